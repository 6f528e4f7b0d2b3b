"""Minimal P- and T-semiflows by the Farkas algorithm.

A P-semiflow is y >= 0, y != 0, with y^T C = 0; a T-semiflow is x >= 0,
x != 0, with C x = 0, where C is the incidence matrix (Murata 1989, sec. V:
S- and T-invariants). A semiflow has *minimal support* when no other
semiflow's support is a proper subset of its support; the minimal-support
semiflow of a given support is unique up to a positive factor, and is
returned with integer coefficients of gcd 1.

Algorithm (Martinez and Silva 1982; Colom and Silva 1991): start from the
table [A | I], where A is C for P-semiflows (one row per place) or C^T for
T-semiflows. Eliminate the columns of A one by one: each row with a
positive entry in column j is combined with each row with a negative entry,
``|a_qj| row_p + a_pj row_q``, rows with a zero entry are kept, rows with a
nonzero entry are dropped. The rows kept after each step are the extreme
rays of the cone {y >= 0 : y^T A[:, eliminated] = 0}, which are exactly its
minimal-support elements. Only *adjacent* pairs are combined (the
combinatorial test of the double description method, Fukuda and Prodon
1996: no third row's support lies inside the union of the two supports), so
the table never holds a non-minimal row.

Two standard measures keep the table small: the next column is the one
that adds the fewest rows (``n_pos * n_neg - n_pos - n_neg``), and rows are
divided by the gcd of their coefficients at every step. Coefficients are
Python ints, so nothing overflows. When a step would leave more than
``max_rows`` rows, or its adjacency tests (pairs x table rows x 64-bit words
of a support) would exceed 50_000 x ``max_rows``, the elimination stops: the result is flagged incomplete
and holds the semiflows found so far (rows whose A part is already zero,
which are minimal-support semiflows of the net, though not all of them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError

DEFAULT_MAX_ROWS = 20_000
# Budget of one elimination step, in (pair, table row, 64-bit word) containment
# tests per allowed table row: 20_000 rows allow 1e9 tests, seconds of numpy work.
_WORK_PER_ROW = 50_000
_RANK_FILTER_WORK = 1_000_000


@dataclass(frozen=True)
class Semiflows:
    """Minimal-support semiflows of a net.

    Attributes:
        kind: "P" (place semiflows, y^T C = 0) or "T" (transition semiflows, C x = 0).
        semiflows: each a {place or transition id: positive coefficient},
            coefficients of gcd 1, keys in net order; the tuple is sorted by
            support (net order of the elements), then by coefficients.
        complete: False when ``max_rows`` stopped the elimination; the
            semiflows listed are then correct and minimal but some may be missing.
        notes: remarks, e.g. where the elimination stopped.
    """

    kind: Literal["P", "T"]
    semiflows: tuple[dict[str, int], ...]
    complete: bool
    notes: tuple[str, ...] = ()


def minimal_semiflows(
    matrix: np.ndarray | Sequence[Sequence[int]], max_rows: int = DEFAULT_MAX_ROWS
) -> tuple[list[tuple[int, ...]], bool]:
    """Minimal-support nonnegative integer solutions y of y^T A = 0.

    Args:
        matrix: the n x m integer matrix A; solutions have length n.
        max_rows: the largest table the elimination may build.

    Returns:
        ``(solutions, complete)``: the solutions as tuples of n Python ints
        with gcd 1, sorted by support then coefficients; ``complete`` is
        False when ``max_rows`` stopped the elimination.

    >>> minimal_semiflows([[1], [-1], [0]])
    ([(1, 1, 0), (0, 0, 1)], True)
    """
    a = np.asarray(matrix, dtype=np.int64)
    if a.ndim != 2:
        raise ValueError(f"expected a 2-d matrix, got shape {a.shape}")
    n, m = a.shape
    if max_rows < 1:
        raise NetError("max_rows", f"must be at least 1, got {max_rows}")
    # A row: (A part as a list of ints, I part as a list of ints, support mask).
    rows: list[tuple[list[int], list[int], int]] = [
        ([int(v) for v in a[i]], [int(i == k) for k in range(n)], 1 << i) for i in range(n)
    ]
    remaining = set(range(m))
    eliminated: list[int] = []
    complete = True
    # Positive and negative entries per column of the table, kept up to date
    # as rows leave and join (recounting the whole table per step is cubic
    # on long chains such as a ring).
    n_pos = [0] * m
    n_neg = [0] * m
    for r in rows:
        _count_signs(r[0], n_pos, n_neg, 1)
    while remaining:
        j = _cheapest_column(n_pos, n_neg, remaining)
        remaining.discard(j)
        eliminated.append(j)
        keep = [r for r in rows if r[0][j] == 0]
        pos = [r for r in rows if r[0][j] > 0]
        neg = [r for r in rows if r[0][j] < 0]
        for r in pos + neg:
            _count_signs(r[0], n_pos, n_neg, -1)
        if not pos or not neg:
            rows = keep
            continue
        n_words = max(1, (n + 63) // 64)
        if len(pos) * len(neg) * len(rows) * n_words > _WORK_PER_ROW * max_rows:
            # The adjacency tests alone would cost too much; such a step
            # would also very likely overflow max_rows.
            complete = False
            remaining.add(j)
            break
        # The rank filter only pays off on big steps (an SVD per step).
        big = len(pos) * len(neg) * len(rows) > _RANK_FILTER_WORK
        widest = max(r[2].bit_count() for r in pos) + max(r[2].bit_count() for r in neg)
        useful = min(n, len(eliminated)) + 1 < widest  # rank <= both dimensions
        max_support = _rank(a[:, eliminated]) + 1 if big and useful else n
        candidates = _minimal_pairs(keep, pos, neg, n, max_support)
        if len(keep) + len(candidates) > max_rows:
            complete = False
            remaining.add(j)
            break
        for p, q in candidates:
            rows_p, rows_q = pos[p], neg[q]
            f_p, f_q = -rows_q[0][j], rows_p[0][j]
            y = [f_p * u + f_q * v for u, v in zip(rows_p[1], rows_q[1], strict=True)]
            c = [f_p * u + f_q * v for u, v in zip(rows_p[0], rows_q[0], strict=True)]
            g = math.gcd(*y)
            keep.append(([v // g for v in c], [v // g for v in y], rows_p[2] | rows_q[2]))
            _count_signs(keep[-1][0], n_pos, n_neg, 1)
        rows = keep
    done = [tuple(r[1]) for r in rows if not any(r[0][k] for k in remaining)]
    done.sort(key=lambda y: (tuple(i for i, v in enumerate(y) if v), y))
    return done, complete


def _rank(b: np.ndarray) -> int:
    """Rank of a small-integer matrix. The tolerance is far below any
    nonzero singular value such matrices have in practice; erring high would
    only weaken the support-size filter it feeds, never drop a semiflow."""
    return int(np.linalg.matrix_rank(b.astype(np.float64), tol=1e-8))


def _count_signs(row: list[int], n_pos: list[int], n_neg: list[int], by: int) -> None:
    """Add ``by`` to the positive or negative count of every nonzero column of ``row``."""
    for k, v in enumerate(row):
        if v > 0:
            n_pos[k] += by
        elif v < 0:
            n_neg[k] += by


def _cheapest_column(n_pos: list[int], n_neg: list[int], remaining: set[int]) -> int:
    """The column whose elimination adds the fewest rows (ties: lowest index)."""
    return min(sorted(remaining), key=lambda j: n_pos[j] * n_neg[j] - n_pos[j] - n_neg[j])


def _minimal_pairs(
    keep: list[tuple[list[int], list[int], int]],
    pos: list[tuple[list[int], list[int], int]],
    neg: list[tuple[list[int], list[int], int]],
    n: int,
    max_support: int,
) -> list[tuple[int, int]]:
    """Pairs (p, q) that combine into an extreme ray of the next cone.

    A pair whose combined support exceeds ``max_support`` is skipped at
    once: a minimal-support y of {y >= 0 : y^T B = 0} has
    |supp y| = rank(B restricted to supp y) + 1 <= rank(B) + 1.

    The combinatorial adjacency test of the double description method
    (Fukuda and Prodon 1996, the combinatorial test): rows p and q of the current table are
    adjacent when no third row of the table has a support contained in
    supp(p) | supp(q). Combining exactly the adjacent pairs yields every
    minimal support of the next table and nothing else, so no later
    filtering is needed. One pair is kept per combined support (two minimal
    rows with equal supports are proportional).

    Supports are bit masks packed into uint64 words, so that the containment
    test runs on whole blocks of pairs at once.
    """
    n_words = max(1, (n + 63) // 64)
    table = _pack([r[2] for r in keep + pos + neg], n_words)  # (W, R)
    negs = _pack([r[2] for r in neg], n_words)  # (W, |neg|)
    block = max(1, _BLOCK_ELEMENTS // max(1, table.shape[1]))
    seen: set[int] = set()
    chosen: list[tuple[int, int]] = []
    for p, rp in enumerate(pos):
        mp = _pack([rp[2]], n_words)[:, 0]
        unions = negs | mp[:, None]  # (W, |neg|)
        sizes = np.bitwise_count(unions).sum(axis=0)
        candidates = np.flatnonzero(sizes <= max_support)
        for start in range(0, len(candidates), block):
            qs = candidates[start : start + block]
            union = unions[:, qs]  # (W, b)
            inside = np.ones((len(qs), table.shape[1]), dtype=bool)
            for w in range(n_words):
                inside &= (table[w][None, :] & ~union[w][:, None]) == 0
            # rows p and q themselves always lie inside their union
            for q in qs[inside.sum(axis=1) == 2].tolist():
                mask = rp[2] | neg[q][2]
                if mask not in seen:
                    seen.add(mask)
                    chosen.append((p, q))
    return chosen


_BLOCK_ELEMENTS = 1 << 22


def _pack(masks: list[int], n_words: int) -> np.ndarray:
    """Bit masks as an (n_words, len(masks)) uint64 array, low word first."""
    low = (1 << 64) - 1
    out = np.empty((n_words, len(masks)), dtype=np.uint64)
    for w in range(n_words):
        out[w] = [(mask >> (64 * w)) & low for mask in masks]
    return out


def _as_dicts(ids: tuple[str, ...], vectors: list[tuple[int, ...]]) -> tuple[dict[str, int], ...]:
    return tuple({ids[i]: v for i, v in enumerate(y) if v} for y in vectors)


def p_semiflows(net: CompiledNet, max_rows: int = DEFAULT_MAX_ROWS) -> Semiflows:
    """Minimal P-semiflows: y >= 0 with y^T C = 0 (Murata 1989, sec. V, S-invariants).

    For every marking m reachable from m0, y . m = y . m0 (token conservation
    weighted by y), whatever the firing sequence.
    """
    vectors, complete = minimal_semiflows(net.incidence, max_rows)
    return _result("P", net.place_ids, vectors, complete, max_rows)


def t_semiflows(net: CompiledNet, max_rows: int = DEFAULT_MAX_ROWS) -> Semiflows:
    """Minimal T-semiflows: x >= 0 with C x = 0 (Murata 1989, sec. V, T-invariants).

    Firing a sequence whose Parikh vector is x from m returns the net to m.
    """
    vectors, complete = minimal_semiflows(net.incidence.T, max_rows)
    return _result("T", net.transition_ids, vectors, complete, max_rows)


def _result(
    kind: Literal["P", "T"],
    ids: tuple[str, ...],
    vectors: list[tuple[int, ...]],
    complete: bool,
    max_rows: int,
) -> Semiflows:
    notes = ()
    if not complete:
        notes = (
            f"the Farkas elimination stopped (table limit max_rows={max_rows}): the "
            f"{kind}-semiflows listed are minimal, but others may be missing",
        )
    return Semiflows(kind, _as_dicts(ids, vectors), complete, notes)


def covered_by_p_semiflows(net: CompiledNet, semiflows: Semiflows | None = None) -> bool:
    """True when every place lies in the support of some P-semiflow.

    The sum of the semiflows is then a y > 0 with y^T C = 0 (the net is
    *conservative*, Murata 1989, sec. V), so y . m = y . m0 for every
    reachable m and m(p) <= y . m0 / y(p): the net is bounded for *every*
    initial marking (structurally bounded). Inhibitor arcs and capacities
    only remove firings, so the conclusion carries over to such nets.

    False means coverage was not shown: structural boundedness may still
    hold (it only needs y > 0 with y^T C <= 0), and on an incomplete
    ``semiflows`` some semiflows may be missing.
    """
    found = semiflows if semiflows is not None else p_semiflows(net)
    if found.kind != "P":
        raise ValueError("covered_by_p_semiflows needs P-semiflows, got T-semiflows")
    covered = {p for y in found.semiflows for p in y}
    return covered >= set(net.place_ids)


def place_bounds_from_p_semiflows(
    net: CompiledNet, semiflows: Semiflows | None = None
) -> dict[str, int]:
    """Structural bound of every place covered by a P-semiflow:
    m(p) <= min over semiflows y with y(p) > 0 of floor(y . m0 / y(p))
    (Murata 1989, sec. V). Places covered by no semiflow are left out.
    """
    found = semiflows if semiflows is not None else p_semiflows(net)
    if found.kind != "P":
        raise ValueError("place_bounds_from_p_semiflows needs P-semiflows, got T-semiflows")
    m0 = {p: int(v) for p, v in zip(net.place_ids, net.m0, strict=True)}
    bounds: dict[str, int] = {}
    for y in found.semiflows:
        total = sum(c * m0[p] for p, c in y.items())
        for p, c in y.items():
            b = total // c
            if p not in bounds or b < bounds[p]:
                bounds[p] = b
    return {p: bounds[p] for p in net.place_ids if p in bounds}


def has_positive_p_invariant(net: CompiledNet) -> bool:
    """Whether some y >= 1 satisfies y^T C = 0, by linear programming on the
    sparse incidence (scipy's HiGHS), for nets too large for the Farkas table.

    Such a y exists exactly when every place lies in the support of some
    P-semiflow (a nonnegative invariant is a nonnegative combination of the
    minimal semiflows), so the answer equals :func:`covered_by_p_semiflows`
    and means the net is structurally bounded (Murata 1989, sec. V).
    """
    import scipy.sparse
    from scipy.optimize import linprog

    if net.n_places == 0:
        return False
    d = net.delta
    # Rows of A_eq are transitions: sum_p C[p, t] y_p = 0.
    a_eq = scipy.sparse.csr_array(
        (d.value.astype(float), d.index, d.ptr), shape=(net.n_transitions, net.n_places)
    )
    res = linprog(
        np.ones(net.n_places),
        A_eq=a_eq,
        b_eq=np.zeros(net.n_transitions),
        bounds=(1, None),
        method="highs",
    )
    return bool(res.status == 0)
