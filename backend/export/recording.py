"""A run as an MCAP recording for Foxglove.

Channels (JSON messages, each with a JSON schema):

* ``/rtm/records``: every run record as stored (schema: the record union);
* ``/rtm/marking``: the marking after each firing and token change, by the
  state equation m' = m + C[:, t] (Murata 1989, eq. (6)) from the run's
  initial marking;
* ``/rtm/task/<place>``: per primitive task, the action and its state
  (running, then its outcome, or cancelled): the action timeline
  (Foxglove's State Transitions panel);
* ``/puma/joint_states`` (Puma runs, from the driver's trace): joint angles
  and velocities at the driver's rate, shaped like sensor_msgs/JointState;
* ``/tf``: the trace's task frames (tool centre point, the object) as
  ``foxglove.FrameTransform``.

Log times are Unix nanoseconds (the run's origin + t), so the robot's
samples and the net's records share one time axis.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from typing import Any

from pydantic import JsonValue, TypeAdapter

from backend.executor.records import Record
from backend.export.mcap_writer import McapWriter
from backend.export.robot_trace import TraceSample
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument

_INTEGER: JsonValue = {"type": "integer"}
_NUMBER: JsonValue = {"type": "number"}
_STRING: JsonValue = {"type": "string"}
_STRING_OR_NULL: JsonValue = {"type": ["string", "null"]}


def _object(title: str | None = None, **properties: JsonValue) -> dict[str, JsonValue]:
    """A JSON Schema object with these properties (titled: a channel's schema)."""
    titled: dict[str, JsonValue] = {"title": title} if title else {}
    return {**titled, "type": "object", "properties": properties}


def _array_of(item: JsonValue) -> JsonValue:
    return {"type": "array", "items": item}


MARKING_SCHEMA = _object(
    "rtm.Marking",
    seq=_INTEGER,
    transition=_STRING_OR_NULL,
    marking={"type": "object", "additionalProperties": _INTEGER},
)
TASK_SCHEMA = _object(
    "rtm.TaskState",
    seq=_INTEGER,
    place=_STRING,
    action=_STRING,
    state=_STRING,
    label=_STRING,
    request_id=_STRING_OR_NULL,
    server=_STRING_OR_NULL,
)
_TIME = _object(sec=_INTEGER, nsec=_INTEGER)
JOINT_STATE_SCHEMA = _object(
    "sensor_msgs/JointState",
    timestamp=_TIME,
    t_sim_s=_NUMBER,
    name=_array_of(_STRING),
    position=_array_of(_NUMBER),
    velocity=_array_of(_NUMBER),
)
FRAME_TRANSFORM_SCHEMA = _object(
    "foxglove.FrameTransform",
    timestamp=_TIME,
    parent_frame_id=_STRING,
    child_frame_id=_STRING,
    translation=_object(x=_NUMBER, y=_NUMBER, z=_NUMBER),
    rotation=_object(x=_NUMBER, y=_NUMBER, z=_NUMBER, w=_NUMBER),
)
JOINT_NAMES = ("q1", "q2", "q3", "q4", "q5", "q6")

_ENCODE = json.JSONEncoder(separators=(",", ":")).encode


def _bytes(obj: Any) -> bytes:
    return _ENCODE(obj).encode("utf-8")


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def quaternion(R: list[list[float]]) -> dict[str, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method,
    Siciliano et al., Robotics, 2009, eq. 2.34 with the largest-diagonal branch).

    >>> quaternion([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}
    """
    m00, m11, m22 = R[0][0], R[1][1], R[2][2]
    trace = m00 + m11 + m22
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x = 0.25 * s, (R[2][1] - R[1][2]) / s
        y, z = (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x = (R[2][1] - R[1][2]) / s, 0.25 * s
        y, z = (R[0][1] + R[1][0]) / s, (R[0][2] + R[2][0]) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x = (R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s
        y, z = 0.25 * s, (R[1][2] + R[2][1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x = (R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s
        y, z = (R[1][2] + R[2][1]) / s, 0.25 * s
    return {"x": x, "y": y, "z": z, "w": w}


class _Channels:
    def __init__(self, writer: McapWriter, doc: NetDocument, robot: bool) -> None:
        self.w = writer
        record_schema = TypeAdapter(Record).json_schema()
        record_schema["title"] = "rtm.Record"
        self.records = writer.channel(
            "/rtm/records", writer.schema("rtm.Record", "jsonschema", _bytes(record_schema))
        )
        self.marking = writer.channel(
            "/rtm/marking", writer.schema("rtm.Marking", "jsonschema", _bytes(MARKING_SCHEMA))
        )
        task_schema = writer.schema("rtm.TaskState", "jsonschema", _bytes(TASK_SCHEMA))
        self.tasks = {
            t.place: writer.channel(f"/rtm/task/{t.place}", task_schema)
            for t in doc.interpretation.primitive_tasks
        }
        self.joints = self.tf = -1
        if robot:
            self.joints = writer.channel(
                "/puma/joint_states",
                writer.schema("sensor_msgs/JointState", "jsonschema", _bytes(JOINT_STATE_SCHEMA)),
            )
            self.tf = writer.channel(
                "/tf",
                writer.schema(
                    "foxglove.FrameTransform", "jsonschema", _bytes(FRAME_TRANSFORM_SCHEMA)
                ),
            )


def _robot_messages(ch: _Channels, s: TraceSample) -> None:
    ns = round(s.unix_s * 1e9)
    stamp = _stamp(ns)
    ch.w.message(
        ch.joints,
        ns,
        _bytes(
            {
                "timestamp": stamp,
                "t_sim_s": s.t_s,
                "name": list(JOINT_NAMES[: len(s.q_rad)]),
                "position": s.q_rad,
                "velocity": s.qd_rad_s,
            }
        ),
    )
    for name, T in s.frames.items():
        ch.w.message(
            ch.tf,
            ns,
            _bytes(
                {
                    "timestamp": stamp,
                    "parent_frame_id": "world",
                    "child_frame_id": name,
                    "translation": {"x": T[0][3], "y": T[1][3], "z": T[2][3]},
                    "rotation": quaternion([row[:3] for row in T[:3]]),
                }
            ),
        )


def mcap_stream(
    records: Iterable[dict[str, JsonValue]],
    doc: NetDocument,
    origin_unix_s: float = 0.0,
    robot: Iterable[TraceSample] | None = None,
    chunk_bytes: int = 1 << 20,
) -> Iterator[bytes]:
    """The MCAP recording of one run as byte chunks.

    Args:
        records: the run's records in ``seq`` order (JSON form).
        doc: the run's net (its incidence for the markings, its tasks).
        origin_unix_s: Unix time of t = 0 for records without their own.
        robot: the driver's trace samples from the run's start on, in time
            order; those up to the run's last record are written.
        chunk_bytes: size of the file's chunks.
    """
    writer = McapWriter(profile="", library="rtm", chunk_bytes=chunk_bytes)
    ch = _Channels(writer, doc, robot is not None)
    cn = CompiledNet.from_net(doc.net)
    pindex, tindex = cn.place_index, cn.transition_index
    columns = cn.incidence.T.tolist()
    samples = iter(robot) if robot is not None else iter(())
    pending: TraceSample | None = next(samples, None)
    m: list[int] = [0] * cn.n_places
    origin = origin_unix_s
    running: dict[str, tuple[str, str | None]] = {}
    for r in records:
        kind = r.get("type")
        if kind == "run_started" and r.get("t_unix_origin") is not None:
            origin = r["t_unix_origin"]
        ns = round((origin + r["t"]) * 1e9)
        while pending is not None and round(pending.unix_s * 1e9) <= ns:
            _robot_messages(ch, pending)
            pending = next(samples, None)
        writer.message(ch.records, ns, _bytes(r))
        changed: str | None = None
        if kind == "run_started":
            m = [0] * cn.n_places
            for p, n in r["marking"].items():
                if p in pindex:
                    m[pindex[p]] = n
            changed = ""
        elif kind == "fired" and r["transition"] in tindex:
            col = columns[tindex[r["transition"]]]
            m = [a + b for a, b in zip(m, col, strict=True)]
            changed = r["transition"]
        elif kind == "token_changed" and r["place"] in pindex:
            m[pindex[r["place"]]] += r["delta"]
            changed = ""
        if changed is not None:
            marking = {p: n for p, n in zip(cn.place_ids, m, strict=True)}
            writer.message(
                ch.marking,
                ns,
                _bytes({"seq": r["seq"], "transition": changed or None, "marking": marking}),
            )
        _task_message(ch, r, ns, running)
        yield from writer.stream()
    yield writer.finish()


def _task_message(
    ch: _Channels, r: dict[str, JsonValue], ns: int, running: dict[str, tuple[str, str | None]]
) -> None:
    kind = r.get("type")
    if kind == "dispatched":
        running[r["request_id"]] = (r["action"], r.get("server"))
        return
    if kind == "action_started":
        state = "running"
    elif kind == "action_finished" and not r.get("ignored"):
        state = r["status"]
    elif kind == "action_cancelled":
        state = "cancelled"
    else:
        return
    place = r.get("place")
    cid = ch.tasks.get(place) if place is not None else None
    if cid is None:
        return
    action, server = running.get(r["request_id"], (r.get("action") or "?", None))
    if state != "running":
        running.pop(r["request_id"], None)
    ch.w.message(
        cid,
        ns,
        _bytes(
            {
                "seq": r["seq"],
                "place": place,
                "action": action,
                "state": state,
                "label": f"{action}: {state}",
                "request_id": r["request_id"],
                "server": server,
            }
        ),
    )
