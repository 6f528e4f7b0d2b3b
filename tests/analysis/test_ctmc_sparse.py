"""The compiled CTMC kernels (backend.analysis.ctmc_sparse) and the compiled
GSPN state space against independent methods: scipy's sparse algebra for the
generator and its transpose, a dense null space and the BiCGSTAB / power
stages for the steady state, and closed forms (the M/M/1/K queue as a GSPN,
the two-state machine)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp

from backend.analysis import ctmc_sparse as ks
from backend.analysis.ctmc import generator, residual, steady_state
from backend.analysis.gspn import analyze_steady_state, tangible_ctmc
from backend.analysis.gspn_model import build_model
from backend.analysis.gspn_space import explore
from backend.petri.document import document_from_dict


def _random_edges(rng: np.random.Generator, n: int, extra: int):
    """A ring (irreducible) plus random edges, duplicates and self-loops included."""
    src = np.r_[np.arange(n), rng.integers(0, n, extra)]
    dst = np.r_[(np.arange(n) + 1) % n, rng.integers(0, n, extra)]
    val = rng.choice([0.5, 1.25, 2.0, 3.5], size=src.size)
    order = np.argsort(src, kind="stable")
    return src[order], dst[order], val[order]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_assembled_generator_equals_scipy_generator(seed):
    rng = np.random.default_rng(seed)
    n = 30
    src, dst, val = _random_edges(rng, n, 90)
    assert (src == dst).any()  # self-loops are exercised
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    # Shuffle within rows: the kernel must not rely on sorted targets.
    perm = np.concatenate([rng.permutation(np.arange(a, b)) for a, b in itertools.pairwise(ptr)])
    indptr, indices, data = ks.assemble_generator(ptr, dst[perm].astype(np.int32), val[perm], n)
    nnz = int(indptr[-1])
    ours = sp.csr_matrix((data[:nnz], indices[:nnz], indptr), shape=(n, n))
    ref = generator(src, dst, val, n)
    assert np.allclose(ours.toarray(), ref.toarray(), rtol=1e-14, atol=1e-14)
    assert ours.nnz == ref.nnz
    for i in range(n):  # rows sorted, diagonal included
        row = indices[indptr[i] : indptr[i + 1]]
        assert (np.diff(row) > 0).all()


def test_row_of_self_loops_only_stays_empty():
    # State 1's only edge is a self-loop: a looping state keeps an empty row.
    ptr = np.array([0, 1, 2, 3], dtype=np.int64)
    dst = np.array([1, 1, 0], dtype=np.int32)
    indptr, _, _ = ks.assemble_generator(ptr, dst, np.array([1.0, 2.0, 3.0]), 3)
    assert np.diff(indptr).tolist() == [2, 0, 2]


def test_transpose_offdiagonal():
    rng = np.random.default_rng(5)
    n = 25
    q = generator(*_random_edges(rng, n, 60), n)
    a_ptr, a_idx, a_val, d = ks.transpose_offdiagonal(
        q.indptr.astype(np.int64), q.indices, q.data, n
    )
    a = sp.csr_matrix((a_val, a_idx, a_ptr), shape=(n, n)).toarray()
    ref = q.T.toarray()
    assert np.allclose(d, -np.diag(ref))
    np.fill_diagonal(ref, 0.0)
    assert np.array_equal(a, ref)


@pytest.mark.parametrize(("distinct", "dtype"), [(4, np.uint8), (300, np.uint16)])
def test_coded_transpose_equals_transpose_then_codes(distinct, dtype):
    """The coded A against the plain transpose: the same rows, columns and
    values entry for entry, and the same d; no codes past ``max_codes``."""
    rng = np.random.default_rng(7)
    n = 200
    src, dst, _ = _random_edges(rng, n, 1500)
    values = rng.choice(np.linspace(0.1, 9.0, distinct), size=src.size)
    q = generator(src, dst, values, n)
    a_ptr, a_idx, a_val, d = ks.transpose_offdiagonal(
        q.indptr.astype(np.int64), q.indices, q.data, n
    )
    coded = ks.coded_transpose(q.indptr, q.indices, q.data, n, ks.MAX_CODES)
    assert coded is not None
    c_ptr, c_idx, codes, table, c_d = coded
    assert codes.dtype == dtype
    assert np.array_equal(c_ptr, a_ptr) and np.array_equal(c_idx, a_idx)
    assert np.array_equal(table[codes], a_val)  # bit for bit
    assert np.array_equal(c_d, d)
    assert table.size == np.unique(a_val).size
    assert ks.coded_transpose(q.indptr, q.indices, q.data, n, table.size - 1) is None


@pytest.mark.parametrize("max_codes", [ks.MAX_CODES, 1])
def test_sor_matches_dense_null_space_and_bicgstab(monkeypatch, max_codes):
    """Coded and plain values; against the null space of Q^T and the
    BiCGSTAB stage (omega = 0 skips SOR)."""
    monkeypatch.setattr(ks, "MAX_CODES", max_codes)
    rng = np.random.default_rng(11)
    n = 60
    q = generator(*_random_edges(rng, n, 200), n)
    sol = steady_state(q)
    assert sol.method == "sor(omega=1.2)"
    ns = la.null_space(q.toarray().T)[:, 0]
    ns /= ns.sum()
    assert np.allclose(sol.pi, ns, atol=1e-10)
    old = steady_state(q, omega=0.0)
    assert old.method == "bicgstab"
    assert np.allclose(sol.pi, old.pi, atol=1e-10)
    assert sol.residual == pytest.approx(residual(q, sol.pi))
    assert sol.residual < 1e-10
    assert sol.pi.sum() == pytest.approx(1.0, abs=1e-14)


def _mm1k(k: int, lam: float, mu: float, m0: int = 0):
    return document_from_dict(
        {
            "net": {
                "places": [{"id": "queue", "initial_tokens": m0, "capacity": k}],
                "transitions": [{"id": "arrive"}, {"id": "serve"}],
                "arcs": [
                    {"source": "arrive", "target": "queue"},
                    {"source": "queue", "target": "serve"},
                ],
            },
            "timing": {"transitions": {"arrive": {"rate_per_s": lam}, "serve": {"rate_per_s": mu}}},
        }
    )


@pytest.mark.parametrize(("k", "m0"), [(5, 0), (300, 1)])
def test_mm1k_gspn_closed_form(k, m0):
    """pi_j = rho^j (1 - rho) / (1 - rho^(K+1)) (Kleinrock 1975, 3.6); K = 300
    from one token makes the key field widen from 1 bit to 9 (and SOR, which
    moves mass one state down per sweep, hands over to BiCGSTAB there)."""
    lam, mu = 1.0, 1.25
    res = analyze_steady_state(_mm1k(k, lam, mu, m0))
    assert res.tangible_markings == k + 1
    assert res.method == ("sor(omega=1.2)" if k < 10 else "bicgstab")
    rho = lam / mu
    j = np.arange(k + 1)
    pi = rho**j * (1 - rho) / (1 - rho ** (k + 1))
    ctmc = tangible_ctmc(_mm1k(k, lam, mu, m0))
    tokens = ctmc.markings[:, 0].astype(int)
    assert np.allclose(res.pi, pi[tokens], atol=1e-10)
    assert res.mean_tokens["queue"] == pytest.approx(float(j @ pi), rel=1e-8)
    assert res.throughput["serve"] == pytest.approx(mu * (1 - pi[0]), rel=1e-8)
    assert res.residual < 1e-10


def test_two_state_machine_graph_in_compressed_rows():
    """up -fail(a)-> down -repair(b)-> up: pi_up = b / (a + b); the graph's
    rows are the BFS order with one edge each."""
    a, b = 0.2, 3.0
    doc = document_from_dict(
        {
            "net": {
                "places": [{"id": "up", "initial_tokens": 1}, {"id": "down"}],
                "transitions": [{"id": "fail"}, {"id": "repair"}],
                "arcs": [
                    {"source": "up", "target": "fail"},
                    {"source": "fail", "target": "down"},
                    {"source": "down", "target": "repair"},
                    {"source": "repair", "target": "up"},
                ],
            },
            "timing": {"transitions": {"fail": {"rate_per_s": a}, "repair": {"rate_per_s": b}}},
        }
    )
    g = explore(build_model(doc))
    assert g.ptr.tolist() == [0, 1, 2]
    assert g.dst.tolist() == [1, 0]
    assert g.src.tolist() == [0, 1]
    assert g.value.tolist() == [a, b]
    res = analyze_steady_state(doc)
    assert res.mean_tokens["up"] == pytest.approx(b / (a + b), rel=1e-10)
