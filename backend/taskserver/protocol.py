"""The executor <-> PN Task Server protocol, version 1 (docs/taskserver-protocol.md).

One websocket connection carries JSON text frames, one message each, with a
``type`` discriminator. Every message schema is defined here once; both the
server and the client validate what they receive with :func:`parse_message`.

Client to server: ``hello`` (must be first: version and shared token),
``execute``, ``cancel``, ``suspend``, ``resume``, ``heartbeat``.
Server to client: ``welcome``, ``started``, ``event``, ``progress``,
``finished``, ``ack``, ``error``, ``heartbeat``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    Field,
    JsonValue,
    StrictInt,
    StrictStr,
    TypeAdapter,
    ValidationError,
)

from backend.petri.action_reports import ActionStatus
from backend.petri.errors import NetError
from backend.petri.frozen import FrozenModel
from backend.petri.limits import loads_json

PROTOCOL_VERSION = 1

RequestId = Annotated[str, Field(min_length=1, max_length=200)]
FinishStatus = Literal[ActionStatus, "cancelled"]
"""How an action ended on the server: an action's status, or cancelled by the client."""
ErrorCode = Literal[
    "unauthorized",
    "version_mismatch",
    "bad_message",
    "unknown_action",
    "bad_parameter",
    "unknown_request",
    "not_supported",
    "internal",
]


class _Msg(FrozenModel):
    """A protocol message: unknown keys are a protocol error."""


class Hello(_Msg):
    """Client, first message: protocol version and shared token."""

    type: Literal["hello"] = "hello"
    # Strict: "1" or 1.0 is no protocol version (a client of another protocol).
    version: StrictInt
    token: StrictStr
    client: str = ""


class ActionInfo(_Msg):
    """One action the server hosts, as announced in ``welcome``."""

    name: str
    task: str
    suspendable: bool = False
    parameters: list[str] = Field(default_factory=list)
    kill_grace_s: float | None = None  # SIGTERM -> SIGKILL grace of its process group


class Welcome(_Msg):
    """Server: the session is open; heartbeat settings and hosted actions."""

    type: Literal["welcome"] = "welcome"
    version: int = PROTOCOL_VERSION
    server: str
    heartbeat_s: float
    dead_after_s: float
    actions: list[ActionInfo] = Field(default_factory=list)
    # The warden's lease: an action is killed at most lease_s + its
    # kill_grace_s after the server's last renewal (None: no warden).
    lease_s: float | None = None


class Execute(_Msg):
    """Client: run an action (idempotent by ``id``)."""

    type: Literal["execute"] = "execute"
    id: RequestId
    task: str = ""
    action: str
    parameters: dict[str, JsonValue] = Field(default_factory=dict)


class Cancel(_Msg):
    """Client: kill a running action."""

    type: Literal["cancel"] = "cancel"
    id: RequestId


class Suspend(_Msg):
    """Client: SIGSTOP a suspendable action."""

    type: Literal["suspend"] = "suspend"
    id: RequestId


class Resume(_Msg):
    """Client: SIGCONT a suspended action."""

    type: Literal["resume"] = "resume"
    id: RequestId


class Heartbeat(_Msg):
    """Both ways: liveness."""

    type: Literal["heartbeat"] = "heartbeat"


class Started(_Msg):
    """Server: the command runs (``duplicate``: it already did)."""

    type: Literal["started"] = "started"
    id: RequestId
    duplicate: bool = False


class EventMsg(_Msg):
    """Server: an event reported while the action runs."""

    type: Literal["event"] = "event"
    id: RequestId
    event: str


class Progress(_Msg):
    """Server: progress of a running action."""

    type: Literal["progress"] = "progress"
    id: RequestId
    fraction: float | None = None
    message: str | None = None


class Finished(_Msg):
    """Server: the action ended (exactly once per request)."""

    type: Literal["finished"] = "finished"
    id: RequestId
    status: FinishStatus
    duration_s: float
    cost: float | None = None
    exit_code: int | None = None
    message: str | None = None
    duplicate: bool = False


class Ack(_Msg):
    """Server: answer to cancel, suspend or resume."""

    type: Literal["ack"] = "ack"
    id: RequestId
    op: Literal["cancel", "suspend", "resume"]
    ok: bool
    message: str | None = None


class Error(_Msg):
    """Server: a refusal or a protocol error, with the request id when it concerns one."""

    type: Literal["error"] = "error"
    code: ErrorCode
    message: str
    id: str | None = None


Message = Annotated[
    Hello
    | Welcome
    | Execute
    | Cancel
    | Suspend
    | Resume
    | Heartbeat
    | Started
    | EventMsg
    | Progress
    | Finished
    | Ack
    | Error,
    Field(discriminator="type"),
]

_ADAPTER: TypeAdapter[Message] = TypeAdapter(Message)


class ProtocolError(ValueError):
    """A frame that is not a valid protocol message."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(problem)


def parse_message(frame: str | bytes) -> BaseModel:
    """Validate one frame; raise :class:`ProtocolError` naming the field at fault."""
    try:
        data = loads_json(frame, "frame")
    except NetError as err:
        raise ProtocolError(f"not JSON within bounds: {err.problem}") from None
    if not isinstance(data, dict):
        raise ProtocolError("a message must be a JSON object")
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "message"
        raise ProtocolError(f"{where}: {first['msg']}") from None


def encode(message: BaseModel) -> str:
    """One frame for ``message`` (None fields left out)."""
    return message.model_dump_json(exclude_none=True)
