"""Behavioural properties read off a reachability graph (Murata 1989, sec. IV).

All functions take a :class:`~backend.analysis.reachability.StateSpace`.
Strongly connected components come from an iterative Tarjan (Tarjan 1972)
in C (:mod:`backend.analysis.native`) with the per-transition liveness
facts in the same pass over the edges; without the C library, from
``scipy.sparse.csgraph.connected_components(connection="strong")`` (plain
Python on small graphs);
witnesses are paths in the BFS tree the search recorded, so they are
shortest firing sequences from m0.

Liveness on a finite reachability graph (Murata 1989, sec. IV-C, def. of
L0..L4):

* ``"dead"`` (L0): t labels no edge, it never fires.
* ``"L1"``: t labels some edge (it can fire at least once).
* ``"L3"``: t labels an edge inside a strongly connected component, i.e. an
  edge on a cycle, so some infinite run fires it infinitely often. On a
  finite graph L2 (fire k times for every k) coincides with L3: a path with
  more t-edges than the graph has edges repeats an edge, which closes a cycle
  through it.
* ``"live"`` (L4): t labels an edge inside every bottom (terminal) SCC. Every
  run ends up in some bottom SCC, and from any state of one that holds a
  t-edge, t can fire again; a bottom SCC without one (a deadlock, say) is a
  state from which t can never fire.

Home markings (Murata 1989, sec. IV-F, reversibility and home state): a
marking reachable from every reachable marking. On a finite graph these are
exactly the markings of the bottom SCC when there is only one, else none.
The net is reversible when m0 is a home marking.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from backend.analysis.reachability import StateSpace

if TYPE_CHECKING:
    import scipy.sparse

__all__ = [
    "IncompleteStateSpace",
    "dead_states",
    "home_states",
    "liveness_levels",
    "place_bounds",
    "reversibility",
    "shortest_path",
]


class IncompleteStateSpace(ValueError):
    """A property that needs the whole graph was asked of a partial one."""


@dataclass(frozen=True)
class _Components:
    label: np.ndarray  # (n_states,) SCC of each state
    n: int
    bottom: np.ndarray  # (n,) bool: no edge leaves the component
    # Per transition, from the C kernel when it ran: labels an edge, labels an
    # edge inside a component, number of bottom components with such an edge.
    facts: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


# Edge arrays are walked in slices of this many edges, so that temporaries
# stay a few tens of MiB even for graphs with 10**8 edges.
_CHUNK = 1 << 22
# Largest (bottom SCCs x transitions) boolean table liveness builds; beyond
# it, distinct (SCC, transition) codes are collected instead.
_TABLE_LIMIT = 50_000_000


def _edge_chunks(ss: StateSpace, label: np.ndarray):
    """Yield (slice, SCC of source, SCC of target, inner mask) per block of edges."""
    for a in range(0, ss.n_edges, _CHUNK):
        sl = slice(a, min(a + _CHUNK, ss.n_edges))
        ls = label[ss.src[sl]]
        ld = label[ss.dst[sl]]
        yield sl, ls, ld, ls == ld


# Graphs up to this many edges get their SCCs from the plain-Python Tarjan
# below (no scipy to import); larger ones from scipy's csgraph.
_SMALL_GRAPH = 50_000

_cache: weakref.WeakKeyDictionary[StateSpace, _Components] = weakref.WeakKeyDictionary()


def _require_complete(ss: StateSpace, what: str) -> None:
    if not ss.complete:
        raise IncompleteStateSpace(
            f"{what} needs the complete reachability graph; the search stopped at "
            f"{ss.n_states} states (raise max_states)"
        )


def _graph(ss: StateSpace) -> scipy.sparse.csr_array:  # scipy: imported when used
    """The graph as a CSR matrix whose data is a stride-0 view of ones.

    csgraph converts the data to float64 and ignores it for searches; a
    broadcast view keeps that from costing 8 bytes per edge. When the edges
    come sorted by source (as explore() makes them) dst is used as is. Only
    nets with two transitions of equal incidence can have parallel edges;
    those get a merged (canonical) matrix instead.
    """
    import scipy.sparse

    n = ss.n_states
    data = np.broadcast_to(np.float64(1.0), (ss.n_edges,))
    src, dst = ss.src, ss.dst
    if ss.n_edges and not bool(np.all(src[1:] >= src[:-1])):
        order = np.argsort(src, kind="stable")
        src, dst = src[order], dst[order]
    idx_t = np.int32 if ss.n_edges < 2**31 and n < 2**31 else np.int64
    indptr = np.zeros(n + 1, dtype=idx_t)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    deltas = ss.net.arc_pairs.delta
    if len(set(deltas)) < len(deltas):
        # Two transitions with the same column C[:, t] can give parallel edges,
        # and csgraph's strong components do not terminate on a CSR matrix
        # with duplicate entries (seen with scipy 1.17): merge them first.
        g = scipy.sparse.csr_array(
            (np.ones(ss.n_edges), dst.astype(idx_t), indptr.copy()), shape=(n, n)
        )
        g.sum_duplicates()
        return g
    return scipy.sparse.csr_array((data, dst.astype(idx_t, copy=False), indptr), shape=(n, n))


def _tarjan(ss: StateSpace) -> tuple[int, np.ndarray]:
    """Strongly connected components by Tarjan's algorithm (Tarjan 1972),
    iterative, in plain Python: (number of components, label of each state)."""
    n = ss.n_states
    succ: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(ss.src.tolist(), ss.dst.tolist(), strict=True):
        succ[a].append(b)
    index = [-1] * n
    low = [0] * n
    label = [-1] * n
    on_stack = [False] * n
    stack: list[int] = []
    counter = n_comp = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        work = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on_stack[v] = True
            else:
                w = succ[v][i - 1]
                low[v] = min(low[v], low[w])
            for k in range(i, len(succ[v])):
                w = succ[v][k]
                if index[w] < 0:
                    work.append((v, k + 1))
                    work.append((w, 0))
                    break
                if on_stack[w]:
                    low[v] = min(low[v], index[w])
            else:
                if low[v] == index[v]:
                    while True:
                        w = stack.pop()
                        on_stack[w] = False
                        label[w] = n_comp
                        if w == v:
                            break
                    n_comp += 1
    return n_comp, np.array(label, dtype=np.int32)


def sorted_edges(ss: StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(indptr, dst, transition)``: the graph in CSR form (int64 row
    pointers); explore() stores edges sorted by source already."""
    if ss.indptr is not None:  # before ss.src, which would expand them into an array
        return ss.indptr, ss.dst, ss.transition
    src, dst, tr = ss.src, ss.dst, ss.transition
    if ss.n_edges and not bool(np.all(src[1:] >= src[:-1])):
        order = np.argsort(src, kind="stable")
        src, dst, tr = src[order], dst[order], tr[order]
    from backend.analysis.native import csr_ptr

    return csr_ptr(src, ss.n_states), dst, tr


def _native_components(ss: StateSpace) -> _Components:
    """SCCs by the C iterative Tarjan, with the per-transition liveness facts."""
    from backend.analysis import native

    indptr, dst, tr = sorted_edges(ss)
    # A complete graph from explore(): every state is reachable from m0.
    comps = native.scc(ss.n_states, indptr, dst, rooted=ss.complete and ss.parent_edge is not None)
    bottom, fires, cyclic, per_t = native.liveness_facts(
        ss.n_states, ss.net.n_transitions, indptr, dst, tr, comps
    )
    return _Components(label=comps[1], n=comps[0], bottom=bottom, facts=(fires, cyclic, per_t))


def _components(ss: StateSpace) -> _Components:
    hit = _cache.get(ss)
    if hit is not None:
        return hit
    from backend.analysis.native import library

    if library() is not None and ss.n_states:
        comp = _native_components(ss)
        _cache[ss] = comp
        return comp
    if ss.n_edges <= _SMALL_GRAPH:
        n, label = _tarjan(ss)
    else:
        from scipy.sparse.csgraph import connected_components

        n, label = connected_components(_graph(ss), directed=True, connection="strong")
    label = label.astype(np.int32)
    bottom = np.ones(n, dtype=bool)
    for _, ls, _, inner in _edge_chunks(ss, label):
        bottom[ls[~inner]] = False
    comp = _Components(label=label, n=int(n), bottom=bottom)
    _cache[ss] = comp
    return comp


def place_bounds(ss: StateSpace) -> dict[str, int]:
    """Largest token count of each place over the reachable markings.

    On a partial state space (``complete`` False) these are lower bounds.
    """
    top = ss.place_maxima
    return {p: int(v) for p, v in zip(ss.net.place_ids, top, strict=True)}


def dead_states(ss: StateSpace) -> np.ndarray:
    """Indices of the reachable markings that enable no transition (deadlocks).

    On a partial state space only states whose successors were all explored
    are considered, so every index returned is a true deadlock.
    """
    if ss.indptr is not None:
        out_deg = np.diff(ss.indptr[: ss.expanded + 1])
    else:
        out_deg = np.bincount(ss.src, minlength=ss.n_states)[: ss.expanded]
    return np.flatnonzero(out_deg == 0)


def _parent_edges(ss: StateSpace) -> np.ndarray:
    if ss.parent_edge is not None:
        return ss.parent_edge
    # A StateSpace built elsewhere: recover a BFS tree with scipy.
    from scipy.sparse.csgraph import breadth_first_order

    _, pred = breadth_first_order(_graph(ss), 0, directed=True, return_predecessors=True)
    # Any edge pred[v] -> v will do; pick the first such edge in edge order.
    parent = np.full(ss.n_states, -1, dtype=np.int64)
    tree = pred[ss.dst] == ss.src
    e = np.flatnonzero(tree)
    first = np.unique(ss.dst[e], return_index=True)[1]
    parent[ss.dst[e[first]]] = e[first]
    return parent


def _edge_source(ss: StateSpace, e: int) -> int:
    """Source state of edge ``e`` (from the row pointers, when kept: no src array)."""
    if ss.indptr is not None:
        return int(np.searchsorted(ss.indptr, e, side="right")) - 1
    return int(ss.src[e])


def _path_to(ss: StateSpace, state: int) -> list[str]:
    parent = _parent_edges(ss)
    names = ss.net.transition_ids
    path: list[str] = []
    v = int(state)
    while v != 0:
        e = int(parent[v])
        path.append(names[int(ss.transition[e])])
        v = _edge_source(ss, e)
    path.reverse()
    return path


def shortest_path(ss: StateSpace, target_states: Iterable[int] | np.ndarray) -> list[str]:
    """Transition ids of a shortest firing sequence from m0 to the nearest target.

    Args:
        ss: the state space.
        target_states: state indices, or a boolean mask over the states.

    Returns:
        The transition ids in firing order (empty when m0 is a target).

    Raises:
        ValueError: no target state given, or an index out of range.
    """
    t = np.asarray(
        list(target_states) if not isinstance(target_states, np.ndarray) else target_states
    )
    if t.dtype == bool:
        if t.shape != (ss.n_states,):
            raise ValueError(f"target mask has shape {t.shape}, expected ({ss.n_states},)")
        t = np.flatnonzero(t)
    if t.size == 0:
        raise ValueError("no target state given")
    if t.min() < 0 or t.max() >= ss.n_states:
        raise ValueError(f"target state out of range 0..{ss.n_states - 1}")
    # States are numbered level by level, so the smallest index is nearest to m0;
    # a StateSpace built elsewhere falls back to true BFS distances.
    if ss.parent_edge is not None:
        return _path_to(ss, int(t.min()))
    from scipy.sparse.csgraph import breadth_first_order

    order = breadth_first_order(_graph(ss), 0, directed=True, return_predecessors=False)
    rank = np.full(ss.n_states, ss.n_states, dtype=np.int64)
    rank[order] = np.arange(order.size)
    best = t[np.argmin(rank[t])]
    if rank[best] == ss.n_states:
        raise ValueError("no target state is reachable from m0")
    return _path_to(ss, int(best))


def liveness_levels(ss: StateSpace) -> dict[str, str]:
    """Liveness level of every transition: ``"dead"``, ``"L1"``, ``"L3"`` or ``"live"``.

    See the module docstring for the definitions (Murata 1989, sec. IV-C).

    Raises:
        IncompleteStateSpace: ``ss`` is partial.
    """
    _require_complete(ss, "liveness")
    comp = _components(ss)
    if comp.facts is not None:
        fires, cyclic, per_t = comp.facts
        return _levels(ss, per_t == int(comp.bottom.sum()), cyclic, fires)
    n_t = ss.net.n_transitions
    n_bottom = int(comp.bottom.sum())
    b_rank = (np.cumsum(comp.bottom) - 1).astype(np.int64)  # bottom SCCs as 0..n_bottom-1
    fires = np.zeros(n_t, dtype=bool)
    cyclic = np.zeros(n_t, dtype=bool)
    # (bottom SCC, transition) pairs of the edges inside bottom SCCs: a table
    # when it is small (the usual case), else a list of distinct codes.
    table = np.zeros((n_bottom, n_t), dtype=bool) if n_bottom * n_t <= _TABLE_LIMIT else None
    pairs = []
    for sl, ls, _, inner in _edge_chunks(ss, comp.label):
        tr = ss.transition[sl].astype(np.intp)
        fires |= np.bincount(tr, minlength=n_t) > 0
        cyclic |= np.bincount(tr[inner], minlength=n_t) > 0
        e = np.flatnonzero(inner & comp.bottom[ls])
        if e.size and table is not None:
            table[b_rank[ls[e]], tr[e]] = True
        elif e.size:
            pairs.append(np.unique(b_rank[ls[e]] * n_t + tr[e]))
    # For each transition: in how many bottom SCCs does it label an edge?
    if table is not None:
        per_t = table.sum(axis=0)
    elif pairs:
        per_t = np.bincount(np.unique(np.concatenate(pairs)) % n_t, minlength=n_t)
    else:
        per_t = np.zeros(n_t, dtype=np.int64)
    return _levels(ss, per_t == n_bottom, cyclic, fires)


def _levels(
    ss: StateSpace, live: np.ndarray, cyclic: np.ndarray, fires: np.ndarray
) -> dict[str, str]:
    out = {}
    for j, name in enumerate(ss.net.transition_ids):
        if live[j]:
            out[name] = "live"
        elif cyclic[j]:
            out[name] = "L3"
        elif fires[j]:
            out[name] = "L1"
        else:
            out[name] = "dead"
    return out


def home_states(ss: StateSpace) -> np.ndarray:
    """Indices of the home markings (reachable from every reachable marking).

    Raises:
        IncompleteStateSpace: ``ss`` is partial.
    """
    _require_complete(ss, "home markings")
    comp = _components(ss)
    bottoms = np.flatnonzero(comp.bottom)
    if bottoms.size != 1:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(comp.label == bottoms[0])


def reversibility(ss: StateSpace) -> tuple[bool, int, list[str] | None]:
    """Whether m0 can be reached back from every reachable marking.

    Returns:
        ``(reversible, number of home markings, counterexample)``. The
        counterexample (None when reversible) is a shortest firing sequence
        from m0 into a bottom SCC that does not hold m0: such a marking cannot
        reach m0, since no edge leaves its SCC. One always exists when m0 is
        not a home marking (m0 then lies outside the unique bottom SCC, or
        there are several).

    Raises:
        IncompleteStateSpace: ``ss`` is partial.
    """
    _require_complete(ss, "reversibility")
    homes = home_states(ss)
    comp = _components(ss)
    if homes.size and comp.label[homes[0]] == comp.label[0]:
        return True, int(homes.size), None
    trapped = comp.bottom[comp.label] & (comp.label != comp.label[0])
    return False, int(homes.size), shortest_path(ss, trapped)
