"""The pick-and-place net end to end: rtm run -> real Puma task server -> actions -> driver.

Exactly the deployment of the demo, minus the browser: the driver process
(unpaced), ``rtm task-server --config nets/examples/puma/tasks.toml`` and
``rtm run nets/examples/puma_pick_and_place.json``. The final marking is
also rebuilt from the records by the executor's state-equation replay, and
the object's pose is read back from the driver.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backend.executor import records_from_json_lines, replay_markings
from backend.petri.io import load_net_file
from robot_sim.rsi import Rsi
from tests.conftest import PUMA_NET, puma_stack, rtm_run_puma

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    with puma_stack(tmp_path_factory.mktemp("puma-e2e")) as found:
        yield found


def run_net(loc: Path, *extra: str) -> tuple[int, list[dict[str, Any]], str]:
    # the fixed choice (locate_avg16) whose firing sequence the tests name
    return rtm_run_puma(loc, "--seed", "1", *extra, "--policy", "highest_reliability")


def fired(recs: list[dict[str, Any]]) -> list[str]:
    return [r["transition"] for r in recs if r["type"] == "fired"]


def finished(recs: list[dict[str, Any]]) -> dict[str, str]:
    by_id = {r["request_id"]: r["action"] for r in recs if r["type"] == "dispatched"}
    return {by_id[r["request_id"]]: r["status"] for r in recs if r["type"] == "action_finished"}


@pytest.fixture
def rsi(stack: tuple[str, Path]) -> Rsi:
    r = Rsi(stack[0])
    r.fault("clear")
    r.reset_workcell(seed=1)
    r.move_joints(r.state()["home_q_rad"], 1.0)
    assert r.wait(5)["state"] == "done"
    return r


def test_pick_and_place_reaches_the_goal(stack: tuple[str, Path], rsi: Rsi) -> None:
    code, recs, err = run_net(stack[1])
    assert code == 0, err
    end = recs[-1]
    assert end["type"] == "run_finished" and end["reason"] == "goal"
    assert end["marking"].get("done") == 1
    assert fired(recs) == [
        "t_start",
        "t_located",
        "t_at_object",
        "t_grasped",
        "t_at_place",
        "t_released",
        "t_homed",
    ]
    # Second method: the executor's state-equation replay of the records.
    doc = load_net_file(PUMA_NET)
    final = replay_markings(doc, records_from_json_lines([json.dumps(r) for r in recs]))[-1][1]
    assert final.get("done") == 1 and final.get("robot") == 1 and final.get("start") == 0
    costs = {r["request_id"]: r.get("cost") for r in recs if r["type"] == "action_finished"}
    locate = next(r for r in recs if r["type"] == "dispatched" and r["place"] == "locate")
    assert costs[locate["request_id"]] == float(locate["parameters"]["pictures"])
    st = rsi.state()
    box = np.array(st["objects"]["box"]["T_world_obj"])
    place = np.array(st["place_T_world_tcp"])
    assert np.linalg.norm(box[:2, 3] - place[:2, 3]) < 0.015
    assert box[2, 3] == pytest.approx(st["object_z_m"])
    assert st["gripper"]["held"] is None


def test_blind_camera_takes_the_recovery_branch(stack: tuple[str, Path], rsi: Rsi) -> None:
    rsi.fault("blind_camera")
    code, recs, err = run_net(stack[1], "--max-firings", "4")
    assert code == 3, err  # the camera stays blind: retries until the limit
    assert fired(recs)[:3] == ["t_start", "t_not_found", "t_recovered"]
    events = [r["event"] for r in recs if r["type"] == "event" and not r.get("ignored")]
    assert "object_not_found" in events and "at_home" in events
    assert any(r["type"] == "dispatched" and r["place"] == "recover" for r in recs)
    assert finished(recs)["recover_home"] == "success"


def test_stalled_joint_gives_an_error_status(stack: tuple[str, Path], rsi: Rsi) -> None:
    rsi.fault("stall_joint", 0)
    code, recs, err = run_net(stack[1], "--max-firings", "4")
    assert code == 3, err
    st = finished(recs)
    assert st["approach"] == "error"
    assert fired(recs)[:3] == ["t_start", "t_located", "t_approach_fault"]
    msg = next(
        r.get("message", "")
        for r in recs
        if r["type"] == "action_finished" and r["status"] == "error"
    )
    assert "stalled" in msg
