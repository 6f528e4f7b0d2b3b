"""The RSI against a real driver process: connection errors, protocol, life cycle."""

from __future__ import annotations

import json
import os
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from backend import launch
from robot_sim import protocol
from robot_sim.errors import RobotSimError
from robot_sim.rsi import Rsi, RsiError
from tests.conftest import puma_driver, run_python, socket_path


@pytest.fixture(scope="module")
def driver() -> Iterator[tuple[launch.PumaDriver, str]]:
    with puma_driver(seed=3) as drv:
        yield drv, drv.socket


def test_not_running_is_a_clear_error(tmp_path: Path) -> None:
    path = str(tmp_path / "nobody.sock")
    with pytest.raises(RsiError) as err:
        Rsi(path).state()
    assert str(err.value) == (
        f"puma driver not running at {path}: start it with python -m robot_sim.driver --socket {path}"
    )


def test_socket_from_environment(monkeypatch: pytest.MonkeyPatch, driver) -> None:
    monkeypatch.delenv("RTM_PUMA_SOCKET", raising=False)
    with pytest.raises(RsiError, match="RTM_PUMA_SOCKET: not set"):
        Rsi()
    monkeypatch.setenv("RTM_PUMA_SOCKET", driver[1])
    assert Rsi().ping()["version"] == protocol.PROTOCOL_VERSION


def test_state_and_motion_through_the_socket(driver) -> None:
    rsi = Rsi(driver[1])
    st = rsi.state()
    assert len(st["q_rad"]) == 6 and st["gripper"]["held"] is None
    q = np.array(st["home_q_rad"])
    q[0] += 0.2
    rsi.move_joints(q, 0.5)
    res = rsi.wait(timeout_s=5)
    assert res["state"] == "done" and res["q_error_rad"] < 0.02
    assert rsi.state()["t_s"] >= st["t_s"] + 0.5
    rsi.move_joints(st["home_q_rad"], 0.5)
    assert rsi.wait(5)["state"] == "done"


def test_refusals_name_the_element(driver) -> None:
    rsi = Rsi(driver[1])
    with pytest.raises(RsiError, match=r"^op: unknown operation 'fly'"):
        rsi.call("fly")
    with pytest.raises(RsiError, match=r"^move_joints\.speed: is not an argument"):
        rsi.call("move_joints", speed=1)
    with pytest.raises(RsiError, match=r"^move_joints\.q_rad: expected 6 joint values"):
        rsi.move_joints([0.0, 1.0], 1.0)
    with pytest.raises(RsiError, match=r"^locate\.pictures: 0 is below the minimum 1"):
        rsi.call("locate", pictures=0)
    with pytest.raises(RsiError, match=r"^gripper\.close: must be true or false"):
        rsi.call("gripper", close="yes")


def test_garbage_lines_get_an_error_reply_and_the_connection_survives(driver) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(driver[1])
        f = s.makefile("rwb")
        f.write(b"this is not json\n")
        f.write(b'{"op": "ping", "args": {}}\n')
        f.write(b"[1, 2]\n")
        f.flush()
        replies = [json.loads(f.readline()) for _ in range(3)]
    assert replies[0]["ok"] is False and replies[0]["element"] == "request"
    assert replies[1]["ok"] is True and replies[1]["result"]["version"] == 1
    assert replies[2]["ok"] is False and "op" in replies[2]["problem"]


def test_parse_request_and_reply_round_trip() -> None:
    op, args = protocol.parse_request(protocol.request("wait", timeout_s=2.5))
    assert (op, args) == ("wait", {"timeout_s": 2.5})
    with pytest.raises(RobotSimError, match=r"request: unknown fields \['x'\]"):
        protocol.parse_request(b'{"op": "ping", "args": {}, "x": 1}')
    assert protocol.parse_reply(protocol.reply_ok({"a": 1})) == {"a": 1}
    with pytest.raises(RobotSimError, match=r"^fault\.kind: bad$"):
        protocol.parse_reply(protocol.reply_error("fault.kind", "bad"))


def test_rsi_command_line(driver) -> None:
    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return run_python("-m", "robot_sim.rsi", "--socket", driver[1], *args, timeout=60)

    out = cli("fault", "blind_camera")
    assert out.returncode == 0 and json.loads(out.stdout)["camera_blind"] is True
    out = cli("fault", "clear")
    assert json.loads(out.stdout) == {"stalled": [], "camera_blind": False}
    bad = run_python("-m", "robot_sim.rsi", "--socket", "/tmp/none-here.sock", "state", timeout=60)
    assert bad.returncode == 2 and "puma driver not running at /tmp/none-here.sock" in bad.stderr


def test_life_cycle_stale_socket_live_socket_and_sigterm() -> None:
    path = socket_path()
    # A socket file left behind by a killed driver: bound, never unlinked.
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(path)
    stale.close()
    assert os.path.exists(path)
    # the block asserts the stop: exit 0 on SIGTERM and the socket removed
    with puma_driver(seed=3, socket_file=path) as drv:
        assert Rsi(path).ping()["pid"] == drv.pid
        second = run_python("-m", "robot_sim.driver", "--socket", path, "--no-viewer", timeout=90)
        assert second.returncode == 2
        assert f"a puma driver is already running at {path}" in second.stderr
        assert Rsi(path).ping()["pid"] == drv.pid  # the first one is untouched
    assert drv.returncode == 0
    assert not os.path.exists(path)
    with pytest.raises(RsiError, match="not running"):
        Rsi(path).ping()


def test_bad_driver_arguments_exit_2() -> None:
    out = run_python(
        *("-m", "robot_sim.driver", "--socket", socket_path()),
        *("--no-viewer", "--realtime-factor", "-1"),
        timeout=90,
    )
    assert out.returncode == 2 and "--realtime-factor must be >= 0" in out.stderr
    long_path = "/tmp/" + "x" * 120 + ".sock"
    out = run_python("-m", "robot_sim.driver", "--socket", long_path, "--no-viewer", timeout=90)
    assert out.returncode == 2 and "too long for a Unix socket" in out.stderr


def test_protocol_docstring_examples() -> None:
    import doctest

    result = doctest.testmod(protocol)
    assert result.attempted > 0 and result.failed == 0


def test_grasp_pose_is_a_rotation_facing_away_from_the_base() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, y, z = rng.uniform(0.2, 0.8), rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.6)
        T = protocol.grasp_pose(x, y, z)
        R = T[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        radial = np.array([x, y, 0.0]) / np.hypot(x, y)
        tool_z = R[:, 2]
        # 55 deg outward from straight down: cos = z-component, sin = radial part.
        assert -tool_z[2] == pytest.approx(np.cos(np.radians(55)))
        assert tool_z @ radial == pytest.approx(np.sin(np.radians(55)))
        assert abs(R[2, 1]) < 1e-12  # jaws close horizontally


def test_seed_defaults_from_the_environment() -> None:
    """``rtm serve --robot-seed`` reaches the driver only through
    RTM_PUMA_SEED: without --seed the driver takes it from its environment
    (a reset of the workcell draws seed * 1000 + the resets so far)."""
    env = {**os.environ, "RTM_PUMA_SEED": "5", "RTM_PUMA_REALTIME_FACTOR": "0"}
    with puma_driver(seed=None, realtime_factor=None, env=env) as drv:
        assert Rsi(drv.socket).reset_workcell()["seed"] // 1000 == 5  # seed * 1000 + resets
