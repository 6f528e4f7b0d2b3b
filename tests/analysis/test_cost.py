"""Reliability, cost and J (paper eqs. 1-7), against closed forms and the
paper's worked example C(pi9) on the Fig. 1 net."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.cost import (
    ActionFigures,
    Figures,
    action_figures,
    cost_function,
    default_rho,
    evaluate_document,
    propagate,
    task_action_figures,
    task_figures,
)
from backend.analysis.language import Macro, Par, Seq, Symbol
from backend.analysis.reduction import reduce_concurrency
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.interpretation import PrimitiveAction, PrimitiveTask, ProblemElementTrial
from backend.petri.io import load_net_file
from tests.conftest import net_doc
from tests.conftest import task as doc_task

ROOT = Path(__file__).resolve().parents[2]
FIG1A = ROOT / "nets" / "examples" / "fig1a.json"


def trials(*rows: tuple[str, float, float]) -> tuple[ProblemElementTrial, ...]:
    return tuple(ProblemElementTrial(element=e, reliability=r, cost=c) for e, r, c in rows)


def task(*actions: PrimitiveAction, r_d: float | None = None) -> PrimitiveTask:
    return PrimitiveTask(place="p", actions=actions, required_reliability=r_d)


# -- eqs. (1)-(4) -------------------------------------------------------------


def test_f_star_is_the_lowest_reliability_meeting_r_d() -> None:
    a = PrimitiveAction(
        name="avg",
        trials=trials(("f1", 0.95, 9.0), ("f2", 0.70, 2.0), ("f3", 0.81, 4.0), ("f4", 0.79, 3.0)),
    )
    fig = action_figures(task(a, r_d=0.8), a)
    assert (fig.element, fig.reliability, fig.cost) == ("f3", 0.81, 4.0)


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(
        st.tuples(st.floats(0, 1), st.floats(0, 100, allow_nan=False)), min_size=1, max_size=8
    ),
    r_d=st.floats(0, 1),
)
def test_f_star_matches_a_brute_force_scan(rows: list[tuple[float, float]], r_d: float) -> None:
    table = trials(*((f"f{i}", r, c) for i, (r, c) in enumerate(rows)))
    a = PrimitiveAction(name="a", trials=table)
    feasible = [t for t in table if t.reliability >= r_d]
    if not feasible:
        with pytest.raises(NetError, match="no problem element meets R_d"):
            action_figures(task(a, r_d=r_d), a)
        return
    fig = action_figures(task(a, r_d=r_d), a)
    # Independent scan: smallest R among the feasible; ties by cost, then order.
    lowest = min(t.reliability for t in feasible)
    tied = [t for t in feasible if t.reliability == lowest]
    cheapest = min(t.cost for t in tied)
    expected = next(t for t in tied if t.cost == cheapest)
    assert (fig.element, fig.reliability, fig.cost) == (
        expected.element,
        expected.reliability,
        expected.cost,
    )


def test_action_without_trials_uses_its_own_figures() -> None:
    a = PrimitiveAction(name="a", cost=3.5, reliability=0.9)
    assert action_figures(task(a), a) == ActionFigures("p", "a", 0.9, 3.5, None)


def test_trials_without_r_d_are_an_error_naming_the_action() -> None:
    a = PrimitiveAction(name="locate_avg4", trials=trials(("f1", 0.9, 1.0)))
    with pytest.raises(NetError, match=r"locate_avg4 of p.*required_reliability"):
        action_figures(task(a), a)


def test_duplicate_problem_elements_are_an_error() -> None:
    a = PrimitiveAction(name="a", trials=trials(("f1", 0.9, 1.0), ("f1", 0.8, 2.0)))
    with pytest.raises(NetError, match="'f1' appears twice"):
        action_figures(task(a, r_d=0.5), a)


def test_no_element_meeting_r_d_names_the_best_reliability() -> None:
    a = PrimitiveAction(name="a", trials=trials(("f1", 0.6, 1.0), ("f2", 0.7, 2.0)))
    with pytest.raises(NetError, match=r"primitive action a of p: no problem element.*0\.7"):
        action_figures(task(a, r_d=0.9), a)


def test_trial_tables_over_different_data_sets_are_inconsistent() -> None:
    a = PrimitiveAction(name="a", trials=trials(("f1", 0.9, 1.0), ("f2", 0.9, 1.0)))
    b = PrimitiveAction(name="b", trials=trials(("f1", 0.9, 1.0), ("f3", 0.9, 1.0)))
    with pytest.raises(NetError, match=r"primitive task p: trial tables of a and b.*f2, f3"):
        task_action_figures(task(a, b, r_d=0.5))


def test_infinite_costs_are_rejected() -> None:
    a = PrimitiveAction(name="a", cost=math.inf)
    with pytest.raises(NetError, match="cost must be finite"):
        action_figures(task(a), a)


# -- eq. (5) ------------------------------------------------------------------


def test_rho_is_one_over_the_largest_action_cost() -> None:
    figs = [ActionFigures("p", "a", 0.9, 2.0), ActionFigures("q", "b", 0.5, 8.0)]
    assert default_rho(figs) == 1 / 8
    assert default_rho([ActionFigures("p", "a", 0.9, 0.0)]) == 0.0
    # rho C lies in [0, 1] for every action, as the paper asks.
    assert all(0.0 <= default_rho(figs) * f.cost <= 1.0 for f in figs)


def test_best_policy_takes_the_action_of_minimum_j() -> None:
    figs = (
        ActionFigures("p", "cheap", 0.55, 1.0),
        ActionFigures("p", "mid", 0.85, 4.0),
        ActionFigures("p", "dear", 0.97, 16.0),
    )
    rho = 1 / 16
    js = {f.action: 1 - f.reliability + rho * f.cost for f in figs}
    fig, chosen = task_figures(figs, rho, "best")
    assert chosen == min(js, key=js.__getitem__) == "mid"
    assert fig == Figures(0.85, 4.0)
    assert cost_function(0.85, 4.0, rho) == pytest.approx(js["mid"])


def test_learned_policy_is_the_expectation_under_p() -> None:
    figs = (ActionFigures("p", "a", 0.5, 1.0), ActionFigures("p", "b", 0.9, 3.0))
    fig, chosen = task_figures(figs, 0.1, "learned", {"a": 0.25, "b": 0.75})
    assert chosen is None
    assert fig.reliability == pytest.approx(0.25 * 0.5 + 0.75 * 0.9)
    assert fig.cost == pytest.approx(0.25 * 1.0 + 0.75 * 3.0)


@pytest.mark.parametrize(
    ("probs", "message"),
    [
        ({"a": 1.0}, "are for actions a, but the net has a, b"),
        ({"a": 0.5, "b": 0.6}, "do not form a probability distribution"),
        ({"a": -0.5, "b": 1.5}, "do not form a probability distribution"),
        (None, "missing"),
    ],
)
def test_learned_policy_rejects_bad_probabilities(
    probs: dict[str, float] | None, message: str
) -> None:
    figs = (ActionFigures("p", "a", 0.5, 1.0), ActionFigures("p", "b", 0.9, 3.0))
    with pytest.raises(NetError, match=message):
        task_figures(figs, 0.1, "learned", probs)


# -- eqs. (6), (7) --------------------------------------------------------------


def test_propagation_by_eqs_6_and_7() -> None:
    f = {"a": Figures(0.9, 2.0), "b": Figures(0.8, 6.0), "c": Figures(0.5, 1.0)}

    def leaf(s: Symbol) -> Figures:
        return f[s.place]

    a, b, c = (Symbol(x) for x in "abc")
    assert propagate(Par((a, b)), leaf) == Figures(pytest.approx(0.72), 6.0)
    assert propagate(Seq((a, b, c)), leaf) == Figures(pytest.approx(0.36), pytest.approx(3.0))
    # A resource state counts in the mean with C = 0 and R = 1 (paper III.B).
    r = Symbol("robot", "resource")
    assert propagate(Seq((a, r)), leaf) == Figures(0.9, 1.0)
    # Brackets first: a (b || c) is a sequence of two, not of three.
    assert propagate(Seq((a, Par((b, c)))), leaf).cost == pytest.approx((2.0 + 6.0) / 2)


def test_golden_c_pi9_of_the_paper_on_fig1() -> None:
    """C(pi9) = max{1/2[C(pi2) + C(pi4)], 1/2[C(pi3) + max{C(pi5), C(pi6)}]} (paper III.B),
    with the concrete figures of nets/examples/fig1a.json."""
    doc = load_net_file(FIG1A)
    ev = evaluate_document(doc)
    c = {p: fig.cost for p, (fig, _) in ev.tasks.items()}
    r = {p: fig.reliability for p, (fig, _) in ev.tasks.items()}
    pi9 = next(m for m in ev.reduced.macros.values() if m.condition == "e")
    expected_c9 = max(0.5 * (c["p2"] + c["p4"]), 0.5 * (c["p3"] + max(c["p5"], c["p6"])))
    got = propagate(pi9, lambda s: ev.tasks[s.place][0])
    assert got.cost == pytest.approx(expected_c9, rel=1e-12)
    assert got.reliability == pytest.approx(math.prod(r[p] for p in ("p2", "p3", "p4", "p5", "p6")))
    # The concrete numbers, worked by hand from the file (rho = 1/4): C2 = 3
    # (grasp_careful, J = 0.02 + 0.75 beats grasp_fast's 0.4 + 0.5), C4 = 3,
    # C3 = 1 (locate_avg1 at f* = image_a), C5 = 1, C6 = 4:
    # C(pi9) = max{(3 + 3)/2, (1 + 4)/2} = 3.
    assert (c["p2"], c["p4"], c["p3"], c["p5"], c["p6"]) == (3.0, 3.0, 1.0, 1.0, 4.0)
    assert got.cost == 3.0
    # The whole string p1 pi9 p8 is a sequence of three (eq. (7)).
    s9 = next(s for s in ev.strings if s.string.compact == "p1 p9 p8")
    assert s9.figures.cost == pytest.approx((c["p1"] + expected_c9 + c["p8"]) / 3)
    assert s9.cost_function == pytest.approx(1 - s9.figures.reliability + ev.rho * s9.figures.cost)


def _two_branch_doc(r_b: float) -> NetDocument:
    """start -> a then b [e] or a then c [not e], done; all tasks."""
    x = {"name": "x"}
    return document_from_dict(
        net_doc(
            "a>tb>b a>tc>c b>tbd>done c>tcd>done",
            name=None,
            marking={"a": 1},
            tasks=[
                doc_task("a", x | {"cost": 1, "reliability": 0.9}),
                doc_task("b", x | {"cost": 2, "reliability": r_b}),
                doc_task("c", x | {"cost": 2, "reliability": 0.7}),
                doc_task("done", x | {"cost": 0, "reliability": 1}),
            ],
            interpretation={"events": ["e"], "conditions": {"tb": "e", "tc": "not e"}},
        )
    )


@pytest.mark.parametrize("r_b", [0.5, 0.95])
def test_strings_are_ranked_by_j_and_the_best_is_named(r_b: float) -> None:
    ev = evaluate_document(_two_branch_doc(r_b))
    rho = 1 / 2
    expected = {
        "a b done": 1 - 0.9 * r_b * 1 + rho * (1 + 2 + 0) / 3,
        "a c done": 1 - 0.9 * 0.7 * 1 + rho * (1 + 2 + 0) / 3,
    }
    got = {s.string.text: s.cost_function for s in ev.strings}
    assert got == pytest.approx(expected)
    js = [s.cost_function for s in ev.strings]
    assert js == sorted(js)
    assert ev.best is not None and ev.best.string.text == min(expected, key=expected.__getitem__)


def test_rho_given_overrides_the_default() -> None:
    ev = evaluate_document(_two_branch_doc(0.5), rho=0.0)
    assert all(s.cost_function == pytest.approx(1 - s.figures.reliability) for s in ev.strings)
    with pytest.raises(NetError, match="rho: must be >= 0"):
        evaluate_document(_two_branch_doc(0.5), rho=-1.0)


def test_primitive_task_place_without_actions_is_an_error() -> None:
    doc = document_from_dict(
        {
            "net": {
                "places": [{"id": "a", "role": "primitive_task", "initial_tokens": 1}],
                "transitions": [],
                "arcs": [],
            }
        }
    )
    with pytest.raises(
        NetError, match="place a: is a primitive-task place without primitive actions"
    ):
        evaluate_document(doc)


def test_macro_figures_equal_the_figures_of_its_expansion() -> None:
    """A macro symbol is replaced by its bracketed string (paper II.A)."""
    f = {p: Figures(0.9 - 0.05 * i, float(i + 1)) for i, p in enumerate("abcd")}
    body = Par((Seq((Symbol("a"), Symbol("b"))), Symbol("c")))
    for outer in itertools.permutations([Macro("m", "e", body), Symbol("d")]):
        direct = propagate(Seq(tuple(outer)), lambda s: f[s.place])
        inner = propagate(body, lambda s: f[s.place])
        by_hand = Figures(inner.reliability * f["d"].reliability, (inner.cost + f["d"].cost) / 2)
        assert direct.reliability == pytest.approx(by_hand.reliability)
        assert direct.cost == pytest.approx(by_hand.cost)


@settings(max_examples=100, deadline=None)
@given(costs=st.lists(st.floats(0, 50, allow_nan=False), min_size=8, max_size=8))
def test_c_pi9_formula_for_any_costs(costs: list[float]) -> None:
    """The paper's closed form of C(pi9) holds for any primitive-task costs."""
    macros = reduce_concurrency(load_net_file(FIG1A)).macros
    c = {f"p{i + 1}": x for i, x in enumerate(costs)}
    got9 = propagate(macros["p9"], lambda s: Figures(1.0, c[s.place])).cost
    got10 = propagate(macros["p10"], lambda s: Figures(1.0, c[s.place])).cost
    assert got9 == pytest.approx(
        max(0.5 * (c["p2"] + c["p4"]), 0.5 * (c["p3"] + max(c["p5"], c["p6"])))
    )
    assert got10 == pytest.approx(max(0.5 * (c["p2"] + c["p4"]), 0.5 * (c["p3"] + c["p7"])))


def test_best_string_of_a_cyclic_net_is_a_whole_task_not_a_truncated_prefix() -> None:
    """The Puma net's recovery loops give strings cut by the cycle bound
    ("locate recover recover recover recover", truncated): prefixes, not words
    of the task language, and they used to be named best because their few
    items have a high product R. The best is the complete string of least J:
    the nominal task, by hand R = .96 .98 .95 .98 .99 .99 (locate_avg4 is
    the best locate action, J = 1 - .96 + 4/16), C = (4 + 2 + 1 + 3 + .5 + 2)
    / 8 (eq. 7 over the 6 tasks and the 2 resource states, start and done)."""
    ev = evaluate_document(load_net_file(ROOT / "nets" / "examples" / "puma_pick_and_place.json"))
    assert ev.strings[0].string.truncated  # the ranking itself is unchanged
    best = ev.best
    assert best is not None and not best.string.truncated
    assert best.string.text == "locate approach grasp transport release home"
    r = 0.96 * 0.98 * 0.95 * 0.98 * 0.99 * 0.99
    c = (4 + 2 + 1 + 3 + 0.5 + 2) / 8
    assert best.figures.reliability == pytest.approx(r, rel=1e-12)
    assert best.figures.cost == pytest.approx(c, rel=1e-12)
    assert best.cost_function == pytest.approx(1 - r + c / 16, rel=1e-12)
    assert all(s.cost_function >= best.cost_function for s in ev.strings if not s.string.truncated)


def test_best_falls_back_on_a_truncated_string_when_all_are() -> None:
    # p1 <-> p2 with no exit: every string is cut by the cycle bound
    doc = document_from_dict(
        net_doc(
            "p1>t1>p2>t2>p1",
            marking={"p1": 1},
            tasks=[doc_task(p, (f"a{p}", 0.9, 1.0)) for p in ("p1", "p2")],
        )
    )
    ev = evaluate_document(doc)
    assert ev.strings and all(s.string.truncated for s in ev.strings)
    assert ev.best is ev.strings[0]
