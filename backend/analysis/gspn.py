"""GSPN analysis: tangible reachability graph, CTMC, steady-state measures and
task reliability / completion time (paper section II.C).

Pipeline: :func:`~backend.analysis.gspn_model.build_model` resolves the
timing, :func:`~backend.analysis.gspn_space.explore` builds the reachability
graph, and :func:`tangible_ctmc` eliminates the vanishing markings: with the
rates R_TT, R_TV out of tangible markings and the switch probabilities P_VV,
P_VT out of vanishing ones, the tangible chain has the rates

    R = R_TT + R_TV (I - P_VV)^-1 P_VT          (Ajmone Marsan et al. 1995, eq. 6.4)

which is exact for vanishing loops that can be left. A closed class made only
of vanishing markings (a timeless trap) makes I - P_VV singular; it is
refused with :class:`TimelessTrap` naming its markings.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from pydantic import ConfigDict, Field
from scipy.sparse.linalg import splu

from backend.analysis.catalogue import GspnResult
from backend.analysis.ctmc import (
    CtmcError,
    absorption,
    closed_classes,
    generator,
    residual,
    steady_state,
    transient,
)
from backend.analysis.gspn_model import GspnError, GspnModel, build_model
from backend.analysis.gspn_space import GspnGraph, explore
from backend.petri.document import NetDocument

_SHOW = 8  # markings named in an error message


class TimelessTrap(GspnError):
    """A loop of vanishing markings that cannot be left."""


class NotErgodic(GspnError):
    """No unique steady state: absorbing markings or several closed classes."""


def format_marking(model: GspnModel, m: np.ndarray) -> str:
    """``{p1: 1, p3: 2}`` (places with tokens only)."""
    ids = model.net.place_ids
    return "{" + ", ".join(f"{ids[i]}: {int(m[i])}" for i in np.flatnonzero(m)) + "}"


def _name_markings(model: GspnModel, ms: np.ndarray) -> str:
    text = ", ".join(format_marking(model, m) for m in ms[:_SHOW])
    return text + (f" and {ms.shape[0] - _SHOW} more" if ms.shape[0] > _SHOW else "")


@dataclass(frozen=True, eq=False)
class TangibleCTMC:
    """The CTMC over tangible markings.

    Attributes:
        model: the GSPN.
        markings: (n_tangible, P) tangible markings; row i is state i of Q.
        Q: CSR generator.
        p0: initial distribution over tangible markings (m0 may be vanishing).
        n_vanishing: number of vanishing markings eliminated.
    """

    model: GspnModel
    markings: np.ndarray
    Q: sp.csr_matrix
    p0: np.ndarray
    n_vanishing: int
    _van_markings: np.ndarray = field(repr=False)
    _r_tv: sp.csr_matrix | None = field(repr=False)
    _lu: object | None = field(repr=False)
    _v_edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(repr=False)

    @property
    def n_tangible(self) -> int:
        return self.markings.shape[0]

    def throughput(self, pi: np.ndarray) -> np.ndarray:
        """Mean firings per second of every transition at the distribution pi.

        Timed t: sum_s pi_s rate_t(s). Immediate t: the expected visits to
        vanishing markings per unit time, x = (pi R_TV)(I - P_VV)^-1, times the
        switch probability of t (Ajmone Marsan et al. 1995, section 6.3).
        """
        model = self.model
        out = np.zeros(model.net.n_transitions)
        en = model.enabled(self.markings)
        for t in np.flatnonzero(model.timed & (model.rate > 0)):
            rows = np.flatnonzero(en[:, t])
            if rows.size:
                out[t] = float(pi[rows] @ model.timed_rates(self.markings[rows], t))
        if self._lu is not None and self._r_tv is not None and self._v_edges is not None:
            inflow = self._r_tv.T @ pi
            visits = self._lu.solve(inflow, trans="T")
            src, prob, tr = self._v_edges
            np.add.at(out, tr, visits[src] * prob)
        return out

    def mean_tokens(self, pi: np.ndarray) -> np.ndarray:
        """E[m(p)] per place (vanishing markings take zero time)."""
        return pi @ self.markings

    def stuck(self) -> np.ndarray:
        """Mask of the states whose generator row is empty.

        Either dead (no timed transition enabled) or *looping*: every firing
        comes back to the same marking (a timed self-loop, or a timed
        transition and then immediate ones back), so the self-loops cancel
        on the diagonal, yet time passes and transitions fire.
        """
        return np.diff(self.Q.indptr) == 0

    def dead(self) -> np.ndarray:
        """Mask of the dead states: an empty row and no timed transition enabled."""
        out = self.stuck()
        rows = np.flatnonzero(out)
        if rows.size:
            model = self.model
            live = model.timed & (model.rate > 0)
            out[rows] = ~model.enabled(self.markings[rows])[:, live].any(axis=1)
        return out


def tangible_ctmc(
    source: NetDocument | GspnModel,
    *,
    max_states: int | None = None,
    stop: Mapping[str, int] | None = None,
) -> TangibleCTMC:
    """Tangible CTMC of a GSPN (vanishing markings eliminated).

    Args:
        source: a net document (timing resolved by ``build_model``) or a model.
        max_states: limit on reachable markings (tangible + vanishing).
        stop: place -> tokens; markings covering it are made absorbing (their
            successors are not explored): task completion.

    Raises:
        TimelessTrap: naming the markings of a vanishing loop that cannot be left.
        StateLimitReached: more than ``max_states`` markings.
    """
    model = source if isinstance(source, GspnModel) else build_model(source)
    stop_vec = None
    if stop:
        stop_vec = np.zeros(model.net.n_places, dtype=np.int64)
        for p, k in stop.items():
            if p not in model.net.place_index:
                raise GspnError(f"place {p}", "no such place (in the success marking)")
            stop_vec[model.net.place_index[p]] = k
    g = explore(model, max_states=max_states, stop=stop_vec)
    return eliminate_vanishing(g)


def _tangible_generator(g: GspnGraph) -> sp.csr_matrix:
    """Q straight from the graph's compressed rows (every marking tangible)."""
    from backend.analysis.ctmc_sparse import assemble_generator

    indptr, indices, data = assemble_generator(g.ptr, g.dst, g.value, g.n)
    nnz = int(indptr[-1])
    indices, data = indices[:nnz], data[:nnz]  # full unless self-loops or duplicates
    if nnz < 2**31:
        indptr = indptr.astype(np.int32)
    q = sp.csr_matrix((g.n, g.n))
    q.indptr, q.indices, q.data = indptr, indices, data  # canonical: no checks, no copies
    q.has_sorted_indices = True
    q.has_canonical_format = True
    return q


def eliminate_vanishing(g: GspnGraph) -> TangibleCTMC:
    """Reduce a reachability graph to its tangible CTMC (module docstring)."""
    model = g.model
    van = g.vanishing
    n = g.n
    local = np.empty(n, dtype=np.int64)
    t_idx = np.flatnonzero(~van)
    v_idx = np.flatnonzero(van)
    local[t_idx] = np.arange(t_idx.size)
    local[v_idx] = np.arange(v_idx.size)
    n_t, n_v = t_idx.size, v_idx.size
    if n_v == 0:
        q = _tangible_generator(g)
        p0 = np.zeros(n_t)
        p0[0] = 1.0
        return TangibleCTMC(model, g.markings, q, p0, 0, g.markings[:0], None, None, None)
    from_v = van[g.src]
    to_v = van[g.dst]
    s_loc, d_loc = local[g.src], local[g.dst]

    def block(mask: np.ndarray, rows: int, cols: int) -> sp.csr_matrix:
        m = sp.csr_matrix((g.value[mask], (s_loc[mask], d_loc[mask])), shape=(rows, cols))
        m.sum_duplicates()
        return m

    r_tt = block(~from_v & ~to_v, n_t, n_t)
    r_tv = block(~from_v & to_v, n_t, n_v)
    p_vt = block(from_v & ~to_v, n_v, n_t)
    p_vv = block(from_v & to_v, n_v, n_v)
    # Timeless traps: closed classes of the vanishing graph with no exit to tangible markings.
    leaves = np.diff(p_vt.indptr) > 0
    for cls in closed_classes(p_vv):
        if not leaves[cls].any():
            ms = g.markings[v_idx[cls]]
            raise TimelessTrap(
                "vanishing markings " + _name_markings(model, ms),
                "form a loop of immediate transitions that cannot be left (timeless trap)",
            )
    lu = splu((sp.identity(n_v, format="csc") - p_vv).tocsc())
    cols = np.unique(p_vt.indices)
    # X = (I - P_VV)^-1 P_VT, solved on the nonzero columns in blocks.
    x_rows: list[np.ndarray] = []
    x_cols: list[np.ndarray] = []
    x_vals: list[np.ndarray] = []
    dense_pvt = p_vt.tocsc()
    for lo in range(0, cols.size, 256):
        cblock = cols[lo : lo + 256]
        rhs = dense_pvt[:, cblock].toarray()
        sol = lu.solve(rhs)
        sol[sol < 1e-15] = 0.0  # rounding noise: X is a probability matrix
        r, c = np.nonzero(sol)
        x_rows.append(r)
        x_cols.append(cblock[c])
        x_vals.append(sol[r, c])
    x = sp.csr_matrix(
        (np.concatenate(x_vals), (np.concatenate(x_rows), np.concatenate(x_cols))),
        shape=(n_v, n_t),
    )
    rates = (r_tt + r_tv @ x).tocoo()
    q = generator(rates.row, rates.col, rates.data, n_t)
    if van[0]:
        p0 = x[local[0]].toarray().ravel()
    else:
        p0 = np.zeros(n_t)
        p0[local[0]] = 1.0
    v_edges = (s_loc[from_v], g.value[from_v], g.transition[from_v])
    return TangibleCTMC(model, g.markings[t_idx], q, p0, n_v, g.markings[v_idx], r_tv, lu, v_edges)


class SteadyStateResult(GspnResult):
    """Steady-state measures of a GSPN: the published result plus ``pi``.

    The measures are the catalogue's :class:`GspnResult` fields (one
    definition for the CLI, the API and this solver); ``pi``, the stationary
    vector over the tangible markings, stays in Python and is not sent.
    """

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    pi: np.ndarray = Field(repr=False)


def _ergodic_class(ctmc: TangibleCTMC) -> np.ndarray:
    """States of the unique closed class, or NotErgodic naming the cause."""
    model = ctmc.model
    q = ctmc.Q
    # A looping marking (empty row, transitions enabled) is a closed class of
    # its own, with pi = 1 there if it is the only one: not absorbing.
    dead = np.flatnonzero(ctmc.dead())
    if dead.size:
        raise NotErgodic(
            "absorbing markings " + _name_markings(model, ctmc.markings[dead]),
            "have no timed transition enabled, so there is no steady state "
            "(a task that ends has a reliability and a completion time instead: "
            "the reliability analysis, rtm reliability)",
        )
    classes = closed_classes(q)
    if len(classes) > 1:
        reps = np.stack([ctmc.markings[c[0]] for c in classes])
        raise NotErgodic(
            f"{len(classes)} closed classes",
            "the chain is not irreducible; one marking of each: " + _name_markings(model, reps),
        )
    return classes[0]


def steady_state_measures(ctmc: TangibleCTMC, tol: float = 1e-10) -> SteadyStateResult:
    """Steady state pi (with residual), mean tokens per place, throughputs.

    A chain with one closed class and transient markings has a unique limit
    distribution too (zero on the transient markings); it is accepted.

    Raises:
        NotErgodic: absorbing markings or several closed classes (named).
        CtmcError: the solver did not reach ``tol``.
    """
    cls = _ergodic_class(ctmc)
    pi = np.zeros(ctmc.n_tangible)
    if cls.size == ctmc.n_tangible:
        sol = steady_state(ctmc.Q, tol=tol)
        pi = sol.pi
    else:
        sub = ctmc.Q[cls][:, cls].tocsr()
        sub = sub - sp.diags(np.asarray(sub.sum(axis=1)).ravel())
        sol = steady_state(sub.tocsr(), tol=tol)
        pi[cls] = sol.pi
    res = residual(ctmc.Q, pi)
    net = ctmc.model.net
    tokens = ctmc.mean_tokens(pi)
    thr = ctmc.throughput(pi)
    return SteadyStateResult(
        tangible_markings=ctmc.n_tangible,
        vanishing_markings=ctmc.n_vanishing,
        mean_tokens={p: float(tokens[i]) for i, p in enumerate(net.place_ids)},
        throughput={t: float(thr[j]) for j, t in enumerate(net.transition_ids)},
        residual=res,
        method=sol.method,
        iterations=sol.iterations,
        pi=pi,
    )


def analyze_steady_state(
    doc: NetDocument, *, max_states: int | None = None, tol: float = 1e-10
) -> SteadyStateResult:
    """Steady state of the GSPN of ``doc``: ``tangible_ctmc`` then the measures."""
    return steady_state_measures(tangible_ctmc(doc, max_states=max_states), tol=tol)


def transient_mean_tokens(ctmc: TangibleCTMC, times: Sequence[float]) -> list[dict[str, float]]:
    """E[m(p) at time t] for each t, by uniformisation from the initial distribution."""
    pt = transient(ctmc.Q, ctmc.p0, list(times))
    tokens = pt @ ctmc.markings
    ids = ctmc.model.net.place_ids
    return [{p: float(row[i]) for i, p in enumerate(ids)} for row in tokens]


@dataclass(frozen=True)
class ReliabilityResult:
    """Task reliability and completion time (paper II.C).

    Attributes:
        p_success: P(the task reaches its success marking).
        p_failure: P(it ends in another dead marking).
        mean_time: E[time to reach any absorbing marking] (inf when absorption
            is not certain, e.g. a live error-recovery loop).
        cdf: [(t, P(T <= t))] with T the time to absorption.
        cdf_success: [(t, P(success by time t))].
    """

    p_success: float
    p_failure: float
    mean_time: float
    cdf: list[tuple[float, float]]
    cdf_success: list[tuple[float, float]]
    tangible_markings: int
    vanishing_markings: int


def success_marking(doc: NetDocument, success: Mapping[str, int] | None) -> dict[str, int]:
    """The success condition: given places/tokens, else the interpretation's goal marking."""
    goal = dict(success) if success else dict(doc.interpretation.goal_marking or {})
    if not goal:
        raise GspnError(
            "success marking",
            "the net has no interpretation.goal_marking; give the success marking "
            "(parameter success {place: tokens}, rtm reliability --success PLACE=N)",
        )
    for p, k in goal.items():
        if k < 0:
            raise GspnError(f"success marking place {p}", f"token count {k} is negative")
    return goal


def analyze_reliability(
    doc: NetDocument,
    deadlines: Sequence[float] = (),
    *,
    success: Mapping[str, int] | None = None,
    reliability: Mapping[str, float] | None = None,
    policy: Mapping[str, Mapping[str, float]] | None = None,
    max_states: int | None = None,
) -> ReliabilityResult:
    """Reliability, mean completion time and P(T <= t) of a task.

    Success: the first marking that covers the success marking (made
    absorbing). Failure: any other dead tangible marking.

    Raises:
        GspnError: no success marking, bad deadlines, timeless trap.
    """
    for t in deadlines:
        if not (t >= 0 and np.isfinite(t)):
            raise GspnError(f"deadline {t}", "must be a finite time >= 0")
    goal = success_marking(doc, success)
    model = build_model(doc, reliability=reliability, policy=policy)
    ctmc = tangible_ctmc(model, max_states=max_states, stop=goal)
    return reliability_measures(ctmc, goal, deadlines)


def reliability_measures(
    ctmc: TangibleCTMC, goal: Mapping[str, int], deadlines: Sequence[float]
) -> ReliabilityResult:
    net = ctmc.model.net
    need = np.zeros(net.n_places, dtype=np.int64)
    for p, k in goal.items():
        need[net.place_index[p]] = k
    ok = np.all(ctmc.markings >= need, axis=1)
    # Success markings are absorbing by construction (not explored further);
    # another state with an empty row is a failure only if it is dead: a
    # looping one runs for ever (neither, mean time inf).
    succ_idx = np.flatnonzero(ok & ctmc.stuck())
    fail_idx = np.flatnonzero(~ok & ctmc.dead())
    dead = np.zeros(ctmc.n_tangible, dtype=bool)
    dead[succ_idx] = True
    dead[fail_idx] = True
    try:
        ab = absorption(ctmc.Q, ctmc.p0, {"success": succ_idx, "failure": fail_idx})
    except CtmcError as err:
        raise GspnError("reliability", str(err)) from None
    cdf: list[tuple[float, float]] = []
    cdf_s: list[tuple[float, float]] = []
    if deadlines:
        try:
            pt = transient(ctmc.Q, ctmc.p0, list(deadlines))
        except CtmcError as err:  # a deadline beyond the step budget: bad input
            raise GspnError("deadline", str(err)) from None
        for t, row in zip(deadlines, pt, strict=True):
            cdf.append((float(t), float(min(1.0, row[dead].sum()))))
            cdf_s.append((float(t), float(min(1.0, row[succ_idx].sum()))))

    def prob(x: float) -> float:
        return min(1.0, max(0.0, x))  # rounding of the linear solves only

    return ReliabilityResult(
        p_success=prob(ab.probability["success"]),
        p_failure=prob(ab.probability["failure"]),
        mean_time=ab.mean_time,
        cdf=cdf,
        cdf_success=cdf_s,
        tangible_markings=ctmc.n_tangible,
        vanishing_markings=ctmc.n_vanishing,
    )
