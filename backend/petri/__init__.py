"""The net layer: structure, markings, the firing rule, the compiled form,
the robotic-task interpretation, GSPN timing and the net document.

The public names are re-exported here lazily (PEP 562), as in
:mod:`backend.analysis`: importing one module of the layer (the compiled
net, say, which needs only numpy) does not load the document models and
pydantic with it.
"""

from __future__ import annotations

from backend.petri.lazy_exports import lazy_exports

_EXPORTS: dict[str, tuple[str, ...]] = {
    "compiled": ("NO_CAPACITY", "CompiledNet"),
    "conditions": ("ConditionSyntaxError", "Expr", "parse_condition", "satisfying_assignment"),
    "document": (
        "NetDocument",
        "document_from_dict",
        "document_from_json",
        "document_to_json",
        "json_schema",
    ),
    "errors": ("NetError", "NotEnabled"),
    "interpretation": ("Interpretation", "PrimitiveAction", "PrimitiveTask", "ProblemElementTrial"),
    "layout": ("Layout", "Point"),
    "marking": ("OMEGA", "Marking"),
    "net": ("Arc", "ArcKind", "PetriNet", "Place", "PlaceRole", "Transition"),
    "semantics": ("enabled_transitions", "fire", "is_enabled", "why_not_enabled"),
    "timing": ("PlaceTiming", "ServerSemantics", "Timing", "TransitionKind", "TransitionTiming"),
}
__all__, __getattr__, __dir__ = lazy_exports("backend.petri", _EXPORTS)
