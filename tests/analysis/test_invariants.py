"""Minimal P/T-semiflows: known invariants of classic nets, exact checks of
y^T C = 0, minimality by an exact rank test and brute-force enumeration."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.invariants import (
    covered_by_p_semiflows,
    minimal_semiflows,
    p_semiflows,
    place_bounds_from_p_semiflows,
    t_semiflows,
)
from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError
from backend.petri.io.pnml import document_from_pnml
from tests.conftest import MCC_SMALL, reference
from tests.conftest import make_net as build_net


def make_net(
    m0: dict[str, int], transitions: dict[str, tuple[dict[str, int], dict[str, int]]]
) -> CompiledNet:
    return CompiledNet.from_net(build_net(m0, transitions))


def as_set(flows) -> set[frozenset]:
    return {frozenset(y.items()) for y in flows}


def check_p_flow(net: CompiledNet, y: dict[str, int]) -> None:
    vec = np.array([y.get(p, 0) for p in net.place_ids], dtype=object)
    assert all(v > 0 for v in y.values())
    assert math.gcd(*y.values()) == 1
    assert all(int(v) == 0 for v in vec @ net.incidence.astype(object))


def check_t_flow(net: CompiledNet, x: dict[str, int]) -> None:
    vec = np.array([x.get(t, 0) for t in net.transition_ids], dtype=object)
    assert all(v > 0 for v in x.values())
    assert math.gcd(*x.values()) == 1
    assert all(int(v) == 0 for v in net.incidence.astype(object) @ vec)


MUTEX = {
    "enter1": ({"idle1": 1, "mutex": 1}, {"cs1": 1}),
    "leave1": ({"cs1": 1}, {"idle1": 1, "mutex": 1}),
    "enter2": ({"idle2": 1, "mutex": 1}, {"cs2": 1}),
    "leave2": ({"cs2": 1}, {"idle2": 1, "mutex": 1}),
}


def test_mutual_exclusion_invariants():
    net = make_net({"idle1": 1, "cs1": 0, "idle2": 1, "cs2": 0, "mutex": 1}, MUTEX)
    p = p_semiflows(net)
    assert p.complete and p.kind == "P"
    assert as_set(p.semiflows) == as_set(
        [{"idle1": 1, "cs1": 1}, {"idle2": 1, "cs2": 1}, {"cs1": 1, "cs2": 1, "mutex": 1}]
    )
    # sorted by support in net order: idle1.. first
    assert p.semiflows[0] == {"idle1": 1, "cs1": 1}
    t = t_semiflows(net)
    assert as_set(t.semiflows) == as_set([{"enter1": 1, "leave1": 1}, {"enter2": 1, "leave2": 1}])
    assert covered_by_p_semiflows(net, p) and covered_by_p_semiflows(net)
    # m(cs1) + m(cs2) + m(mutex) = 1 bounds each of them by 1.
    assert place_bounds_from_p_semiflows(net, p) == dict.fromkeys(net.place_ids, 1)


def test_producer_consumer_with_buffer():
    k = 3
    net = make_net(
        {"p_ready": 1, "p_full": 0, "buffer": 0, "free": k, "c_ready": 1, "c_got": 0},
        {
            "produce": ({"p_ready": 1}, {"p_full": 1}),
            "put": ({"p_full": 1, "free": 1}, {"p_ready": 1, "buffer": 1}),
            "get": ({"buffer": 1, "c_ready": 1}, {"c_got": 1, "free": 1}),
            "consume": ({"c_got": 1}, {"c_ready": 1}),
        },
    )
    p = p_semiflows(net)
    assert as_set(p.semiflows) == as_set(
        [{"p_ready": 1, "p_full": 1}, {"buffer": 1, "free": 1}, {"c_ready": 1, "c_got": 1}]
    )
    assert as_set(t_semiflows(net).semiflows) == as_set(
        [{"produce": 1, "put": 1, "get": 1, "consume": 1}]
    )
    assert place_bounds_from_p_semiflows(net)["buffer"] == k


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_dining_philosophers(n):
    transitions = {}
    m0 = {}
    for i in range(n):
        m0 |= {f"think{i}": 1, f"eat{i}": 0, f"fork{i}": 1}
    for i in range(n):
        forks = {f"fork{i}": 1, f"fork{(i + 1) % n}": 1}
        transitions[f"take{i}"] = ({f"think{i}": 1, **forks}, {f"eat{i}": 1})
        transitions[f"release{i}"] = ({f"eat{i}": 1}, {f"think{i}": 1, **forks})
    net = make_net(m0, transitions)
    p = p_semiflows(net)
    expected = [{f"think{i}": 1, f"eat{i}": 1} for i in range(n)]
    # fork i is held by philosopher i (left) or i-1 (right)
    expected += [{f"fork{i}": 1, f"eat{i}": 1, f"eat{(i - 1) % n}": 1} for i in range(n)]
    assert as_set(p.semiflows) == as_set(expected)
    assert as_set(t_semiflows(net).semiflows) == as_set(
        [{f"take{i}": 1, f"release{i}": 1} for i in range(n)]
    )
    for y in p.semiflows:
        check_p_flow(net, y)


def test_two_cycle_and_weights():
    net = make_net({"p1": 1, "p2": 0}, {"t1": ({"p1": 1}, {"p2": 1}), "t2": ({"p2": 1}, {"p1": 1})})
    assert p_semiflows(net).semiflows == ({"p1": 1, "p2": 1},)
    assert t_semiflows(net).semiflows == ({"t1": 1, "t2": 1},)
    # 2 p1 -> p2 -> 2 p1 ... conserved quantity m(p1) + 2 m(p2); t-flow (1, 1)
    net = make_net({"p1": 2, "p2": 0}, {"t1": ({"p1": 2}, {"p2": 1}), "t2": ({"p2": 1}, {"p1": 2})})
    assert p_semiflows(net).semiflows == ({"p1": 1, "p2": 2},)
    assert place_bounds_from_p_semiflows(net) == {"p1": 2, "p2": 1}
    # 3 t1 = 2 t2 balance: t1: p -> 2q, t2: 3q -> ... p needs 2 t2 per 3 t1
    net = make_net({"p": 0, "q": 0}, {"t1": ({"p": 2}, {"q": 3}), "t2": ({"q": 2}, {"p": 3})})
    # p: -2 t1 + 3 t2 = 0, q: 3 t1 - 2 t2 = 0 -> only x = 0; y: -2 y_p + 3 y_q = 0
    # and 3 y_p - 2 y_q = 0 -> only y = 0
    assert p_semiflows(net).semiflows == ()
    assert t_semiflows(net).semiflows == ()


def test_unconnected_place_and_source_transition():
    net = make_net({"lonely": 1, "p": 0}, {"src": ({}, {"p": 1})})
    assert p_semiflows(net).semiflows == ({"lonely": 1},)
    assert not covered_by_p_semiflows(net)
    assert t_semiflows(net).semiflows == ()
    assert place_bounds_from_p_semiflows(net) == {"lonely": 1}


def test_max_rows_stops_with_flag_and_sound_partial_result():
    # n independent 2-cycles sharing nothing give n semiflows; a net whose
    # P-semiflows explode: the "all-pairs" net p_i -> t_ij -> q_j.
    n = 6
    transitions = {f"t{i}{j}": ({f"p{i}": 1}, {f"q{j}": 1}) for i in range(n) for j in range(n)}
    m0 = {f"p{i}": 1 for i in range(n)} | {f"q{j}": 0 for j in range(n)}
    net = make_net(m0, transitions)
    full = t_semiflows(net)
    assert full.complete and full.semiflows == ()
    p = p_semiflows(net)
    # y(p_i) = y(q_j) for all i, j: the single semiflow sum of all places
    assert p.semiflows == (dict.fromkeys(net.place_ids, 1),)
    cut = p_semiflows(net, max_rows=3)
    assert not cut.complete and cut.notes
    for y in cut.semiflows:
        check_p_flow(net, y)
    assert set(map(frozenset, (y.items() for y in cut.semiflows))) <= as_set(p.semiflows)
    with pytest.raises(NetError, match="max_rows: must be at least 1"):
        p_semiflows(net, max_rows=0)


def test_covered_rejects_t_semiflows():
    net = make_net({"p1": 1, "p2": 0}, {"t1": ({"p1": 1}, {"p2": 1}), "t2": ({"p2": 1}, {"p1": 1})})
    with pytest.raises(ValueError, match="P-semiflows"):
        covered_by_p_semiflows(net, t_semiflows(net))


# --- brute force -----------------------------------------------------------


def exact_rank(rows: list[list[int]]) -> int:
    """Rank by Gaussian elimination over the rationals."""
    mat = [[Fraction(v) for v in row] for row in rows]
    rank, n_cols = 0, len(mat[0]) if mat else 0
    for col in range(n_cols):
        pivot = next((r for r in range(rank, len(mat)) if mat[r][col] != 0), None)
        if pivot is None:
            continue
        mat[rank], mat[pivot] = mat[pivot], mat[rank]
        for r in range(len(mat)):
            if r != rank and mat[r][col] != 0:
                f = mat[r][col] / mat[rank][col]
                mat[r] = [a - f * b for a, b in zip(mat[r], mat[rank], strict=True)]
        rank += 1
    return rank


def check_against_brute_force(a: np.ndarray, bound: int) -> None:
    """Every minimal-support solution of y^T A = 0, y in {0..bound}^n, is found."""
    found, complete = minimal_semiflows(a)
    assert complete
    n = a.shape[0]
    supports = [frozenset(i for i, v in enumerate(y) if v) for y in found]
    for y, s in zip(found, supports, strict=True):
        assert all(int(v) == 0 for v in np.array(y, dtype=object) @ a.astype(object))
        assert min(y) >= 0 and math.gcd(*y) == 1
        # Minimal support <=> the solutions supported inside s form a line:
        # rank of the rows of A in s is |s| - 1.
        assert exact_rank([[int(v) for v in a[i]] for i in sorted(s)]) == len(s) - 1
    for s1, s2 in itertools.combinations(supports, 2):
        assert not (s1 <= s2 or s2 <= s1)
    brute = [
        y
        for y in itertools.product(range(bound + 1), repeat=n)
        if any(y) and not np.any(np.array(y, dtype=np.int64) @ a)
    ]
    brute_supports = {frozenset(i for i, v in enumerate(y) if v) for y in brute}
    brute_minimal = {s for s in brute_supports if not any(o < s for o in brute_supports)}
    for s in brute_supports:
        # every solution's support contains a minimal support that was found
        assert any(f <= s for f in supports)
    for s in brute_minimal:
        # a minimal support among small solutions is a found support, or
        # strictly contains one whose semiflow needs coefficients > bound
        assert s in supports or any(f < s and max(found[k]) > bound for k, f in enumerate(supports))
    for y in brute:
        s = frozenset(i for i, v in enumerate(y) if v)
        if s in supports:
            base = found[supports.index(s)]
            g = math.gcd(*y)
            assert tuple(v // g for v in y) == base


def test_brute_force_on_the_mutex_net():
    net = make_net({"idle1": 1, "cs1": 0, "idle2": 1, "cs2": 0, "mutex": 1}, MUTEX)
    check_against_brute_force(np.asarray(net.incidence), bound=3)
    check_against_brute_force(np.asarray(net.incidence.T), bound=3)


def test_brute_force_on_a_net_with_many_overlapping_semiflows():
    # p_i -> t -> q_j style: 2 inputs to each of 2 transitions that share outputs
    a = np.array([[-1, -1, 0], [-1, 0, -1], [1, 0, 0], [0, 1, 1], [0, 0, 2], [1, 1, -1]])
    check_against_brute_force(a, bound=3)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.integers(1, 4).flatmap(
        lambda n: st.integers(1, 4).flatmap(
            lambda m: st.lists(
                st.lists(st.integers(-2, 2), min_size=m, max_size=m), min_size=n, max_size=n
            )
        )
    )
)
def test_brute_force_on_random_matrices(rows):
    check_against_brute_force(np.array(rows, dtype=np.int64), bound=4)


# --- reference nets of the Model Checking Contest ----------------------------


MCC_NETS = sorted(
    (set(MCC_SMALL) - {"LamportFastMutEx-PT-2", "NeoElection-PT-2", "Philosophers-PT-000005"})
    | {
        "Dekker-PT-010",
        "GPPP-PT-C0001N0000000001",
        "JoinFreeModules-PT-0003",
        "Kanban-PT-00005",
        "Philosophers-PT-000010",
        "Referendum-PT-0010",
        "RefineWMG-PT-002002",
        "SwimmingPool-PT-01",
    }
)


def load_mcc(name: str) -> CompiledNet:
    return CompiledNet.from_net(
        document_from_pnml(reference("mcc", f"{name}.pnml").read_bytes()).net
    )


def random_walk(net: CompiledNet, rng: np.random.Generator, steps: int) -> list[np.ndarray]:
    """Markings along a random firing walk by the compiled firing rule."""
    m = net.m0.copy()
    out = [m]
    for _ in range(steps):
        enabled = np.flatnonzero(net.enabled_mask(m))
        if enabled.size == 0:
            break
        m = net.fire(m, int(rng.choice(enabled)))
        assert (m >= 0).all()
        out.append(m)
    return out


@pytest.mark.parametrize("name", MCC_NETS)
def test_semiflows_of_mcc_nets(name):
    net = load_mcc(name)
    c = net.incidence.astype(object)
    p = p_semiflows(net)
    t = t_semiflows(net)
    assert p.complete and t.complete
    index_p, index_t = net.place_index, net.transition_index
    vectors = []
    for y in p.semiflows:
        check_p_flow(net, y)
        vec = np.zeros(net.n_places, dtype=np.int64)
        for place, v in y.items():
            vec[index_p[place]] = v
        vectors.append(vec)
    for x in t.semiflows:
        check_t_flow(net, x)
    # minimal supports: the rows of C in the support have rank |support| - 1
    for y in p.semiflows[:40]:
        rows = [[int(v) for v in c[index_p[place]]] for place in y]
        assert exact_rank(rows) == len(y) - 1
    for x in t.semiflows[:40]:
        cols = [[int(v) for v in c[:, index_t[tr]]] for tr in x]
        assert exact_rank(cols) == len(x) - 1
    # token sums y . m stay constant along random firing walks
    rng = np.random.default_rng(20261213)
    y_matrix = np.array(vectors, dtype=np.int64).reshape(len(vectors), net.n_places)
    bounds = place_bounds_from_p_semiflows(net, p)
    for _ in range(3):
        walk = np.array(random_walk(net, rng, 300))
        sums = walk @ y_matrix.T
        assert (sums == sums[0]).all()
        for place, b in bounds.items():
            assert walk[:, index_p[place]].max() <= b
