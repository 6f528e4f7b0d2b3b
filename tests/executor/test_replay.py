"""Replay of a recorded run reproduces every live marking.

Random runs (hypothesis, seeded by its database-free derandomized mode) on
the example nets: random statuses and events for every dispatched action and
random forced operator changes. Checked against two independent references:
the live marking the interpreter held when each record was emitted, and the
reference firing rule of backend.petri.semantics applied step by step.
"""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.executor.interpreter import Dispatch, Interpreter, OperatorRefused
from backend.executor.records import JsonLinesSink, records_from_json_lines
from backend.executor.replay import replay_marking, replay_markings
from backend.petri.action_reports import ActionOutcome
from backend.petri.errors import NetError
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from backend.petri.semantics import fire, why_not_enabled

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"
NETS = ["pick_place.json", "fork_join.json", "conflict.json", "stepped.json"]
DOCS = {n: load_net_file(EXEC / n) for n in NETS}


class SnapshotSink:
    def __init__(self) -> None:
        self.records = []
        self.live: list[tuple[int, Marking]] = []
        self.interp: Interpreter | None = None

    def __call__(self, record) -> None:
        self.records.append(record)
        assert self.interp is not None
        self.live.append((record.seq, self.interp.marking))


def run_random(name: str, data) -> tuple[SnapshotSink, Interpreter]:
    doc = DOCS[name]
    sink = SnapshotSink()
    it = Interpreter(doc, sink=sink, clock=lambda: 0.0, max_firings=60, finish_on_dead=False)
    sink.interp = it
    it.start()
    events = list(doc.interpretation.events)
    places = [p.id for p in doc.net.places]
    for _ in range(data.draw(st.integers(0, 25), label="steps")):
        if it.finished:
            break
        pending = [e for e in it.take_effects() if isinstance(e, Dispatch)]
        running = [i for i in it.instances() if i.status is None and i.state != "cancelled"]
        choice = data.draw(st.sampled_from(["finish", "operator", "step"]), label="what")
        if choice == "finish" and running:
            inst = data.draw(st.sampled_from(running), label="instance")
            it.action_started(inst.request_id)
            for e in data.draw(
                st.lists(st.sampled_from(events), max_size=3) if events else st.just([])
            ):
                it.action_event(inst.request_id, e)
            status = data.draw(st.sampled_from(["success", "failure", "error"]), label="status")
            it.action_finished(inst.request_id, ActionOutcome(status))
        elif choice == "operator":
            place = data.draw(st.sampled_from(places), label="place")
            delta = data.draw(st.sampled_from([1, -1]), label="delta")
            try:
                if delta > 0:
                    it.insert_tokens(place, who="h", why="random", force=True)
                else:
                    it.remove_tokens(place, who="h", why="random", force=True)
            except OperatorRefused:
                pass
        elif choice == "step" and doc.interpretation.step_place:
            it.step(who="h")
        del pending
    return sink, it


@settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(name=st.sampled_from(NETS), data=st.data())
def test_replay_equals_live_markings_and_reference_rule(name, data):
    sink, _ = run_random(name, data)
    doc = DOCS[name]
    replayed = replay_markings(doc, sink.records)
    assert replayed == sink.live
    for rec in sink.records:  # the executor's unvalidated records are valid ones
        assert type(rec).model_validate(rec.model_dump()) == rec
        assert records_from_json_lines([rec.model_dump_json()])[0] == rec
    previous = Marking(doc.net.initial_marking())
    for (seq, marking), rec in zip(replayed, sink.records, strict=True):
        if rec.type == "fired":
            assert why_not_enabled(doc.net, previous, rec.transition) is None
            assert fire(doc.net, previous, rec.transition) == marking
        elif rec.type != "token_changed":
            assert marking == previous, f"record {seq} ({rec.type}) changed the marking"
        previous = marking


def test_json_lines_round_trip_and_replay_at_step():
    doc = DOCS["pick_place.json"]
    import io

    buf = io.StringIO()
    it = Interpreter(doc, sink=JsonLinesSink(buf), clock=lambda: 0.0)
    it.start()
    rid = it.take_effects()[0].request_id
    it.action_started(rid)
    it.action_event(rid, "object_seen")
    it.action_finished(rid, ActionOutcome("success"))
    it.action_finished(it.take_effects()[0].request_id, ActionOutcome("success"))
    records = records_from_json_lines(buf.getvalue())
    assert records[-1].type == "run_finished" and records[-1].reason == "goal"
    assert replay_marking(doc, records, records[-1].seq) == Marking({"done": 1})
    fired_t_start = next(r for r in records if r.type == "fired")
    assert replay_marking(doc, records, fired_t_start.seq) == Marking({"locate": 1})


def test_replay_rejects_bad_logs():
    doc = DOCS["pick_place.json"]
    import pytest

    with pytest.raises(NetError, match="does not start with run_started"):
        replay_markings(
            doc, records_from_json_lines('{"seq":0,"t":0,"type":"fired","transition":"t_start"}')
        )
    with pytest.raises(NetError, match="line 1"):
        records_from_json_lines("{not json")
    with pytest.raises(NetError, match="record"):
        records_from_json_lines('{"seq":0,"t":0,"type":"teleported"}')
