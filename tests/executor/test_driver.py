"""The asyncio driver with the in-process backend (instant actions)."""

from __future__ import annotations

import asyncio
from pathlib import Path

from backend.executor.actions import InProcessBackend, InstantOutcome, RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.policy import Choice
from backend.executor.records import ListSink, Selection
from backend.petri.action_reports import ActionOutcome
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


class ManualBackend:
    """Records what it is sent; the test plays the task servers."""

    def __init__(self) -> None:
        self.submitted: list[tuple[str, str, str | None]] = []
        self.changed = asyncio.Event()

    async def start(self, listener):
        self.listener = listener

    async def submit(self, request):
        self.submitted.append((request.request_id, request.task, request.server))
        self.changed.set()

    async def cancel(self, request_id):
        pass

    async def suspend(self, request_id):
        return False

    async def resume(self, request_id):
        return False

    async def close(self):
        pass


async def held(driver: Driver) -> None:
    """Returns once the driver holds a dispatch back (yielding to its loop)."""
    while not driver.held:
        await asyncio.sleep(0)


def shared_resource_net():
    """a on server s1 and then b on server s2, both holding resource R."""
    from backend.petri.document import document_from_dict

    places = [
        {"id": "R", "role": "resource", "initial_tokens": 1},
        {"id": "ready", "initial_tokens": 1},
        {"id": "a", "role": "primitive_task"},
        {"id": "mid"},
        {"id": "b", "role": "primitive_task"},
        {"id": "end"},
    ]
    arcs = [
        ("ready", "start_a"), ("R", "start_a"), ("start_a", "a"),
        ("a", "a_done"), ("a_done", "R"), ("a_done", "mid"),
        ("mid", "start_b"), ("R", "start_b"), ("start_b", "b"),
        ("b", "b_done"), ("b_done", "R"), ("b_done", "end"),
    ]  # fmt: skip
    return document_from_dict(
        {
            "net": {
                "places": places,
                "transitions": [{"id": t} for t in ("start_a", "a_done", "start_b", "b_done")],
                "arcs": [{"source": s, "target": t} for s, t in arcs],
            },
            "interpretation": {
                "primitive_tasks": [
                    {"place": "a", "actions": [{"name": "act_a"}]},
                    {"place": "b", "actions": [{"name": "act_b"}]},
                ],
                "goal_marking": {"end": 1, "R": 1},
            },
        }
    )


def test_a_fenced_request_holds_its_resource_on_every_server_until_cleared():
    doc = shared_resource_net()
    sink = ListSink()
    servers = {"act_a": "s1", "act_b": "s2"}
    interp = Interpreter(
        doc, sink=sink, server_for=lambda p, a, d: servers[a], accept_priority=True
    )
    backend = ManualBackend()
    driver = Driver(interp, backend)

    async def until(predicate):
        while not predicate():
            backend.changed.clear()
            await asyncio.wait_for(backend.changed.wait(), 10)

    async def main():
        run = asyncio.create_task(driver.run(timeout_s=30))
        await until(lambda: len(backend.submitted) == 1)
        rid_a, place, server = backend.submitted[0]
        assert (place, server) == ("a", "s1")
        driver.action_fenced(rid_a, "s1", "task server 's1' lost: no heartbeat")
        driver.action_finished(
            rid_a, ActionOutcome("error", message="lost")
        )  # the recovery returns R
        await asyncio.wait_for(held(driver), 10)  # the driver fired start_b
        # b runs on another server, but needs R, which the lost a may hold
        assert len(backend.submitted) == 1 and len(driver.held) == 1
        driver.fence_cleared(rid_a, "s1", "confirmed by task server 's1': already finished")
        await until(lambda: len(backend.submitted) == 2)
        rid_b, place, server = backend.submitted[1]
        assert (place, server) == ("b", "s2") and not driver.held
        driver.action_finished(rid_b, ActionOutcome("success"))
        return await run

    assert asyncio.run(main()) == "goal"
    fence = sink.of_type("action_fenced")[0]
    # every place of role resource (the default role) start_a consumes
    assert fence.resources == ["R", "ready"] and fence.server == "s1" and fence.place == "a"
    cleared = sink.of_type("fence_cleared")[0]
    assert cleared.who == "task server" and cleared.seq > fence.seq


def test_an_operator_clears_a_fence_and_a_held_dispatch_to_its_server_goes_out():
    doc = shared_resource_net()
    sink = ListSink()
    interp = Interpreter(doc, sink=sink, server_for=lambda p, a, d: "s1", accept_priority=True)
    backend = ManualBackend()
    driver = Driver(interp, backend)

    async def main():
        run = asyncio.create_task(driver.run(timeout_s=30))
        while not backend.submitted:
            backend.changed.clear()
            await asyncio.wait_for(backend.changed.wait(), 10)
        rid_a = backend.submitted[0][0]
        driver.action_fenced(rid_a, "s1", "lost")
        driver.action_finished(rid_a, ActionOutcome("error", message="lost"))
        await asyncio.wait_for(held(driver), 10)
        assert len(backend.submitted) == 1
        assert driver.clear_fence(who="operator", why="the arm is unplugged") == [rid_a]
        while len(backend.submitted) < 2:
            backend.changed.clear()
            await asyncio.wait_for(backend.changed.wait(), 10)
        driver.action_finished(backend.submitted[1][0], ActionOutcome("success"))
        return await run

    assert asyncio.run(main()) == "goal"
    cleared = sink.of_type("fence_cleared")[0]
    assert (cleared.who, cleared.why) == ("operator", "the arm is unplugged")
