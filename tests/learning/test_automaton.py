"""The learning scheme of eqs. (8)-(10) (paper III.C): estimates, reinforcement,
probabilities, exact persistence and convergence in a seeded simulation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.learning.automaton import ActionLearner, LearningError, LearningState, Status
from backend.learning.simulation import simulate_task

NAMES = ("avg1", "avg4", "avg16")
COSTS = (1.0, 4.0, 16.0)
TRUE_R = (0.55, 0.85, 0.97)
RHO = 1 / 16  # 1 / max C, eq. (5)


def optimal() -> str:
    j = [1 - r + RHO * c for r, c in zip(TRUE_R, COSTS, strict=True)]
    return NAMES[int(np.argmin(j))]


@settings(max_examples=50, deadline=None)
@given(outcomes=st.lists(st.tuples(st.integers(0, 2), st.sampled_from(list(Status))), max_size=60))
def test_eqs_8_to_10_against_their_closed_forms(outcomes: list[tuple[int, Status]]) -> None:
    learner = ActionLearner("t", NAMES, COSTS, RHO, exploration=0.0)
    ys: dict[int, list[float]] = {i: [] for i in range(3)}
    lambdas: list[np.ndarray] = []
    for i, status in outcomes:
        learner.update(NAMES[i], status)
        ys[i].append(1.0 if status is Status.SUCCESS else 0.0)
        # eq. (8) is the sample mean of the outcomes (1.0 before any trial).
        est = [float(np.mean(ys[k])) if ys[k] else 1.0 for k in range(3)]
        assert learner.estimates == pytest.approx(est, abs=1e-12)
        # eq. (10): unit mass on the minimisers of J_hat, split on ties.
        j = np.array([1 - r + RHO * c for r, c in zip(est, COSTS, strict=True)])
        lam = np.isclose(j, j.min(), rtol=0, atol=1e-12).astype(float)
        lambdas.append(lam / lam.sum())
        # eq. (9) with gain 1/(n+1) from p(0) uniform: p(n) = mean of lambda(0..n-1).
        assert learner.probabilities == pytest.approx(np.mean(lambdas, axis=0), abs=1e-9)
        assert math.fsum(learner.probabilities) == pytest.approx(1.0, abs=1e-12)
    assert learner.steps == len(outcomes) == sum(learner.trials)
    assert learner.errors == tuple(
        sum(1 for i, s in outcomes if i == k and s is Status.ERROR) for k in range(3)
    )


def test_ties_split_the_reinforcement_equally() -> None:
    learner = ActionLearner("t", ("a", "b", "c"), (2.0, 2.0, 5.0), 0.1, exploration=0.0)
    assert learner.reinforcement() == (0.5, 0.5, 0.0)
    learner.update("a", "success")
    assert learner.probabilities == (0.5, 0.5, 0.0)


def test_error_counts_as_a_failure_and_is_recorded() -> None:
    a = ActionLearner("t", ("x", "y"), (1.0, 1.0), 1.0, exploration=0.0)
    b = ActionLearner("t", ("x", "y"), (1.0, 1.0), 1.0, exploration=0.0)
    a.update("x", "error")
    b.update("x", "failure")
    assert a.estimates == b.estimates and a.probabilities == b.probabilities
    assert (a.errors, b.errors) == ((1, 0), (0, 0))


def test_converges_to_the_optimal_action_in_a_seeded_simulation() -> None:
    rng = np.random.default_rng(20240601)
    learner = ActionLearner("locate", NAMES, COSTS, RHO)
    curve = simulate_task(learner, TRUE_R, 4000, rng)
    for point in curve:  # a distribution at every step
        assert math.fsum(point.probabilities.values()) == pytest.approx(1.0, abs=1e-12)
        assert all(p >= 0 for p in point.probabilities.values())
    assert learner.best_action() == optimal() == "avg4"
    assert dict(zip(NAMES, learner.probabilities, strict=True))["avg4"] > 0.95
    # Every action was tried and the estimates approach the true reliabilities.
    for name, r, n in zip(NAMES, TRUE_R, learner.trials, strict=True):
        assert n > 0
        tol = 4 * math.sqrt(r * (1 - r) / n) + 1e-9
        assert abs(dict(zip(NAMES, learner.estimates, strict=True))[name] - r) <= tol


def test_convergence_over_many_seeds() -> None:
    wins = 0
    for seed in range(20):
        learner = ActionLearner("locate", NAMES, COSTS, RHO)
        simulate_task(learner, TRUE_R, 2000, np.random.default_rng(seed))
        wins += learner.best_action() == optimal()
    assert wins == 20


def test_paper_scheme_without_exploration_can_lock_onto_a_worse_action() -> None:
    """Why exploration is there: with exploration 0, an action whose first
    trial failed may keep p = 0 forever (documented in automaton.py)."""
    locked = []
    for seed in range(30):
        learner = ActionLearner("locate", NAMES, COSTS, RHO, exploration=0.0)
        simulate_task(learner, TRUE_R, 1500, np.random.default_rng(seed))
        p = dict(zip(NAMES, learner.probabilities, strict=True))
        if learner.best_action() != optimal():
            assert p["avg4"] == 0.0  # never chosen again after its failure
            locked.append(seed)
    assert locked  # at least one such seed exists in this range


def test_state_round_trips_exactly_and_continues_identically() -> None:
    learner = ActionLearner("locate", NAMES, COSTS, RHO)
    simulate_task(learner, TRUE_R, 333, np.random.default_rng(7), error_share=0.5)
    restored = ActionLearner.from_dict(json.loads(json.dumps(learner.to_dict())))
    assert restored == learner
    assert restored.estimates == learner.estimates  # bit for bit
    a = simulate_task(learner, TRUE_R, 200, np.random.default_rng(8))
    b = simulate_task(restored, TRUE_R, 200, np.random.default_rng(8))
    assert a == b and restored.to_dict() == learner.to_dict()


def test_net_state_round_trip() -> None:
    s = LearningState(
        {
            "p1": ActionLearner("p1", ("a", "b"), (1.0, 2.0), 0.5),
            "p2": ActionLearner("p2", ("c",), (3.0,), 0.5),
        }
    )
    s.learners["p1"].update("b", "success")
    back = LearningState.from_dict(json.loads(json.dumps(s.to_dict())))
    assert back == s
    # b succeeded, but untried a keeps its optimistic R_hat = 1 and is cheaper:
    # J_hat = (0.5, 1.0), so lambda = (1, 0) and p(1) = lambda(0).
    assert back.probabilities() == {"p1": {"a": 1.0, "b": 0.0}, "p2": {"c": 1.0}}
    with pytest.raises(LearningError, match="primitive task p9: has no learning state"):
        back["p9"]


def _saved() -> dict:
    learner = ActionLearner("p1", ("a", "b"), (1.0, 2.0), 0.5)
    learner.update("a", "success")
    return learner.to_dict()


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["actions"][0].update(probability=0.7), "probabilities sum to"),
        (lambda d: d["actions"][0].update(trials=-1), "trials must be a non-negative integer"),
        (lambda d: d["actions"][0].update(errors=5), "more errors than trials"),
        (lambda d: d.update(steps=7), "steps 7 is not the sum of the trials 1"),
        (lambda d: d["actions"][1].update(name="a"), "two primitive actions have the same name"),
        (lambda d: d["actions"][0].pop("estimate"), "lacks estimate"),
        (lambda d: d["actions"][0].update(estimate=1.5), "initial estimates must lie in"),
        (lambda d: d["actions"][0].update(cost="x"), "cost must be a number"),
        (lambda d: d.update(rho=-1), "rho must be >= 0"),
        (lambda d: d.pop("task"), "without a 'task' name"),
        (lambda d: d.pop("exploration"), "learning state of p1: lacks exploration"),
    ],
)
def test_bad_saved_states_are_clear_errors(mutate, message: str) -> None:  # type: ignore[no-untyped-def]
    data = _saved()
    mutate(data)
    with pytest.raises(LearningError, match=message):
        ActionLearner.from_dict(data)


def test_bad_learner_input() -> None:
    with pytest.raises(LearningError, match="needs at least one primitive action"):
        ActionLearner("t", (), (), 1.0)
    with pytest.raises(LearningError, match="2 costs for 1 actions"):
        ActionLearner("t", ("a",), (1.0, 2.0), 1.0)
    learner = ActionLearner("t", ("a",), (1.0,), 1.0)
    with pytest.raises(LearningError, match="no primitive action 'zz'"):
        learner.update("zz", "success")
    with pytest.raises(LearningError, match="unknown status 'done'"):
        learner.update("a", "done")
    with pytest.raises(LearningError, match="not an 'rtm-learning-state' document"):
        LearningState.from_dict({"tasks": {}})


def test_exploration_decays_and_selection_stays_a_distribution() -> None:
    learner = ActionLearner("t", NAMES, COSTS, RHO, exploration=2.0)
    assert learner.exploration_rate() == 1.0
    for _ in range(99):
        learner.update("avg4", "success")
    assert learner.exploration_rate() == pytest.approx(2.0 / math.sqrt(100))
    q = learner.selection_probabilities()
    assert math.fsum(q) == pytest.approx(1.0) and min(q) >= learner.exploration_rate() / 3


class _FixedU:
    """A generator whose next uniform is given (to walk the partial sums of q)."""

    def __init__(self, u: float) -> None:
        self.u = u

    def random(self) -> float:
        return self.u


def test_draw_splits_each_segment_of_q_into_its_p_share_then_its_exploration_share():
    a = ActionLearner("t", ["a", "b", "c"], [1.0, 4.0, 16.0], rho=1 / 16, exploration=1.0)
    a.update("c", "success")  # p = lambda(0) = (1, 0, 0); n = 1, eps = 1/sqrt(2)
    eps = 1 / math.sqrt(2)
    assert a.probabilities == (1.0, 0.0, 0.0)
    # q = ((1-eps) + eps/3, eps/3, eps/3); segment a is [0, q_a): its first
    # (1-eps) is p's share, the rest exploration; b and c are all exploration.
    p_share = 1 - eps
    q_a = p_share + eps / 3
    cases = [
        (0.0, "a", False),
        (p_share - 1e-9, "a", False),
        (p_share + 1e-9, "a", True),
        (q_a - 1e-9, "a", True),
        (q_a + 1e-9, "b", True),
        (1 - 1e-9, "c", True),
    ]
    for u, action, explored in cases:
        d = a.draw(_FixedU(u))
        assert (d.action, d.explored) == (action, explored), u
        assert d.action == a.choose(_FixedU(u))  # the same action choose draws
        assert d.epsilon == pytest.approx(eps)
        assert d.probabilities == (1.0, 0.0, 0.0)
        assert d.target == (1.0, 0.0, 0.0)  # eq. (10): a untried, J_hat = rho C lowest
        assert sum(d.sampled) == pytest.approx(1.0)


def test_exploration_draws_have_probability_eps_and_are_uniform():
    """The two-stage reading of one uniform: P(explored) = eps_n and the
    explored action is uniform over the k alternatives (binomial bounds of
    4.5 sigma over 60000 seeded draws)."""
    a = ActionLearner("t", ["a", "b", "c", "d"], [1.0, 2.0, 3.0, 4.0], rho=0.1, exploration=0.5)
    for _ in range(8):
        a.update("b", "failure")
    a.update("a", "success")
    eps = a.exploration_rate()
    rng = np.random.default_rng(7)
    n = 60000
    draws = [a.draw(rng) for _ in range(n)]
    explored = [d.action for d in draws if d.explored]
    sd = math.sqrt(n * eps * (1 - eps))
    assert abs(len(explored) - n * eps) < 4.5 * sd
    m = len(explored)
    for name in a.actions:
        c = explored.count(name)
        assert abs(c - m / 4) < 4.5 * math.sqrt(m * 0.25 * 0.75), name
    from_p = [d.action for d in draws if not d.explored]
    for name, p in zip(a.actions, a.probabilities, strict=True):
        c = from_p.count(name)
        assert abs(c - len(from_p) * p) < 4.5 * math.sqrt(len(from_p) * p * (1 - p)) + 1e-9, name


def test_without_exploration_every_draw_is_from_p():
    a = ActionLearner("t", ["a", "b"], [1.0, 2.0], rho=0.1, exploration=0.0)
    rng = np.random.default_rng(3)
    assert not any(a.draw(rng).explored for _ in range(200))
