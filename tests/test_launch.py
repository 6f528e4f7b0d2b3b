"""backend.launch: readiness waits end on the event or the deadline, a
process that dies first fails at once with its output, and the clean stop
leaves no process of the group behind."""

from __future__ import annotations

import signal
import socket
import sys
from pathlib import Path

import pytest

from backend import launch
from tests.conftest import pid_alive

# prints a line, starts a child in its own group that ignores SIGTERM, prints its pid
PARENT_AND_CHILD = (
    "import signal, subprocess, sys, time\n"
    "print('started', flush=True)\n"
    "c = subprocess.Popen([sys.executable, '-c', "
    "'import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(120)'])\n"
    "print('child', c.pid, flush=True)\n"
    "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
    "time.sleep(120)\n"
)


def python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def test_free_port_is_bindable() -> None:
    port = launch.free_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # raises if somebody held it
        assert s.getsockname() == ("127.0.0.1", port)


def test_wait_until_returns_the_value_or_names_what_it_waited_for() -> None:
    calls = iter([None, 0, "yes"])
    assert launch.wait_until(lambda: next(calls), 5, "third call", interval_s=0) == "yes"
    with pytest.raises(launch.LaunchError, match=r"after 0.05 s waiting for nothing"):
        launch.wait_until(lambda: None, 0.05, "nothing", interval_s=0.01)


def test_wait_line_stop_and_the_group_kill(tmp_path: Path) -> None:
    log = tmp_path / "out.log"
    with launch.Launched(python(PARENT_AND_CHILD), name="parent", log=log) as p:
        assert p.wait_line("started", 30) == "started"
        child = int(p.wait_line("child", 30).split()[1])
        assert pid_alive(child)
        with pytest.raises(launch.LaunchError, match=r"parent: no line with 'never'.*running"):
            p.wait_line("never", 0.05)
        # SIGTERM is ignored by both: the stop kills the group after its wait
        code = p.stop(timeout_s=0.2)
    assert code == -9
    launch.wait_until(lambda: not pid_alive(child), 10, "the child killed with its group")
    assert log.read_text(encoding="utf-8").splitlines()[0] == "started"


def test_a_process_that_exits_first_fails_at_once_with_its_output() -> None:
    code = "import sys; print('bad flag --x'); sys.exit(2)"
    with launch.Launched(python(code), name="quitter") as p:
        with pytest.raises(launch.LaunchError) as err:
            p.wait_line("ready", 60)
        assert p.wait_exit(10) == 2
    assert "quitter: output ended before a line with 'ready'" in str(err.value)
    assert "bad flag --x" in str(err.value)


def test_task_server_on_a_port_the_kernel_chose(tmp_path: Path) -> None:
    cfg = tmp_path / "t.toml"
    cfg.write_text('[server]\nname = "t"\ntoken = "launch-test-token-0123"\n', encoding="utf-8")
    with launch.task_server(cfg) as ts:
        assert ts.url == f"ws://127.0.0.1:{ts.port}"
        with socket.create_connection(("127.0.0.1", ts.port), timeout=10):
            pass
    assert not ts.alive()


def test_serve_answers_health_and_a_busy_port_fails_with_exit_2(tmp_path: Path) -> None:
    with launch.serve(tmp_path / "data", args=["--no-robot", "--no-task-servers"]) as svc:
        assert svc.health() is not None and svc.health()["status"] == "ok"
        with pytest.raises(launch.LaunchError) as err:
            launch.serve(tmp_path / "other", port=svc.port, args=["--no-robot"], timeout_s=60)
        assert "exit code 2" in str(err.value) and str(svc.port) in str(err.value)
    # ended by its SIGTERM (uvicorn re-raises it after its graceful shutdown), not the group kill
    assert svc.returncode in (0, -signal.SIGTERM)


def test_wait_line_finds_lines_after_the_kept_tail_moved_on() -> None:
    class Short(launch.Launched):
        TAIL = 4  # keep 4 to 8 lines: the front is dropped while it prints

    code = "for i in range(25): print(i)\nprint('late', flush=True)"
    with Short(python(code), name="chatty") as p:
        assert p.wait_line("late", 30) == "late"
        assert p.wait_line("2", 0, start=20) == "20"  # counted from the first line ever
        assert p.lines[-1] == "late" and len(p.lines) <= 2 * p.TAIL
