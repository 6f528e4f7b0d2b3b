"""Each primitive action's statuses, events and costs against a real driver process.

The action programs run in-process through their ``main(argv)`` (the same
code the task server starts as ``python -m robot_sim.actions.NAME``), and
once as a real subprocess for cancellation. Expected poses and times come
from the driver's state read through the RSI, not from the actions' output.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from robot_sim.rsi import Rsi
from robot_sim.vision import expected_reliability
from tests.conftest import puma_driver

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def driver() -> Iterator[str]:
    with puma_driver(seed=2) as drv:  # asserts exit 0 on SIGTERM at the end
        yield drv.socket


@dataclass
class Outcome:
    code: int
    events: list[str]
    status: str | None
    cost: float | None
    stderr: str


@pytest.fixture
def act(driver: str, capsys: pytest.CaptureFixture[str]) -> Callable[..., Outcome]:
    def run(name: str, *args: str, socket: str | None = None) -> Outcome:
        mod = importlib.import_module(f"robot_sim.actions.{name}")
        saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            code = mod.main(["--socket", socket or driver, *args])
        finally:
            for s, h in saved.items():
                signal.signal(s, h)
        out = capsys.readouterr()
        lines = [json.loads(x) for x in out.out.splitlines() if x.startswith("{")]
        status = [x for x in lines if "status" in x]
        assert len(status) <= 1
        return Outcome(
            code,
            [x["event"] for x in lines if "event" in x],
            status[0]["status"] if status else None,
            status[0].get("cost") if status else None,
            out.err,
        )

    return run


@pytest.fixture
def rsi(driver: str) -> Rsi:
    r = Rsi(driver)
    r.fault("clear")
    r.reset_workcell(seed=5)
    r.move_joints(r.state()["home_q_rad"], 1.0)
    assert r.wait(5)["state"] == "done"
    return r


def test_pick_and_place_sequence(act, rsi: Rsi) -> None:
    obj0 = np.array(rsi.state()["objects"]["box"]["T_world_obj"])
    out = act("locate_object", "--pictures", "16")
    assert (out.code, out.events, out.status, out.cost) == (0, ["object_located"], "success", 16.0)
    est = np.array(rsi.state()["located"]["xy_m"])
    assert np.linalg.norm(est - obj0[:2, 3]) <= 0.003

    t0 = rsi.state()["t_s"]
    out = act("approach")
    t1 = rsi.state()["t_s"]
    assert (out.code, out.events, out.status) == (0, ["at_object"], "success")
    assert 1.8 <= out.cost <= t1 - t0 + 1e-9  # 1.2 s move + 0.6 s descent, plus settling
    assert rsi.state()["label"] == "approach: success"
    tcp = np.array(rsi.state()["T_world_tcp"])
    assert np.linalg.norm(tcp[:2, 3] - est) < 0.01

    out = act("grasp")
    assert (out.code, out.events, out.status) == (0, ["grasped"], "success")
    assert rsi.state()["gripper"]["held"] == "box"

    out = act("move_to_pose", "--target", "place")
    assert (out.code, out.events, out.status) == (0, ["at_place"], "success")
    out = act("release")
    assert (out.code, out.events, out.status) == (0, ["released"], "success")
    st = rsi.state()
    place = np.array(st["place_T_world_tcp"])
    box = np.array(st["objects"]["box"]["T_world_obj"])
    assert np.linalg.norm(box[:2, 3] - place[:2, 3]) < 0.015
    assert box[2, 3] == pytest.approx(st["object_z_m"])
    assert np.array(st["T_world_tcp"])[2, 3] > place[2, 3] + 0.07  # retreated

    out = act("home")
    assert (out.code, out.events, out.status) == (0, ["at_home"], "success")
    st = rsi.state()
    assert np.abs(np.array(st["q_rad"]) - st["home_q_rad"]).max() < 0.02


def test_locate_with_a_blind_camera_is_an_error(act, rsi: Rsi) -> None:
    rsi.fault("blind_camera")
    out = act("locate_object", "--pictures", "4")
    assert (out.code, out.events, out.status, out.cost) == (2, ["object_not_found"], "error", 4.0)
    assert "camera blind" in out.stderr
    assert rsi.state()["located"] is None


def test_one_picture_succeeds_at_the_closed_form_rate(rsi: Rsi) -> None:
    n = 60
    hits = sum(rsi.locate(1)["success"] for _ in range(n))
    p = expected_reliability(1, 0.002374, 0.003)
    sd = (n * p * (1 - p)) ** 0.5
    assert abs(hits - n * p) <= 3.3 * sd  # two-sided 99.9 % binomial band


def test_approach_without_a_located_object_faults(act, rsi: Rsi) -> None:
    out = act("approach")
    assert (out.code, out.events, out.status) == (2, ["fault"], "error")
    assert "no located object" in out.stderr


def test_approach_with_a_stalled_joint_faults(act, rsi: Rsi) -> None:
    assert act("locate_object", "--pictures", "16").code == 0
    rsi.fault("stall_joint", 0)
    out = act("approach")
    assert (out.code, out.events, out.status) == (2, ["fault"], "error")
    assert "joint 0 (stalled)" in out.stderr
    st = rsi.state()
    assert st["motion"]["state"] == "fault" and st["motion_done"]


def test_grasp_on_nothing_is_a_miss(act, rsi: Rsi) -> None:
    out = act("grasp")
    assert (out.code, out.events, out.status) == (2, ["grasp_missed"], "error")
    assert out.cost == pytest.approx(0.3, abs=0.01)  # jaw travel in simulated time


def test_release_with_nothing_held_is_a_failure(act, rsi: Rsi) -> None:
    out = act("release")
    assert (out.code, out.events, out.status) == (1, [], "failure")
    assert "nothing was held" in out.stderr


def test_move_joints_statuses(act, rsi: Rsi) -> None:
    home = rsi.state()["home_q_rad"]
    q = list(home)
    q[0] += 0.3
    arg = ",".join(repr(v) for v in q)
    out = act("move_joints", "--q", arg, "--duration-s", "0.6")
    assert (out.code, out.events, out.status) == (0, ["at_joints"], "success")
    # A specification the controllers cannot meet: failure, execution may proceed.
    out = act("move_joints", "--q", "home", "--duration-s", "0.6", "--tolerance-rad", "1e-9")
    assert (out.code, out.events, out.status) == (1, ["at_joints"], "failure")
    bad = list(home)
    bad[4] = 2.5  # beyond +-100 deg
    out = act("move_joints", "--q", ",".join(map(repr, bad)))
    assert (out.code, out.events, out.status) == (2, ["fault"], "error")
    assert "limit" in out.stderr and "joint 4" in out.stderr
    # No time to settle: a timeout, and the robot is stopped.
    out = act("move_joints", "--q", arg, "--duration-s", "0.6", "--timeout-s", "0")
    assert (out.code, out.status) == (2, "error") and "timeout" in out.stderr
    assert rsi.state()["motion_done"]


def test_move_to_pose_to_explicit_coordinates(act, rsi: Rsi) -> None:
    out = act("move_to_pose", "--target", "0.55,-0.05,0.40", "--event", "there")
    assert (out.code, out.events, out.status) == (0, ["there"], "success")
    tcp = np.array(rsi.state()["T_world_tcp"])
    assert np.linalg.norm(tcp[:3, 3] - [0.55, -0.05, 0.40]) < 0.01
    out = act("move_to_pose", "--target", "3,0,0.4")
    assert (out.code, out.events, out.status) == (2, ["fault"], "error")


def test_recover_home_drops_the_object_and_goes_home(act, rsi: Rsi) -> None:
    assert act("locate_object", "--pictures", "16").code == 0
    assert act("approach").code == 0
    assert act("grasp").code == 0
    out = act("home", "--recover")
    assert (out.code, out.events, out.status) == (0, ["at_home"], "success")
    st = rsi.state()
    assert st["gripper"]["held"] is None and st["label"] == "home: success"
    assert np.array(st["objects"]["box"]["T_world_obj"])[2, 3] == pytest.approx(st["object_z_m"])


def test_driver_not_running_is_an_error_status(act, tmp_path: Path) -> None:
    out = act("home", socket=str(tmp_path / "none.sock"))
    assert (out.code, out.events, out.status) == (2, [], "error")
    assert "puma driver not running at" in out.stderr


def test_cancel_stops_the_robot(driver: str, rsi: Rsi) -> None:
    home = rsi.state()["home_q_rad"]
    goal = list(home)
    goal[0] += 1.2
    before = rsi.state()["motion"]["id"]
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "robot_sim.actions.move_joints"),
            *("--q", ",".join(map(repr, goal)), "--duration-s", "30"),
        ],
        cwd=ROOT,
        env={**os.environ, "RTM_PUMA_SOCKET": driver},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        m = rsi.state()["motion"]
        if m["id"] != before and m["state"] == "moving" and rsi.state()["t_s"] > 0:
            break
        time.sleep(0.05)
    else:
        proc.kill()
        proc.communicate()
        pytest.fail("the action never started its motion")
    rsi.wait_sim(0.3)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 143
    assert '"status"' not in out and "cancelled, robot stopped" in err
    st = rsi.state()
    assert st["motion"]["state"] == "aborted" and st["motion_done"]
    assert abs(st["q_rad"][0] - goal[0]) > 0.5
    rsi.wait_sim(0.5)
    assert max(abs(v) for v in rsi.state()["qd_rad_s"]) < 0.05
    assert rsi.state()["label"] == "move_joints: cancelled"


def test_the_scene_caption_names_the_request_that_moves_the_robot(
    act, rsi: Rsi, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Under a task server (RTM_REQUEST_ID set) the caption carries the
    request id of the dispatch record, so it is matched to the net's record."""
    monkeypatch.setenv("RTM_REQUEST_ID", "run1-1:7")
    out = act("home")
    assert out.status == "success"
    assert rsi.state()["label"] == "home: success [run1-1:7]"
