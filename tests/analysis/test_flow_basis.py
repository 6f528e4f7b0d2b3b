"""The sparse integer flow basis against independent methods: exact rank by
rational elimination, the Farkas minimal semiflows on reference nets, and
the closed form of a ring too big for the Farkas table."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis import flow_basis, report
from backend.analysis.flow_basis import integer_kernel_basis, p_flow_basis, t_flow_basis
from backend.analysis.invariants import p_semiflows, t_semiflows
from backend.analysis.report import qualitative_report
from backend.petri.compiled import CompiledNet, Csr
from backend.petri.document import NetDocument
from tests.analysis import reach_netgen as netgen
from tests.conftest import mcc_net


def exact_rank(rows: list[list[int]]) -> int:
    """Rank over the rationals by Gauss-Jordan on Fractions (independent of the module)."""
    m = [[Fraction(v) for v in r] for r in rows]
    rank = 0
    n_cols = len(m[0]) if m else 0
    for c in range(n_cols):
        piv = next((i for i in range(rank, len(m)) if m[i][c]), None)
        if piv is None:
            continue
        m[rank], m[piv] = m[piv], m[rank]
        for i in range(len(m)):
            if i != rank and m[i][c]:
                f = m[i][c] / m[rank][c]
                m[i] = [a - f * b for a, b in zip(m[i], m[rank], strict=True)]
        rank += 1
    return rank


def check_basis(matrix: np.ndarray, vectors, pivots, n: int) -> list[int]:
    """Every vector solves z^T matrix = 0 exactly, has gcd 1, and holds exactly
    one free (non-pivot) variable; their number is n - rank. Returns the free
    variable of each vector."""
    a = matrix.astype(object)
    assert len(vectors) == n - exact_rank(matrix.T.tolist()) if matrix.size else n
    free = set(range(n)) - {int(p) for p in pivots}
    owners = []
    for v in vectors:
        z = np.array([v.get(i, 0) for i in range(n)], dtype=object)
        assert not any(z @ a)
        assert math.gcd(*v.values()) == 1
        mine = [k for k in v if k in free]
        assert len(mine) == 1
        owners.append(mine[0])
    assert sorted(owners) == sorted(free)
    return owners


def coordinates(y: list[int], vectors, owners) -> list[Fraction]:
    """y in the basis: its coordinate on a vector is y at that vector's free variable
    divided by the vector's entry there (no other vector has that variable)."""
    coef = [Fraction(y[f], v[f]) for v, f in zip(vectors, owners, strict=True)]
    rebuilt = [Fraction(0)] * len(y)
    for c, v in zip(coef, vectors, strict=True):
        if c:
            for i, x in v.items():
                rebuilt[i] += c * x
    assert rebuilt == y  # y lies in the span, exactly
    return coef


REFERENCE_NETS = [
    "Kanban-PT-00005",
    "Philosophers-PT-000005",
    "Railroad-PT-005",
    "GPPP-PT-C0001N0000000001",
    "CircularTrains-PT-012",
    "SimpleLoadBal-PT-02",
    "HouseConstruction-PT-00002",
    "DatabaseWithMutex-PT-02",
]


@pytest.mark.parametrize("name", REFERENCE_NETS)
def test_basis_spans_every_farkas_semiflow(name: str) -> None:
    cn = CompiledNet.from_net(mcc_net(name))
    for kind, basis, farkas, ids, matrix in (
        ("P", p_flow_basis(cn), p_semiflows(cn), cn.place_ids, cn.incidence),
        ("T", t_flow_basis(cn), t_semiflows(cn), cn.transition_ids, cn.incidence.T),
    ):
        assert basis is not None and basis.kind == kind and farkas.complete
        n = len(ids)
        owners = check_basis(matrix, basis.vectors, basis.pivots, n)
        index = {e: i for i, e in enumerate(ids)}
        minimal = [frozenset(index[e] for e in y) for y in farkas.semiflows]
        all_positive = all(min(v.values()) > 0 for v in basis.vectors)
        for y in farkas.semiflows:
            vec = [y.get(e, 0) for e in ids]
            coef = coordinates(vec, basis.vectors, owners)
            if all_positive:
                assert min(coef, default=0) >= 0
        # a positive basis vector is a semiflow: its support holds a minimal one
        for v in basis.semiflows:
            assert any(s <= set(v) for s in minimal)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda n_vars: st.lists(
            st.lists(st.integers(-3, 3), min_size=n_vars, max_size=n_vars), min_size=0, max_size=7
        ).map(lambda rows: (n_vars, rows))
    )
)
def test_kernel_basis_of_random_integer_matrices(case) -> None:
    n_vars, rows = case
    ptr, idx, val = [0], [], []
    for r in rows:
        for j, c in enumerate(r):
            if c:
                idx.append(j)
                val.append(c)
        ptr.append(len(idx))
    a = Csr(np.array(ptr), np.array(idx, dtype=np.int32), np.array(val, dtype=np.int64))
    found = integer_kernel_basis(a, n_vars)
    assert found is not None
    vectors, pivots = found
    matrix = np.array(rows, dtype=np.int64).reshape(len(rows), n_vars)
    check_basis(matrix.T, vectors, pivots, n_vars)
    assert len(pivots) == (exact_rank(rows) if rows else 0)


def test_elimination_budget_gives_up() -> None:
    cn = CompiledNet.from_net(netgen.ring(50))
    assert p_flow_basis(cn, max_entries=10) is None
    assert t_flow_basis(cn, max_entries=10) is None


def test_ring_beyond_the_farkas_limit_has_its_closed_form() -> None:
    # One token round n places: the one P-semiflow is all ones (the token count),
    # the one T-semiflow is all ones (one round), n markings, live, 1-bounded.
    n = 20_000
    net = netgen.ring(n)
    assert n * n > report.FARKAS_LIMIT
    f = qualitative_report(NetDocument(name="ring", net=net)).figures
    assert f["semiflow_method"] == "flow_basis"
    assert f["p_semiflows"] == [dict.fromkeys(net.place_ids, 1)]
    assert f["t_semiflows"] == [dict.fromkeys(net.transition_ids, 1)]
    assert f["p_flows_signed"] == [] and f["t_flows_signed"] == []
    assert f["reachable_markings"] == n and f["reachability_edges"] == n
    assert f["bounded"] and f["safe"] and f["live"] and f["reversible"]
    assert set(f["place_bounds"].values()) == {1}
    assert f["deadlock_markings"] == 0 and f["home_markings"] == n
    assert not f["partial"]


@pytest.mark.parametrize(
    "name", ["Kanban-PT-00005", "Railroad-PT-005", "HouseConstruction-PT-00002"]
)
def test_report_with_the_basis_keeps_every_other_figure(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    doc = NetDocument(name=name, net=mcc_net(name))
    farkas = qualitative_report(doc, max_states=200_000).figures
    monkeypatch.setattr(report, "FARKAS_LIMIT", 0)
    basis = qualitative_report(doc, max_states=200_000).figures
    assert farkas["semiflow_method"] == "farkas" and basis["semiflow_method"] == "flow_basis"
    assert farkas["p_flows_signed"] is None
    semiflow_keys = {"p_semiflows", "t_semiflows", "p_flows_signed", "t_flows_signed"}
    semiflow_keys |= {"semiflow_method", "notes"}
    assert {k: v for k, v in basis.items() if k not in semiflow_keys} == {
        k: v for k, v in farkas.items() if k not in semiflow_keys
    }
    cn = CompiledNet.from_net(doc.net)
    n_flows = len(basis["p_semiflows"]) + len(basis["p_flows_signed"])
    assert n_flows == cn.n_places - exact_rank(cn.incidence.tolist())


def test_report_without_a_basis_decides_boundedness_by_linear_programming(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(report, "FARKAS_LIMIT", 0)
    monkeypatch.setattr(flow_basis, "p_flow_basis", lambda net: None)  # report loads it when used
    doc = NetDocument(name="ring", net=netgen.ring(30))
    f = qualitative_report(doc).figures
    assert f["semiflow_method"] == "none"
    assert f["p_semiflows"] == [] and f["p_flows_signed"] is None
    assert f["bounded"] and f["reachable_markings"] == 30
    assert any("linear programming" in note for note in f["notes"])
