"""Typed, sequence-numbered run records (the executor's event log).

Every firing, event, dispatch, status and operator action of a run is one
record with a ``type`` discriminator, a run-local strictly increasing ``seq``
and a time ``t`` in seconds from the injected clock. The records alone are
enough to rebuild the marking at any step (see :mod:`backend.executor.replay`),
so a run can be logged as JSON lines, persisted and replayed.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Annotated, Any, Literal, TextIO, TypeVar

from pydantic import BaseModel, Field, JsonValue, TypeAdapter, ValidationError

from backend.petri.action_reports import ActionStatus
from backend.petri.errors import NetError
from backend.petri.frozen import FrozenModel

Status = ActionStatus
FinishReason = Literal["dead", "goal", "stopped", "limit"]


class _Record(FrozenModel):
    seq: int = Field(ge=0)
    t: float


class RunStarted(_Record):
    """The run begins: net name, seed, initial marking, accepted conflicts."""

    type: Literal["run_started"] = "run_started"
    run_id: str
    net: str
    seed: int
    marking: dict[str, int]
    accepted_conflicts: list[list[str]] = Field(default_factory=list)
    t_unix_origin: float | None = Field(
        default=None,
        description="Unix time of t = 0 (wall clock), so exports carry absolute timestamps",
    )
    policy: str | None = Field(
        default=None, description="the selection policy's name, when the caller gives it"
    )


class Fired(_Record):
    """A transition fired, consuming the listed action instances and their events."""

    type: Literal["fired"] = "fired"
    transition: str
    consumed: list[str] = Field(default_factory=list, description="request ids of action instances")
    events: list[str] = Field(default_factory=list, description="events the condition saw")
    unused_events: list[str] = Field(
        default_factory=list, description="events of the consumed instances the condition ignores"
    )
    marking_after: dict[str, int] | None = None
    step_pending: int | None = Field(
        default=None,
        ge=0,
        description="on a firing granted by a virtual step only: the grants left after it",
    )


class Selection(FrozenModel):
    """How the action of a dispatch was chosen (paper III.B: "the first step
    consists of selecting which of its translating primitive actions will
    actually run").

    ``draw`` is ``fixed`` for a policy that does not draw (highest declared
    reliability, first declared action); for the learning automaton
    (eqs. 8-10) it is ``exploration`` when the action came from the
    exploration share eps_n of q (uniform over the alternatives) and
    ``probability`` when it was drawn from p, the distribution eq. (9) keeps.
    """

    policy: str = Field(description="learned | highest_reliability | first | another policy's name")
    draw: Literal["fixed", "exploration", "probability"]
    reason: str = Field(description="one line for people: why this action")
    epsilon: float | None = Field(default=None, description="eps_n at the draw (learned)")
    steps: int | None = Field(default=None, ge=0, description="n = sum of trials at the draw")
    probabilities: dict[str, float] | None = Field(
        default=None, description="p_i of every alternative at the draw (eq. 9)"
    )
    estimates: dict[str, float] | None = Field(
        default=None, description="R_hat_i of every alternative at the draw (eq. 8)"
    )
    sampled: dict[str, float] | None = Field(
        default=None, description="q_i = (1 - eps_n) p_i + eps_n / k, what was sampled"
    )
    target: dict[str, float] | None = Field(
        default=None,
        description="lambda_i at the draw (eq. 10): where eq. (9) moves p, not what runs",
    )


class Dispatched(_Record):
    """A primitive action was chosen for a token and sent to its task server."""

    type: Literal["dispatched"] = "dispatched"
    place: str
    action: str
    server: str | None = None
    request_id: str
    parameters: dict[str, JsonValue] = Field(default_factory=dict)
    selection: Selection | None = Field(
        default=None, description="how the action was chosen (policy, draw, p at that moment)"
    )


class ActionStarted(_Record):
    """The task server started the action."""

    type: Literal["action_started"] = "action_started"
    place: str
    request_id: str


class EventRecord(_Record):
    """An event reported by an action; ``ignored`` with a ``reason`` when it does not count."""

    type: Literal["event"] = "event"
    place: str | None = None
    request_id: str
    event: str
    ignored: bool = False
    reason: str | None = None


class ActionFinished(_Record):
    """The action ended with a status (``ignored`` for a request no longer live)."""

    type: Literal["action_finished"] = "action_finished"
    place: str | None = None
    request_id: str
    action: str | None = None
    status: Status
    duration_s: float | None = None
    cost: float | None = None
    message: str | None = None
    ignored: bool = False


class ActionCancelled(_Record):
    """A live action instance was dropped (stop, goal, operator removal)."""

    type: Literal["action_cancelled"] = "action_cancelled"
    place: str
    request_id: str
    reason: str
    dropped_events: list[str] = Field(default_factory=list)


class ActionFenced(_Record):
    """A running action's task server was lost: the action is fenced.

    Until the fence is cleared the driver dispatches nothing to ``server``
    nor to a place whose start consumes one of ``resources`` (the resource
    places the lost action may hold); docs/execution.md, "Fencing".
    """

    type: Literal["action_fenced"] = "action_fenced"
    place: str | None = None
    request_id: str
    server: str | None = None
    resources: list[str] = Field(default_factory=list)
    message: str | None = None


class FenceCleared(_Record):
    """A fence was lifted: its server confirmed the action gone, or an operator cleared it."""

    type: Literal["fence_cleared"] = "fence_cleared"
    request_id: str
    server: str | None = None
    who: str
    why: str


class TokenChanged(_Record):
    """An operator added (delta > 0) or removed tokens."""

    type: Literal["token_changed"] = "token_changed"
    place: str
    delta: int
    who: str
    why: str
    forced: bool = False


class Paused(_Record):
    """No new firings or dispatches from here on."""

    type: Literal["paused"] = "paused"
    who: str
    why: str
    suspend: bool = False


class Resumed(_Record):
    """Firing and dispatching resume."""

    type: Literal["resumed"] = "resumed"
    who: str
    why: str
    cleared_steps: int | None = Field(
        default=None,
        ge=0,
        description="when leaving step mode: the step grants not spent, now dropped",
    )


class StepGranted(_Record):
    """Step-by-step execution on a net without a step place (a virtual step
    place, paper IV): one more firing is allowed while the run is held;
    ``pending`` counts the grants not spent yet, this one included."""

    type: Literal["step_granted"] = "step_granted"
    who: str
    why: str
    pending: int = Field(ge=1)


class BreakpointHit(_Record):
    """A breakpoint on a transition (before it fires) or a place (a token entered)."""

    type: Literal["breakpoint_hit"] = "breakpoint_hit"
    transition: str | None = None
    place: str | None = None


class Stopped(_Record):
    """The run was stopped; the listed requests were cancelled."""

    type: Literal["stopped"] = "stopped"
    who: str
    why: str
    cancelled: list[str] = Field(default_factory=list)


class RunFinished(_Record):
    """The run ended: dead, goal, stopped or limit."""

    type: Literal["run_finished"] = "run_finished"
    reason: FinishReason
    marking: dict[str, int]
    firings: int


Record = Annotated[
    RunStarted
    | Fired
    | Dispatched
    | ActionStarted
    | EventRecord
    | ActionFinished
    | ActionCancelled
    | ActionFenced
    | FenceCleared
    | TokenChanged
    | Paused
    | Resumed
    | StepGranted
    | BreakpointHit
    | Stopped
    | RunFinished,
    Field(discriminator="type"),
]

_ADAPTER: TypeAdapter[Record] = TypeAdapter(Record)

_Defaults = tuple[dict[str, object], list[tuple[str, Callable[[], object]]]]
"""A record class's static defaults by field, and its fields made by a factory."""

_DEFAULTS: dict[type[BaseModel], _Defaults] = {}

RecordT = TypeVar("RecordT", bound=BaseModel)


def _defaults(cls: type[BaseModel]) -> _Defaults:
    found = _DEFAULTS.get(cls)
    if found is None:
        static: dict[str, object] = {}
        factories: list[tuple[str, Callable[[], object]]] = []
        for name, info in cls.model_fields.items():
            if info.default_factory is not None:
                factories.append((name, info.default_factory))  # type: ignore[arg-type]
            elif not info.is_required():
                static[name] = info.default
        found = _DEFAULTS[cls] = (static, factories)
    return found


def build_record(cls: type[RecordT], fields: Mapping[str, object]) -> RecordT:
    """Make a record from fields the executor built itself, without validation.

    This is what ``model_construct`` does, with the defaults resolved once
    per class instead of per record (per-record resolution cost 40 % of the
    executor's hot loop). Tests check that every record equals its
    validated form.
    """
    static, factories = _defaults(cls)
    data = dict(static)
    for name, factory in factories:
        if name not in fields:
            data[name] = factory()
    data.update(fields)
    obj = cls.__new__(cls)
    object.__setattr__(obj, "__dict__", data)
    object.__setattr__(obj, "__pydantic_fields_set__", set(fields))
    object.__setattr__(obj, "__pydantic_extra__", None)
    object.__setattr__(obj, "__pydantic_private__", None)
    return obj


EventSink = Callable[[BaseModel], None]
"""Anything that accepts records, one call per record, in ``seq`` order."""


def record_from_dict(data: object) -> BaseModel:
    """Validate one record (e.g. a parsed JSON line); raise NetError naming the line."""
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "record"
        raise NetError(f"record {where}", first["msg"]) from None


def json_lines(lines: Iterable[str]) -> Iterator[tuple[int, object]]:
    """Each non-blank line of a JSON-lines run log, numbered from 1, parsed.

    Raises:
        NetError: a line that is not JSON, naming ``line N``.
    """
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            yield i, json.loads(line)
        except json.JSONDecodeError as err:
            raise NetError(f"line {i}", f"invalid JSON: {err.msg}") from None


def records_from_json_lines(lines: str | list[str]) -> list[BaseModel]:
    """Parse a JSON-lines run log (as printed by ``rtm run --json``)."""
    text_lines = lines.splitlines() if isinstance(lines, str) else lines
    out: list[BaseModel] = []
    for i, data in json_lines(text_lines):
        try:
            out.append(record_from_dict(data))
        except NetError as err:
            raise NetError(f"line {i}: {err.element}", err.problem) from None
    return out


class ListSink:
    """Keeps every record in memory (tests, replay, the service's run view)."""

    def __init__(self) -> None:
        self.records: list[BaseModel] = []

    def __call__(self, record: BaseModel) -> None:
        self.records.append(record)

    def of_type(self, kind: str) -> list[Any]:
        return [r for r in self.records if getattr(r, "type", None) == kind]


class JsonLinesSink:
    """Writes each record as one JSON line to a text stream and flushes it."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def __call__(self, record: BaseModel) -> None:
        self.stream.write(record.model_dump_json(exclude_none=True))
        self.stream.write("\n")
        self.stream.flush()


class FanOutSink:
    """Sends every record to several sinks in order."""

    def __init__(self, *sinks: EventSink) -> None:
        self.sinks = list(sinks)

    def __call__(self, record: BaseModel) -> None:
        for sink in self.sinks:
            sink(record)
