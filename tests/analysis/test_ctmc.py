"""backend.analysis.ctmc against closed forms and independent dense methods
(scipy.linalg: null space / expm / solve) on random chains."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.ctmc import (
    CtmcError,
    absorption,
    closed_classes,
    generator,
    power_iteration,
    residual,
    steady_state,
    transient,
)

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


@st.composite
def rate_edges(draw, irreducible: bool = False):
    n = draw(st.integers(2, 9))
    k = draw(st.integers(1, 3 * n))
    src = draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k))
    dst = draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k))
    rate = draw(st.lists(st.floats(0.01, 50.0), min_size=k, max_size=k))
    if irreducible:  # a cycle through all states guarantees one class
        src += list(range(n))
        dst += [(i + 1) % n for i in range(n)]
        rate += draw(st.lists(st.floats(0.01, 50.0), min_size=n, max_size=n))
    return n, np.array(src), np.array(dst), np.array(rate)


@SETTINGS
@given(rate_edges())
def test_generator_rows_sum_to_zero_and_off_diagonal_nonnegative(chain):
    n, src, dst, rate = chain
    q = generator(src, dst, rate, n)
    assert np.allclose(np.asarray(q.sum(axis=1)).ravel(), 0.0, atol=1e-12)
    dense = q.toarray()
    off = dense - np.diag(np.diag(dense))
    assert (off >= 0).all()
    # Off-diagonal entries are the summed rates of the edges i -> j, i != j.
    ref = np.zeros((n, n))
    for s, d, r in zip(src, dst, rate, strict=True):
        if s != d:
            ref[s, d] += r
    assert np.allclose(off, ref)


@SETTINGS
@given(rate_edges(irreducible=True))
def test_steady_state_matches_dense_null_space(chain):
    n, src, dst, rate = chain
    q = generator(src, dst, rate, n)
    sol = steady_state(q, tol=1e-12)
    ns = la.null_space(q.toarray().T)
    assert ns.shape[1] == 1
    ref = ns[:, 0] / ns[:, 0].sum()
    assert sol.pi.sum() == pytest.approx(1.0)
    assert sol.residual < 1e-12
    assert sol.residual == pytest.approx(residual(q, sol.pi), abs=1e-15)
    assert np.allclose(sol.pi, ref, atol=1e-9)


def test_two_state_machine_closed_form():
    a, b = 0.3, 2.5  # up -> down at a, down -> up at b
    q = generator(np.array([0, 1]), np.array([1, 0]), np.array([a, b]), 2)
    sol = steady_state(q)
    assert sol.pi == pytest.approx([b / (a + b), a / (a + b)], rel=1e-10)
    # P(up at t | up at 0) = b/(a+b) + a/(a+b) exp(-(a+b) t)
    ts = [0.0, 0.1, 1.0, 7.5]
    p = transient(q, np.array([1.0, 0.0]), ts)
    expected = [b / (a + b) + a / (a + b) * np.exp(-(a + b) * t) for t in ts]
    assert p[:, 0] == pytest.approx(expected, abs=1e-11)


def test_birth_death_steady_state_closed_form():
    lam, mu, k = 1.3, 2.1, 12
    src = np.r_[np.arange(k), np.arange(1, k + 1)]
    dst = np.r_[np.arange(1, k + 1), np.arange(k)]
    rate = np.r_[np.full(k, lam), np.full(k, mu)]
    q = generator(src, dst, rate, k + 1)
    rho = lam / mu
    ref = rho ** np.arange(k + 1) * (1 - rho) / (1 - rho ** (k + 1))
    sol = steady_state(q)
    assert sol.residual < 1e-10
    assert np.allclose(sol.pi, ref, atol=1e-10)
    pi_p, _ = power_iteration(q, tol=1e-12)
    assert np.allclose(pi_p, ref, atol=1e-10)


@SETTINGS
@given(rate_edges(), st.lists(st.floats(0.0, 3.0), min_size=1, max_size=4))
def test_transient_matches_expm(chain, times):
    n, src, dst, rate = chain
    q = generator(src, dst, rate, n)
    p0 = np.zeros(n)
    p0[0] = 1.0
    got = transient(q, p0, times)
    for t, row in zip(times, got, strict=True):
        assert np.allclose(row, p0 @ la.expm(q.toarray() * t), atol=1e-9)


def test_absorption_matches_dense_solve_and_closed_form():
    # 0 -> 1 (a), 0 -> 2 (b) absorbing 2; 1 -> 3 (c) absorbing 3.
    a, b, c = 1.0, 3.0, 0.5
    q = generator(np.array([0, 0, 1]), np.array([1, 2, 3]), np.array([a, b, c]), 4)
    ab = absorption(q, np.array([1.0, 0, 0, 0]), {"s": np.array([3]), "f": np.array([2])})
    assert ab.probability["s"] == pytest.approx(a / (a + b))
    assert ab.probability["f"] == pytest.approx(b / (a + b))
    assert ab.mean_time == pytest.approx(1 / (a + b) + a / (a + b) / c)


def test_absorption_not_certain_gives_infinite_mean_time():
    # 0 -> 1 absorbing, 0 -> 2 <-> 3 a closed class that never ends.
    q = generator(np.array([0, 0, 2, 3]), np.array([1, 2, 3, 2]), np.ones(4), 4)
    ab = absorption(q, np.array([1.0, 0, 0, 0]), {"s": np.array([1])})
    assert ab.probability["s"] == pytest.approx(0.5)
    assert ab.mean_time == float("inf")


def test_closed_classes_and_errors():
    q = generator(np.array([0, 0, 2, 3]), np.array([1, 2, 3, 2]), np.ones(4), 4)
    classes = sorted(sorted(c.tolist()) for c in closed_classes(q))
    assert classes == [[1], [2, 3]]
    with pytest.raises(CtmcError, match="negative"):
        transient(q, np.array([1.0, 0, 0, 0]), [-1.0])
    with pytest.raises(CtmcError, match="did not reach"):
        power_iteration(
            generator(np.array([0, 1]), np.array([1, 0]), np.array([1.0, 1e-6]), 2), max_iter=3
        )


def test_steady_state_never_returns_unconverged_answer():
    # Two closed classes: no unique solution; the solvers must raise, not guess.
    q = sp.csr_matrix(generator(np.array([0, 1, 2, 3]), np.array([1, 0, 3, 2]), np.ones(4), 4))
    try:
        sol = steady_state(q, max_iter=50, max_power=200)
    except CtmcError:
        return
    assert sol.residual < 1e-10  # if an answer comes back it is a true solution


def test_power_iteration_takes_over_when_bicgstab_stops_early():
    lam, mu, k = 1.0, 1.5, 30
    src = np.r_[np.arange(k), np.arange(1, k + 1)]
    dst = np.r_[np.arange(1, k + 1), np.arange(k)]
    q = generator(src, dst, np.r_[np.full(k, lam), np.full(k, mu)], k + 1)
    sol = steady_state(q, max_iter=1, omega=0.0)
    assert sol.method == "bicgstab+power"
    assert sol.residual < 1e-10
    rho = lam / mu
    ref = rho ** np.arange(k + 1)
    assert np.allclose(sol.pi, ref / ref.sum(), atol=1e-9)


@pytest.mark.parametrize(("omega", "method"), [(1.2, "sor(omega=1.2)"), (1.0, "sor(omega=1)")])
def test_sor_is_the_first_stage(omega, method):
    lam, mu, k = 1.0, 1.5, 30
    src = np.r_[np.arange(k), np.arange(1, k + 1)]
    dst = np.r_[np.arange(1, k + 1), np.arange(k)]
    q = generator(src, dst, np.r_[np.full(k, lam), np.full(k, mu)], k + 1)
    sol = steady_state(q, omega=omega)
    assert sol.method == method
    ref = (lam / mu) ** np.arange(k + 1)
    assert np.allclose(sol.pi, ref / ref.sum(), atol=1e-9)


def test_diverging_sor_hands_over_to_bicgstab():
    # omega = 1.99 over-relaxes far too much on this chain; the answer must
    # still be right, from the next stage.
    rng = np.random.default_rng(3)
    n = 40
    src = np.r_[np.arange(n), rng.integers(0, n, 120)]
    dst = np.r_[(np.arange(n) + 1) % n, rng.integers(0, n, 120)]
    q = generator(src, dst, rng.uniform(0.1, 5.0, src.size), n)
    sol = steady_state(q, omega=1.99)
    assert sol.method == "bicgstab"
    ns = la.null_space(q.toarray().T)[:, 0]
    assert np.allclose(sol.pi, ns / ns.sum(), atol=1e-9)
    assert sol.residual < 1e-10


def _absorbing_birth_chain(lam: float, mu: float, k: int) -> sp.csr_matrix:
    """Birth-death on 0..k (birth lam, death mu) with k absorbing: the time to
    reach k is finite with probability 1, so P(absorbed by t) -> 1."""
    src, dst, rate = [], [], []
    for i in range(k):
        src.append(i), dst.append(i + 1), rate.append(lam)
        if i > 0:
            src.append(i), dst.append(i - 1), rate.append(mu)
    return generator(np.array(src), np.array(dst), np.array(rate), k + 1)


def test_transient_at_long_times_is_accurate_and_quick():
    """M/M/1/3 from empty until full (lam 1, mu 2; mean 11 s by first passage):
    P(T <= 1e5 s) = 1 - O(e^-1e4). The Poisson weights of a window near
    lam t = 3e5 summed to 1 - 3e-10 (scipy's pmf at large means), so the
    cdf missed 1 by 3e-10 against the documented 1e-12; and t = 1e9 (3e9
    uniformisation steps) did not finish. Now the window is normalised and
    a floating-point fixed point of the iteration ends it exactly."""
    q = _absorbing_birth_chain(1.0, 2.0, 3)
    p0 = np.array([1.0, 0.0, 0.0, 0.0])
    out = transient(q, p0, [1e5, 1e9])
    assert out[:, 3] == pytest.approx([1.0, 1.0], abs=1e-12)
    assert np.abs(out[:, :3]).max() < 1e-12


def test_transient_refuses_a_time_an_unsettling_chain_cannot_reach():
    # a fast pair (rates 1000) linked to a third state by rates 1e-3: each
    # uniformisation step (lam = 1020) moves the slow mass by ~1e-6 of itself,
    # so the chain is far from settled after the budget of steps; a time that
    # needs more is refused naming it instead of running for hours
    q = generator(
        np.array([0, 1, 1, 2]), np.array([1, 0, 2, 1]), np.array([1e3, 1e3, 1e-3, 1e-3]), 3
    )
    p0 = np.array([1.0, 0.0, 0.0])
    with pytest.raises(CtmcError, match=r"time 1000: .* uniformisation steps"):
        transient(q, p0, [1e3], max_steps=10_000)
    # within the budget: as before (against the dense matrix exponential)
    (row,) = transient(q, p0, [2.0], max_steps=10_000)
    assert row == pytest.approx(p0 @ la.expm(q.toarray() * 2.0), abs=1e-10)
