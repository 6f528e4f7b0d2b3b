"""Step-by-step execution on nets without a step place (paper IV: "step-by-step
execution is possible" by token insertion in special places).

The interpreter then acts as if the net had a *virtual step place*, a control
place that is an input of every transition. The independent expectation is
that very net written out: the same net plus a real control place ``vstep``
with an arc to every transition, declared as its ``step_place``, run by the
interpreter's existing step-place semantics. Random runs (hypothesis,
derandomized) check that both fire the same transitions, dispatch the same
actions and hold the same markings, with ``step_pending`` equal to the tokens
in ``vstep``. Small hand-checked nets cover the rest: one firing per grant,
grants waiting for a marking or for events, queued tasks staying queued,
resume dropping grants, breakpoints, and replay of the records.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.executor.interpreter import Dispatch, Interpreter, OperatorRefused
from backend.executor.records import records_from_json_lines
from backend.executor.replay import replay_markings
from backend.petri.action_reports import ActionOutcome
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from tests.conftest import net_doc, task

EXAMPLES = Path(__file__).resolve().parents[2] / "nets" / "examples"
NETS = {
    "pick_place": EXAMPLES / "exec" / "pick_place.json",
    "fork_join": EXAMPLES / "exec" / "fork_join.json",
    "conflict": EXAMPLES / "exec" / "conflict.json",
    "puma": EXAMPLES / "puma_pick_and_place.json",
}
DOCS = {k: load_net_file(p) for k, p in NETS.items()}


def with_step_place(doc: NetDocument) -> NetDocument:
    """The virtual step place written out: control place ``vstep``, an input of
    every transition, declared as the net's step place."""
    data = doc.model_dump(mode="json")
    data["net"]["places"].append({"id": "vstep", "role": "control", "initial_tokens": 0})
    for t in data["net"]["transitions"]:
        data["net"]["arcs"].append({"source": "vstep", "target": t["id"], "weight": 1})
    data["interpretation"]["step_place"] = "vstep"
    data["interpretation"]["goal_marking"] = data["interpretation"].get("goal_marking")
    return document_from_dict(data)


class Recorder:
    """Records plus the live marking at each record (for the replay check)."""

    def __init__(self) -> None:
        self.records: list[Any] = []
        self.live: list[tuple[int, Marking]] = []
        self.interp: Interpreter | None = None

    def __call__(self, record: Any) -> None:
        self.records.append(record)
        assert self.interp is not None
        self.live.append((record.seq, self.interp.marking))

    def of_type(self, kind: str) -> list[Any]:
        return [r for r in self.records if r.type == kind]


def make(doc: NetDocument, **kw: Any) -> tuple[Interpreter, Recorder]:
    rec = Recorder()
    kw.setdefault("finish_on_dead", False)
    it = Interpreter(doc, sink=rec, clock=lambda: 0.0, run_id="r", **kw)
    rec.interp = it
    return it, rec


def fired(rec: Recorder) -> list[str]:
    return [r.transition for r in rec.of_type("fired")]


def dispatched(rec: Recorder) -> list[tuple[str, str, str]]:
    return [(r.request_id, r.place, r.action) for r in rec.of_type("dispatched")]


def finish(it: Interpreter, rid: str, status: str = "success", events: tuple[str, ...] = ()):
    it.action_started(rid)
    for e in events:
        it.action_event(rid, e)
    it.action_finished(rid, ActionOutcome(status, 0.1))


def chain(extra_places=(), extra_arcs=(), tasks=("m1", "m2"), p0=1, **interp: Any) -> NetDocument:
    """p0 -> t0 -> m1 -> t1 -> m2 -> t2 -> p3 with m1, m2 primitive tasks."""
    places = [
        {"id": "p0", "role": "control", "initial_tokens": p0},
        {"id": "m1", "role": "primitive_task"},
        {"id": "m2", "role": "primitive_task"},
        {"id": "p3"},
        *extra_places,
    ]
    arcs = [
        ("p0", "t0"),
        ("t0", "m1"),
        ("m1", "t1"),
        ("t1", "m2"),
        ("m2", "t2"),
        ("t2", "p3"),
        *extra_arcs,
    ]
    transitions = sorted(
        {a for a, _ in arcs if a.startswith("t")} | {b for _, b in arcs if b.startswith("t")}
    )
    return document_from_dict(
        {
            "net": {
                "places": places,
                "transitions": [{"id": t} for t in transitions],
                "arcs": [{"source": s, "target": t} for s, t in arcs],
            },
            "interpretation": {
                "primitive_tasks": [{"place": p, "actions": [{"name": f"do_{p}"}]} for p in tasks],
                "goal_marking": {"p3": 1},
                **interp,
            },
        }
    )


# ------------------------------------------------------------ hand-checked
def test_each_grant_fires_exactly_one_transition_and_dispatches_its_task():
    it, rec = make(chain())
    it.start()
    assert fired(rec) == ["t0"] and [d[0] for d in dispatched(rec)] == ["r:1"]
    it.take_effects()
    it.step(who="op", why="look closer")
    paused = rec.of_type("paused")
    assert [(p.who, p.why) for p in paused] == [("op", "step mode")]
    (grant,) = rec.of_type("step_granted")
    assert (grant.who, grant.why, grant.pending) == ("op", "look closer", 1)
    assert it.paused and it.stepping and it.step_pending == 1
    assert fired(rec) == ["t0"]  # m1 still running: the grant waits
    finish(it, "r:1")
    assert fired(rec) == ["t0", "t1"] and it.step_pending == 0
    assert rec.of_type("fired")[-1].step_pending == 0
    effects = it.take_effects()
    assert [(e.request_id, e.task) for e in effects if isinstance(e, Dispatch)] == [("r:2", "m2")]
    assert it.paused  # held: the next firing needs the next step
    finish(it, "r:2")
    assert fired(rec) == ["t0", "t1"] and it.marking == Marking({"m2": 1})
    it.step(who="op")
    assert fired(rec) == ["t0", "t1", "t2"] and it.finished == "goal"
    assert len(rec.of_type("paused")) == 1  # stepping a paused run does not pause again
    assert rec.of_type("run_finished")[-1].firings == 3


def test_grants_accumulate_two_steps_two_firings():
    doc = chain(tasks=(), p0=0)  # no primitive tasks: a token in p0 could run to the goal
    it, rec = make(doc)
    it.start()
    it.step(who="op")
    it.step(who="op")
    assert fired(rec) == [] and it.step_pending == 2  # nothing fireable yet
    assert [r.pending for r in rec.of_type("step_granted")] == [1, 2]
    it.insert_tokens("p0", who="op", why="go")
    assert fired(rec) == ["t0", "t1"] and it.step_pending == 0 and it.finished is None
    assert [r.step_pending for r in rec.of_type("fired")] == [1, 0]
    it.step(who="op")
    assert fired(rec) == ["t0", "t1", "t2"] and it.finished == "goal"


def test_grants_pending_together_are_each_spent_on_one_firing():
    it, rec = make(chain())
    it.start()
    it.step(who="op")
    it.step(who="op")
    it.step(who="op")
    assert [r.pending for r in rec.of_type("step_granted")] == [1, 2, 3]
    finish(it, "r:1")  # t1 fires (2 left), m2 is dispatched
    assert fired(rec) == ["t0", "t1"] and it.step_pending == 2
    finish(it, "r:2")  # t2 fires (1 left): goal
    assert fired(rec) == ["t0", "t1", "t2"] and it.finished == "goal"
    assert [r.step_pending for r in rec.of_type("fired")] == [None, 2, 1]


def test_a_grant_waits_for_the_marking_then_for_the_events_of_its_condition():
    doc = document_from_dict(
        net_doc(
            "a>t_go b>t_go gate>t_go t_go>out",
            name=None,
            marking={"a": 1, "b": 1},
            transitions="t_go",
            roles={"gate": "control"},
            tasks=[task("a", ("do_a",)), task("b", ("do_b",))],
            interpretation={"events": ["xa", "xb"], "conditions": {"t_go": "xa and xb"}},
        )
    )
    it, rec = make(doc)
    it.start()
    it.step(who="op")
    finish(it, "r:1", events=("xa",))
    assert fired(rec) == []  # b still running
    it.action_started("r:2")
    it.action_event("r:2", "xb")
    assert fired(rec) == []  # the event is in, but b has not finished
    it.action_finished("r:2", ActionOutcome("success"))
    assert fired(rec) == [] and it.step_pending == 1  # the gate is empty
    it.insert_tokens("gate", who="op", why="go")
    assert fired(rec) == ["t_go"] and it.step_pending == 0
    assert rec.of_type("fired")[0].events == ["xa", "xb"]


def test_a_grant_is_not_spent_while_the_condition_is_false():
    doc = chain(
        tasks=("m1", "m2"),
        events=["ok"],
        conditions={"t1": "ok"},
    )
    it, rec = make(doc)
    it.start()
    it.step(who="op")
    finish(it, "r:1")  # no "ok": t1 cannot fire, the grant stays
    assert fired(rec) == ["t0"] and it.step_pending == 1
    assert it.is_dead()  # nothing can fire, nothing runs: only the operator can help


def test_dispatches_of_the_stepped_firing_go_out_queued_ones_wait_for_resume():
    doc = chain(extra_places=[{"id": "side", "role": "primitive_task"}], tasks=("m1", "m2", "side"))
    it, rec = make(doc)
    it.start()
    it.take_effects()
    it.pause(who="op", why="look")
    it.insert_tokens("side", who="op", why="extra", force=True)  # paused: queued
    assert it.take_effects() == []
    it.step(who="op")
    finish(it, "r:1")
    effects = [e for e in it.take_effects() if isinstance(e, Dispatch)]
    assert [e.task for e in effects] == ["m2"]
    (side,) = it.instances("side")
    assert side.state == "queued"
    assert [d[1] for d in dispatched(rec)] == ["m1", "m2"]
    it.resume(who="op", why="go on")
    assert [e.task for e in it.take_effects() if isinstance(e, Dispatch)] == ["side"]
    assert rec.of_type("resumed")[-1].cleared_steps == 0


def test_resume_drops_the_pending_grants_and_runs_free():
    it, rec = make(chain(), finish_on_dead=True)
    it.start()
    for _ in range(3):
        it.step(who="op")
    finish(it, "r:1")  # one grant spent on t1
    assert it.step_pending == 2
    it.resume(who="op", why="enough stepping")
    (resumed,) = rec.of_type("resumed")
    assert (resumed.who, resumed.why, resumed.cleared_steps) == ("op", "enough stepping", 2)
    assert not it.paused and not it.stepping and it.step_pending == 0
    finish(it, "r:2")  # free running again: t2 fires without a step
    assert fired(rec) == ["t0", "t1", "t2"] and it.finished == "goal"
    assert rec.of_type("fired")[-1].step_pending is None


def test_plain_resume_after_a_plain_pause_records_no_cleared_steps():
    it, rec = make(chain())
    it.start()
    it.pause(who="op", why="x")
    it.resume(who="op", why="y")
    assert rec.of_type("resumed")[0].cleared_steps is None
    assert rec.of_type("step_granted") == []


def test_step_at_a_transition_breakpoint_fires_that_transition():
    it, rec = make(chain())
    it.set_breakpoint(transition="t1")
    it.start()
    finish(it, "r:1")
    assert fired(rec) == ["t0"] and it.paused
    assert rec.of_type("breakpoint_hit")[0].transition == "t1"
    it.step(who="op")
    assert fired(rec) == ["t0", "t1"] and it.paused and it.step_pending == 0
    assert [d[1] for d in dispatched(rec)] == ["m1", "m2"]
    assert len(rec.of_type("paused")) == 1


def test_a_granted_firing_into_a_place_with_a_breakpoint_still_dispatches():
    it, rec = make(chain())
    it.set_breakpoint(place="m2")
    it.start()
    it.step(who="op")
    finish(it, "r:1")
    assert fired(rec) == ["t0", "t1"] and [d[1] for d in dispatched(rec)] == ["m1", "m2"]
    assert rec.of_type("breakpoint_hit") == []


def test_a_headless_stepped_run_waits_for_grants_and_ends_only_when_truly_dead():
    it, rec = make(chain(events=["ok"], conditions={"t2": "ok"}), finish_on_dead=True)
    it.start()
    it.step(who="op")
    finish(it, "r:1")  # t1 fires on the grant; m2 runs
    finish(it, "r:2")  # without "ok" t2 can never fire, and nothing runs
    assert it.finished == "dead" and rec.of_type("run_finished")[-1].reason == "dead"

    it, rec = make(chain(), finish_on_dead=True)
    it.start()
    it.step(who="op")
    finish(it, "r:1")
    finish(it, "r:2")  # t2 is fireable and waits for its grant: not dead
    assert it.finished is None and it.paused and it.step_pending == 0
    it.step(who="op")
    assert it.finished == "goal"


def test_an_operator_token_reaching_the_goal_ends_a_stepped_run():
    it, rec = make(chain(tasks=(), p0=0))
    it.start()
    it.step(who="op")
    it.insert_tokens("p3", who="op", why="done by hand", force=True)
    assert it.finished == "goal" and fired(rec) == []


def test_step_refused_after_the_end_and_before_the_start():
    it, _ = make(chain(tasks=()), finish_on_dead=True)
    with pytest.raises(OperatorRefused, match="not started"):
        it.step(who="op")
    it.start()
    assert it.finished == "goal"
    with pytest.raises(OperatorRefused, match=r"already finished \(goal\)"):
        it.step(who="op")


def test_nets_with_a_step_place_keep_the_token_semantics():
    doc = load_net_file(EXAMPLES / "exec" / "stepped.json")
    it, rec = make(doc)
    it.start()
    it.step(who="op")
    assert fired(rec) == ["t0"] and not it.paused and not it.stepping
    assert rec.of_type("step_granted") == [] and rec.of_type("paused") == []
    assert [(r.place, r.delta) for r in rec.of_type("token_changed")] == [("step", 1)]
    assert rec.of_type("fired")[0].step_pending is None


def test_replay_of_a_stepped_run_reproduces_every_marking_and_records_validate():
    it, rec = make(
        chain(extra_places=[{"id": "side", "role": "primitive_task"}], tasks=("m1", "m2", "side"))
    )
    it.start()
    it.step(who="op")
    it.insert_tokens("side", who="op", why="extra", force=True)
    it.step(who="op")
    finish(it, "r:1")
    it.resume(who="op", why="go")  # r:2 is the side task, r:3 m2's
    finish(it, "r:2")
    finish(it, "r:3")
    assert it.finished == "goal"
    assert replay_markings(it.doc, rec.records) == rec.live
    for r in rec.records:  # built without validation, yet valid and round-tripping
        assert type(r).model_validate(r.model_dump()) == r
        assert records_from_json_lines([r.model_dump_json(exclude_none=True)])[0] == r


# ------------------------------------------- against the written-out step place
@settings(
    max_examples=120, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(name=st.sampled_from(sorted(NETS)), data=st.data())
def test_virtual_step_place_equals_the_written_out_step_place(name, data):
    doc = DOCS[name]
    vdoc = with_step_place(doc)
    virt, vrec = make(doc, max_firings=40)
    real, rrec = make(vdoc, max_firings=40, record_markings=True)
    virt.start()
    real.start()
    # What the net fires at start before the first step, the written-out net
    # fires with as many step tokens (no action has reported in between).
    for _ in fired(vrec):
        real.step(who="op")
    virt.step(who="op")
    real.step(who="op")
    events = list(doc.interpretation.events)
    non_task = [
        p.id
        for p in doc.net.places
        if p.id not in {t.place for t in doc.interpretation.primitive_tasks}
    ]
    for _ in range(data.draw(st.integers(4, 40), label="moves")):
        assert fired(vrec) == fired(rrec)
        assert dispatched(vrec) == dispatched(rrec)
        marking = dict(real.marking.items())
        left = marking.pop("vstep", 0)
        assert dict(virt.marking.items()) == marking
        assert virt.finished == real.finished
        if virt.finished:
            assert virt.step_pending == 0 and not virt.stepping  # a finished run holds no grants
            break
        assert virt.step_pending == left
        live = sorted(i.request_id for i in virt.instances() if i.status is None)
        assert live == sorted(i.request_id for i in real.instances() if i.status is None)
        move = data.draw(st.sampled_from(["finish", "finish", "step", "tokens"]), label="move")
        if move == "finish" and live:
            rid = data.draw(st.sampled_from(live), label="request")
            # Mostly the events the place's exits test, so conditions do come true.
            place = next(i for i in virt.instances() if i.request_id == rid).place
            tb = virt.tables
            exits = tb.outputs[tb.compiled.place_index[place]]
            relevant = sorted({e for j in exits for e in tb.condition_events[j]}) or events
            choices = [(e,) for e in relevant] + [()]
            choices += [(a, b) for a in relevant for b in events if a != b]
            evs = data.draw(st.sampled_from(choices), label="events") if events else ()
            status = data.draw(st.sampled_from(["success", "success", "failure", "error"]))
            finish(virt, rid, status, evs)
            finish(real, rid, status, evs)
        elif move == "step":
            virt.step(who="op")
            real.step(who="op")
        elif move == "tokens":
            place = data.draw(st.sampled_from(non_task), label="place")
            delta = data.draw(st.sampled_from([1, -1]), label="delta")
            outcomes = []
            for it in (virt, real):
                try:
                    if delta > 0:
                        it.insert_tokens(place, who="op", why="r", force=True)
                    else:
                        it.remove_tokens(place, who="op", why="r", force=True)
                    outcomes.append(None)
                except OperatorRefused as err:
                    outcomes.append(err.problem)
            assert outcomes[0] == outcomes[1]
    # the grants left after each granted firing = the step tokens left in vstep
    after = [r for r in vrec.of_type("fired") if r.step_pending is not None]
    written = rrec.of_type("fired")[len(rrec.of_type("fired")) - len(after) :]
    assert [r.step_pending for r in after] == [r.marking_after.get("vstep", 0) for r in written]
    assert replay_markings(doc, vrec.records) == vrec.live


def test_a_run_started_in_step_mode_holds_its_first_firing():
    """start_stepping: the first firing already waits for a step (the free
    run above fires t0 at start); resume returns to free running."""
    it, rec = make(chain(), start_stepping=True)
    it.start()
    assert fired(rec) == [] and it.paused and it.stepping and it.step_pending == 0
    assert [(p.who, p.why) for p in rec.of_type("paused")] == [
        ("operator", "step mode from the start")
    ]
    it.step(who="op")
    assert fired(rec) == ["t0"] and [d[1] for d in dispatched(rec)] == ["m1"]
    assert len(rec.of_type("paused")) == 1
    finish(it, "r:1")
    assert fired(rec) == ["t0"]  # held again
    it.resume(who="op", why="go")
    assert fired(rec) == ["t0", "t1"]
    finish(it, "r:2")
    assert fired(rec) == ["t0", "t1", "t2"] and it.finished == "goal"
    # A net with a step place keeps its own gating: the option changes nothing.
    doc = chain(
        extra_places=({"id": "s", "role": "control"},),
        extra_arcs=(("s", "t0"), ("s", "t1"), ("s", "t2")),
        step_place="s",
    )
    it2, rec2 = make(doc, start_stepping=True)
    it2.start()
    assert not it2.paused and rec2.of_type("paused") == []
