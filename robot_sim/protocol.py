"""Messages between the Puma driver and the RSI (paper Fig. 3: RSI <-> USP).

The driver listens on a Unix domain socket; every request is one JSON
object on one line, every reply one JSON line (JSON lines: debuggable with
``socat - UNIX-CONNECT:PATH``)::

    {"op": "move_pose", "args": {"T_world_tcp": [[...]], "duration_s": 1.2}}
    {"ok": true, "result": {"motion": 3, "duration_s": 1.2}}
    {"ok": false, "element": "T_world_tcp", "problem": "no IK solution ..."}

Poses travel as nested 4 x 4 lists (row major, metres). The shared pose
convention of both ends lives here too (:func:`grasp_pose`).
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal, TypedDict

import numpy as np

from robot_sim.errors import RobotSimError

PROTOCOL_VERSION = 1
"""Bumped on any incompatible change of the messages below."""

OPS: dict[str, tuple[str, ...]] = {
    "ping": (),
    "state": (),
    "move_joints": ("q_rad", "duration_s"),
    "move_pose": ("T_world_tcp", "duration_s"),
    "move_line": ("T_world_tcp", "duration_s"),
    "wait": ("timeout_s",),
    "wait_sim": ("duration_s",),
    "abort": (),
    "gripper": ("close",),
    "locate": ("pictures",),
    "fault": ("kind", "joint"),
    "reset_workcell": ("seed",),
    "set_label": ("text",),
}
"""Operation -> the argument names it accepts (all others are refused)."""

FAULT_KINDS = ("stall_joint", "blind_camera", "clear")
"""Fault injection switches of the driver."""

MAX_LINE_BYTES = 1 << 20
"""Longest accepted request line; longer input is refused, not buffered."""

Pose = list[list[float]]
"""A homogeneous transform as 4 nested rows of 4 (metres)."""

MotionState = Literal["moving", "settling", "done", "fault", "aborted"]


# -- the results of the operations (the ``result`` of an ok reply) ----------------------
class PingResult(TypedDict):
    version: int
    pid: int


class Located(TypedDict):
    """The last successful locate: the object's estimated xy and the grasp pose there."""

    xy_m: list[float]
    T_world_tcp: Pose


class GripperState(TypedDict):
    width_m: float
    held: str | None


class ObjectState(TypedDict):
    T_world_obj: Pose
    size_m: list[float]


class MotionInfo(TypedDict):
    id: int
    state: MotionState
    fault: str | None


class FaultState(TypedDict):
    stalled: list[int]
    joint_limit: list[int]
    torque_saturated: list[int]
    camera_blind: bool


class StateResult(TypedDict):
    """Everything an action needs to know about the cell (op ``state``)."""

    t_s: float
    q_rad: list[float]
    qd_rad_s: list[float]
    home_q_rad: list[float]
    T_world_tcp: Pose
    gripper: GripperState
    objects: dict[str, ObjectState]
    place_T_world_tcp: Pose
    object_z_m: float
    located: Located | None
    label: str
    motion: MotionInfo | None
    motion_done: bool
    faults: FaultState
    underruns: int
    frames_sent: int


class MotionQueued(TypedDict, total=False):
    """A motion was queued (``move_joints``, ``move_pose``, ``move_line``)."""

    motion: int
    duration_s: float
    goal_q_rad: list[float]  # move_pose: the IK solution chosen


class WaitResult(TypedDict, total=False):
    """How the last motion ended (``wait``); without a motion only state, fault, t_s, timeout."""

    motion: int
    state: MotionState
    fault: str | None
    timeout: bool
    t_s: float
    elapsed_s: float
    tcp_error_m: float
    q_error_rad: float


class TimeResult(TypedDict):
    t_s: float


class AbortResult(TypedDict):
    q_rad: list[float]


class GripperResult(TypedDict):
    held: str | None
    object: str | None
    width_m: float
    offset_m: float | None


class LocateResult(TypedDict):
    success: bool
    reason: str
    estimate_xy_m: list[float] | None
    error_m: float | None
    cost: float
    duration_s: float
    reliability: float


class FaultResult(TypedDict):
    stalled: list[int]
    camera_blind: bool


class ResetResult(TypedDict):
    seed: int
    T_world_obj: Pose


class LabelResult(TypedDict):
    label: str


Result = (
    PingResult
    | StateResult
    | MotionQueued
    | WaitResult
    | TimeResult
    | AbortResult
    | GripperResult
    | LocateResult
    | FaultResult
    | ResetResult
    | LabelResult
)
"""The ``result`` of an ok reply, by operation."""

JsonObject = dict[str, object]
"""A decoded JSON object whose keys are checked where it is used."""


def encode(obj: JsonObject | Result) -> bytes:
    """One JSON line (UTF-8, newline terminated)."""
    return (json.dumps(obj, separators=(",", ":"), allow_nan=False) + "\n").encode()


def request(op: str, **args: Any) -> bytes:
    """Encode a request line."""
    return encode({"op": op, "args": args})


def parse_request(line: bytes) -> tuple[str, JsonObject]:
    """Decode and check one request line.

    Returns:
        (op, args) with op in :data:`OPS` and only its declared arguments.

    Raises:
        RobotSimError: Not JSON, not an object, unknown op or argument.
    """
    try:
        obj = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RobotSimError("request", f"not a JSON line: {err}") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("op"), str):
        raise RobotSimError("request", 'expected an object {"op": NAME, "args": {...}}')
    op = obj["op"]
    if op not in OPS:
        raise RobotSimError("op", f"unknown operation {op!r}; known: {', '.join(OPS)}")
    args = obj.get("args", {})
    if not isinstance(args, dict):
        raise RobotSimError(f"{op}.args", "must be an object")
    for name in args:
        if name not in OPS[op]:
            raise RobotSimError(f"{op}.{name}", "is not an argument of this operation")
    extra = set(obj) - {"op", "args"}
    if extra:
        raise RobotSimError("request", f"unknown fields {sorted(extra)}")
    return op, args


def reply_ok(result: Result) -> bytes:
    """Encode a successful reply."""
    return encode({"ok": True, "result": result})


def reply_error(element: str, problem: str) -> bytes:
    """Encode a refusal naming the element and the problem."""
    return encode({"ok": False, "element": element, "problem": problem})


def parse_reply(line: bytes) -> JsonObject:
    """Decode a reply; a refusal is raised as :class:`RobotSimError`."""
    try:
        obj = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RobotSimError("reply", f"driver sent something that is not JSON: {err}") from None
    if not isinstance(obj, dict) or "ok" not in obj:
        raise RobotSimError("reply", "driver sent a reply without 'ok'")
    if not obj["ok"]:
        raise RobotSimError(str(obj.get("element", "driver")), str(obj.get("problem", "refused")))
    result = obj.get("result", {})
    return result if isinstance(result, dict) else {"value": result}


# -- argument checks shared by the driver ----------------------------------------------


def number(op: str, name: str, value: Any, *, lo: float | None = None, hi: float | None = None):
    """A finite float within [lo, hi], else a RobotSimError naming ``op.name``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RobotSimError(f"{op}.{name}", f"must be a finite number, got {value!r}")
    if lo is not None and value < lo:
        raise RobotSimError(f"{op}.{name}", f"{value!r} is below the minimum {lo:g}")
    if hi is not None and value > hi:
        raise RobotSimError(f"{op}.{name}", f"{value!r} is above the maximum {hi:g}")
    return float(value)


def pose(op: str, name: str, value: Any) -> np.ndarray:
    """A finite rigid transform (4 x 4, orthonormal rotation), else a RobotSimError."""
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise RobotSimError(f"{op}.{name}", "must be a 4 x 4 list of numbers") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise RobotSimError(f"{op}.{name}", "must be a finite 4 x 4 homogeneous transform")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise RobotSimError(f"{op}.{name}", "rotation part is not a proper rotation matrix")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise RobotSimError(f"{op}.{name}", "last row must be [0, 0, 0, 1]")
    return T


# -- pose convention ---------------------------------------------------------------------


GRASP_PITCH_RAD = math.radians(-55.0)
"""Tilt of the tool from straight down, outward along the radial direction.

With the Toolbox's Puma 560 joint limits (q3 within +-135 deg, q5 within
+-100 deg) a straight-down tool is out of reach over most of a table below
the shoulder; tilted 55 deg outward, the whole pick area keeps >= 15 deg
from every joint limit.
"""


def grasp_pose(
    x_m: float, y_m: float, z_m: float, pitch_rad: float = GRASP_PITCH_RAD
) -> np.ndarray:
    """World TCP pose of a top grasp at (x, y, z), tool tilted outward by ``pitch``.

    ``R = Rz(atan2(y, x)) Ry(pitch) Rx(pi)`` (elementary rotations, Corke
    2017 section 2.2): facing away from the robot base, tool z pointing down
    (pitch 0) or down and outward (pitch < 0); the jaws close along the
    horizontal tool y axis.

    Example:
        >>> T = grasp_pose(0.5, 0.0, 0.4, pitch_rad=0.0)
        >>> [float(v) for v in T[:3, 2]]
        [0.0, 0.0, -1.0]
    """
    yaw = math.atan2(y_m, x_m)
    cz, sz = math.cos(yaw), math.sin(yaw)
    cy, sy = math.cos(pitch_rad), math.sin(pitch_rad)
    Rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = (x_m, y_m, z_m)
    return T


def as_list(T: np.ndarray) -> list[list[float]]:
    """A pose as nested lists for JSON."""
    return [[float(v) for v in row] for row in np.asarray(T)]
