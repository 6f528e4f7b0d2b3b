"""Faults with the real executor, real client and real server processes:
a server killed mid-action, a server cut off (frozen: heartbeats stop), a
restarted server, and a run stopped / paused with actions running."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from backend.executor.actions import RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.records import ListSink
from backend.petri.io import load_net_file
from backend.taskserver.client import TaskServerClient

from .conftest import at_first_grasp, first_grasp_started, grasp_lines, run_beside

# Each test starts and kills real server processes and waits on heartbeats.
pytestmark = pytest.mark.slow

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"
ROUTES = {"locate_blob": "aux", "go_home": "aux", "grasp_object": "arm"}


@pytest.fixture(scope="module")
def aux(module_servers, tools):
    return module_servers.start(
        "aux",
        [
            {
                "name": "locate_blob",
                "argv": tools.act("--events", "object_seen", "--status", "success"),
                "status_from": "json_lines",
            },
            {"name": "go_home", "argv": tools.act("--sleep", "0.2")},
        ],
    )


def start_arm(servers, tools, tmp_path, grasp_args):
    log = tmp_path / "grasp.log"
    arm = servers.start(
        "arm",
        [
            {
                "name": "grasp_object",
                "primitive_task": "grasp",
                "argv": tools.act("--log", str(log), *grasp_args),
                "parameters": {"force": {"type": "float", "min": 0, "max": 1}},
                "timeout_s": 60,
            }
        ],
    )
    return arm, log


def make_driver(arm, aux, tools, *, max_firings=400):
    doc = load_net_file(EXEC / "pick_place.json")
    sink = ListSink()
    interp = Interpreter(
        doc, sink=sink, server_for=lambda p, a, d: ROUTES[a], max_firings=max_firings
    )
    clients = {
        "arm": TaskServerClient("arm", arm.url, tools.TOKEN, reconnect_delay_s=0.05),
        "aux": TaskServerClient("aux", aux.url, tools.TOKEN),
    }
    return Driver(interp, RoutingBackend(clients)), sink, clients


def test_server_killed_mid_action_error_then_recovery_then_restart(servers, aux, tools, tmp_path):
    arm, log = start_arm(servers, tools, tmp_path, ["--hang-first", str(tmp_path / "hung")])
    driver, sink, clients = make_driver(arm, aux, tools)

    # mid-action, then the recovery, then a restart
    reason = run_beside(
        driver, lambda: at_first_grasp(log, sink, arm.kill, lambda: servers.restart(arm)), 60
    )
    assert reason == "goal", "\n".join(r.model_dump_json(exclude_none=True) for r in sink.records)
    grasps = [r for r in sink.of_type("action_finished") if r.action == "grasp_object"]
    first = grasps[0]
    assert (
        first.status == "error" and "task server 'arm'" in first.message and "lost" in first.message
    )
    after = sink.records[sink.records.index(first) + 1]
    assert after.type == "fired" and after.transition == "t_grasp_error"  # the recovery branch
    assert grasps[-1].status == "success"
    starts = [rid for rid, kind, _ in grasp_lines(log) if kind == "start"]
    assert len(starts) == len(set(starts))  # nothing executed twice
    assert first.request_id in starts and starts.count(first.request_id) == 1
    assert clients["arm"].connections >= 2  # reconnected to the restarted server
    # the hung action did not outlive its killed server (PR_SET_PDEATHSIG)
    hung_pid = next(pid for rid, kind, pid in grasp_lines(log) if rid == first.request_id)
    tools.wait_until(lambda: not tools.pid_alive(hung_pid), 15, "the orphaned action to die")


def test_server_cut_off_is_detected_by_heartbeat_and_stale_action_cancelled(
    servers, aux, tools, tmp_path
):
    arm, log = start_arm(servers, tools, tmp_path, ["--hang-first", str(tmp_path / "hung")])
    driver, sink, clients = make_driver(arm, aux, tools)

    # the socket stays open: only the heartbeat can tell
    assert run_beside(driver, lambda: at_first_grasp(log, sink, arm.freeze, arm.thaw), 60) == "goal"
    grasps = [r for r in sink.of_type("action_finished") if r.action == "grasp_object"]
    assert grasps[0].status == "error"
    dead_after = clients["arm"].welcome.dead_after_s
    assert f"no heartbeat for {dead_after:g} s" in grasps[0].message
    # detected within the bound (dead_after) plus scheduling slack, far
    # before the hung action could have ended on its own (it never does)
    dispatched = next(r for r in sink.of_type("dispatched") if r.request_id == grasps[0].request_id)
    assert grasps[0].t - dispatched.t < dead_after + 30
    lines = grasp_lines(log)
    stale_pid = next(pid for rid, kind, pid in lines if rid == grasps[0].request_id)
    tools.wait_until(lambda: not tools.pid_alive(stale_pid), 15, "the stale action to be cancelled")
    starts = [rid for rid, kind, _ in lines if kind == "start"]
    assert len(starts) == len(set(starts))


def test_stop_cancels_running_actions_on_their_server(servers, aux, tools, tmp_path):
    arm, log = start_arm(servers, tools, tmp_path, ["--hang"])
    driver, sink, _ = make_driver(arm, aux, tools)

    async def operator():
        await asyncio.to_thread(tools.wait_until, lambda: first_grasp_started(log))
        driver.stop(who="op", why="emergency")

    assert run_beside(driver, operator, 60) == "stopped"
    stopped = sink.of_type("stopped")[0]
    assert stopped.who == "op" and len(stopped.cancelled) == 1
    pid = grasp_lines(log)[0][2]
    tools.wait_until(lambda: not tools.pid_alive(pid), 15, "the cancelled grasp to die")


def test_pause_lets_running_action_finish_without_new_firings(servers, aux, tools, tmp_path):
    go = tmp_path / "go"
    arm, log = start_arm(servers, tools, tmp_path, ["--wait-file", str(go)])
    driver, sink, _ = make_driver(arm, aux, tools)

    async def operator():
        await asyncio.to_thread(tools.wait_until, lambda: first_grasp_started(log))
        driver.pause(who="op", why="inspect")
        go.touch()
        await asyncio.to_thread(
            tools.wait_until,
            lambda: any(
                r.type == "action_finished" and r.action == "grasp_object" for r in sink.records
            ),
        )
        n_fired = len(sink.of_type("fired"))
        await asyncio.sleep(0.3)
        assert len(sink.of_type("fired")) == n_fired  # paused: the finished grasp waits
        driver.resume(who="op", why="done inspecting")

    assert run_beside(driver, operator, 60) == "goal"
    kinds = [r.type for r in sink.records]
    assert kinds.index("paused") < kinds.index("resumed")
    last_fire = sink.of_type("fired")[-1]
    assert last_fire.transition == "t_grasped" and last_fire.seq > sink.of_type("resumed")[0].seq


def test_frozen_server_is_fenced_its_action_dies_before_the_recovery(servers, tools, tmp_path):
    """SIGSTOP of the arm 0.5 s into a 3 s grasp: the warden kills the grasp
    within its bound while the arm stays frozen; the net's recovery (go_home
    on another server) starts only after that; nothing more goes to the arm
    until, thawed, it confirms the grasp gone."""
    home_log = tmp_path / "home.log"
    arm, log = start_arm(servers, tools, tmp_path, ["--sleep", "3"])
    aux = servers.start(
        "aux_check",
        [
            {
                "name": "locate_blob",
                "argv": tools.act("--events", "object_seen", "--status", "success"),
                "status_from": "json_lines",
            },
            {
                "name": "go_home",
                "argv": tools.act("--log", str(home_log), "--check-dead", str(log)),
            },
        ],
    )
    driver, sink, _ = make_driver(arm, aux, tools)
    seen: dict[str, object] = {}

    async def chaos():
        await asyncio.to_thread(tools.wait_until, lambda: first_grasp_started(log))
        started = time.monotonic()
        grasp_pid = grasp_lines(log)[0][2]
        await asyncio.to_thread(tools.wait_until, lambda: time.monotonic() >= started + 0.5)
        arm.freeze()
        try:
            await asyncio.to_thread(
                tools.wait_until, lambda: not tools.pid_alive(grasp_pid), 30, "the fence"
            )
            seen["frozen_when_killed"] = _stopped(arm.proc.pid)
            # the retry of the grasp is held back while the arm cannot confirm
            await asyncio.to_thread(tools.wait_until, lambda: driver.held, 30, "a held grasp")
            seen["grasp_starts_while_frozen"] = len(grasp_lines(log))
        finally:
            arm.thaw()

    reason = run_beside(driver, chaos, 90)
    assert reason == "goal", "\n".join(r.model_dump_json(exclude_none=True) for r in sink.records)
    assert seen["frozen_when_killed"] is True  # the warden, not the server
    assert seen["grasp_starts_while_frozen"] == 1
    first = next(r for r in sink.of_type("action_finished") if r.action == "grasp_object")
    assert first.status == "error" and "no heartbeat" in first.message and "fenced" in first.message
    fence = next(r for r in sink.of_type("action_fenced"))
    cleared = next(r for r in sink.of_type("fence_cleared"))
    assert fence.request_id == cleared.request_id == first.request_id and fence.server == "arm"
    assert cleared.who == "task server" and "confirmed" in cleared.why
    assert fence.seq < first.seq < cleared.seq
    # no recovery action ran while the abandoned grasp was alive
    checks = [ln.split() for ln in home_log.read_text().splitlines() if " alive " in ln]
    assert checks and all(int(n) == 0 for _, _, n in checks)
    # the next grasp started on the arm only after the arm confirmed
    second = [r for r in sink.of_type("action_started") if r.place == "grasp"][1]
    assert second.seq > cleared.seq
    starts = [rid for rid, kind, _ in grasp_lines(log) if kind == "start"]
    assert len(starts) == len(set(starts))


def _stopped(pid: int) -> bool:
    with open(f"/proc/{pid}/stat", "rb") as fh:
        return fh.read().rsplit(b")", 1)[1].split()[0] in (b"T", b"t")
