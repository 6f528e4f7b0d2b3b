"""The net layer: structure, markings, the firing rule, the compiled form,
the robotic-task interpretation, GSPN timing and the net document."""

from backend.petri.compiled import NO_CAPACITY, CompiledNet
from backend.petri.conditions import (
    ConditionSyntaxError,
    Expr,
    parse_condition,
    satisfying_assignment,
)
from backend.petri.document import (
    NetDocument,
    document_from_dict,
    document_from_json,
    document_to_json,
    json_schema,
)
from backend.petri.errors import NetError, NotEnabled
from backend.petri.interpretation import (
    Interpretation,
    PrimitiveAction,
    PrimitiveTask,
    ProblemElementTrial,
)
from backend.petri.layout import Layout, Point
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, PlaceRole, Transition
from backend.petri.semantics import enabled_transitions, fire, is_enabled, why_not_enabled
from backend.petri.timing import (
    PlaceTiming,
    ServerSemantics,
    Timing,
    TransitionKind,
    TransitionTiming,
)

__all__ = [
    "NO_CAPACITY",
    "OMEGA",
    "Arc",
    "ArcKind",
    "CompiledNet",
    "ConditionSyntaxError",
    "Expr",
    "Interpretation",
    "Layout",
    "Marking",
    "NetDocument",
    "NetError",
    "NotEnabled",
    "PetriNet",
    "Place",
    "PlaceRole",
    "PlaceTiming",
    "Point",
    "PrimitiveAction",
    "PrimitiveTask",
    "ProblemElementTrial",
    "ServerSemantics",
    "Timing",
    "Transition",
    "TransitionKind",
    "TransitionTiming",
    "document_from_dict",
    "document_from_json",
    "document_to_json",
    "enabled_transitions",
    "fire",
    "is_enabled",
    "json_schema",
    "parse_condition",
    "satisfying_assignment",
    "why_not_enabled",
]
