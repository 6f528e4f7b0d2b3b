"""The deterministic simulation mode of the learning scheme."""

from __future__ import annotations

import numpy as np
import pytest

from backend.learning.automaton import ActionLearner, LearningError, Status
from backend.learning.simulation import draw_status, simulate_task


def fresh() -> ActionLearner:
    return ActionLearner("p", ("a", "b"), (1.0, 3.0), 1 / 3)


def test_same_seed_same_curves() -> None:
    a = simulate_task(fresh(), (0.6, 0.9), 300, np.random.default_rng(5))
    b = simulate_task(fresh(), (0.6, 0.9), 300, np.random.default_rng(5))
    c = simulate_task(fresh(), (0.6, 0.9), 300, np.random.default_rng(6))
    assert a == b
    assert a != c
    assert [p.episode for p in a] == list(range(1, 301))


def test_outcome_frequencies_match_the_reliability() -> None:
    rng = np.random.default_rng(11)
    n = 20_000
    draws = [draw_status(0.7, 0.25, rng) for _ in range(n)]
    freq = {s: draws.count(s) / n for s in Status}
    # Binomial standard errors are below 0.004 here; 5 sigma margins.
    assert freq[Status.SUCCESS] == pytest.approx(0.7, abs=0.02)
    assert freq[Status.ERROR] == pytest.approx(0.3 * 0.25, abs=0.015)
    assert freq[Status.FAILURE] == pytest.approx(0.3 * 0.75, abs=0.02)


def test_curve_points_record_the_learner_after_each_episode() -> None:
    learner = fresh()
    curve = simulate_task(learner, (0.5, 0.5), 50, np.random.default_rng(1), error_share=1.0)
    last = curve[-1]
    assert last.estimates == dict(zip(learner.actions, learner.estimates, strict=True))
    assert last.probabilities == dict(zip(learner.actions, learner.probabilities, strict=True))
    assert {p.status for p in curve} <= {Status.SUCCESS, Status.ERROR}
    assert sum(learner.errors) == sum(p.status is Status.ERROR for p in curve)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reliabilities": (0.5,)}, "1 reliabilities for 2 actions"),
        ({"reliabilities": (0.5, 1.5)}, "action b: reliability 1.5 is not in"),
        ({"episodes": -1}, "episodes must be a non-negative integer"),
        ({"error_share": 2.0}, "error share 2.0 is not in"),
    ],
)
def test_bad_simulation_input(kwargs: dict, message: str) -> None:  # type: ignore[type-arg]
    args = {"reliabilities": (0.5, 0.5), "episodes": 3, "error_share": 0.0, **kwargs}
    with pytest.raises(LearningError, match=message):
        simulate_task(
            fresh(),
            args["reliabilities"],
            args["episodes"],
            np.random.default_rng(0),
            args["error_share"],
        )
