"""An integer basis of the P- or T-flows of a large net, by sparse exact elimination.

A P-flow is any integer y with y^T C = 0, a T-flow any x with C x = 0
(Murata 1989, sec. V: S- and T-invariants; signs are free, unlike a
semiflow's). The Farkas table of :mod:`backend.analysis.invariants` lists
the *minimal semiflows*, but its rows are as long as the net and their
number can grow exponentially, so on big nets tools fall back to a
generating set of the flow space instead (TINA's ``struct`` prints "flow
bases" for P and T; GreatSPN and LoLA bound their invariant enumeration).

This module solves the sparse homogeneous system A z = 0 (A = C^T for
P-flows, one equation per transition; A = C for T-flows, one per place) by
Gauss-Jordan elimination over the integers, fraction-free (Bareiss 1968:
``a_rv * s - a_sv * r`` and a division by the row's gcd, so every
coefficient stays an exact Python int). Rows are dictionaries of their
nonzero entries, and each variable keeps the set of rows it occurs in, so a
step costs the entries it touches: on a ring or a chain every step touches
two rows of two entries and the whole elimination is linear. The pivot is
picked greedily (the shortest row first, in it the variable occurring in
the fewest rows: Markowitz 1957's rule of least fill-in). When the
entries held exceed a budget the elimination gives up (``None``): the
caller then says the flows were not computed.

After the elimination every row reads ``a_s z_{piv(s)} + sum_f c_sf z_f = 0``
over the *free* variables f alone. The basis has one vector per free
variable: ``z_f = L``, ``z_{piv(s)} = -c_sf L / a_s`` for every row s that
holds f, L the least multiple that keeps all entries integral, divided by
the gcd and signed so that its first entry is positive. Its vectors are
linearly independent (each is the only one with a nonzero on its own free
variable) and there are n - rank(A) of them, so they span the whole flow
space over the rationals. A vector whose entries are all >= 0 is a
semiflow (not always of minimal support).

The pivot variables of the P-problem are also the places whose counts
determine every reachable marking (each free place f is fixed by its basis
vector: y . m = y . m0 with y_f != 0 and every other entry on pivots),
which is what the reachability keys of :mod:`backend.analysis.statespace_keys`
need.
"""

from __future__ import annotations

import heapq
import itertools
import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from backend.petri.compiled import CompiledNet, Csr

# Largest number of row entries the elimination may hold at once. A Python
# dict entry costs ~100 bytes, so this is a few hundred MiB at worst.
DEFAULT_MAX_ENTRIES = 2_000_000


@dataclass(frozen=True)
class FlowBasis:
    """An integer basis of the flows of a net.

    Attributes:
        kind: "P" (y^T C = 0) or "T" (C x = 0).
        vectors: one per free variable, as {element index: nonzero coefficient},
            keys ascending, coefficients of gcd 1, first coefficient positive;
            the tuple is sorted by support (ascending element indices).
        pivots: sorted indices of the pivot (determined) variables; their
            number is rank(C).
    """

    kind: Literal["P", "T"]
    vectors: tuple[dict[int, int], ...]
    pivots: np.ndarray

    @property
    def semiflows(self) -> tuple[dict[int, int], ...]:
        """The basis vectors whose coefficients are all positive."""
        return tuple(v for v in self.vectors if all(c > 0 for c in v.values()))


def integer_kernel_basis(
    rows: Csr, n_vars: int, max_entries: int = DEFAULT_MAX_ENTRIES
) -> tuple[list[dict[int, int]], list[int]] | None:
    """An integer basis of {z : A z = 0} for the sparse integer matrix A.

    Args:
        rows: A in CSR form, one row per equation, ``index`` the variables.
        n_vars: the number of variables (columns of A).
        max_entries: the most row entries the elimination may hold at once.

    Returns:
        ``(vectors, pivots)``: the basis vectors (one per free variable, as
        described in the module docstring, unsorted) and the pivot
        variables in elimination order; None when ``max_entries`` was exceeded.

    >>> import numpy as np
    >>> # z0 - z1 = 0, z1 - z2 = 0 over three variables: the kernel is (1, 1, 1)
    >>> a = Csr(np.array([0, 2, 4]), np.array([0, 1, 1, 2]), np.array([1, -1, 1, -1]))
    >>> integer_kernel_basis(a, 3)
    ([{0: 1, 1: 1, 2: 1}], [0, 2])
    """
    ptr, idx, val = rows.ptr.tolist(), rows.index.tolist(), rows.value.tolist()
    eqs: list[dict[int, int]] = []
    occurs: list[set[int]] = [set() for _ in range(n_vars)]
    for a, b in itertools.pairwise(ptr):
        row = {v: c for v, c in zip(idx[a:b], val[a:b], strict=True) if c}
        if row:
            for v in row:
                occurs[v].add(len(eqs))
            eqs.append(row)
    held = sum(len(r) for r in eqs)
    if held > max_entries:
        return None
    pivot_of = [-1] * len(eqs)
    is_pivot = [False] * n_vars
    order: list[int] = []
    heap = [(len(r), i) for i, r in enumerate(eqs)]
    heapq.heapify(heap)
    while heap:
        size, r = heapq.heappop(heap)
        row = eqs[r]
        if pivot_of[r] >= 0 or not row:
            continue
        if size != len(row):  # stale entry: the row changed since it was pushed
            heapq.heappush(heap, (len(row), r))
            continue
        v = min(row, key=lambda u: (len(occurs[u]), u))
        a_rv = row[v]
        for s in sorted(occurs[v] - {r}):
            other = eqs[s]
            a_sv = other[v]
            g = math.gcd(a_rv, a_sv)
            f_s, f_r = a_rv // g, a_sv // g
            before = len(other)
            if f_s != 1:
                for u in other:
                    other[u] *= f_s
            for u, c in row.items():
                new = other.get(u, 0) - f_r * c
                if new:
                    if u not in other:
                        occurs[u].add(s)
                    other[u] = new
                elif u in other:
                    del other[u]
                    occurs[u].discard(s)
            g = math.gcd(*other.values()) if other else 1
            if g > 1:
                for u in other:
                    other[u] //= g
            held += len(other) - before
            if held > max_entries:
                return None
            if pivot_of[s] < 0 and other:
                heapq.heappush(heap, (len(other), s))
        pivot_of[r] = v
        is_pivot[v] = True
        order.append(v)
    vectors: list[dict[int, int]] = []
    for f in range(n_vars):
        if is_pivot[f]:
            continue
        holders = sorted(occurs[f])  # every nonempty row is a pivot row by now
        scale = 1
        for s in holders:
            a_s = eqs[s][pivot_of[s]]
            scale = math.lcm(scale, abs(a_s) // math.gcd(a_s, eqs[s][f]))
        vec = {f: scale}
        for s in holders:
            vec[pivot_of[s]] = -eqs[s][f] * scale // eqs[s][pivot_of[s]]
        g = math.gcd(*vec.values())
        sign = 1 if vec[min(vec)] > 0 else -1
        vectors.append({k: sign * c // g for k, c in sorted(vec.items())})
    return vectors, order


def p_flow_basis(net: CompiledNet, max_entries: int = DEFAULT_MAX_ENTRIES) -> FlowBasis | None:
    """A basis of the P-flows, y^T C = 0 (one equation per transition: its column of C)."""
    return _cached("P", net, max_entries, lambda: net.delta, net.n_places)


def t_flow_basis(net: CompiledNet, max_entries: int = DEFAULT_MAX_ENTRIES) -> FlowBasis | None:
    """A basis of the T-flows, C x = 0 (one equation per place: its row of C)."""
    return _cached(
        "T", net, max_entries, lambda: _transpose(net.delta, net.n_places), net.n_transitions
    )


# (net, kind, budget) -> basis: the report and the reachability keys ask for
# the same P-basis of the same immutable net.
_CACHE: weakref.WeakKeyDictionary[CompiledNet, dict[tuple[str, int], FlowBasis | None]] = (
    weakref.WeakKeyDictionary()
)


def _cached(
    kind: Literal["P", "T"],
    net: CompiledNet,
    max_entries: int,
    rows: Callable[[], Csr],
    n_vars: int,
) -> FlowBasis | None:
    per_net = _CACHE.setdefault(net, {})
    key = (kind, max_entries)
    if key not in per_net:
        per_net[key] = _basis(kind, rows(), n_vars, max_entries)
    return per_net[key]


def _basis(kind: Literal["P", "T"], rows: Csr, n_vars: int, max_entries: int) -> FlowBasis | None:
    found = integer_kernel_basis(rows, n_vars, max_entries)
    if found is None:
        return None
    vectors, order = found
    vectors.sort(key=lambda v: tuple(v))
    pivots = np.array(sorted(order), dtype=np.int64)
    return FlowBasis(kind, tuple(vectors), pivots)


def _transpose(rel: Csr, n_cols: int) -> Csr:
    """The CSR of the transpose of ``rel`` (``n_cols`` columns), linear in its entries."""
    order = np.argsort(rel.index, kind="stable")
    ptr = np.zeros(n_cols + 1, dtype=np.int64)
    np.cumsum(np.bincount(rel.index, minlength=n_cols), out=ptr[1:])
    return Csr(ptr, rel.rows[order].astype(np.int32), rel.value[order])
