"""The catalogue of analyses: one parameter model and one result model per kind.

The service's API (``POST /api/nets/{id}/analysis/{kind}``, ``POST
/api/nets/{id}/jobs``) and the ``rtm`` subcommands take their parameters
from the same :class:`Params` models, so a default, a bound and a
description is written once: OpenAPI documents it, argparse offers it
(:func:`backend.commands._options.add_options`) and :func:`parse_params`
checks it with a message that names the parameter. The result models are
the JSON the API returns (its ``response_model``) and ``rtm ... --json``
prints.

One state limit serves every exploring analysis: ``MAX_STATES`` (5,000,000
markings) for the qualitative report, the GSPN steady state and the
reliability alike, in the CLI and in the service. The service used to stop
GSPN analyses at 200,000 markings; but its analyses run in a job process of
their own, at lower priority and cancellable, so a large limit cannot hold
the web server, and the lower limit only refused nets the CLI solves.

This module imports nothing heavy (pydantic only): the web server and the
CLI read the catalogue without loading the engines.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    JsonValue,
    ModelWrapValidatorHandler,
    ValidationError,
    create_model,
    model_validator,
)

from backend.analysis.statespace_limit import MAX_STATES
from backend.petri.errors import NetError


class Params(BaseModel):
    """Parameters of one analysis kind (``kind``): strict JSON types (an
    integer is no float, a bool no number), no unknown key."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    kind: ClassVar[str] = ""

    @model_validator(mode="wrap")
    @classmethod
    def _name_the_parameter(cls, data: Any, handler: ModelWrapValidatorHandler[Params]) -> Params:
        """Any error as a :class:`NetError` naming ``params.<name>`` and its
        type and bounds; pydantic carries it as the error's ``ctx["error"]``,
        which the API answers as such (422) and :func:`parse_params` re-raises."""
        if isinstance(data, cls):
            return data
        if not isinstance(data, dict):
            raise NetError("params", f"must be a JSON object of {cls.kind}'s parameters")
        unknown = sorted(set(data) - set(cls.model_fields))
        if unknown:
            raise NetError(
                f"params.{unknown[0]}",
                f"unknown parameter of {cls.kind}; its parameters are "
                + ", ".join(sorted(cls.model_fields)),
            )
        try:
            return handler(data)
        except ValidationError as err:
            first = err.errors()[0]
            name = str(first["loc"][0])
            raise NetError(
                f"params.{name}", _problem(cls, name, data.get(name), first["msg"])
            ) from None


def _int(default: int, low: int, high: int, description: str) -> Any:
    return Field(default=default, ge=low, le=high, description=description)


def _num(default: float | None, description: str, **bounds: float) -> Any:
    """A finite number, ``>= 0`` unless other bounds are given."""
    return Field(
        default=default, allow_inf_nan=False, description=description, **(bounds or {"ge": 0.0})
    )


MaxStates = Annotated[
    int,
    Field(
        ge=1,
        le=1_000_000_000,
        description="stop after N reachable markings (exit code 3 in the CLI)",
    ),
]
Rho = Annotated[
    float | None,
    Field(
        ge=0.0,
        allow_inf_nan=False,
        description="weight rho of the cost in J = 1 - R + rho C (eq. (5)); default 1/max C",
    ),
]


class QualitativeParams(Params):
    """Boundedness, liveness, reversibility, invariants, conflicts (paper II.D)."""

    kind: ClassVar[str] = "qualitative"
    max_states: MaxStates = MAX_STATES


class CoverabilityParams(Params):
    """The coverability tree (Karp-Miller), as a graph."""

    kind: ClassVar[str] = "coverability"
    max_nodes: int = _int(20_000, 1, 1_000_000_000, "stop after N tree nodes")


class EvaluateParams(Params):
    """Task strings ranked by J = 1 - R + rho C (paper eqs. (1)-(7))."""

    kind: ClassVar[str] = "evaluate"
    rho: Rho = None
    cycle_bound: int = _int(2, 0, 50, "times a path may re-enter a node through its duplicates")
    max_strings: int = _int(10_000, 1, 1_000_000, "stop after N task strings")
    policy: Literal["best", "learned"] = Field(
        default="best",
        description="best: each task's action of least J; learned: the probabilities given",
    )
    probabilities: dict[str, dict[str, float] | None] | None = Field(
        default=None,
        description="for policy learned: {task: {action: probability}}",
        json_schema_extra={"expected": "{task: {action: probability}}"},
    )


class LearnParams(Params):
    """The learning scheme of eqs. (8)-(10) simulated per primitive task."""

    kind: ClassVar[str] = "learn"
    episodes: int = _int(200, 1, 100_000, "runs of each primitive task")
    seed: int = _int(0, 0, 2**63 - 1, "seed of the simulation")
    rho: Rho = None
    exploration: float = _num(
        1.0, "c of the decaying exploration c/sqrt(n+1); 0 = the paper's scheme exactly"
    )


class GspnParams(Params):
    """Steady state of the net's GSPN (paper II.C; docs/gspn.md)."""

    kind: ClassVar[str] = "gspn"
    max_states: MaxStates = MAX_STATES
    tol: float = _num(1e-10, "residual ||pi Q||_1 to reach", gt=0.0, lt=1.0)


class ReliabilityParams(Params):
    """Task reliability, mean completion time and P(T <= t) (paper II.C)."""

    kind: ClassVar[str] = "reliability"
    deadlines: list[float] = Field(
        default=[],  # pydantic copies it for each instance
        description="times in seconds for P(T <= t)",
        json_schema_extra={"expected": "a list of times in seconds"},
    )
    success: dict[str, int] | None = Field(
        default=None,
        description="success marking {place: tokens} (default: the goal marking)",
        json_schema_extra={"expected": "{place: tokens}"},
    )
    reliability: dict[str, float] | None = Field(
        default=None,
        description="reliability of P-timed primitive-task places {place: R}",
        json_schema_extra={"expected": "{name: probability}"},
    )
    max_states: MaxStates = MAX_STATES


# ---------------------------------------------------------------- results


class Result(BaseModel):
    """What an analysis returns (extra keys pass through unchanged)."""

    model_config = ConfigDict(extra="allow")


class ConflictWitness(BaseModel):
    """Two transitions of a set whose conditions hold together under
    ``events``, enabled together at ``marking`` (when one was found)."""

    model_config = ConfigDict(extra="allow")

    transitions: list[str]
    events: dict[str, bool]
    marking: dict[str, int | Literal["omega"]] | None = None


class Conflict(BaseModel):
    """A conflict set: transitions sharing an input place, and whether their
    conditions exclude each other (paper II.D)."""

    place: str
    transitions: list[str]
    exclusive: bool
    witness: ConflictWitness | None = None


class QualitativeResult(Result):
    """The figures of ``rtm analyze --json``; None where a figure is unknown
    (state limit reached, or the net is unbounded)."""

    places: int
    transitions: int
    bounded: bool | None
    safe: bool | None
    place_bounds: dict[str, int | Literal["omega"]] | None
    max_tokens_in_marking: int | Literal["omega"] | None
    reachable_markings: int | None
    deadlock_markings: int | None
    deadlock_trace: list[str] | None
    transition_liveness: dict[str, str | None] | None
    live: bool | None
    reversible: bool | None
    home_markings: int | None
    omega_places: list[str]
    coverability_nodes: int
    p_semiflows: list[dict[str, int]]
    t_semiflows: list[dict[str, int]]
    # "farkas": every minimal semiflow; "flow_basis": the positive vectors of
    # an integer flow basis (big nets), the other vectors in *_flows_signed;
    # "none": not enumerated
    semiflow_method: Literal["farkas", "flow_basis", "none"] = "farkas"
    p_flows_signed: list[dict[str, int]] | None = None
    t_flows_signed: list[dict[str, int]] | None = None
    conflicts: list[Conflict]
    partial: bool
    approximate: bool
    notes: list[str]


class TreeNode(BaseModel):
    id: int
    marking: dict[str, int | Literal["omega"]]
    kind: str
    parent: int | None
    via: str | None
    depth: int
    duplicate_of: int | None


class TreeEdge(BaseModel):
    source: int
    transition: str
    target: int


class CoverabilityResult(Result):
    nodes: list[TreeNode]
    edges: list[TreeEdge]
    omega_places: list[str]
    bounded: bool
    complete: bool
    approximate: bool
    notes: list[str]


class TaskFigures(BaseModel):
    """R, C and J of a primitive task with its selected action."""

    R: float
    C: float
    J: float
    action: str | None


class EvaluateResult(Result):
    rho: float
    policy: str
    limit_reached: bool
    strings: list[dict[str, JsonValue]]
    best: dict[str, JsonValue] | None
    tasks: dict[str, TaskFigures]


class LearnedTask(BaseModel):
    optimal: str
    final_choice: str
    final: dict[str, JsonValue]
    curve: list[dict[str, JsonValue]]


class LearnResult(Result):
    episodes: int
    seed: int
    rho: float
    tasks: dict[str, LearnedTask]


class GspnResult(Result):
    tangible_markings: int
    vanishing_markings: int
    mean_tokens: dict[str, float]
    throughput: dict[str, float]
    residual: float
    method: str
    iterations: int

    @classmethod
    def of(cls, res: Any) -> GspnResult:
        """From :class:`backend.analysis.gspn.SteadyStateResult` (``rtm gspn`` and the API)."""
        return cls(**{name: getattr(res, name) for name in cls.model_fields})


class CdfPoint(BaseModel):
    t: float
    p: float


class ReliabilityResult(Result):
    p_success: float
    p_failure: float
    mean_time: float | None = Field(description="None when the task may run forever")
    cdf: list[CdfPoint]
    cdf_success: list[CdfPoint]
    tangible_markings: int
    vanishing_markings: int

    @classmethod
    def of(cls, res: Any, finite: bool = True) -> ReliabilityResult:
        """From :class:`backend.analysis.gspn.ReliabilityResult`; an infinite mean
        time is None unless ``finite`` is False (``rtm reliability`` prints inf)."""
        mean = res.mean_time
        return cls(
            p_success=res.p_success,
            p_failure=res.p_failure,
            mean_time=None if finite and not math.isfinite(mean) else mean,
            cdf=[CdfPoint(t=t, p=p) for t, p in res.cdf],
            cdf_success=[CdfPoint(t=t, p=p) for t, p in res.cdf_success],
            tangible_markings=res.tangible_markings,
            vanishing_markings=res.vanishing_markings,
        )


# ---------------------------------------------------------------- the table

PARAMS: dict[str, type[Params]] = {
    m.kind: m
    for m in (
        QualitativeParams,
        CoverabilityParams,
        EvaluateParams,
        LearnParams,
        GspnParams,
        ReliabilityParams,
    )
}
RESULTS: dict[str, type[Result]] = {
    "qualitative": QualitativeResult,
    "coverability": CoverabilityResult,
    "evaluate": EvaluateResult,
    "learn": LearnResult,
    "gspn": GspnResult,
    "reliability": ReliabilityResult,
}
KINDS = tuple(PARAMS)


def _problem(model: type[Params], name: str, value: object, pydantic_msg: str) -> str:
    """The message for a bad value of parameter ``name``: its type and bounds."""
    field = model.model_fields[name]
    bounds = {
        k: getattr(m, k) for m in field.metadata for k in ("ge", "gt", "le", "lt") if hasattr(m, k)
    }
    if field.annotation is int:
        return f"must be an integer in [{bounds['ge']}, {bounds['le']}], got {value!r}"
    if field.annotation in (float, float | None):
        if "lt" in bounds:
            return f"must be a finite number in ({bounds['gt']:g}, {bounds['lt']:g}), got {value!r}"
        return f"must be a finite number >= {bounds['ge']:g}, got {value!r}"
    extra = field.json_schema_extra
    if isinstance(extra, dict) and "expected" in extra:
        return f"must be {extra['expected']}"
    return pydantic_msg


def parse_params(kind: str, raw: object) -> Params:
    """``raw`` (a JSON object, or None for every default) checked as the
    parameters of ``kind``.

    Raises:
        NetError: ``kind`` unknown (element ``kind``), or a parameter unknown
            or out of its type and bounds (element ``params.<name>``).
    """
    model = PARAMS.get(kind)
    if model is None:
        raise NetError(
            "kind", f"unknown analysis {kind!r}; choose one of {', '.join(sorted(PARAMS))}"
        )
    try:
        return model.model_validate({} if raw is None else raw)
    except ValidationError as err:
        raise named_error(err) from None


def named_error(err: ValidationError) -> NetError | ValidationError:
    """The :class:`NetError` a Params validator raised inside ``err``, if any."""
    for e in err.errors():
        cause = (e.get("ctx") or {}).get("error")
        if isinstance(cause, NetError):
            return cause
    return err


def _job_request(model: type[Params]) -> type[BaseModel]:
    kind = model.kind
    return create_model(
        f"{model.__name__.removesuffix('Params')}Job",
        __config__=ConfigDict(extra="forbid"),
        __doc__=f"A {kind} analysis job: ``kind`` {kind!r} and its parameters.",
        kind=(Literal[kind], Field(description="the analysis")),  # type: ignore[valid-type]
        params=(model, Field(default_factory=model)),
    )


def defaults(kind: str) -> dict[str, JsonValue]:
    """Every parameter of ``kind`` with its default value, as JSON."""
    return PARAMS[kind]().model_dump(mode="json")


JOBS: tuple[type[BaseModel], ...] = tuple(_job_request(m) for m in PARAMS.values())
JobRequest = Annotated[Union[JOBS], Field(discriminator="kind")]  # noqa: UP007
"""``POST /api/nets/{id}/jobs``: one body model per kind, told apart by ``kind``."""


__all__ = [
    "KINDS",
    "MAX_STATES",
    "PARAMS",
    "RESULTS",
    "CoverabilityParams",
    "CoverabilityResult",
    "EvaluateParams",
    "EvaluateResult",
    "GspnParams",
    "GspnResult",
    "JobRequest",
    "LearnParams",
    "LearnResult",
    "Params",
    "QualitativeParams",
    "QualitativeResult",
    "ReliabilityParams",
    "ReliabilityResult",
    "Result",
    "defaults",
    "named_error",
    "parse_params",
]
