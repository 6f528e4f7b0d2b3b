"""The pure interpreter core, driven by hand: no asyncio, no sockets.

Each test feeds action reports and operator commands and checks the records
and effects against the semantics written in docs/execution.md; markings are
checked against the reference firing rule of backend.petri.semantics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from backend.executor.interpreter import (
    Cancel,
    Dispatch,
    Interpreter,
    OperatorRefused,
    Resume,
    Suspend,
)
from backend.executor.records import ListSink
from backend.executor.tables import status_targets
from backend.petri.action_reports import ActionOutcome
from backend.petri.document import document_from_dict
from backend.petri.errors import NetError
from backend.petri.interpretation import PrimitiveAction, PrimitiveTask
from backend.petri.io import load_net_file
from backend.petri.marking import Marking

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


def load(name: str):
    return load_net_file(EXEC / name)


def make(doc, **kw: Any) -> tuple[Interpreter, ListSink]:
    sink = ListSink()
    it = Interpreter(doc, sink=sink, clock=lambda: 0.0, **kw)
    return it, sink


def dispatches(it: Interpreter) -> list[Dispatch]:
    return [e for e in it.take_effects() if isinstance(e, Dispatch)]


def finish(it: Interpreter, rid: str, status: str = "success", events: tuple[str, ...] = ()):
    it.action_started(rid)
    for e in events:
        it.action_event(rid, e)
    it.action_finished(rid, ActionOutcome(status, 0.1))


def fired(sink: ListSink) -> list[str]:
    return [r.transition for r in sink.of_type("fired")]


def net(places, transitions, arcs, interpretation=None, timing=None):
    data: dict[str, Any] = {
        "net": {
            "places": places,
            "transitions": [{"id": t} for t in transitions],
            "arcs": [
                {"source": s, "target": t, **kw}
                for s, t, *rest in arcs
                for kw in [rest[0] if rest else {}]
            ],
        },
        "interpretation": interpretation or {},
    }
    if timing:
        data["timing"] = timing
    return document_from_dict(data)


def test_sequential_run_reaches_goal_and_passes_parameters():
    it, sink = make(load("pick_place.json"))
    it.start()
    (d1,) = dispatches(it)
    assert (d1.task, d1.action, d1.parameters) == ("locate", "locate_blob", {})
    finish(it, d1.request_id, events=("object_seen",))
    (d2,) = dispatches(it)
    assert (d2.task, d2.action, d2.parameters) == ("grasp", "grasp_object", {"force": 0.5})
    finish(it, d2.request_id)
    assert it.finished == "goal"
    assert fired(sink) == ["t_start", "t_located", "t_grasped"]
    assert it.marking == Marking({"done": 1})
    assert [r.seq for r in sink.records] == list(range(len(sink.records)))
    assert sink.records[-1].type == "run_finished"


def test_condition_not_met_leaves_token_and_run_ends_dead():
    it, sink = make(load("pick_place.json"))
    it.start()
    (d1,) = dispatches(it)
    finish(it, d1.request_id, events=())  # success, but object_seen never reported
    assert fired(sink) == ["t_start"]
    assert it.finished == "dead"
    assert it.marking == Marking({"locate": 1})


def test_error_status_takes_recovery_branch_then_retries():
    it, sink = make(load("pick_place.json"))
    it.start()
    finish(it, dispatches(it)[0].request_id, events=("object_seen",))
    grasp = dispatches(it)[0]
    finish(it, grasp.request_id, "error")
    home = dispatches(it)[0]
    assert home.task == "home"
    finish(it, home.request_id)
    again = dispatches(it)[0]
    assert again.task == "locate" and again.request_id != grasp.request_id
    assert fired(sink) == ["t_start", "t_located", "t_grasp_error", "t_homed", "t_start"]
    errors = [r for r in sink.of_type("action_finished") if r.status == "error"]
    assert [r.request_id for r in errors] == [grasp.request_id]


def test_status_routing_rules():
    task = PrimitiveTask(
        place="p",
        actions=(PrimitiveAction(name="a"),),
        success_transitions=("ok",),
        error_transitions=("err",),
    )
    targets = status_targets(task, ("ok", "err", "other"))
    assert targets["success"] == {"ok"}
    assert targets["failure"] == {"ok"}  # failure proceeds on the normal branch
    assert targets["error"] == {"err"}
    bare = PrimitiveTask(place="p", actions=(PrimitiveAction(name="a"),))
    assert status_targets(bare, ("x", "y"))["error"] == {"x", "y"}
    with_fail = task.model_copy(update={"failure_transitions": ("other",)})
    assert status_targets(with_fail, ("ok", "err", "other"))["failure"] == {"other"}


def test_failure_status_proceeds_on_the_success_branch():
    it, sink = make(load("pick_place.json"))
    it.start()
    finish(it, dispatches(it)[0].request_id, events=("object_seen",))
    finish(it, dispatches(it)[0].request_id, "failure")
    assert fired(sink)[-1] == "t_grasped" and it.finished == "goal"


def test_error_with_no_route_blocks_the_token():
    it, sink = make(load("pick_place.json"))
    it.start()
    finish(it, dispatches(it)[0].request_id, "error", events=("object_seen",))
    assert fired(sink) == ["t_start"] and it.finished == "dead"


@pytest.mark.parametrize("order", [("look", "open_gripper"), ("open_gripper", "look")])
def test_fork_join_dispatches_both_and_joins_on_events_of_both(order):
    it, sink = make(load("fork_join.json"))
    it.start()
    ds = {d.task: d for d in dispatches(it)}
    assert set(ds) == {"look", "open_gripper"}
    events = {"look": ("object_seen",), "open_gripper": ("gripper_open",)}
    finish(it, ds[order[0]].request_id, events=events[order[0]])
    assert fired(sink) == ["t_fork"]  # the join waits for the other branch
    finish(it, ds[order[1]].request_id, events=events[order[1]])
    assert fired(sink) == ["t_fork", "t_join"]
    join = sink.of_type("fired")[-1]
    assert sorted(join.consumed) == sorted(d.request_id for d in ds.values())
    assert join.events == ["gripper_open", "object_seen"]
    assert it.marking == Marking({"done": 1}) and it.finished == "dead"


def test_fork_join_missing_event_takes_abort():
    it, sink = make(load("fork_join.json"))
    it.start()
    ds = {d.task: d for d in dispatches(it)}
    finish(it, ds["look"].request_id, events=("object_seen",))
    finish(it, ds["open_gripper"].request_id, events=())
    assert fired(sink) == ["t_fork", "t_abort"]
    assert it.marking == Marking({"failed": 1})


def test_exclusive_conflict_and_default_policy():
    it, sink = make(load("conflict.json"))
    it.start()
    (d,) = dispatches(it)
    assert d.action == "scan_slow"  # highest reliability (0.95 > 0.6)
    finish(it, d.request_id, events=())
    (d2,) = dispatches(it)
    finish(it, d2.request_id, events=("found",))
    assert fired(sink) == ["t_retry", "t_found"]
    assert it.finished == "goal"


def _race_net(priority_second: int | None = None):
    timing = None
    if priority_second is not None:
        timing = {"transitions": {"b": {"kind": "immediate", "priority": priority_second}}}
    return net(
        [{"id": "p", "initial_tokens": 1}, {"id": "qa"}, {"id": "qb"}],
        ["a", "b"],
        [("p", "a"), ("p", "b"), ("a", "qa"), ("b", "qb")],
        timing=timing,
    )


def test_non_exclusive_conflict_refused_unless_priority_accepted():
    with pytest.raises(NetError) as err:
        Interpreter(_race_net())
    assert "transitions a, b" in str(err.value) and "not mutually exclusive" in str(err.value)
    it, sink = make(_race_net(), accept_priority=True)
    it.start()
    assert fired(sink) == ["a"]  # declaration order
    assert sink.records[0].accepted_conflicts == [["a", "b"]]
    it2, sink2 = make(_race_net(priority_second=2), accept_priority=True)
    it2.start()
    assert fired(sink2) == ["b"]  # higher declared priority first


def test_conflict_on_shared_task_place_with_overlapping_conditions_is_refused():
    doc = net(
        [{"id": "t", "role": "primitive_task", "initial_tokens": 1}, {"id": "x"}, {"id": "y"}],
        ["t1", "t2"],
        [("t", "t1"), ("t", "t2"), ("t1", "x"), ("t2", "y")],
        {
            "events": ["a", "b"],
            "primitive_tasks": [{"place": "t", "actions": [{"name": "act"}]}],
            "conditions": {"t1": "a", "t2": "b"},
        },
    )
    with pytest.raises(
        NetError, match=r"both hold when events a, b occurred and the action ends with success"
    ):
        Interpreter(doc)


def test_success_and_error_exits_are_exclusive_by_status():
    # pick_place's grasp has t_grasped (success) and t_grasp_error (error), no conditions
    doc = load("pick_place.json")
    inputs = {
        t: {a.source for a in doc.net.arcs if a.target == t} for t in ("t_grasped", "t_grasp_error")
    }
    assert "grasp" in inputs["t_grasped"] & inputs["t_grasp_error"]  # a structural conflict
    # ... that needs no accepted priority: the statuses route the token
    assert Interpreter(doc).accepted_conflicts == []


def test_event_condition_without_task_input_is_refused():
    doc = net(
        [{"id": "p", "initial_tokens": 1}, {"id": "q"}],
        ["t"],
        [("p", "t"), ("t", "q")],
        {"events": ["e"], "conditions": {"t": "e"}},
    )
    with pytest.raises(NetError, match="transition t: its condition uses events"):
        Interpreter(doc)


def test_events_count_only_from_running_actions():
    it, sink = make(load("pick_place.json"), finish_on_dead=False)
    it.start()
    (d,) = dispatches(it)
    it.action_event("nobody:7", "object_seen")
    it.action_started(d.request_id)
    it.action_event(d.request_id, "not_declared")
    it.action_finished(d.request_id, ActionOutcome("success"))
    it.action_event(d.request_id, "object_seen")  # after the end: ignored
    evs = sink.of_type("event")
    assert [(e.event, e.ignored, e.reason) for e in evs] == [
        ("object_seen", True, "no running action with this request id"),
        ("not_declared", True, "undeclared event"),
        ("object_seen", True, "action already finished"),
    ]
    assert it.is_dead()  # the late event did not count: t_located never fires


def test_unused_events_are_listed_and_dropped_on_firing():
    doc = net(
        [{"id": "t", "role": "primitive_task", "initial_tokens": 1}, {"id": "x"}],
        ["go"],
        [("t", "go"), ("go", "x")],
        {
            "events": ["a", "b", "t.success"],
            "primitive_tasks": [{"place": "t", "actions": [{"name": "act"}]}],
            "conditions": {"go": "a and t.success"},
        },
    )
    it, sink = make(doc)
    it.start()
    finish(it, dispatches(it)[0].request_id, events=("a", "b"))
    rec = sink.of_type("fired")[0]
    assert rec.events == ["a", "b", "t.success"]
    assert rec.unused_events == ["b"]


def test_weighted_arc_consumes_first_finished_instances_in_order():
    doc = net(
        [{"id": "t", "role": "primitive_task", "initial_tokens": 3}, {"id": "x"}],
        ["go"],
        [("t", "go", {"weight": 2}), ("go", "x")],
        {"primitive_tasks": [{"place": "t", "actions": [{"name": "act"}]}]},
    )
    it, sink = make(doc)
    it.start()
    ds = dispatches(it)
    assert len(ds) == 3  # one instance per token
    finish(it, ds[2].request_id)
    assert fired(sink) == []
    finish(it, ds[0].request_id)
    assert sink.of_type("fired")[0].consumed == [ds[0].request_id, ds[2].request_id]
    assert it.marking == Marking({"t": 1, "x": 1})
    assert [i.request_id for i in it.instances("t")] == [ds[1].request_id]


def _control_net():
    return net(
        [
            {"id": "go", "role": "control"},
            {"id": "p", "initial_tokens": 1},
            {"id": "t", "role": "primitive_task"},
            {"id": "q", "capacity": 1},
        ],
        ["start", "end"],
        [("go", "start"), ("p", "start"), ("start", "t"), ("t", "end"), ("end", "q")],
        {"primitive_tasks": [{"place": "t", "actions": [{"name": "act"}]}]},
    )


def test_control_place_insertion_and_refusals():
    it, sink = make(_control_net(), finish_on_dead=False)
    it.start()
    assert fired(sink) == []
    with pytest.raises(OperatorRefused, match="place p: not a control place"):
        it.insert_tokens("p", who="ana", why="test")
    with pytest.raises(OperatorRefused, match="place go: holds 0 token"):
        it.remove_tokens("go", who="ana", why="test")
    with pytest.raises(NetError, match="place nowhere: no such place"):
        it.insert_tokens("nowhere", who="ana", why="test")
    it.insert_tokens("go", who="ana", why="let it start")
    assert fired(sink) == ["start"]
    change = sink.of_type("token_changed")[0]
    assert (change.place, change.delta, change.who, change.why, change.forced) == (
        "go",
        1,
        "ana",
        "let it start",
        False,
    )
    finish(it, dispatches(it)[0].request_id)
    assert it.marking == Marking({"q": 1})
    with pytest.raises(OperatorRefused, match="exceed its capacity 1"):
        it.insert_tokens("q", who="ana", why="x", force=True)


def test_forced_changes_on_task_place_dispatch_and_cancel():
    it, sink = make(_control_net(), finish_on_dead=False)
    it.start()
    it.insert_tokens("t", 2, who="bo", why="extra runs", force=True)
    ds = dispatches(it)
    assert len(ds) == 2
    it.remove_tokens("t", who="bo", why="one too many", force=True)
    (cancel,) = it.take_effects()
    assert cancel == Cancel(ds[1].request_id, None)  # newest instance goes
    dropped = sink.of_type("action_cancelled")[0]
    assert dropped.request_id == ds[1].request_id and "bo" in dropped.reason
    assert sink.of_type("token_changed")[-1].forced is True
    finish(it, ds[1].request_id)  # late report of the cancelled action
    assert sink.of_type("action_finished")[-1].ignored is True
    finish(it, ds[0].request_id)
    assert fired(sink) == ["end"]


def test_step_mode_fires_one_transition_per_step():
    it, sink = make(load("stepped.json"), finish_on_dead=False)
    it.start()
    assert fired(sink) == []
    it.step(who="op")
    assert fired(sink) == ["t0"]
    m1 = dispatches(it)[0]
    finish(it, m1.request_id)
    assert fired(sink) == ["t0"]  # finished, but waits for the next step
    it.step(who="op")
    assert fired(sink) == ["t0", "t1"]
    finish(it, dispatches(it)[0].request_id)
    it.step(who="op")
    assert fired(sink) == ["t0", "t1", "t2"] and it.finished == "goal"
    assert [r.why for r in sink.of_type("token_changed")] == ["step"] * 3


def test_step_without_step_place_is_refused_before_start_and_after_the_end():
    # (stepping a net without a step place: tests/executor/test_step_virtual.py)
    it, _ = make(load("pick_place.json"))
    with pytest.raises(OperatorRefused, match="not started"):
        it.step(who="op")
    it.start()
    it.stop(who="op", why="enough")
    with pytest.raises(OperatorRefused, match="already finished"):
        it.step(who="op")


def test_pause_blocks_firing_and_dispatch_until_resume():
    it, sink = make(_control_net(), finish_on_dead=False)
    it.start()
    it.insert_tokens("go", who="op", why="start")
    d = dispatches(it)[0]
    it.pause(who="op", why="look")
    finish(it, d.request_id)
    assert fired(sink) == ["start"]  # the action finished, no new firing
    it.insert_tokens("t", who="op", why="queued while paused", force=True)
    assert dispatches(it) == []
    it.resume(who="op", why="go on")
    assert fired(sink) == ["start", "end"]
    assert len(dispatches(it)) == 1  # the queued instance is dispatched now


def test_pause_with_suspend_then_resume_effects():
    it, sink = make(_control_net(), finish_on_dead=False)
    it.start()
    it.insert_tokens("go", who="op", why="start")
    d = dispatches(it)[0]
    it.action_started(d.request_id)
    it.pause(who="op", why="hold", suspend=True)
    assert it.take_effects() == [Suspend(d.request_id, None)]
    it.resume(who="op", why="go")
    assert it.take_effects() == [Resume(d.request_id, None)]
    assert [r.type for r in sink.records[-2:]] == ["paused", "resumed"]
    assert sink.of_type("paused")[0].suspend is True


def test_stop_cancels_running_actions_and_ends_run():
    it, sink = make(load("fork_join.json"))
    it.start()
    ds = dispatches(it)
    it.stop(who="op", why="enough")
    assert sorted(e.request_id for e in it.take_effects() if isinstance(e, Cancel)) == sorted(
        d.request_id for d in ds
    )
    assert sink.of_type("stopped")[0].cancelled == [d.request_id for d in ds]
    assert it.finished == "stopped"
    n = len(sink.records)
    finish(it, ds[0].request_id)
    assert len(sink.records) == n  # the run is over: nothing more is recorded
    with pytest.raises(OperatorRefused, match="already finished"):
        it.insert_tokens("start", who="op", why="x", force=True)


def test_breakpoints_on_transition_and_place():
    it, sink = make(load("pick_place.json"))
    it.set_breakpoint(transition="t_located")
    it.set_breakpoint(place="grasp")
    it.start()
    finish(it, dispatches(it)[0].request_id, events=("object_seen",))
    assert fired(sink) == ["t_start"] and it.paused
    assert sink.of_type("breakpoint_hit")[0].transition == "t_located"
    it.resume(who="op", why="continue")
    # t_located fires (its breakpoint is passed once), its token enters grasp
    assert fired(sink) == ["t_start", "t_located"] and it.paused
    assert sink.of_type("breakpoint_hit")[1].place == "grasp"
    assert dispatches(it) == []  # paused: grasp is queued, not dispatched
    it.set_breakpoint(transition="t_located", on=False)
    it.resume(who="op", why="continue")
    finish(it, dispatches(it)[0].request_id)
    assert it.finished == "goal"
    with pytest.raises(NetError, match="no such transition"):
        it.set_breakpoint(transition="nope")


def test_max_firings_limits_a_cycle():
    doc = net(
        [{"id": "p", "initial_tokens": 1}],
        ["loop"],
        [("p", "loop"), ("loop", "p")],
    )
    it, _ = make(doc, max_firings=50)
    it.start()
    assert it.finished == "limit" and it.firings == 50


def test_inhibitor_and_capacity_respected():
    doc = net(
        [{"id": "src", "initial_tokens": 5}, {"id": "dst", "capacity": 2}, {"id": "block"}],
        ["move", "drain"],
        [
            ("src", "move"),
            ("move", "dst"),
            ("dst", "drain"),
            ("drain", "block"),
            ("block", "drain", {"kind": "inhibitor", "weight": 1}),
        ],
    )
    it, sink = make(doc, accept_priority=False)
    it.start()
    # move fires twice (capacity 2), drain once (its inhibitor then holds), move once more
    assert it.marking == Marking({"src": 2, "dst": 2, "block": 1})
    assert fired(sink).count("drain") == 1


def _scripted_run(seed: int):
    it, sink = make(load("pick_place.json"), seed=seed, run_id="fixed")
    it.start()
    statuses = iter(["error", "success"])
    while it.finished is None:
        effects = [e for e in it.take_effects() if isinstance(e, Dispatch)]
        assert effects, "the run stalled"
        for d in effects:
            status = next(statuses) if d.task == "grasp" else "success"
            finish(it, d.request_id, status, events=("object_seen",) if d.task == "locate" else ())
    return [r.model_dump() for r in sink.records]


def test_same_inputs_give_identical_records():
    assert _scripted_run(1) == _scripted_run(1)
    first = _scripted_run(1)
    assert first[0]["run_id"] == "fixed" and first[-1]["reason"] == "goal"
