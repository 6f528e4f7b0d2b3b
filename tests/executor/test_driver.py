"""The asyncio driver with the in-process backend (instant actions)."""

from __future__ import annotations

import asyncio
from pathlib import Path

from backend.executor.actions import InProcessBackend, InstantOutcome, RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.policy import Choice
from backend.executor.records import ListSink, Selection
from backend.petri.io import load_net_file
from backend.petri.marking import Marking

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


def handlers(grasp_statuses: list[str]):
    statuses = iter(grasp_statuses)
    return {
        "locate_blob": lambda r: InstantOutcome(events=("object_seen",)),
        "grasp_object": lambda r: InstantOutcome(next(statuses), cost=r.parameters["force"]),
        "go_home": lambda r: InstantOutcome(),
    }


class CountingPolicy:
    """A policy that records what the executor told it (the learning hook)."""

    def __init__(self) -> None:
        self.updates: list[tuple[str, str, str, float | None]] = []

    def choose(self, task_place, actions, rng):
        return Choice(actions[-1].name, Selection(policy="last", draw="fixed", reason="last"))

    def update(self, task_place, action_name, status, measured_cost):
        self.updates.append((task_place, action_name, status, measured_cost))


def test_driver_runs_to_goal_through_recovery_and_feeds_the_policy():
    doc = load_net_file(EXEC / "pick_place.json")
    sink = ListSink()
    policy = CountingPolicy()
    interp = Interpreter(doc, sink=sink, policy=policy)
    reason = asyncio.run(Driver(interp, InProcessBackend(handlers(["error", "success"]))).run())
    assert reason == "goal"
    assert interp.marking == Marking({"done": 1})
    assert policy.updates == [
        ("locate", "locate_blob", "success", None),
        ("grasp", "grasp_object", "error", 0.5),
        ("home", "go_home", "success", None),
        ("locate", "locate_blob", "success", None),
        ("grasp", "grasp_object", "success", 0.5),
    ]


def test_undeliverable_request_ends_with_error_status():
    doc = load_net_file(EXEC / "pick_place.json")
    sink = ListSink()
    # Only the 'arm' backend exists; locate_blob is routed to 'vision'.
    routes = {"locate_blob": "vision", "grasp_object": "arm", "go_home": "arm"}
    interp = Interpreter(doc, sink=sink, server_for=lambda place, action, declared: routes[action])
    backend = RoutingBackend({"arm": InProcessBackend(handlers([]))})
    reason = asyncio.run(Driver(interp, backend).run())
    assert reason == "dead"
    (fin,) = sink.of_type("action_finished")
    assert fin.status == "error" and "no task server named 'vision'" in fin.message


def test_operator_control_from_another_task_and_timeout_stop():
    doc = load_net_file(EXEC / "stepped.json")
    sink = ListSink()
    interp = Interpreter(doc, sink=sink, finish_on_dead=False)
    driver = Driver(
        interp,
        InProcessBackend(
            {"move_a": lambda r: InstantOutcome(), "move_b": lambda r: InstantOutcome()}
        ),
    )

    async def operator():
        await driver.started.wait()
        for _ in range(3):
            driver.step(who="op")
            await asyncio.sleep(0)

    async def main():
        op = asyncio.create_task(operator())
        reason = await driver.run(timeout_s=5.0)
        await op
        return reason

    assert asyncio.run(main()) == "goal"
    assert [r.transition for r in sink.of_type("fired")] == ["t0", "t1", "t2"]

    interp2 = Interpreter(doc, sink=ListSink(), finish_on_dead=False)
    assert asyncio.run(Driver(interp2, InProcessBackend()).run(timeout_s=0.05)) == "stopped"
