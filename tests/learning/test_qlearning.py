"""Q-learning at free-choice decision points: structure, convergence to the
closed-form success probabilities of each branch, persistence."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.learning.automaton import LearningError
from backend.learning.qlearning import (
    QLearner,
    TaskOutcome,
    decision_points,
    run_episode,
    train,
)
from backend.petri.compiled import CompiledNet
from backend.petri.net import Arc, PetriNet, Place, PlaceRole, Transition

TASK = PlaceRole.PRIMITIVE_TASK


def two_branch_net(second_stage: bool = False) -> CompiledNet:
    """start -> ta -> A | tb -> B; A and B succeed into mid (or goal) or err to fail.
    With ``second_stage``, mid chooses tc -> C or td -> D before the goal."""
    places = [Place(id="start", initial_tokens=1), Place(id="goal"), Place(id="fail")]
    arcs = []
    trs = []

    def task(name: str, src: str, choose: str, dst: str) -> None:
        places.append(Place(id=name, role=TASK))
        trs.extend(Transition(id=t) for t in (choose, f"{name}_ok", f"{name}_err"))
        arcs.extend(
            [
                Arc(source=src, target=choose),
                Arc(source=choose, target=name),
                Arc(source=name, target=f"{name}_ok"),
                Arc(source=f"{name}_ok", target=dst),
                Arc(source=name, target=f"{name}_err"),
                Arc(source=f"{name}_err", target="fail"),
            ]
        )

    after = "mid" if second_stage else "goal"
    if second_stage:
        places.append(Place(id="mid"))
    task("A", "start", "ta", after)
    task("B", "start", "tb", after)
    if second_stage:
        task("C", "mid", "tc", "goal")
        task("D", "mid", "td", "goal")
    return CompiledNet.from_net(PetriNet(places=places, transitions=trs, arcs=arcs))


def outcomes(rel: dict[str, float]) -> dict[str, TaskOutcome]:
    return {k: TaskOutcome(r, (f"{k}_ok",), (), (f"{k}_err",)) for k, r in rel.items()}


def exits(rel: dict[str, float]) -> set[str]:
    return {f"{k}_{s}" for k in rel for s in ("ok", "err")}


def test_decision_points_are_the_free_conflicts() -> None:
    net = two_branch_net(second_stage=True)
    rel = {"A": 0.9, "B": 0.4, "C": 0.5, "D": 0.8}
    points = decision_points(net, exits(rel))
    assert [(d.place, d.transitions) for d in points] == [
        ("start", ("ta", "tb")),
        ("mid", ("tc", "td")),
    ]
    # A conflict with an event-driven transition is not free.
    assert [d.place for d in decision_points(net, exits(rel) | {"tc"})] == ["start"]


def test_q_values_converge_to_the_branch_success_probabilities() -> None:
    net = two_branch_net()
    rel = {"A": 0.9, "B": 0.4}
    learner = QLearner(net.place_ids, alpha=None, epsilon=0.3)
    points = decision_points(net, exits(rel))
    train(net, learner, points, outcomes(rel), 3000, np.random.default_rng(3), goal={"goal": 1})
    q = learner.values()["start @ start:1"]
    # With alpha = 1/n, Q is the sample mean of the 0/1 rewards: within 5 sigma.
    n_a = learner._visits[("start", tuple(int(x) for x in net.m0), "ta")]
    n_b = learner._visits[("start", tuple(int(x) for x in net.m0), "tb")]
    assert q["ta"] == pytest.approx(0.9, abs=5 * (0.09 / n_a) ** 0.5)
    assert q["tb"] == pytest.approx(0.4, abs=5 * (0.24 / n_b) ** 0.5)
    assert learner.greedy("start", tuple(int(x) for x in net.m0), ("ta", "tb")) == "ta"


def test_delayed_reward_propagates_through_two_decisions() -> None:
    """Q(start, ta) -> R_A * max(R_C, R_D) with gamma = 1 (Bellman optimality)."""
    net = two_branch_net(second_stage=True)
    rel = {"A": 0.9, "B": 0.6, "C": 0.5, "D": 0.8}
    learner = QLearner(net.place_ids, alpha=0.02, epsilon=0.2)
    points = decision_points(net, exits(rel))
    rng = np.random.default_rng(12)
    train(net, learner, points, outcomes(rel), 12_000, rng, goal={"goal": 1})
    start = tuple(int(x) for x in net.m0)
    q = learner.values()
    assert q["start @ start:1"]["ta"] == pytest.approx(0.9 * 0.8, abs=0.08)
    assert q["start @ start:1"]["tb"] == pytest.approx(0.6 * 0.8, abs=0.08)
    assert q["mid @ mid:1"]["td"] == pytest.approx(0.8, abs=0.08)
    assert learner.greedy("start", start, ("ta", "tb")) == "ta"
    # Playing greedily afterwards succeeds about R_A * R_D of the time.
    wins = sum(
        run_episode(net, learner, points, outcomes(rel), rng, {"goal": 1}, learn=False).success
        for _ in range(2000)
    )
    assert wins / 2000 == pytest.approx(0.72, abs=0.05)


def test_q_table_round_trip_and_determinism() -> None:
    net = two_branch_net()
    rel = {"A": 0.7, "B": 0.5}
    points = decision_points(net, exits(rel))
    a = QLearner(net.place_ids)
    b = QLearner(net.place_ids)
    ra = train(net, a, points, outcomes(rel), 200, np.random.default_rng(1), goal={"goal": 1})
    rb = train(net, b, points, outcomes(rel), 200, np.random.default_rng(1), goal={"goal": 1})
    assert ra == rb and a == b
    back = QLearner.from_dict(json.loads(json.dumps(a.to_dict())))
    assert back == a and back.values() == a.values()


def test_dead_marking_without_goal_counts_as_success_and_unsuccessful_tasks_end_runs() -> None:
    net = two_branch_net()
    rel = {"A": 1.0, "B": 0.0}
    learner = QLearner(net.place_ids, epsilon=0.0)
    points = decision_points(net, exits(rel))
    ep = run_episode(net, learner, points, outcomes(rel), np.random.default_rng(0))
    assert ep.success and ep.fired == ("ta", "A_ok")  # greedy tie -> first option
    ep = run_episode(
        net,
        QLearner(net.place_ids, epsilon=1.0),
        points,
        outcomes({"A": 0.0, "B": 0.0}),
        np.random.default_rng(0),
    )
    assert not ep.success and "unsuccessful" in ep.reason


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alpha": 0.0}, "alpha must be in"),
        ({"gamma": 1.5}, "gamma must be in"),
        ({"epsilon": -0.1}, "epsilon must be in"),
        ({"initial": float("nan")}, "initial value must be finite"),
    ],
)
def test_bad_parameters(kwargs: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(LearningError, match=message):
        QLearner(("p",), **kwargs)


def test_bad_q_document() -> None:
    with pytest.raises(LearningError, match="not an 'rtm-q-values' document"):
        QLearner.from_dict({})
    data = QLearner(("p", "q")).to_dict()
    data["entries"] = [{"place": "p", "marking": [1], "transition": "t", "q": 0.0, "visits": 1}]
    with pytest.raises(LearningError, match="marking of p has the wrong length"):
        QLearner.from_dict(data)
