"""The pick-and-place net end to end: rtm run -> real Puma task server -> actions -> driver.

Exactly the deployment of the demo, minus the browser: the driver process
(unpaced), ``rtm task-server --config nets/examples/puma/tasks.toml`` and
``rtm run nets/examples/puma_pick_and_place.json``. The final marking is
also rebuilt from the records by the executor's state-equation replay, and
the object's pose is read back from the driver.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backend.executor import records_from_json_lines, replay_markings
from backend.petri.io import load_net_file
from robot_sim.rsi import Rsi

ROOT = Path(__file__).resolve().parents[2]
NET = ROOT / "nets" / "examples" / "puma_pick_and_place.json"
TASKS = ROOT / "nets" / "examples" / "puma" / "tasks.toml"
TOKEN = "puma-e2e-token-0123456789"

pytestmark = pytest.mark.slow


def _wait_line(proc: subprocess.Popen[str], needle: str, what: str) -> str:
    assert proc.stdout is not None
    while True:
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        line = proc.stdout.readline() if ready else ""
        if not line:
            proc.kill()
            _, err = proc.communicate()
            pytest.fail(f"{what} did not print {needle!r}: {err[-2000:]}")
        if needle in line:
            return line


def _stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


@contextlib.contextmanager
def puma_stack(tmp: Path, *driver_args: str) -> Iterator[tuple[str, Path]]:
    """The unpaced driver (seed 1 unless ``driver_args`` say otherwise) and the
    Puma task server; yields the driver's socket and a location file."""
    sock = os.path.join(tempfile.mkdtemp(prefix="rtm-puma-", dir="/tmp"), "d.sock")
    env = {**os.environ, "RTM_PUMA_SOCKET": sock, "RTM_TASK_SERVER_TOKEN": TOKEN}
    drv = subprocess.Popen(
        [
            *(sys.executable, "-m", "robot_sim.driver", "--socket", sock),
            *("--no-viewer", "--realtime-factor", "0", "--seed", "1", *driver_args),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_line(drv, "ready", "the puma driver")
    ts = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "task-server", "--config", str(TASKS), "--port", "0"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = _wait_line(ts, "listening on", "the puma task server")
        url = line.split("listening on", 1)[1].strip()
        loc = tmp / "locations.toml"
        loc.write_text(
            f'[servers.puma]\nurl = "{url}"\ntoken_env = "RTM_TASK_SERVER_TOKEN"\n',
            encoding="utf-8",
        )
        yield sock, loc
    finally:
        _stop(ts)
        _stop(drv)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    with puma_stack(tmp_path_factory.mktemp("puma-e2e")) as found:
        yield found


def run_net(loc: Path, *extra: str) -> tuple[int, list[dict[str, Any]], str]:
    out = subprocess.run(
        [
            *(sys.executable, "-m", "backend.cli", "run", str(NET)),
            *("--locations", str(loc), "--seed", "1", "--json", *extra),
            # the fixed choice (locate_avg16) whose firing sequence the tests name
            *("--policy", "highest_reliability"),
        ],
        cwd=ROOT,
        env={**os.environ, "RTM_TASK_SERVER_TOKEN": TOKEN},
        capture_output=True,
        text=True,
        timeout=600,
    )
    recs = [json.loads(x) for x in out.stdout.splitlines() if x.startswith("{")]
    return out.returncode, recs, out.stderr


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
    doc = load_net_file(NET)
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
