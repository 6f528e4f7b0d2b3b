"""The Monte Carlo simulator as an independent check of every analytic GSPN
figure: steady-state mean tokens and throughputs (batch means), task
reliability, mean completion time and P(T <= t) (independent replications).
Each analytic value must lie in the simulator's 99.9% confidence interval,
and the intervals must be narrow enough for the check to mean something."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.analysis.gspn import (
    analyze_reliability,
    analyze_steady_state,
    tangible_ctmc,
    transient_mean_tokens,
)
from backend.analysis.gspn_model import GspnError, build_model
from backend.analysis.simulate import (
    Estimate,
    simulate_steady,
    simulate_task,
    simulate_transient,
)
from tests.analysis import test_gspn as gspn_tests
from tests.analysis import test_gspn_reliability as rel_tests

CONF = 0.999


def check(est: Estimate, value: float, rel_width: float = 0.2, abs_width: float = 0.02) -> None:
    assert est.contains(value), (
        f"analytic {value} outside the simulation CI [{est.low}, {est.high}]"
    )
    assert est.high - est.low < max(rel_width * abs(value), abs_width), f"CI too wide: {est}"


def check_steady(
    doc, horizon: float, seed: int, warmup: float = 50.0, rel_width: float = 0.2
) -> None:
    res = analyze_steady_state(doc)
    sim = simulate_steady(
        build_model(doc),
        horizon,
        np.random.default_rng(seed),
        warmup=warmup,
        batches=40,
        confidence=CONF,
    )
    for p, v in res.mean_tokens.items():
        check(sim.mean_tokens[p], v, rel_width)
    for t, v in res.throughput.items():
        check(sim.throughput[t], v, rel_width)


def test_mm1k_steady_state_agrees_with_simulation():
    check_steady(gspn_tests.mm1k(1.0, 1.6, 4), horizon=20_000.0, seed=1)


def test_machine_repair_infinite_server_agrees_with_simulation():
    doc = gspn_tests.gspn(
        {"up": 4, "broken": 0},
        {
            "fail": ({"up": 1}, {"broken": 1}, gspn_tests.rate(0.5, "infinite")),
            "repair": ({"broken": 1}, {"up": 1}, gspn_tests.rate(1.2)),
        },
    )
    check_steady(doc, horizon=20_000.0, seed=2)


def test_vanishing_loop_and_switch_agree_with_simulation():
    check_steady(gspn_tests.switch_net(1.0, 1.0, loop=True), horizon=25_000.0, seed=3)
    check_steady(gspn_tests.switch_net(1.0, 3.0), horizon=25_000.0, seed=4)


def test_kanban_n1_agrees_with_simulation():
    # 16 places share the events: intervals are wider than for one queue.
    check_steady(
        gspn_tests.kanban_from_mcc(1), horizon=40_000.0, seed=5, warmup=100.0, rel_width=0.3
    )


def check_task(doc, deadlines, seed: int, runs: int = 20_000, **kw) -> None:
    res = analyze_reliability(doc, deadlines, **kw)
    model = build_model(doc)
    goal = kw.get("success") or doc.interpretation.goal_marking
    sim = simulate_task(
        model, goal, runs, np.random.default_rng(seed), deadlines=deadlines, confidence=CONF
    )
    assert sim.censored == 0
    check(sim.p_success, res.p_success)
    check(sim.p_failure, res.p_failure)
    check(sim.mean_time, res.mean_time)
    for (t, p), (ts, est) in zip(res.cdf, sim.cdf, strict=True):
        assert t == ts
        check(est, p, abs_width=0.03)


def test_sequential_task_agrees_with_simulation():
    check_task(rel_tests.sequential(), [0.5, 1.0, 3.0, 8.0], seed=6)


def test_retry_loop_task_agrees_with_simulation():
    doc = rel_tests.task_doc(
        [("p1", 1, "primitive_task"), ("retry", 0, "control"), ("done", 0, "resource")],
        {"ok": (["p1"], ["done"]), "fail": (["p1"], ["retry"]), "again": (["retry"], ["p1"])},
        [rel_tests.prim("p1", 0.6, "ok", "fail")],
        place_rates={"p1": 3.0},
        goal={"done": 1},
    )
    check_task(doc, [0.2, 0.6, 1.5], seed=7)


def test_p_timed_semantics_by_direct_sampling():
    """Second method for the mapping itself: sample the paper's P-timed model
    directly (an exp(mu) sojourn, then a Bernoulli(R) switch) in the test."""
    rng = np.random.default_rng(8)
    n = 40_000
    t1 = rng.exponential(1 / rel_tests.MU1, n)
    ok1 = rng.random(n) < rel_tests.R1
    t2 = rng.exponential(1 / rel_tests.MU2, n)
    ok2 = rng.random(n) < rel_tests.R2
    total = t1 + np.where(ok1, t2, 0.0)
    success = ok1 & ok2
    res = analyze_reliability(rel_tests.sequential(), [1.0, 4.0])
    z = 3.29  # 99.9%
    assert abs(success.mean() - res.p_success) < z * math.sqrt(
        res.p_success * (1 - res.p_success) / n
    )
    assert abs(total.mean() - res.mean_time) < z * total.std() / math.sqrt(n)
    for t, p in res.cdf:
        assert abs((total <= t).mean() - p) < z * math.sqrt(p * (1 - p) / n)


def test_simulator_refuses_timeless_traps_and_dead_markings():
    trap = gspn_tests.gspn(
        {"start": 1, "c": 0, "d": 0},
        {
            "go": ({"start": 1}, {"c": 1}, gspn_tests.rate(1.0)),
            "cd": ({"c": 1}, {"d": 1}, gspn_tests.imm()),
            "dc": ({"d": 1}, {"c": 1}, gspn_tests.imm()),
        },
    )
    with pytest.raises(GspnError, match="timeless trap"):
        simulate_steady(build_model(trap), 10.0, np.random.default_rng(0), max_immediate=1000)
    dead = gspn_tests.gspn({"a": 1, "end": 0}, {"t": ({"a": 1}, {"end": 1}, gspn_tests.rate(1.0))})
    with pytest.raises(GspnError, match="dead marking"):
        simulate_steady(build_model(dead), 10.0, np.random.default_rng(0))


def test_simulation_is_reproducible_with_a_seed():
    model = build_model(gspn_tests.mm1k(1.0, 2.0, 3))
    a = simulate_steady(model, 500.0, np.random.default_rng(42))
    b = simulate_steady(model, 500.0, np.random.default_rng(42))
    assert a == b


def test_transient_mean_tokens_agree_with_simulation():
    # Vanishing initial marking, a switch and an M/M/1/K-like queue; times out of order.
    doc = gspn_tests.gspn(
        {"choice": 1, "a": 0, "b": 0, "free": 3, "queue": 0},
        {
            "pick_a": ({"choice": 1}, {"a": 1}, gspn_tests.imm(1.0)),
            "pick_b": ({"choice": 1}, {"b": 1}, gspn_tests.imm(3.0)),
            "ab": ({"a": 1}, {"b": 1}, gspn_tests.rate(0.7)),
            "ba": ({"b": 1}, {"a": 1}, gspn_tests.rate(0.4)),
            "arrive": ({"free": 1}, {"queue": 1}, gspn_tests.rate(1.5)),
            "serve": ({"queue": 1}, {"free": 1}, gspn_tests.rate(1.0)),
        },
    )
    times = [2.0, 0.0, 0.5, 6.0]
    analytic = transient_mean_tokens(tangible_ctmc(doc), times)
    sim = simulate_transient(
        build_model(doc), times, 6000, np.random.default_rng(9), confidence=CONF
    )
    for exact, est in zip(analytic, sim, strict=True):
        for p, v in exact.items():
            check(est[p], v, rel_width=0.2, abs_width=0.06)
    assert analytic[1] == pytest.approx({"choice": 0, "a": 0.25, "b": 0.75, "free": 3, "queue": 0})
