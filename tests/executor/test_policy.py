"""The fixed default selection policies."""

from __future__ import annotations

import random

from backend.executor.policy import FirstActionPolicy, HighestReliabilityPolicy, SelectionPolicy
from backend.petri.interpretation import PrimitiveAction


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
    assert pol.choose("p", acts, rng) == "c"
    assert rng.getstate() == state  # the default never draws
    assert FirstActionPolicy().choose("p", acts, rng) == "a"
