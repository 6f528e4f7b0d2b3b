"""Sparse continuous-time Markov chains: generator, classes, steady state,
transient probabilities and absorption.

Conventions: Q is an n x n scipy CSR generator with q_ij >= 0 (i != j) and
rows summing to 0; distributions are row vectors, pi Q = 0 at steady state
(Stewart 1994, ch. 1). Every steady-state answer carries its residual
||pi Q||_1, and a solver that does not reach the tolerance raises instead of
returning its last iterate.

Steady-state solver (chosen by measurement on the Kanban GSPN, BENCHMARKS.md):
SOR with omega = 1.2 on Q^T x = 0 (Stewart 1994, section 3.3), the sweeps
compiled by numba over the transposed off-diagonal part of Q with its values
as byte codes when few are distinct (:mod:`backend.analysis.ctmc_sparse`):
48 sweeps at N = 4, 75 at N = 5 and 102 at N = 6 (Gauss-Seidel, omega = 1,
needs 187 at N = 4; 1.15 and 1.25 need 85 and 109; scipy's sparse triangular
solve made a sweep cost about 20 matrix-vector products, hence the compiled
sweep). Over-relaxation can diverge (omega = 1.3 did at N = 3 and 4), so SOR
is watched and abandoned when its residual is not finite or has not halved
in 100 sweeps. Then BiCGSTAB (van der Vorst 1992; Barrett et al. 1994,
Templates, section 2.3.8) on Q^T x = 0 with the equation of one state
replaced by x_0 = 1 (Stewart 1994, section 2.3) and right Jacobi scaling
folded into the matrix (about 260 iterations of two products at N = 5).
When BiCGSTAB stalls or returns entries below -tol, power iteration on the
uniformised chain P = I + Q / Lambda (Lambda = 1.02 max |q_ii|, aperiodic,
Stewart 1994, section 3.1) continues from its iterate until the residual is
below the tolerance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu
from scipy.stats import poisson


class CtmcError(ValueError):
    """The chain does not have the asked-for property (names the cause)."""


def generator(src: np.ndarray, dst: np.ndarray, rate: np.ndarray, n: int) -> sp.csr_matrix:
    """Q from rate edges i -> j (duplicates summed, self-loops cancel).

    When ``src`` is sorted (the reachability graph's edges are), the CSR
    arrays are written directly with the diagonal first in each row: no
    COO conversion, so the peak memory is the matrix itself.
    """
    src = np.asarray(src)
    dst = np.asarray(dst)
    rate = np.asarray(rate, dtype=float)
    if src.size and np.any(src[1:] < src[:-1]):
        order = np.argsort(src, kind="stable")
        src, dst, rate = src[order], dst[order], rate[order]
    counts = np.bincount(src, minlength=n)
    idx_dtype = np.int32 if src.size + n < 2**31 else np.int64
    indptr = np.zeros(n + 1, dtype=idx_dtype)
    np.cumsum(counts + 1, out=indptr[1:])
    pos = np.arange(src.size, dtype=idx_dtype)
    pos += src.astype(idx_dtype, copy=False)
    pos += 1
    indices = np.empty(src.size + n, dtype=idx_dtype)
    data = np.empty(src.size + n)
    indices[pos] = dst
    data[pos] = rate
    del pos
    diag = indptr[:-1]
    indices[diag] = np.arange(n, dtype=idx_dtype)
    data[diag] = -np.bincount(src, weights=rate, minlength=n)
    q = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    q.sum_duplicates()  # self-loops land on the diagonal and cancel there
    q.eliminate_zeros()  # an absorbing state keeps an empty row
    return q


def residual(q: sp.spmatrix, pi: np.ndarray) -> float:
    """||pi Q||_1."""
    return float(np.abs(q.T @ pi).sum())


def closed_classes(q: sp.spmatrix) -> list[np.ndarray]:
    """Bottom strongly connected components (closed communicating classes),
    each sorted, ordered by their smallest state.

    The components come from the search's C Tarjan when the library is
    built (:func:`backend.analysis.native.scc`), else from scipy; which of
    them has a positive rate leaving it from one compiled pass over Q.
    """
    from backend.analysis import ctmc_sparse as ks
    from backend.analysis import native

    q = sp.csr_matrix(q)
    n = q.shape[0]
    if n == 0:
        return []
    indptr = q.indptr.astype(np.int64, copy=False)
    if native.library() is not None:
        k, label, members, comp_ptr = native.scc(n, indptr, q.indices)
    else:
        k, label = csgraph.connected_components(q, directed=True, connection="strong")
        members = np.argsort(label, kind="stable")
        comp_ptr = np.searchsorted(label[members], np.arange(k + 1))
    open_ = ks.open_components(indptr, q.indices, q.data, label, k)
    out = []
    for c in np.flatnonzero(~open_):
        a, b = int(comp_ptr[c]), int(comp_ptr[c + 1])
        out.append(np.arange(n) if b - a == n else np.sort(members[a:b]).astype(np.int64))
    out.sort(key=lambda cls: int(cls[0]))
    return out


@dataclass(frozen=True)
class SteadyState:
    """pi with the residual ||pi Q||_1 it satisfies and how it was found."""

    pi: np.ndarray
    residual: float
    method: str
    iterations: int


def power_iteration(
    q: sp.spmatrix, tol: float = 1e-10, max_iter: int = 1_000_000, x0: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Power iteration on the uniformised chain until ||pi Q||_1 < tol.

    Returns:
        (pi, iterations). Raises CtmcError when ``max_iter`` is exhausted.
    """
    a = q.T.tocsr()
    n = q.shape[0]
    lam = 1.02 * float(np.max(-q.diagonal(), initial=0.0))
    if lam == 0.0:
        raise CtmcError("the chain has no transitions")
    pi = np.full(n, 1.0 / n) if x0 is None else np.array(x0, dtype=float)
    pi /= pi.sum()
    for k in range(1, max_iter + 1):
        w = a @ pi
        if np.abs(w).sum() < tol:
            return pi, k - 1
        w *= 1.0 / lam
        pi += w
        if k % 64 == 0:
            pi /= pi.sum()  # rounding drift only; P is stochastic
    raise CtmcError(f"power iteration did not reach residual {tol} in {max_iter} iterations")


# BiCGSTAB gives up when its residual estimate has not halved in this many
# checks (4 iterations each); the Kanban runs halve it about every 7 iterations.
_STALL_CHECKS = 100


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """Inner product without BLAS: on a loaded machine OpenBLAS threads made
    ``a @ b`` 20x slower than this single-threaded loop (measured)."""
    return float(np.einsum("i,i->", a, b))


def _bicgstab(q: sp.spmatrix, tol: float, max_iter: int) -> tuple[np.ndarray | None, int]:
    """BiCGSTAB on Q^T x = 0, x_0 = 1, right Jacobi scaling.

    Returns:
        (x, iterations, converged); x is the last iterate normalised to sum 1
        (a warm start for power iteration when not converged), or None.
    """
    n = q.shape[0]
    a = q.T.tocsr()  # our own copy: modified in place below
    # Replace row 0 by e_0 (zeros stay stored): the system becomes nonsingular
    # for an irreducible chain (Stewart 1994, section 2.3).
    row0 = slice(a.indptr[0], a.indptr[1])
    a.data[row0] = np.where(a.indices[row0] == 0, 1.0, 0.0)
    d = -q.diagonal()
    d[0] = 1.0
    if np.any(d <= 0) or not np.any(a.indices[row0] == 0):
        return None, 0, False
    dinv = 1.0 / d
    # Right scaling B = A' D^-1 (solve B y = e_0, x = D^-1 y), in place, in blocks.
    for lo in range(0, a.data.size, 1 << 22):
        blk = slice(lo, lo + (1 << 22))
        a.data[blk] *= dinv[a.indices[blk]]
    b_mat = a
    # Start from the uniform distribution scaled to x_0 = 1: a dense initial
    # residual (r = e_0 would make r_hat . r vanish after one step).
    y = d * np.full(n, 1.0)
    r = -(b_mat @ y)
    r[0] += 1.0
    r_hat = r.copy()
    p = np.zeros(n)
    v = np.zeros(n)
    s = np.empty(n)
    rho = alpha = omega = 1.0

    target = 0.5 * tol
    progress = {"best": np.inf, "stalled": 0}  # checks since the estimate last halved

    def converged() -> np.ndarray | None:
        """The normalised iterate once its true residual is below tol.

        The recursive residual r drifts from the true one, so a small
        estimate is confirmed with one product by Q^T; if that fails the
        estimate's target is tightened and the iteration goes on."""
        nonlocal target
        x = dinv * y
        total = x.sum()
        if total <= 0:
            return None
        # Columns of Q^T sum to 0, so row 0 of A x is minus the sum of the others.
        est = (np.abs(r[1:]).sum() + abs(r[1:].sum())) / total
        if est < 0.5 * progress["best"]:
            progress["best"], progress["stalled"] = est, 0
        else:
            progress["stalled"] += 1
        if est >= target:
            return None
        x /= total
        if residual(q, x) < tol:
            return x
        target *= 0.1
        return None

    if (done := converged()) is not None:
        return done, 0, True

    def last() -> np.ndarray | None:
        x = dinv * y
        total = x.sum()
        return x / total if np.isfinite(total) and total > 0 else None

    for k in range(1, max_iter + 1):
        rho_new = _dot(r_hat, r)
        if rho_new == 0.0 or omega == 0.0:
            return last(), k, False
        beta = (rho_new / rho) * (alpha / omega)
        rho = rho_new
        p -= omega * v
        p *= beta
        p += r
        v = b_mat @ p
        denom = _dot(r_hat, v)
        if denom == 0.0:
            return last(), k, False
        alpha = rho / denom
        np.multiply(v, -alpha, out=s)
        s += r
        t = b_mat @ s
        tt = _dot(t, t)
        omega = _dot(t, s) / tt if tt > 0 else 0.0
        y += alpha * p
        y += omega * s
        np.multiply(t, -omega, out=r)
        r += s
        if (k % 4 == 0 or omega == 0.0) and (done := converged()) is not None:
            return done, k, True
        if progress["stalled"] > _STALL_CHECKS:
            return last(), k, False  # no progress: hand over to power iteration
    return last(), max_iter, False


def _sor(
    q: sp.spmatrix, tol: float, omega: float, max_sweeps: int
) -> tuple[np.ndarray | None, int, bool]:
    """SOR (Stewart 1994, section 3.3) with compiled sweeps on the transposed
    off-diagonal part of Q (values as codes when few are distinct,
    :mod:`backend.analysis.ctmc_sparse`).

    The true residual (it costs about a sweep) is checked after 10 sweeps,
    then after nine tenths of the sweeps its observed rate of decrease
    predicts are still needed (at most 40): a few checks in all, and the
    answer a sweep or two after the tolerance is met.
    Gives up (returns not converged) when the residual is not finite or has
    not halved in 100 sweeps: over-relaxation can diverge, and the caller
    then moves on to BiCGSTAB.
    """
    from backend.analysis import ctmc_sparse as ks

    q = sp.csr_matrix(q)
    n = q.shape[0]
    coded = ks.coded_transpose(q.indptr, q.indices, q.data, n, ks.MAX_CODES)
    if coded is not None and coded[1].size:
        a_ptr, a_idx, codes, table, d = coded
        a_val = np.empty(0)  # the codes stand for the values
    else:
        a_ptr, a_idx, a_val, d = ks.transpose_offdiagonal(
            q.indptr.astype(np.int64, copy=False), q.indices, q.data, n
        )
        codes, table = np.empty(0, dtype=np.uint16), np.empty(0)
    if np.any(d <= 0):
        return None, 0, False
    x = np.full(n, 1.0 / n)
    best, best_at, done, step = np.inf, 0, 0, 10
    prev = None
    while done < max_sweeps:
        ks.sor_sweeps(a_ptr, a_idx, a_val, codes, table, d, x, omega, step)
        done += step
        if not np.all(np.isfinite(x)):
            return None, done, False
        res = ks.residual_l1(a_ptr, a_idx, a_val, codes, table, d, x)
        if res < tol:
            return x, done, True
        if prev is not None and 0 < res < prev:
            per_sweep = (res / prev) ** (1.0 / step)
            wanted = np.log(tol / res) / np.log(per_sweep) if per_sweep < 1 else 10
            step = int(min(40, max(1, np.ceil(0.9 * wanted))))
        else:
            step = 10
        prev = res
        if res < 0.5 * best:
            best, best_at = res, done
        elif done - best_at >= 100:
            break
    return None, done, False


def steady_state(
    q: sp.spmatrix,
    tol: float = 1e-10,
    max_iter: int = 5_000,
    max_power: int = 2_000_000,
    omega: float = 1.2,
) -> SteadyState:
    """Stationary distribution of an irreducible CTMC, with its residual.

    SOR with relaxation ``omega`` first (compiled sweeps; at N = 5 of the
    Kanban GSPN 75 sweeps against 256 BiCGSTAB iterations of two products
    each), then BiCGSTAB (at most ``max_iter`` iterations) if SOR stalls or
    diverges, then power iteration from the clipped iterate. An answer is
    accepted only when the true residual is below ``tol`` and no entry is
    below -tol.

    Raises:
        CtmcError: when the solvers do not reach ``tol`` (never a silent answer).
    """
    n = q.shape[0]
    if n == 1:
        return SteadyState(np.ones(1), 0.0, "trivial", 0)
    if omega > 0:
        x, sweeps, ok = _sor(q, tol, omega, max_sweeps=max_iter)
        if ok and x is not None and x.min() >= -tol:
            x = np.clip(x, 0.0, None)
            x /= x.sum()
            res = residual(q, x)
            if res < tol:
                return SteadyState(x, res, f"sor(omega={omega:g})", sweeps)
    x, it, ok = _bicgstab(q, tol, max_iter)
    if ok and x is not None and x.min() >= -tol:
        x = np.clip(x, 0.0, None)
        x /= x.sum()
        res = residual(q, x)
        if res < tol:
            return SteadyState(x, res, "bicgstab", it)
    start = None if x is None else np.clip(x, 0.0, None)
    if start is not None and not start.sum() > 0:
        start = None
    pi, it_p = power_iteration(q, tol, max_iter=max_power, x0=start)
    return SteadyState(pi, residual(q, pi), "bicgstab+power", it + it_p)


def _poisson_window(lam_t: float, eps: float) -> tuple[int, np.ndarray]:
    """Left truncation point and Poisson(lam_t) weights covering 1 - eps of the mass
    (the truncation of Fox and Glynn 1988, with scipy's stable pmf)."""
    if lam_t == 0.0:
        return 0, np.ones(1)
    lo = int(poisson.ppf(eps / 2, lam_t))
    hi = int(poisson.isf(eps / 2, lam_t)) + 1
    w = poisson.pmf(np.arange(lo, hi + 1), lam_t)
    # Normalised as Fox and Glynn do: at large means the pmf values carry a
    # common relative error (the window summed to 1 - 3e-10 at lam t = 3e5).
    return lo, w / w.sum()


MAX_UNIFORMISATION_STEPS = 20_000_000


def transient(
    q: sp.spmatrix,
    p0: np.ndarray,
    times: Sequence[float],
    eps: float = 1e-12,
    max_steps: int = MAX_UNIFORMISATION_STEPS,
) -> np.ndarray:
    """p(t) = p0 exp(Q t) for each t by uniformisation (Jensen 1953; Stewart 1994, 8.3).

    The iteration v_{k+1} = v_k (I + Q / lam) stops early when v reaches a
    floating-point fixed point (an absorbing chain does once its transient
    mass has underflowed): every later iterate is then the same vector, so
    the remaining Poisson weights apply to it exactly and a deadline of 1e9 s
    costs no more than the settling does.

    Returns:
        (len(times), n) array; the truncation error of each row is below ``eps`` in l1.

    Raises:
        CtmcError: a time needs more than ``max_steps`` steps (lam t) and the
            chain has not settled by then (naming the time).
    """
    times = [float(t) for t in times]
    if any(t < 0 for t in times):
        raise CtmcError("a time is negative")
    n = q.shape[0]
    out = np.zeros((len(times), n))
    lam = 1.02 * float(np.max(-q.diagonal(), initial=0.0))
    if lam == 0.0:
        out[:] = p0
        return out
    a = q.T.tocsr()
    windows = [_poisson_window(lam * t, eps) for t in times]
    k_max = max(lo + w.size - 1 for lo, w in windows)
    v = np.array(p0, dtype=float)
    for k in range(k_max + 1):
        for i, (lo, w) in enumerate(windows):
            if lo <= k < lo + w.size:
                out[i] += w[k - lo] * v
        nxt = v + (a @ v) / lam
        if np.array_equal(nxt, v):
            for i, (lo, w) in enumerate(windows):
                out[i] += w[max(k + 1 - lo, 0) :].sum() * v
            break
        if k >= max_steps:
            t = max(times)
            raise CtmcError(
                f"time {t:g}: P(t) needs about {lam * t:.3g} uniformisation steps "
                f"(max rate {lam / 1.02:.3g} x t) and the chain has not settled after "
                f"{max_steps:,}"
            )
        v = nxt
    return out


@dataclass(frozen=True)
class Absorption:
    """Where and when a chain started from p0 is absorbed.

    Attributes:
        probability: {label: P(absorbed in that set of markings)}.
        mean_time: E[time to absorption in any absorbing marking]; inf when
            absorption is not certain.
    """

    probability: dict[str, float]
    mean_time: float


def absorption(q: sp.spmatrix, p0: np.ndarray, targets: dict[str, np.ndarray]) -> Absorption:
    """Absorption probabilities and mean time to absorption (Kulkarni 1995, 6.5).

    ``targets`` maps labels to index arrays of absorbing states (rows of Q
    equal to 0). With T the states that can reach a target, h_S solves
    (-Q_TT) h_S = Q_TS 1 and the mean time tau solves (-Q_TT) tau = 1.
    """
    n = q.shape[0]
    absorbing = np.zeros(n, dtype=bool)
    for idx in targets.values():
        absorbing[idx] = True
    q = sp.csr_matrix(q)
    rows_nonzero = np.diff(q.indptr) > 0
    if np.any(rows_nonzero[absorbing]):
        raise CtmcError("a target state is not absorbing")
    # States that can reach some target (reverse reachability).
    can = absorbing.copy()
    rev = q.T.tocsr()
    frontier = np.flatnonzero(absorbing)
    while frontier.size:
        nxt = np.unique(rev[frontier].indices)
        nxt = nxt[~can[nxt]]
        can[nxt] = True
        frontier = nxt
    trans = np.flatnonzero(can & ~absorbing)
    prob: dict[str, float] = {}
    p0 = np.asarray(p0, dtype=float)
    if trans.size == 0:
        for label, idx in targets.items():
            prob[label] = float(p0[idx].sum())
        certain = bool(np.isclose(sum(prob.values()), 1.0))
        return Absorption(prob, 0.0 if certain else float("inf"))
    m = (-q[trans][:, trans]).tocsc()
    lu = splu(m)
    for label, idx in targets.items():
        rhs = np.asarray(q[trans][:, idx].sum(axis=1)).ravel()
        h = lu.solve(rhs)
        prob[label] = float(p0[trans] @ h + p0[idx].sum())
    total = sum(prob.values())
    if total < 1.0 - 1e-9:
        return Absorption(prob, float("inf"))
    tau = lu.solve(np.ones(trans.size))
    return Absorption(prob, float(p0[trans] @ tau))
