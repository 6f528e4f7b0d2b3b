"""Task reliability and completion time (paper II.C) against closed forms:
sequential primitive tasks (hypoexponential time, R = R1 R2 as in eq. (7)),
parallel ones (max of exponentials, R = R1 R2 as in eq. (6)), a retry loop
(geometric number of exp(mu) attempts: exactly exp(mu R)); the P-timed
mapping against the same net written as a transition-timed GSPN."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from backend.analysis.gspn import analyze_reliability, tangible_ctmc
from backend.analysis.gspn_model import GspnError, action_reliability, build_model
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from tests.conftest import net_doc

MU1, MU2, R1, R2 = 2.0, 0.5, 0.9, 0.8
DEADLINES = [0.0, 0.3, 1.0, 2.5, 6.0, 20.0]


def task_doc(
    places: list[tuple[str, int, str]],
    transitions: dict[str, tuple[list[str], list[str]]],
    tasks: list[dict[str, Any]],
    place_rates: dict[str, float] | None = None,
    timing: dict[str, Any] | None = None,
    goal: dict[str, int] | None = None,
) -> NetDocument:
    arcs = []
    for t, (ins, outs) in transitions.items():
        arcs += [{"source": p, "target": t} for p in ins]
        arcs += [{"source": t, "target": p} for p in outs]
    return document_from_dict(
        {
            "net": {
                "places": [{"id": p, "initial_tokens": n, "role": role} for p, n, role in places],
                "transitions": [{"id": t} for t in transitions],
                "arcs": arcs,
            },
            "interpretation": {"primitive_tasks": tasks, "goal_marking": goal},
            "timing": {
                "transitions": timing or {},
                "places": {p: {"rate_per_s": r} for p, r in (place_rates or {}).items()},
            },
        }
    )


def prim(place: str, rel: float, ok: str, fail: str, **action: Any) -> dict[str, Any]:
    return {
        "place": place,
        "actions": [{"name": f"{place}_a", "reliability": rel, **action}],
        "success_transitions": [ok],
        "failure_transitions": [fail],
    }


SERIES = {
    "ok1": (["p1"], ["p2"]),
    "fail1": (["p1"], ["failed"]),
    "ok2": (["p2"], ["done"]),
    "fail2": (["p2"], ["failed"]),
}
"""p1 then p2, each ending in success (on to the next) or failure."""


def series_places(role: str) -> list[tuple[str, int, str]]:
    """The places of :data:`SERIES`: p1 (marked) and p2 with ``role``, done and failed."""
    return [("p1", 1, role), ("p2", 0, role), ("done", 0, "resource"), ("failed", 0, "resource")]


def sequential(
    r1: float = R1, r2: float = R2, rates: dict[str, float] | None = None
) -> NetDocument:
    """p1 then p2, each a primitive task that succeeds or fails (eq. 7's
    series); ``rates`` are the tasks' place rates (both by default)."""
    return task_doc(
        series_places("primitive_task"),
        SERIES,
        [prim("p1", r1, "ok1", "fail1"), prim("p2", r2, "ok2", "fail2")],
        place_rates={"p1": MU1, "p2": MU2} if rates is None else rates,
        goal={"done": 1},
    )


def hypoexp_cdf(a: float, b: float, t: float) -> float:
    return 1 - (b * math.exp(-a * t) - a * math.exp(-b * t)) / (b - a)


def test_sequential_tasks_closed_form():
    res = analyze_reliability(sequential(), DEADLINES)
    assert res.p_success == pytest.approx(R1 * R2, rel=1e-10)  # eq. (7)
    assert res.p_failure == pytest.approx(1 - R1 * R2, rel=1e-10)
    assert res.mean_time == pytest.approx(1 / MU1 + R1 / MU2, rel=1e-10)
    for (t, p), (_, ps) in zip(res.cdf, res.cdf_success, strict=True):
        done = (1 - R1) * (1 - math.exp(-MU1 * t)) + R1 * hypoexp_cdf(MU1, MU2, t)
        assert p == pytest.approx(done, abs=1e-10)
        assert ps == pytest.approx(R1 * R2 * hypoexp_cdf(MU1, MU2, t), abs=1e-10)


def test_parallel_tasks_closed_form():
    doc = task_doc(
        [
            ("start", 1, "resource"),
            ("p1", 0, "primitive_task"),
            ("p2", 0, "primitive_task"),
            ("s1", 0, "resource"),
            ("s2", 0, "resource"),
            ("f1", 0, "resource"),
            ("f2", 0, "resource"),
            ("done", 0, "resource"),
        ],
        {
            "fork": (["start"], ["p1", "p2"]),
            "ok1": (["p1"], ["s1"]),
            "fail1": (["p1"], ["f1"]),
            "ok2": (["p2"], ["s2"]),
            "fail2": (["p2"], ["f2"]),
            "join": (["s1", "s2"], ["done"]),
        },
        [prim("p1", R1, "ok1", "fail1"), prim("p2", R2, "ok2", "fail2")],
        place_rates={"p1": MU1, "p2": MU2},
        goal={"done": 1},
    )
    res = analyze_reliability(doc, DEADLINES)
    assert res.vanishing_markings >= 1  # the initial fork and the join are immediate
    assert res.p_success == pytest.approx(R1 * R2, rel=1e-10)  # eq. (6)
    assert res.mean_time == pytest.approx(1 / MU1 + 1 / MU2 - 1 / (MU1 + MU2), rel=1e-10)
    for t, p in res.cdf:
        assert p == pytest.approx((1 - math.exp(-MU1 * t)) * (1 - math.exp(-MU2 * t)), abs=1e-10)


def test_retry_loop_is_exponential_with_rate_mu_r():
    doc = task_doc(
        [("p1", 1, "primitive_task"), ("retry", 0, "control"), ("done", 0, "resource")],
        {"ok": (["p1"], ["done"]), "fail": (["p1"], ["retry"]), "again": (["retry"], ["p1"])},
        [prim("p1", 0.6, "ok", "fail")],
        place_rates={"p1": 3.0},
        goal={"done": 1},
    )
    res = analyze_reliability(doc, DEADLINES)
    assert res.p_success == pytest.approx(1.0)
    assert res.mean_time == pytest.approx(1 / (3.0 * 0.6), rel=1e-10)
    for t, p in res.cdf:
        assert p == pytest.approx(1 - math.exp(-3.0 * 0.6 * t), abs=1e-10)


def test_p_timed_mapping_equals_transition_timed_net():
    """The switch after an exp(mu) sojourn is the race of exp(mu R) and exp(mu (1 - R))."""
    mapped = tangible_ctmc(build_model(sequential()), stop={"done": 1})
    explicit_doc = task_doc(
        series_places("resource"),
        SERIES,
        [],
        timing={
            "ok1": {"rate_per_s": MU1 * R1},
            "fail1": {"rate_per_s": MU1 * (1 - R1)},
            "ok2": {"rate_per_s": MU2 * R2},
            "fail2": {"rate_per_s": MU2 * (1 - R2)},
        },
    )
    explicit = tangible_ctmc(explicit_doc, stop={"done": 1})
    assert np.array_equal(mapped.markings, explicit.markings)
    assert np.allclose(mapped.Q.toarray(), explicit.Q.toarray(), rtol=1e-14, atol=0)
    res = analyze_reliability(explicit_doc, [1.0], success={"done": 1})
    assert res.p_success == pytest.approx(R1 * R2)


def test_action_selection_by_cost_function_and_policy():
    task = {
        "place": "p1",
        "actions": [
            {"name": "fast", "reliability": 0.7, "cost": 1.0, "mean_duration_s": 0.5},
            {"name": "careful", "reliability": 0.95, "cost": 4.0, "mean_duration_s": 2.0},
        ],
        "success_transitions": ["ok1"],
        "failure_transitions": ["fail1"],
    }
    doc = task_doc(
        [("p1", 1, "primitive_task"), ("done", 0, "resource"), ("failed", 0, "resource")],
        {"ok1": (["p1"], ["done"]), "fail1": (["p1"], ["failed"])},
        [task],
        goal={"done": 1},
    )
    # J = 1 - R + C / max C: fast 0.3 + 0.25 = 0.55, careful 0.05 + 1 = 1.05.
    from backend.petri.interpretation import PrimitiveTask

    pt = PrimitiveTask.model_validate(task)
    assert action_reliability(pt) == (0.7, 0.5)
    res = analyze_reliability(doc, [])
    assert res.p_success == pytest.approx(0.7)
    assert res.mean_time == pytest.approx(0.5)  # the sojourn rate is 1 / mean duration
    res = analyze_reliability(doc, [], policy={"p1": {"fast": 0.5, "careful": 0.5}})
    assert res.p_success == pytest.approx(0.825)
    assert res.mean_time == pytest.approx(1.25)
    res = analyze_reliability(doc, [], reliability={"p1": 0.99})
    assert res.p_success == pytest.approx(0.99)
    with pytest.raises(NetError, match="do not form a probability distribution"):
        analyze_reliability(doc, [], policy={"p1": {"fast": 0.5, "careful": 0.4}})
    with pytest.raises(NetError, match="are for actions slow"):
        analyze_reliability(doc, [], policy={"p1": {"slow": 1.0}})


def test_reliability_errors_name_the_element():
    with pytest.raises(GspnError, match="goal_marking"):
        analyze_reliability(
            task_doc(
                [("p1", 1, "primitive_task"), ("done", 0, "resource"), ("failed", 0, "resource")],
                {"ok1": (["p1"], ["done"]), "fail1": (["p1"], ["failed"])},
                [prim("p1", 0.5, "ok1", "fail1")],
                place_rates={"p1": 1.0},
            )
        )
    no_fail = task_doc(
        [("p1", 1, "primitive_task"), ("done", 0, "resource")],
        {"ok1": (["p1"], ["done"])},
        [
            {
                "place": "p1",
                "actions": [{"name": "a", "reliability": 0.5}],
                "success_transitions": ["ok1"],
            }
        ],
        place_rates={"p1": 1.0},
        goal={"done": 1},
    )
    with pytest.raises(
        GspnError, match=r"place p1: reliability 0\.5 < 1 but the place has no failure"
    ):
        analyze_reliability(no_fail)
    own_rate = task_doc(
        [("p1", 1, "primitive_task"), ("done", 0, "resource"), ("failed", 0, "resource")],
        {"ok1": (["p1"], ["done"]), "fail1": (["p1"], ["failed"])},
        [prim("p1", 0.5, "ok1", "fail1")],
        place_rates={"p1": 1.0},
        timing={"ok1": {"rate_per_s": 2.0}},
        goal={"done": 1},
    )
    with pytest.raises(GspnError, match="transition ok1: has its own rate"):
        analyze_reliability(own_rate)
    no_time = sequential(R1, R2, rates={"p1": MU1})
    with pytest.raises(GspnError, match="primitive task p2: has no duration"):
        analyze_reliability(no_time)
    with pytest.raises(GspnError, match="deadline -1"):
        analyze_reliability(sequential(), [-1.0])
    with pytest.raises(GspnError, match="token count -1 is negative"):
        analyze_reliability(sequential(), [], success={"done": -1})
    with pytest.raises(GspnError, match="place nowhere"):
        analyze_reliability(sequential(), [], success={"nowhere": 1})
    with pytest.raises(GspnError, match="not P-timed"):
        analyze_reliability(sequential(), [], reliability={"done": 0.5})


def test_weights_split_a_success_group():
    # Two success exits with weights 1 and 3 share R; the failure exit takes 1 - R.
    doc = task_doc(
        [
            ("p1", 1, "primitive_task"),
            ("a", 0, "resource"),
            ("b", 0, "resource"),
            ("failed", 0, "resource"),
        ],
        {"ok_a": (["p1"], ["a"]), "ok_b": (["p1"], ["b"]), "fail1": (["p1"], ["failed"])},
        [
            {
                "place": "p1",
                "actions": [{"name": "x", "reliability": 0.8}],
                "success_transitions": ["ok_a", "ok_b"],
                "failure_transitions": ["fail1"],
            }
        ],
        place_rates={"p1": 1.0},
        timing={
            "ok_a": {"kind": "immediate", "weight": 1.0},
            "ok_b": {"kind": "immediate", "weight": 3.0},
        },
    )
    assert analyze_reliability(doc, [], success={"b": 1}).p_success == pytest.approx(0.8 * 0.75)
    assert analyze_reliability(doc, [], success={"a": 1}).p_success == pytest.approx(0.8 * 0.25)


def test_a_marking_that_only_loops_is_neither_success_nor_failure():
    """From s: go (rate 2) to done (success), crash (rate 1) to a dead marking
    (failure), stray (rate 1) to a marking whose only move, spin, returns to
    it: the task then runs for ever. By hand: p_success = 2/4, p_failure =
    1/4, absorption is not certain so the mean time is inf, and P(T <= t) =
    (3/4)(1 - e^-4t). It used to count the looping marking as a failure."""
    doc = document_from_dict(
        net_doc(
            "s>go>done s>crash>dead s>stray>lost>spin>lost",
            marking={"s": 1},
            timing={
                "transitions": {
                    "go": {"rate_per_s": 2.0},
                    "crash": {"rate_per_s": 1.0},
                    "stray": {"rate_per_s": 1.0},
                    "spin": {"rate_per_s": 5.0},
                }
            },
        )
    )
    res = analyze_reliability(doc, DEADLINES, success={"done": 1})
    assert res.p_success == pytest.approx(0.5, abs=1e-12)
    assert res.p_failure == pytest.approx(0.25, abs=1e-12)
    assert res.mean_time == math.inf
    for (t, p), (_, ps) in zip(res.cdf, res.cdf_success, strict=True):
        assert p == pytest.approx(0.75 * (1 - math.exp(-4 * t)), abs=1e-10)
        assert ps == pytest.approx(0.5 * (1 - math.exp(-4 * t)), abs=1e-10)


def test_a_far_deadline_is_exact_and_quick():
    # sequential tasks (mean 1/mu1 + R1/mu2): at t = 1e9 s every run has
    # ended, P(T <= t) = 1 and P(success by t) = R1 R2 (3e9 uniformisation
    # steps before the early stop at the chain's fixed point)
    res = analyze_reliability(sequential(), [1e9])
    (t, p), (_, ps) = res.cdf[0], res.cdf_success[0]
    assert t == 1e9 and p == pytest.approx(1.0, abs=1e-12)
    assert ps == pytest.approx(R1 * R2, abs=1e-12)
