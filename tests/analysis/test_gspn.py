"""GSPN steady state against closed forms: M/M/1/K (with a complementary
place and with a place capacity), the two-state machine, the machine-repair
model (infinite server), random switches and vanishing loops, priorities;
errors for timeless traps, non-ergodic nets and bad timing; the Kanban state
counts of Ciardo and Tilgner 1996 on the MCC net."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.gspn import (
    NotErgodic,
    TimelessTrap,
    analyze_steady_state,
    tangible_ctmc,
)
from backend.analysis.gspn_model import GspnError, build_model
from backend.analysis.gspn_space import StateLimitReached, explore
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.io import load_net_file
from tests.conftest import REFERENCE, reachability_bfs


def gspn(places: dict[str, int], transitions: dict[str, tuple], **extra: Any) -> NetDocument:
    """transitions: id -> (inputs {p: w}, outputs {p: w}, timing dict or None)."""
    arcs = []
    timing = {}
    for t, (ins, outs, tt) in transitions.items():
        arcs += [{"source": p, "target": t, "weight": w} for p, w in ins.items()]
        arcs += [{"source": t, "target": p, "weight": w} for p, w in outs.items()]
        if tt is not None:
            timing[t] = tt
    places_list = []
    for p, n in places.items():
        places_list.append({"id": p, "initial_tokens": n, **extra.pop(f"place_{p}", {})})
    data = {
        "net": {
            "places": places_list,
            "transitions": [{"id": t} for t in transitions],
            "arcs": arcs,
        },
        "timing": {"transitions": timing, **extra.pop("timing", {})},
        **extra,
    }
    return document_from_dict(data)


def rate(r: float, server: str = "single") -> dict:
    return {"kind": "timed", "rate_per_s": r, "server": server}


def imm(w: float = 1.0, priority: int = 1) -> dict:
    return {"kind": "immediate", "weight": w, "priority": priority}


def mm1k(lam: float, mu: float, k: int) -> NetDocument:
    return gspn(
        {"free": k, "queue": 0},
        {
            "arrive": ({"free": 1}, {"queue": 1}, rate(lam)),
            "serve": ({"queue": 1}, {"free": 1}, rate(mu)),
        },
    )


def mm1k_closed_form(lam: float, mu: float, k: int) -> tuple[np.ndarray, float]:
    rho = lam / mu
    p = rho ** np.arange(k + 1)
    p /= p.sum()
    return p, float(p @ np.arange(k + 1))


# k = 300: token counts beyond int8 and key fields widened several times.
@pytest.mark.parametrize(
    ("lam", "mu", "k"), [(1.0, 2.0, 5), (3.0, 1.5, 8), (1.0, 1.0, 4), (0.9, 1.0, 300)]
)
def test_mm1k_queue(lam, mu, k):
    # A residual of 1e-10 bounds sum |pi Q|, not the error of the mean of a
    # 300-state tail; ask for 1e-13 to compare to 1e-9.
    res = analyze_steady_state(mm1k(lam, mu, k), tol=1e-13)
    p, mean = mm1k_closed_form(lam, mu, k)
    assert res.tangible_markings == k + 1
    assert res.vanishing_markings == 0
    assert res.residual < 1e-13
    assert res.mean_tokens["queue"] == pytest.approx(mean, rel=1e-9)
    assert res.mean_tokens["free"] == pytest.approx(k - mean, rel=1e-9)
    assert res.throughput["arrive"] == pytest.approx(lam * (1 - p[-1]), rel=1e-9)
    assert res.throughput["serve"] == pytest.approx(mu * (1 - p[0]), rel=1e-9)


def test_mm1k_with_place_capacity():
    lam, mu, k = 2.0, 3.0, 6
    doc = gspn(
        {"queue": 0},
        {"arrive": ({}, {"queue": 1}, rate(lam)), "serve": ({"queue": 1}, {}, rate(mu))},
        place_queue={"capacity": k},
    )
    res = analyze_steady_state(doc)
    p, mean = mm1k_closed_form(lam, mu, k)
    assert res.tangible_markings == k + 1
    assert res.mean_tokens["queue"] == pytest.approx(mean, rel=1e-9)
    assert res.throughput["arrive"] == pytest.approx(lam * (1 - p[-1]), rel=1e-9)


def test_two_state_machine():
    a, b = 0.2, 1.7
    doc = gspn(
        {"up": 1, "down": 0},
        {"fail": ({"up": 1}, {"down": 1}, rate(a)), "repair": ({"down": 1}, {"up": 1}, rate(b))},
    )
    res = analyze_steady_state(doc)
    assert res.mean_tokens["up"] == pytest.approx(b / (a + b), rel=1e-10)
    assert res.throughput["fail"] == pytest.approx(a * b / (a + b), rel=1e-10)


def test_machine_repair_infinite_server():
    # K machines fail independently (infinite server, rate lam each), one repairman (mu):
    # p_n ~ K!/(K-n)! (lam/mu)^n with n broken machines (Kleinrock 1975, 3.8).
    lam, mu, k = 0.4, 1.1, 5
    doc = gspn(
        {"up": k, "broken": 0},
        {
            "fail": ({"up": 1}, {"broken": 1}, rate(lam, "infinite")),
            "repair": ({"broken": 1}, {"up": 1}, rate(mu)),
        },
    )
    res = analyze_steady_state(doc)
    n = np.arange(k + 1)
    p = np.array([math.factorial(k) / math.factorial(k - i) * (lam / mu) ** i for i in n])
    p /= p.sum()
    assert res.mean_tokens["broken"] == pytest.approx(float(p @ n), rel=1e-9)
    assert res.throughput["fail"] == pytest.approx(float(p @ (lam * (k - n))), rel=1e-9)


def switch_net(w1: float, w2: float, loop: bool = False) -> NetDocument:
    trans = {
        "go": ({"start": 1}, {"choice": 1}, rate(2.0)),
        "pick_a": ({"choice": 1}, {"a": 1}, imm(w1)),
        "pick_b": ({"choice": 1}, {"b": 1}, imm(w2)),
        "back_a": ({"a": 1}, {"start": 1}, rate(0.5)),
        "back_b": ({"b": 1}, {"start": 1}, rate(4.0)),
    }
    if loop:  # choice -> again -> choice: a vanishing loop that can be left
        trans["pick_b"] = ({"choice": 1}, {"again": 1}, imm(w2))
        trans["redo"] = ({"again": 1}, {"choice": 1}, imm(1.0))
    places = {"start": 1, "choice": 0, "a": 0, "b": 0}
    if loop:
        places["again"] = 0
    return gspn(places, trans)


def test_random_switch_renewal_reward():
    # One cycle: exp(2) in start, then a with prob q (mean 1/0.5) or b (mean 1/4).
    w1, w2 = 1.0, 3.0
    res = analyze_steady_state(switch_net(w1, w2))
    q = w1 / (w1 + w2)
    cycle = 1 / 2.0 + q / 0.5 + (1 - q) / 4.0
    assert res.tangible_markings == 3
    assert res.vanishing_markings == 1
    assert res.mean_tokens["start"] == pytest.approx((1 / 2.0) / cycle, rel=1e-9)
    assert res.mean_tokens["a"] == pytest.approx((q / 0.5) / cycle, rel=1e-9)
    assert res.mean_tokens["choice"] == 0.0
    assert res.throughput["pick_a"] == pytest.approx(q / cycle, rel=1e-9)
    assert res.throughput["pick_b"] == pytest.approx((1 - q) / cycle, rel=1e-9)


def test_vanishing_loop_that_can_be_left():
    # From choice: a with prob 1/2, else around the loop again; so a always,
    # and choice is visited 2 times per cycle on average (geometric).
    res = analyze_steady_state(switch_net(1.0, 1.0, loop=True))
    cycle = 1 / 2.0 + 1 / 0.5
    assert res.tangible_markings == 2
    assert res.vanishing_markings == 2
    assert res.mean_tokens["a"] == pytest.approx((1 / 0.5) / cycle, rel=1e-9)
    assert res.throughput["pick_a"] == pytest.approx(1 / cycle, rel=1e-9)
    assert res.throughput["pick_b"] == pytest.approx(1 / cycle, rel=1e-9)
    assert res.throughput["redo"] == pytest.approx(1 / cycle, rel=1e-9)


def test_priorities_cut_lower_immediate_transitions():
    doc = gspn(
        {"start": 1, "choice": 0, "a": 0, "b": 0},
        {
            "go": ({"start": 1}, {"choice": 1}, rate(1.0)),
            "hi": ({"choice": 1}, {"a": 1}, imm(1.0, priority=2)),
            "lo": ({"choice": 1}, {"b": 1}, imm(100.0, priority=1)),
            "back_a": ({"a": 1}, {"start": 1}, rate(1.0)),
            "back_b": ({"b": 1}, {"start": 1}, rate(1.0)),
        },
    )
    res = analyze_steady_state(doc)
    assert res.tangible_markings == 2  # {b: 1} is never reached
    assert res.throughput["lo"] == 0.0
    assert res.throughput["hi"] == pytest.approx(0.5)


def test_initial_vanishing_marking_is_resolved():
    doc = gspn(
        {"choice": 1, "a": 0, "b": 0},
        {
            "pick_a": ({"choice": 1}, {"a": 1}, imm(1.0)),
            "pick_b": ({"choice": 1}, {"b": 1}, imm(3.0)),
            "ab": ({"a": 1}, {"b": 1}, rate(1.0)),
            "ba": ({"b": 1}, {"a": 1}, rate(1.0)),
        },
    )
    ctmc = tangible_ctmc(doc)
    order = [ctmc.model.net.place_ids[int(np.flatnonzero(m)[0])] for m in ctmc.markings]
    assert dict(zip(order, ctmc.p0, strict=True)) == pytest.approx({"a": 0.25, "b": 0.75})


def test_timeless_trap_is_refused_naming_its_markings():
    doc = gspn(
        {"start": 1, "c": 0, "d": 0},
        {
            "go": ({"start": 1}, {"c": 1}, rate(1.0)),
            "cd": ({"c": 1}, {"d": 1}, imm()),
            "dc": ({"d": 1}, {"c": 1}, imm()),
        },
    )
    with pytest.raises(TimelessTrap) as err:
        analyze_steady_state(doc)
    assert "{c: 1}" in str(err.value) and "{d: 1}" in str(err.value)
    assert "timeless trap" in str(err.value)


def test_absorbing_markings_are_named():
    doc = gspn({"a": 1, "end": 0}, {"t": ({"a": 1}, {"end": 1}, rate(1.0))})
    with pytest.raises(NotErgodic, match=r"absorbing markings \{end: 1\}"):
        analyze_steady_state(doc)


def test_marking_whose_only_moves_are_self_loops_is_not_absorbing():
    # time passes and "tick" fires at rate 2 for ever: pi = 1 on {p: 1}, X(tick) = 2.
    # Its generator row is empty (the self-loop cancels), which used to be taken for
    # "no timed transition enabled".
    doc = gspn({"p": 1}, {"tick": ({"p": 1}, {"p": 1}, rate(2.0))})
    res = analyze_steady_state(doc)
    assert res.mean_tokens == pytest.approx({"p": 1.0})
    assert res.throughput == pytest.approx({"tick": 2.0})
    # reached after a transient start
    doc = gspn(
        {"s": 1, "a": 0},
        {"start": ({"s": 1}, {"a": 1}, rate(1.0)), "spin": ({"a": 1}, {"a": 1}, rate(3.0))},
    )
    res = analyze_steady_state(doc)
    assert res.mean_tokens == pytest.approx({"s": 0.0, "a": 1.0})
    assert res.throughput == pytest.approx({"start": 0.0, "spin": 3.0})


def test_pipe_gspn3_settles_in_a_marking_that_returns_to_itself():
    """PIPE's gspn3.xml: {P2, P5} is left by T5 (rate 1) and T6 (rate 1), and
    both come back to it through immediate transitions (T5 then T0, T3; T6
    then T2, T4), while T1 (needs P0 and P3 together) can only fire from m0.
    By hand: pi = 1 on {P2: 1, P5: 1}; X(T5) = X(T6) = 1, so X(T0) = X(T3) =
    X(T2) = X(T4) = 1 and X(T1) = X(T7) = 0."""
    doc = load_net_file(str(REFERENCE / "pipe" / "gspn3.xml"))
    res = analyze_steady_state(doc)
    expected = {p: 0.0 for p in ("P0", "P1", "P3", "P4", "P6")} | {"P2": 1.0, "P5": 1.0}
    assert res.mean_tokens == pytest.approx(expected, abs=1e-12)
    ones = {t: 1.0 for t in ("T0", "T2", "T3", "T4", "T5", "T6")}
    assert res.throughput == pytest.approx(ones | {"T1": 0.0, "T7": 0.0}, abs=1e-12)


def test_several_closed_classes_are_refused():
    doc = gspn(
        {"s": 1, "a1": 0, "a2": 0, "b1": 0, "b2": 0},
        {
            "to_a": ({"s": 1}, {"a1": 1}, rate(1.0)),
            "to_b": ({"s": 1}, {"b1": 1}, rate(1.0)),
            "a12": ({"a1": 1}, {"a2": 1}, rate(1.0)),
            "a21": ({"a2": 1}, {"a1": 1}, rate(1.0)),
            "b12": ({"b1": 1}, {"b2": 1}, rate(1.0)),
            "b21": ({"b2": 1}, {"b1": 1}, rate(1.0)),
        },
    )
    with pytest.raises(NotErgodic, match="2 closed classes"):
        analyze_steady_state(doc)


def test_transient_start_with_one_closed_class_is_accepted():
    doc = gspn(
        {"s": 1, "a": 0, "b": 0},
        {
            "start": ({"s": 1}, {"a": 1}, rate(1.0)),
            "ab": ({"a": 1}, {"b": 1}, rate(1.0)),
            "ba": ({"b": 1}, {"a": 1}, rate(3.0)),
        },
    )
    res = analyze_steady_state(doc)
    assert res.mean_tokens == pytest.approx({"s": 0.0, "a": 0.75, "b": 0.25})


def test_missing_rate_is_named():
    with pytest.raises(GspnError, match="transition serve: has no rate"):
        build_model(
            gspn(
                {"q": 1},
                {"arrive": ({}, {"q": 1}, rate(1.0)), "serve": ({"q": 1}, {}, None)},
                place_q={"capacity": 3},
            )
        )


@pytest.mark.parametrize(
    ("timing", "words"),
    [
        ({"kind": "timed", "rate_per_s": 0.0}, "greater than 0"),
        ({"kind": "timed", "rate_per_s": -2.0}, "greater than 0"),
        ({"kind": "timed", "rate_per_s": 1.0, "weight": 2.0}, "not a weight"),
        ({"kind": "immediate", "rate_per_s": 1.0}, "not a rate"),
        ({"kind": "immediate", "weight": 0.0}, "greater than 0"),
    ],
)
def test_bad_timing_is_rejected_naming_the_transition(timing, words):
    with pytest.raises(NetError) as err:
        gspn({"a": 1}, {"t": ({"a": 1}, {"a": 1}, timing)})
    assert "t" in (err.value.element or "")
    assert words in str(err.value)


def test_infinite_server_without_input_is_refused():
    with pytest.raises(GspnError, match="transition src: infinite-server"):
        build_model(gspn({"a": 0}, {"src": ({}, {"a": 1}, rate(1.0, "infinite"))}))


def test_state_limit():
    with pytest.raises(StateLimitReached):
        analyze_steady_state(mm1k(1.0, 1.0, 50), max_states=10)


# ---------------------------------------------------------------- hypothesis


@st.composite
def random_state_machine(draw):
    """Token-conserving nets (every transition moves tokens between places),
    so they are bounded; a mix of timed and immediate transitions."""
    n_p = draw(st.integers(2, 4))
    n_t = draw(st.integers(2, 6))
    places = {f"p{i}": 0 for i in range(n_p)}
    places["p0"] = draw(st.integers(1, 3))
    trans = {}
    for j in range(n_t):
        a = draw(st.integers(0, n_p - 1))
        b = draw(st.integers(0, n_p - 1))
        timing = (
            rate(draw(st.floats(0.1, 10.0)), draw(st.sampled_from(["single", "infinite"])))
            if draw(st.booleans()) or j == 0
            else imm(draw(st.floats(0.1, 5.0)), draw(st.integers(1, 2)))
        )
        trans[f"t{j}"] = ({f"p{a}": 1}, {f"p{b}": 1}, timing)
    return gspn(places, trans)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(random_state_machine())
def test_tangible_generator_rows_sum_to_zero_and_p0_is_a_distribution(doc):
    try:
        ctmc = tangible_ctmc(doc)
    except TimelessTrap:
        return
    q = ctmc.Q
    assert np.allclose(np.asarray(q.sum(axis=1)).ravel(), 0.0, atol=1e-9)
    assert ctmc.p0.sum() == pytest.approx(1.0)
    assert (ctmc.p0 >= 0).all()
    # Every tangible marking enables no immediate transition, every eliminated one does.
    model = ctmc.model
    en = model.enabled(ctmc.markings)
    assert not (en & ~model.timed).any()
    g = explore(model)
    assert g.vanishing.sum() == ctmc.n_vanishing
    assert (~g.vanishing).sum() == ctmc.n_tangible
    try:
        res = analyze_steady_state(doc)
    except NotErgodic:
        return
    assert sum(np.asarray(res.pi)) == pytest.approx(1.0)
    assert res.residual < 1e-10
    tokens = sum(res.mean_tokens.values())
    assert tokens == pytest.approx(sum(n.initial_tokens for n in doc.net.places))


# ---------------------------------------------------------------- Kanban

KANBAN_RATES = {
    "tin4": 1.0, "tredo4": 0.36, "tok4": 0.84, "tback4": 0.3, "tsynch4_23": 0.4,
    "tredo2": 0.42, "tok2": 0.98, "tback2": 0.3, "tredo3": 0.39, "tok3": 0.91,
    "tback3": 0.3, "tsynch1_23": 0.5, "tredo1": 0.33, "tok1": 0.77, "tback1": 0.3,
    "tout1": 0.9,
}  # fmt: skip


def kanban_from_mcc(n: int) -> NetDocument:
    path = REFERENCE / "mcc" / "Kanban-PT-00005.pnml"
    if not path.exists():
        pytest.fail(f"reference nets missing: {path}")
    doc = load_net_file(path)
    data = doc.model_dump(mode="json")
    for p in data["net"]["places"]:
        if p["initial_tokens"]:
            p["initial_tokens"] = n
    data["timing"] = {"transitions": {t: {"rate_per_s": r} for t, r in KANBAN_RATES.items()}}
    return document_from_dict(data)


@pytest.mark.parametrize(("n", "count"), [(1, 160), (2, 4600)])
def test_kanban_tangible_counts(n, count):
    # Ciardo and Tilgner 1996, table 1; also |RS| of the MCC Kanban model.
    doc = kanban_from_mcc(n)
    assert {t.id for t in doc.net.transitions} == set(KANBAN_RATES)
    res = analyze_steady_state(doc)
    assert res.tangible_markings == count
    assert res.vanishing_markings == 0
    assert res.residual < 1e-10
    # Flow balance: the 4 cells pass every part on, so in = synch = out.
    thr = res.throughput
    for t in ("tok4", "tsynch4_23", "tok2", "tok3", "tsynch1_23", "tok1", "tout1"):
        assert thr[t] == pytest.approx(thr["tin4"], rel=1e-8)
    # P-invariants: each cell holds its n kanbans.
    tok = res.mean_tokens
    for c in "1234":
        cell = tok[f"Pm{c}"] + tok[f"Pback{c}"] + tok[f"Pout{c}"] + tok[f"P{c}"]
        assert cell == pytest.approx(n, rel=1e-9)


def test_ring_wider_than_64_key_bits():
    # 70 places, one token: keys do not fit in 63 bits and fall back to raw bytes.
    # Cycle of exponential stages: pi_i ~ 1 / rate_i (renewal reward).
    n = 70
    rates = [0.5 + (i % 7) for i in range(n)]
    doc = gspn(
        {f"p{i}": int(i == 0) for i in range(n)},
        {f"t{i}": ({f"p{i}": 1}, {f"p{(i + 1) % n}": 1}, rate(rates[i])) for i in range(n)},
    )
    res = analyze_steady_state(doc)
    inv = np.array([1 / r for r in rates])
    assert res.tangible_markings == n
    assert [res.mean_tokens[f"p{i}"] for i in range(n)] == pytest.approx(inv / inv.sum(), rel=1e-8)


@st.composite
def random_timed_net(draw, servers=("single",)):
    """Small nets with weights, inhibitor arcs and capacities, all transitions
    timed (each with a server semantics drawn from ``servers``)."""
    n_p = draw(st.integers(1, 4))
    n_t = draw(st.integers(1, 4))
    places = [
        {
            "id": f"p{i}",
            "initial_tokens": draw(st.integers(0, 2)),
            "capacity": draw(st.sampled_from([None, 3, 4])),
        }
        for i in range(n_p)
    ]
    for p in places:
        if p["capacity"] is None:
            del p["capacity"]
    arcs = []
    for j in range(n_t):
        for i in range(n_p):
            kind = draw(st.sampled_from(["none", "none", "in", "out", "inh"]))
            w = draw(st.integers(1, 2))
            if kind == "in":
                arcs.append({"source": f"p{i}", "target": f"t{j}", "weight": w})
            elif kind == "out":
                arcs.append({"source": f"t{j}", "target": f"p{i}", "weight": w})
            elif kind == "inh":
                arcs.append(
                    {"source": f"p{i}", "target": f"t{j}", "weight": w, "kind": "inhibitor"}
                )
    return document_from_dict(
        {
            "net": {
                "places": places,
                "transitions": [{"id": f"t{j}"} for j in range(n_t)],
                "arcs": arcs,
            },
            "timing": {
                "transitions": {
                    f"t{j}": {"rate_per_s": 1.0 + j, "server": draw(st.sampled_from(servers))}
                    for j in range(n_t)
                }
            },
        }
    )


@settings(max_examples=60, deadline=None, derandomize=True)
@given(random_timed_net())
def test_explore_matches_reference_firing_rule(doc):
    """Second method: plain BFS with backend.petri.semantics on the name-keyed net."""
    from backend.petri.marking import Marking

    net = doc.net
    try:
        g = explore(build_model(doc), max_states=300)
    except StateLimitReached:
        return
    seen, edges = reachability_bfs(net)
    ids = net.place_ids
    ours = {Marking({ids[i]: int(v) for i, v in enumerate(row) if v}) for row in g.markings}
    assert ours == seen
    assert g.src.size == edges
    assert not g.vanishing.any()


# ------------------------------------------- timed-only nets: the reachability search

GRAPH_FIELDS = ("markings", "vanishing", "ptr", "dst", "value", "transition")


def gspn_search_graph(model, max_states: int):
    """The graph from this module's own search (vanishing-aware), whatever the net."""
    from backend.analysis.gspn_space import _Search

    search = _Search(model, max_states, None)
    search.run()
    return search.graph()


def assert_same_graph(a, b) -> None:
    for field in GRAPH_FIELDS:
        x, y = getattr(a, field), getattr(b, field)
        assert x.dtype == y.dtype, field
        assert np.array_equal(x, y), field


@settings(max_examples=80, deadline=None, derandomize=True)
@given(random_timed_net(servers=("single", "infinite")))
def test_timed_only_graph_from_the_reachability_search_equals_the_gspn_search(doc):
    """A net of timed transitions only is explored by the reachability search
    (gspn_space._timed_graph): the same states in the same order, the same
    edges and the same rates (infinite server: times the enabling degree)
    as the GSPN's own search, bit for bit."""
    try:
        model = build_model(doc)
    except GspnError:
        return  # infinite server on a transition without inputs: refused
    try:
        ours = explore(model, max_states=300)
    except StateLimitReached:
        with pytest.raises(StateLimitReached):
            gspn_search_graph(model, 300)
        return
    assert_same_graph(ours, gspn_search_graph(model, 300))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_kanban_graph_from_the_reachability_search_equals_the_gspn_search(n):
    """Kanban (all timed) through the C reachability search and through the
    GSPN search: the same graph; N = 3 (58,400 markings) runs the compiled
    searches, not the plain-Python one for tiny spaces."""
    model = build_model(kanban_from_mcc(n))
    ours = explore(model)
    assert ours.n == {1: 160, 2: 4600, 3: 58400}[n]
    assert_same_graph(ours, gspn_search_graph(model, 2**31 - 2))


def test_machine_repair_rates_from_the_reachability_search_carry_the_enabling_degree():
    """K machines failing at lam each (infinite server), one repairman: the
    edge 'fail' out of the state with k machines up has rate k * lam."""
    k, lam, mu = 4, 0.3, 2.0
    doc = gspn(
        {"up": k, "broken": 0},
        {
            "fail": ({"up": 1}, {"broken": 1}, rate(lam, "infinite")),
            "repair": ({"broken": 1}, {"up": 1}, rate(mu)),
        },
    )
    g = explore(build_model(doc))
    up = g.markings[:, 0].astype(int)
    fail = g.transition == 0
    assert sorted(g.value[fail] / lam) == pytest.approx(sorted(up[g.src[fail]]))
    assert set(g.value[~fail].tolist()) == {mu}


def test_the_state_limit_is_the_same_on_both_searches():
    """Kanban N = 1 has 160 markings: a limit of 160 holds them, 159 does not."""
    model = build_model(kanban_from_mcc(1))
    assert explore(model, max_states=160).n == 160
    assert gspn_search_graph(model, 160).n == 160
    with pytest.raises(StateLimitReached):
        explore(model, max_states=159)
    with pytest.raises(StateLimitReached):
        gspn_search_graph(model, 159)
    with pytest.raises(StateLimitReached):  # no limit the reachability search refuses
        explore(model, max_states=0)
    assert explore(model, max_states=2**40).n == 160


def test_a_net_with_an_immediate_transition_or_a_stop_keeps_the_gspn_search(monkeypatch):
    import backend.analysis.gspn_space as gspn_space

    def no_plain_search(*_a, **_k):
        raise AssertionError("the reachability search must not be used here")

    monkeypatch.setattr(gspn_space, "_timed_graph", no_plain_search)
    vanishing = gspn(
        {"a": 1, "b": 0, "c": 0},
        {
            "go": ({"a": 1}, {"b": 1}, rate(1.0)),
            "choose": ({"b": 1}, {"c": 1}, imm()),
            "back": ({"c": 1}, {"a": 1}, rate(2.0)),
        },
    )
    assert explore(build_model(vanishing)).vanishing.any()
    timed = build_model(kanban_from_mcc(1))
    stop = np.zeros(timed.net.n_places, dtype=np.int64)
    stop[int(np.flatnonzero(timed.net.m0)[0])] = 2
    assert explore(timed, stop=stop).n == 160  # never covered: the whole space
