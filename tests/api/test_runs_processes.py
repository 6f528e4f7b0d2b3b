"""The local-process supervisor with small real child processes: readiness
lines, concurrent start ordered by ``after``, skipped and failed processes
reported (never restarted), process groups killed on stop, survivors of a
killed service killed at the next start, stale sockets removed, and the
local-process file refused with the element named."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from backend.petri.errors import NetError
from backend.services.processes import PIDFILE, Supervisor, load_local, parse_local
from tests.conftest import example_doc, pid_alive, wait_until

ROOT = Path(__file__).resolve().parents[2]

# A child that prints "ready", spawns a grandchild in its own group, then waits.
CHILD = (
    "import subprocess, sys, time\n"
    "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
    "print('grandchild', g.pid, flush=True)\n"
    "time.sleep(float(sys.argv[1]))\n"
    "print('service ready on', sys.argv[2], flush=True)\n"
    "time.sleep(120)\n"
)


def _wait_dead(pids: list[int], timeout: float = 10.0) -> None:
    wait_until(lambda: not any(map(pid_alive, pids)), timeout, f"the processes {pids} to die")


def _config(tmp: Path, body: str) -> Path:
    (tmp / "child.py").write_text(CHILD, encoding="utf-8")
    path = tmp / "local.toml"
    path.write_text(body, encoding="utf-8")
    return path


def _grandchild(sup: Supervisor, name: str) -> int:
    for line in sup.children[name].tail:
        if line.startswith("grandchild"):
            return int(line.split()[1])
    pytest.fail(f"{name} printed no grandchild pid: {list(sup.children[name].tail)}")


def test_start_ready_order_skip_fail_and_stop(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        f"""
[[process]]
name = "robot"
kind = "robot"
argv = ["{{python}}", "{tmp_path}/child.py", "0.2", "{{port}}"]
ready = "ready"
stale = ["{{data}}/robot.sock"]

[[process]]
name = "arm"
kind = "task_server"
after = ["robot"]
argv = ["{{python}}", "{tmp_path}/child.py", "0", "{{port}}"]
env = {{ MY_TOKEN = "{{token}}" }}
ready = "ready on"
server = {{ url = "ws://127.0.0.1:{{port}}", token = "{{token}}" }}

[[process]]
name = "absent"
kind = "task_server"
argv = ["{{python}}", "nowhere.py"]
requires = ["{{root}}/no/such/file.toml"]
server = {{ url = "ws://127.0.0.1:{{port}}" }}

[[process]]
name = "crashes"
kind = "other"
argv = ["{{python}}", "-c", "import sys; print('boom'); sys.exit(3)"]
ready = "ready"

[[process]]
name = "silent"
kind = "other"
argv = ["{{python}}", "-c", "import time; time.sleep(60)"]
ready = "ready"
ready_timeout_s = 1.5

[actions]
grasp = "arm"
far = "absent"
""",
    )
    data = tmp_path / "data"
    data.mkdir()
    (data / "robot.sock").write_text("stale", encoding="utf-8")
    sup = Supervisor(load_local(path), data, ROOT)
    try:
        sup.start()
        states = {c.spec.name: c.state for c in sup.children.values()}
        assert states == {
            "robot": "running",
            "arm": "running",
            "absent": "skipped",
            "crashes": "failed",
            "silent": "failed",
        }
        assert not (data / "robot.sock").exists()
        assert "file.toml is missing" in sup.children["absent"].message
        assert "exited with code 3" in sup.children["crashes"].message
        assert "boom" in sup.children["crashes"].message
        assert "no readiness line" in sup.children["silent"].message
        assert not pid_alive(sup.children["silent"].pid or 0)
        arm = sup.children["arm"]
        # the arm waited for the robot's readiness line
        assert (arm.started_at or 0) >= (sup.children["robot"].started_at or 0)
        locations = sup.location_map()
        assert set(locations.servers) == {"arm"}
        assert locations.servers["arm"].url == f"ws://127.0.0.1:{arm.port}"
        assert locations.servers["arm"].token == arm.token and len(arm.token or "") >= 24
        assert locations.actions == {"grasp": "arm"}
        pids = json.loads((data / PIDFILE).read_text())
        assert set(pids) == {"robot", "arm"}
        grandchildren = [_grandchild(sup, "robot"), _grandchild(sup, "arm")]
        group = [sup.children["robot"].pid or 0, arm.pid or 0, *grandchildren]
        assert all(pid_alive(p) for p in group)
    finally:
        sup.stop()
    _wait_dead(group)  # children and grandchildren: the whole process groups
    assert not (data / PIDFILE).exists()
    assert {c.state for c in sup.children.values()} >= {"stopped"}


def test_an_exit_is_reported_not_restarted(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        """
[[process]]
name = "short"
argv = ["{python}", "-c", "print('ready', flush=True); import time; time.sleep(0.5)"]
ready = "ready"
""",
    )
    sup = Supervisor(load_local(path), tmp_path / "data", ROOT)
    try:
        sup.start()
        assert sup.children["short"].state == "running"
        first = sup.children["short"].pid
        deadline = time.monotonic() + 10
        while sup.children["short"].state == "running" and time.monotonic() < deadline:
            time.sleep(0.05)
        child = sup.children["short"]
        assert child.state == "exited" and child.exit_code == 0 and child.pid == first
        assert "exited with code 0" in child.public().message
    finally:
        sup.stop()


def test_survivors_of_a_killed_service_are_killed_at_the_next_start(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        f"""
[[process]]
name = "worker"
argv = ["{{python}}", "{tmp_path}/child.py", "0", "{{port}}"]
ready = "ready"
""",
    )
    data = tmp_path / "data"
    first = Supervisor(load_local(path), data, ROOT)
    first.start()
    old = [first.children["worker"].pid or 0, _grandchild(first, "worker")]
    assert all(pid_alive(p) for p in old)
    # the service "dies" without its shutdown; a new one starts on the same data
    second = Supervisor(load_local(path), data, ROOT)
    try:
        second.start()
        _wait_dead(old)
        assert second.children["worker"].state == "running"
        assert second.children["worker"].pid not in old
    finally:
        second.stop()
        first.stop()


def test_a_pid_file_naming_a_foreign_process_leaves_it_alone(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    (data / PIDFILE).write_text(
        json.dumps({"x": {"pgid": os.getpid(), "cmdline": "something else"}}), encoding="utf-8"
    )
    sup = Supervisor(parse_local({}), data, ROOT)
    assert sup.kill_stale() == []  # our own pid, another command line: reused pid
    assert pid_alive(os.getpid())


@pytest.mark.parametrize(
    ("text", "element", "problem"),
    [
        ("[[process]]\nname = 'a'\nargv = []\n", "process[a].argv", "must not be empty"),
        ("[[process]]\nname = 'a'\nargv = ['x']\nkind = 'robo'\n", "process[a].kind", "one of"),
        ("[[process]]\nargv = ['x']\n", "process[0].name", "name is required"),
        ("[[process]]\nname = 'a'\nargv = ['x']\ncolour = 1\n", "process[a].colour", "unknown key"),
        (
            "[[process]]\nname = 'a'\nargv = ['x']\nafter = ['b']\n",
            "process[a].after",
            "not a process listed before",
        ),
        (
            "[[process]]\nname = 'a'\nkind = 'task_server'\nargv = ['x']\n",
            "process[a].server",
            "needs server",
        ),
        ("[actions]\ngrasp = 'nobody'\n", "actions.grasp", "not a task_server process"),
        ("[servers]\n", "servers", "unknown section"),
        (
            "[[process]]\nname = 'a'\nargv = ['x']\nready_timeout_s = -1\n",
            "ready_timeout_s",
            "seconds",
        ),
    ],
)
def test_bad_local_files_name_the_element(
    tmp_path: Path, text: str, element: str, problem: str
) -> None:
    path = tmp_path / "local.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(NetError) as err:
        load_local(path)
    assert element in err.value.element and problem in err.value.problem


def test_the_default_local_file_is_valid() -> None:
    config = load_local(ROOT / "nets" / "examples" / "local.toml")
    names = [p.name for p in config.processes]
    assert names == ["puma-driver", "puma"]
    puma = example_doc("puma_pick_and_place.json")
    actions = {a["name"] for t in puma["interpretation"]["primitive_tasks"] for a in t["actions"]}
    assert set(config.actions) == actions and set(config.actions.values()) == {"puma"}


def test_no_robot_and_no_task_servers_flags(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        """
[[process]]
name = "robot"
kind = "robot"
argv = ["{python}", "-c", "print('ready')"]
[[process]]
name = "ts"
kind = "task_server"
argv = ["{python}", "-c", "print('ready')"]
server = { url = "ws://127.0.0.1:{port}" }
""",
    )
    sup = Supervisor(
        load_local(path), tmp_path / "d", ROOT, start_robot=False, start_task_servers=False
    )
    sup.start()
    assert [c.message for c in sup.children.values()] == [
        "not started (--no-robot)",
        "not started (--no-task-servers)",
    ]
