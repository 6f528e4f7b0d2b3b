"""The net document: structure, robotic-task interpretation, GSPN timing and
layout in one JSON document (schema: docs/net.schema.json).

Cross references are checked here: every element named by the
interpretation, the timing or the layout exists and has the right kind, the
events used by conditions are declared, and the conditions parse.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue, ValidationError, model_validator

from backend.petri.conditions import Expr, parse_condition
from backend.petri.errors import NetError
from backend.petri.interpretation import Interpretation
from backend.petri.layout import Layout
from backend.petri.net import PetriNet, PlaceRole
from backend.petri.timing import Timing

FORMAT = "rtm-net"
VERSION = 1


class NetDocument(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    format: Literal["rtm-net"] = FORMAT
    version: Literal[1] = VERSION
    name: str = ""
    description: str = ""
    net: PetriNet = Field(default_factory=PetriNet)
    interpretation: Interpretation = Field(default_factory=Interpretation)
    timing: Timing = Field(default_factory=Timing)
    layout: Layout = Field(default_factory=Layout)

    @model_validator(mode="after")
    def _check_references(self) -> NetDocument:
        check_references(self)
        return self

    def conditions(self) -> dict[str, Expr]:
        """Parsed condition of every transition (``true`` where none is given)."""
        from backend.petri.conditions import TRUE

        parsed = {
            t: parse_condition(c, f"transition {t}")
            for t, c in self.interpretation.conditions.items()
        }
        return {t.id: parsed.get(t.id, TRUE) for t in self.net.transitions}


def check_references(doc: NetDocument) -> None:
    net, interp = doc.net, doc.interpretation
    places = {p.id: p for p in net.places}
    transitions = set(net.transition_ids)
    events = set(interp.events)
    if len(events) != len(interp.events):
        raise NetError("interpretation.events", "an event is declared twice")
    seen_tasks: set[str] = set()
    for task in interp.primitive_tasks:
        where = f"primitive task {task.place}"
        if task.place not in places:
            raise NetError(where, "no such place")
        if places[task.place].role is not PlaceRole.PRIMITIVE_TASK:
            raise NetError(
                where, f"place role is {places[task.place].role.value!r}, not 'primitive_task'"
            )
        if task.place in seen_tasks:
            raise NetError(where, "declared twice")
        seen_tasks.add(task.place)
        names = [a.name for a in task.actions]
        if len(set(names)) != len(names):
            raise NetError(where, "two primitive actions have the same name")
        outputs = set(net.output_transitions(task.place))
        for label, group in (
            ("success", task.success_transitions),
            ("failure", task.failure_transitions),
            ("error", task.error_transitions),
        ):
            for t in group:
                if t not in transitions:
                    raise NetError(where, f"{label} transition {t!r} does not exist")
                if t not in outputs:
                    raise NetError(
                        where, f"{label} transition {t!r} is not an output transition of the place"
                    )
    for t, text in interp.conditions.items():
        if t not in transitions:
            raise NetError(f"condition of {t}", "no such transition")
        expr = parse_condition(text, f"transition {t}")
        unknown = sorted(expr.events() - events)
        if unknown:
            raise NetError(
                f"transition {t}", f"condition uses undeclared event(s) {', '.join(unknown)}"
            )
    for element in interp.hidden:
        if element not in places and element not in transitions:
            raise NetError(f"hidden element {element}", "no such place or transition")
    for label, marking in (("goal_marking", interp.goal_marking or {}),):
        for p, n in marking.items():
            if p not in places:
                raise NetError(f"{label} place {p}", "no such place")
            if n < 0:
                raise NetError(f"{label} place {p}", "negative token count")
    if interp.step_place is not None:
        sp = places.get(interp.step_place)
        if sp is None:
            raise NetError(f"step_place {interp.step_place}", "no such place")
        if sp.role is not PlaceRole.CONTROL:
            raise NetError(f"step_place {interp.step_place}", "must be a control place")
    for t in doc.timing.transitions:
        if t not in transitions:
            raise NetError(f"timing of {t}", "no such transition")
    for p in doc.timing.places:
        if p not in places:
            raise NetError(f"timing of {p}", "no such place")
    for n in doc.layout.nodes:
        if n not in places and n not in transitions:
            raise NetError(f"layout of {n}", "no such place or transition")
    arc_ids = {a.id for a in net.arcs}
    for a in doc.layout.arcs:
        if a not in arc_ids:
            raise NetError(f"layout of arc {a}", "no such arc")
    for fold, members in doc.layout.folds.items():
        if fold in places or fold in transitions or fold in arc_ids:
            raise NetError(f"fold {fold}", "its id is already the id of a net element")
        for m in members:
            if m not in places and m not in transitions:
                raise NetError(f"fold {fold}", f"no such place or transition {m!r}")


def _name_location(data: object, loc: tuple[int | str, ...]) -> str:
    """Turn a pydantic location into words: ('net', 'places', 0, 'x') becomes
    "net.places[p1].x" when the first place has id p1."""
    parts: list[str] = []
    node: object = data
    for key in loc:
        if isinstance(key, int) and isinstance(node, list) and key < len(node):
            node = node[key]
            ident = None
            if isinstance(node, dict):
                ident = node.get("id") or node.get("place") or node.get("name")
                if not ident and "source" in node:
                    ident = f"{node.get('source')}->{node.get('target')}"
            parts[-1:] = [f"{parts[-1] if parts else ''}[{ident if ident else key}]"]
            continue
        parts.append(str(key))
        node = node.get(key) if isinstance(node, dict) else None
    return ".".join(parts) or "document"


def _describe_validation_error(err: ValidationError, data: object = None) -> NetError:
    first = err.errors()[0]
    loc = _name_location(data, tuple(first["loc"]))
    msg = first["msg"]
    ctx = first.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, NetError):
        return cause
    msg = msg.removeprefix("Value error, ")
    return NetError(loc, msg)


def document_from_dict(data: object) -> NetDocument:
    """Validate a parsed JSON value as a net document; raise :class:`NetError`."""
    if not isinstance(data, dict):
        raise NetError("document", "a net document must be a JSON object")
    try:
        return NetDocument.model_validate(data)
    except ValidationError as err:
        raise _describe_validation_error(err, data) from None


def document_from_json(text: str | bytes) -> NetDocument:
    """Parse and validate a JSON net document within the input bounds of
    :mod:`backend.petri.limits` (depth, digits, Unicode); raise NetError."""
    from backend.petri.limits import loads_json

    return document_from_dict(loads_json(text, "document"))


def document_to_json(doc: NetDocument, indent: int | None = 2) -> str:
    return doc.model_dump_json(indent=indent, exclude_defaults=False)


def json_schema() -> dict[str, JsonValue]:
    return NetDocument.model_json_schema()
