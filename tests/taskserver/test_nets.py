"""The example nets executed against a real task server process: fork/join
(concurrent actions, a join condition over events of both branches, cwd and
env of the action), a conflict resolved by exclusive conditions with a retry,
and step-by-step execution through the step control place."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from backend.executor.actions import RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.records import ListSink
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from backend.taskserver.client import TaskServerClient

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


@pytest.fixture(scope="module")
def cell(module_servers, tools, tmp_path_factory):
    work = tmp_path_factory.mktemp("cell")
    act = tools.act
    return module_servers.start(
        "cell",
        [
            # each waits for the other's file: the fork must run both at once
            {
                "name": "look_around",
                "argv": act(
                    "--events",
                    "object_seen",
                    "--touch",
                    str(work / "look"),
                    "--wait-file",
                    str(work / "open"),
                ),
                "timeout_s": 20,
            },
            {
                "name": "open_gripper",
                # relative --touch: proves the working directory; the event comes from env
                "argv": act(
                    "--event-from-env",
                    "GRIPPER_EVENT",
                    "--touch",
                    "open",
                    "--wait-file",
                    str(work / "look"),
                ),
                "cwd": str(work),
                "env": {"GRIPPER_EVENT": "gripper_open"},
                "timeout_s": 20,
            },
            {"name": "scan_fast", "argv": act("--status", "success"), "status_from": "both"},
            {
                "name": "scan_slow",
                "argv": act("--events-seq", "|found", "--state", str(work / "scan")),
            },
            {"name": "move_a", "argv": act("--sleep", "0.05")},
            {"name": "move_b", "argv": act("--sleep", "0.05")},
            {
                "name": "hold_still",
                "argv": act("--log", str(work / "hold.log"), "--sleep", "2.0"),
                "suspendable": True,
            },
        ],
    ), work


def run(doc_name, cell, tools, *, operator=None, **kw):
    cell = cell[0]
    doc = doc_name if not isinstance(doc_name, str) else load_net_file(EXEC / doc_name)
    sink = ListSink()
    interp = Interpreter(doc, sink=sink, server_for=lambda p, a, d: "cell", **kw)
    driver = Driver(
        interp, RoutingBackend({"cell": TaskServerClient("cell", cell.url, tools.TOKEN)})
    )

    async def main():
        task = asyncio.create_task(operator(driver, sink)) if operator else None
        reason = await driver.run(timeout_s=60)
        if task:
            await task
        return reason

    return asyncio.run(main()), sink, interp


def test_fork_join_runs_branches_concurrently_and_joins_on_both_events(cell, tools):
    reason, sink, interp = run("fork_join.json", cell, tools)
    assert reason == "dead"
    assert [r.transition for r in sink.of_type("fired")] == ["t_fork", "t_join"]
    join = sink.of_type("fired")[-1]
    assert join.events == ["gripper_open", "object_seen"]
    assert interp.marking == Marking({"done": 1})
    assert {r.status for r in sink.of_type("action_finished")} == {"success"}


def test_conflict_net_retries_until_found(cell, tools):
    reason, sink, _ = run("conflict.json", cell, tools)
    assert reason == "goal"
    assert [r.transition for r in sink.of_type("fired")] == ["t_retry", "t_found"]
    assert {r.action for r in sink.of_type("dispatched")} == {"scan_slow"}


def test_step_mode_with_running_actions(cell, tools):
    seen_between: list[int] = []

    async def operator(driver, sink):
        await driver.started.wait()
        for k in range(1, 4):
            driver.step(who="op", why=f"step {k}")
            if k == 3:
                break

            def ready(k=k):
                return len(sink.of_type("action_finished")) >= k

            await asyncio.to_thread(tools.wait_until, ready)
            await asyncio.sleep(0.1)
            seen_between.append(len(sink.of_type("fired")))

    reason, sink, _ = run("stepped.json", cell, tools, operator=operator, finish_on_dead=False)
    assert reason == "goal"
    assert seen_between == [1, 2]  # finished actions wait for the next step
    assert [r.why for r in sink.of_type("token_changed")] == ["step 1", "step 2", "step 3"]


def test_pause_with_suspend_stops_the_action_process_then_resume(cell, tools):
    from backend.petri.document import document_from_dict

    doc = document_from_dict(
        {
            "net": {
                "places": [
                    {"id": "hold", "role": "primitive_task", "initial_tokens": 1},
                    {"id": "done"},
                ],
                "transitions": [{"id": "t"}],
                "arcs": [{"source": "hold", "target": "t"}, {"source": "t", "target": "done"}],
            },
            "interpretation": {
                "primitive_tasks": [{"place": "hold", "actions": [{"name": "hold_still"}]}],
                "goal_marking": {"done": 1},
            },
        }
    )
    log = cell[1] / "hold.log"
    states: list[str] = []

    def state(pid):
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]

    async def operator(driver, sink):
        await asyncio.to_thread(tools.wait_until, lambda: log.exists() and log.read_text())
        pid = int(log.read_text().split()[2])
        driver.pause(who="op", why="hold on", suspend=True)
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) == "T", 10, "SIGSTOP")
        states.append(state(pid))
        driver.resume(who="op", why="go")
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) != "T", 10, "SIGCONT")

    reason, sink, _ = run(doc, cell, tools, operator=operator)
    assert reason == "goal" and states == ["T"]
    assert sink.of_type("paused")[0].suspend is True
    assert sink.of_type("action_finished")[0].status == "success"
