"""The fixed default selection policies."""

from __future__ import annotations

import asyncio
import random
from pathlib import Path

from backend.executor.actions import InProcessBackend, InstantOutcome
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.policy import FirstActionPolicy, HighestReliabilityPolicy, SelectionPolicy
from backend.executor.records import ListSink, record_from_dict
from backend.petri.interpretation import PrimitiveAction
from backend.petri.io import load_net_file

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


def test_highest_reliability_then_lower_cost_then_order():
    acts = [
        PrimitiveAction(name="a", reliability=0.8, cost=1.0),
        PrimitiveAction(name="b", reliability=0.9, cost=5.0),
        PrimitiveAction(name="c", reliability=0.9, cost=2.0),
        PrimitiveAction(name="d", reliability=0.9, cost=2.0),
    ]
    pol = HighestReliabilityPolicy()
    assert isinstance(pol, SelectionPolicy)
    rng = random.Random(1)
    state = rng.getstate()
    assert pol.choose("p", acts, rng).action == "c"
    assert rng.getstate() == state  # the default never draws
    assert FirstActionPolicy().choose("p", acts, rng).action == "a"


def test_every_dispatch_record_says_how_its_action_was_chosen():
    doc = load_net_file(EXEC / "pick_place.json")
    for policy, name in (
        (HighestReliabilityPolicy(), "highest_reliability"),
        (FirstActionPolicy(), "first"),
    ):
        sink = ListSink()
        interp = Interpreter(doc, sink=sink, policy=policy)
        outcomes = {"locate_blob": lambda r: InstantOutcome(events=("object_seen",))}
        outcomes["grasp_object"] = lambda r: InstantOutcome("success")
        outcomes["go_home"] = lambda r: InstantOutcome()
        asyncio.run(Driver(interp, InProcessBackend(outcomes)).run())
        dispatched = sink.of_type("dispatched")
        assert dispatched
        for rec in dispatched:
            assert rec.selection.policy == name
            assert rec.selection.draw == "fixed"
            assert rec.selection.reason
            # the validated form of the record carries it too (JSON round trip)
            assert record_from_dict(rec.model_dump(mode="json")) == rec
