"""The RSI result types of robot_sim/protocol.py say what the driver sends.

Every operation is served by an in-process driver and its result's keys
and value types are compared with the operation's TypedDict: a key the
driver adds, drops or renames fails here, not in an action at run time.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Iterator

import numpy as np
import pytest

from robot_sim import protocol
from robot_sim.driver import PumaDriver
from robot_sim.protocol import as_list
from robot_sim.viewer import RecordingViewer


@pytest.fixture(scope="module")
def driver() -> Iterator[PumaDriver]:
    d = PumaDriver(seed=5, realtime_factor=0, viewer=RecordingViewer())
    d.start()
    yield d
    d.stop()


def _conforms(value: object, hint: object, where: str) -> list[str]:
    """Where ``value`` does not fit the type ``hint`` (TypedDicts, lists,
    dicts, unions, literals and JSON scalars)."""
    origin = typing.get_origin(hint)
    if hint is type(None):
        return [] if value is None else [f"{where}: {value!r} is not None"]
    if origin in (typing.Union, types.UnionType):
        options = [_conforms(value, h, where) for h in typing.get_args(hint)]
        return [] if any(not o for o in options) else [f"{where}: {value!r} fits no {hint}"]
    if origin is typing.Literal:
        return [] if value in typing.get_args(hint) else [f"{where}: {value!r} not in {hint}"]
    if typing.is_typeddict(hint):
        if not isinstance(value, dict):
            return [f"{where}: {value!r} is not an object"]
        hints = typing.get_type_hints(hint)
        problems = [f"{where}.{k}: not declared" for k in value if k not in hints]
        problems += [f"{where}.{k}: missing" for k in hint.__required_keys__ if k not in value]
        for k, v in value.items():
            if k in hints:
                problems += _conforms(v, hints[k], f"{where}.{k}")
        return problems
    if origin is list:
        (item,) = typing.get_args(hint)
        if not isinstance(value, list):
            return [f"{where}: {value!r} is not a list"]
        return [p for i, v in enumerate(value) for p in _conforms(v, item, f"{where}[{i}]")]
    if origin is dict:
        _, item = typing.get_args(hint)
        if not isinstance(value, dict):
            return [f"{where}: {value!r} is not an object"]
        return [p for k, v in value.items() for p in _conforms(v, item, f"{where}.{k}")]
    if hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return [] if ok else [f"{where}: {value!r} is not a number"]
    if hint in (int, str, bool):
        ok = isinstance(value, hint) and (hint is bool or not isinstance(value, bool))
        return [] if ok else [f"{where}: {value!r} is not {hint.__name__}"]
    raise AssertionError(f"{where}: no check for {hint}")


def test_the_checker_finds_a_wrong_key_and_a_wrong_type() -> None:
    assert _conforms({"t_s": 1.0}, protocol.TimeResult, "r") == []
    assert _conforms({"t_s": "1"}, protocol.TimeResult, "r") == ["r.t_s: '1' is not a number"]
    assert _conforms({"t_s": 1.0, "x": 1}, protocol.TimeResult, "r") == ["r.x: not declared"]
    assert _conforms({}, protocol.TimeResult, "r") == ["r.t_s: missing"]
    assert _conforms({"stalled": [True], "camera_blind": False}, protocol.FaultResult, "r") == [
        "r.stalled[0]: True is not int"
    ]


def test_every_operation_has_a_result_type() -> None:
    assert set(protocol.OPS) == set(RESULTS)


def _serve(driver: PumaDriver, op: str, **args: object) -> object:
    # The result as it travels: encoded and decoded as one JSON reply line.
    line = protocol.reply_ok(driver.handle(op, dict(args)))
    return protocol.parse_reply(line)


RESULTS: dict[str, object] = {
    "ping": protocol.PingResult,
    "state": protocol.StateResult,
    "move_joints": protocol.MotionQueued,
    "move_pose": protocol.MotionQueued,
    "move_line": protocol.MotionQueued,
    "wait": protocol.WaitResult,
    "wait_sim": protocol.TimeResult,
    "abort": protocol.AbortResult,
    "gripper": protocol.GripperResult,
    "locate": protocol.LocateResult,
    "fault": protocol.FaultResult,
    "reset_workcell": protocol.ResetResult,
    "set_label": protocol.LabelResult,
}


def test_each_result_is_its_declared_type(driver: PumaDriver) -> None:
    home = driver.op_state()["home_q_rad"]
    located = _serve(driver, "locate", pictures=16)
    assert isinstance(located, dict) and located["success"]  # 16 pictures: within tolerance
    T_grasp = np.array(driver.op_state()["located"]["T_world_tcp"])  # type: ignore[index]
    above = T_grasp.copy()
    above[2, 3] += 0.08
    calls: list[tuple[str, dict[str, object]]] = [
        ("ping", {}),
        ("state", {}),
        ("wait", {"timeout_s": 1.0}),  # before any motion: the short form
        ("move_pose", {"T_world_tcp": as_list(above), "duration_s": 0.5}),
        ("wait", {"timeout_s": 5.0}),
        ("move_line", {"T_world_tcp": as_list(T_grasp), "duration_s": 0.3}),
        ("wait", {"timeout_s": 5.0}),
        ("gripper", {"close": True}),
        ("state", {}),  # something held, something located
        ("gripper", {"close": False}),
        ("move_joints", {"q_rad": home, "duration_s": 0.5}),
        ("abort", {}),
        ("wait", {"timeout_s": 5.0}),  # an aborted motion
        ("wait_sim", {"duration_s": 0.05}),
        ("fault", {"kind": "blind_camera"}),
        ("locate", {"pictures": 1}),  # blind: no estimate, no error
        ("fault", {"kind": "clear"}),
        ("set_label", {"text": "checking results"}),
        ("reset_workcell", {"seed": 7}),
    ]
    problems: list[str] = []
    for i, (op, args) in enumerate(calls):
        problems += _conforms(_serve(driver, op, **args), RESULTS[op], f"{i}:{op}")
    assert problems == []
