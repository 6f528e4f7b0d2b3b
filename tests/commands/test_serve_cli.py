"""``rtm serve`` refuses bad settings with exit code 2 and a message, before
anything starts; the simulated Puma's pace reaches the driver through the
environment it inherits."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.conftest import run_python


def _run(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return run_python(*args, env=env, timeout=60)


def _serve(*args: str) -> subprocess.CompletedProcess[str]:
    return _run(["-m", "backend.cli", "serve", *args])


def test_serve_refuses_a_negative_robot_realtime_factor(tmp_path: Path) -> None:
    r = _serve("--data", str(tmp_path), "--robot-realtime-factor", "-1")
    assert r.returncode == 2, r.stderr
    assert "--robot-realtime-factor" in r.stderr and ">= 0" in r.stderr
    assert "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir()), "nothing may be created before the settings are valid"


def test_driver_reads_its_default_pace_from_the_environment(tmp_path: Path) -> None:
    sock = str(tmp_path / "puma.sock")
    bad = _run(
        ["-m", "robot_sim.driver", "--socket", sock, "--no-viewer"],
        env={"RTM_PUMA_REALTIME_FACTOR": "fast"},
    )
    assert bad.returncode == 2
    assert "RTM_PUMA_REALTIME_FACTOR" in bad.stderr and "Traceback" not in bad.stderr
    negative = _run(
        ["-m", "robot_sim.driver", "--socket", sock, "--no-viewer"],
        env={"RTM_PUMA_REALTIME_FACTOR": "-3"},
    )
    assert negative.returncode == 2 and ">= 0" in negative.stderr


def test_serve_on_a_busy_port_is_refused_before_claiming_to_listen(tmp_path: Path) -> None:
    """A port another process holds: exit 2 naming --port and the address,
    and no "listening on" line (a supervisor or a script waiting for that
    line must not take a failed start for a running service)."""
    import socket

    holder = socket.create_server(("127.0.0.1", 0))
    try:
        port = holder.getsockname()[1]
        r = _serve(
            "--data", str(tmp_path / "data"), "--port", str(port), "--no-robot", "--no-task-servers"
        )
    finally:
        holder.close()
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "listening on" not in r.stdout
    assert "--port" in r.stderr and f"127.0.0.1:{port}" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "data").exists(), "nothing may be created when the port is busy"


def test_serve_and_driver_refuse_a_negative_robot_seed(tmp_path: Path) -> None:
    r = _serve("--data", str(tmp_path / "d"), "--robot-seed", "-2")
    assert r.returncode == 2 and "--robot-seed" in r.stderr and "Traceback" not in r.stderr
    bad = _run(
        ["-m", "robot_sim.driver", "--socket", str(tmp_path / "s.sock"), "--no-viewer"],
        env={"RTM_PUMA_SEED": "x"},
    )
    assert bad.returncode == 2 and "RTM_PUMA_SEED" in bad.stderr


def test_serve_refuses_a_port_out_of_range(tmp_path: Path) -> None:
    # --port 70000 used to end in a traceback (OverflowError from bind)
    for flag, value in (("--port", "70000"), ("--port", "-1"), ("--viser-port", "65536")):
        r = _serve("--data", str(tmp_path / "data"), flag, value, "--no-robot", "--no-task-servers")
        assert r.returncode == 2, (flag, value, r.stderr)
        assert "port" in r.stderr and value in r.stderr and "0..65535" in r.stderr
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "data").exists()
