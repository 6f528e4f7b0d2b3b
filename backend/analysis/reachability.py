"""The reachability graph of a P/T net, built by a vectorised breadth-first search.

The reachability graph has one node per marking reachable from m0 and one
edge m --t--> m' per enabled transition t with m' = m + C[:, t] (Murata 1989,
sec. IV-A and eq. (6)). The search runs level by level: for the whole
frontier at once it computes which transitions are enabled (one numpy pass
per transition over the columns its arcs touch), packs every successor into
an exact bit-packed key (:mod:`backend.analysis.statespace_keys`) by adding
the packed incidence column to the parent's key, dedupes the keys with a
sort (:mod:`backend.analysis.statespace_sort`) and looks them up in the
sorted runs of visited keys with ``np.searchsorted``. A level is expanded in
batches of at most ~10**6 edges, which bounds the temporaries. No Python code
runs per state or per edge; the Python loops are per level, batch and
transition.

States are numbered in discovery order, level by level, so state indices grow
with BFS depth and ``parent_edge`` gives a shortest-path tree from m0. Edges
are stored sorted by source state (then transition): ``dst`` with the
cumulative out-degrees is the graph's CSR form.

>>> from backend.petri.net import PetriNet, Place, Transition, Arc
>>> net = PetriNet(places=[Place(id="a", initial_tokens=1), Place(id="b")],
...                transitions=[Transition(id="go"), Transition(id="back")],
...                arcs=[Arc(source="a", target="go"), Arc(source="go", target="b"),
...                      Arc(source="b", target="back"), Arc(source="back", target="a")])
>>> ss = explore(CompiledNet.from_net(net))
>>> ss.n_states, ss.n_edges, ss.complete
(2, 2, True)
>>> ss.marking(1)
Marking({b: 1})
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from backend.analysis.statespace_keys import KeyCodec, key_places
from backend.analysis.statespace_limit import StateLimitReached
from backend.analysis.statespace_sort import group_keys
from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking

__all__ = ["StateLimitReached", "StateSpace", "explore", "find_state"]

_DTYPES = (np.uint8, np.uint16, np.uint32, np.uint64)
_BATCH_EDGES = 1 << 20  # edges expanded at once: bounds the temporaries


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A (possibly partial) reachability graph.

    Attributes:
        net: the compiled net it belongs to.
        markings: (n_states, n_places) token counts, in the smallest unsigned
            dtype that holds them; row 0 is m0.
        src, dst: (n_edges,) int32 state indices of each edge. Edges are
            sorted by src (then by transition), so ``dst`` with the running
            out-degree sum is the graph in CSR form.
        transition: (n_edges,) transition index of each edge.
        complete: False when ``max_states`` stopped the search.
        parent_edge: (n_states,) int64 index of the edge through which each
            state was first reached (-1 for m0); these edges form a BFS tree.
        n_expanded: states ``0 .. n_expanded-1`` have all their successors
            recorded (equals n_states when complete).
    """

    net: CompiledNet
    markings: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    transition: np.ndarray
    complete: bool
    parent_edge: np.ndarray | None = field(default=None, repr=False)
    n_expanded: int | None = None

    @property
    def n_states(self) -> int:
        return int(self.markings.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.src.shape[0])

    @property
    def expanded(self) -> int:
        return self.n_states if self.n_expanded is None else self.n_expanded

    def marking(self, i: int) -> Marking:
        """The name-keyed marking of state ``i``."""
        return self.net.marking_from_vector(self.markings[i])


def find_state(ss: StateSpace, marking: Marking | np.ndarray) -> int | None:
    """Index of ``marking`` in ``ss``, or None when it is not among its states."""
    if isinstance(marking, Marking):
        if any(p not in ss.net.place_index for p in marking):
            return None
        v = ss.net.marking_vector(marking)
    else:
        v = np.asarray(marking)
    if v.shape != (ss.net.n_places,) or (v < 0).any():
        return None
    hits = np.flatnonzero(np.all(ss.markings == v, axis=1))
    return int(hits[0]) if hits.size else None


@dataclass
class _Arcs:
    """Per-transition arc lists, precomputed once (place index, number)."""

    pre: list[list[tuple[int, int]]]
    inhibit: list[list[tuple[int, int]]]
    cap_limit: list[list[tuple[int, int]]]  # m(p) <= limit keeps the capacity
    grow: list[list[tuple[int, int]]]  # places the transition adds tokens to

    @classmethod
    def of(cls, net: CompiledNet) -> _Arcs:
        a = net.arc_pairs
        grow = [[(p, d) for p, d in row if d > 0] for row in a.delta]
        return cls(list(a.pre), list(a.inhibit), list(a.cap), grow)


def _enabled_rows(
    f: np.ndarray, arcs: _Arcs, t: int, cache: dict[tuple[int, int, int], np.ndarray]
) -> np.ndarray | None:
    """Column indices of the frontier ``f`` (n_places, k) where t is enabled; None = all.

    ``cache`` keeps the per-place comparisons of this level, which several
    transitions share (a fork is input to four transitions of the philosophers).
    """
    tests = []
    for kind, lst in ((0, arcs.pre[t]), (1, arcs.inhibit[t]), (2, arcs.cap_limit[t])):
        for p, w in lst:
            m = cache.get((kind, p, w))
            if m is None:
                m = f[p] >= w if kind == 0 else (f[p] < w if kind == 1 else f[p] <= w)
                cache[(kind, p, w)] = m
            tests.append(m)
    if not tests:
        return None
    if len(tests) == 1:
        return np.flatnonzero(tests[0])
    mask = np.logical_and(tests[0], tests[1])
    for m in tests[2:]:
        np.logical_and(mask, m, out=mask)
    return np.flatnonzero(mask)


def _dtype_for(v: int) -> np.dtype:
    for dt in _DTYPES:
        if v <= np.iinfo(dt).max:
            return np.dtype(dt)
    raise OverflowError(f"token count {v} does not fit in 64 bits")


class _SortedRun:
    """One sorted array of keys with the state index of each."""

    def __init__(self, keys: np.ndarray, ids: np.ndarray) -> None:
        self.keys = keys
        self.ids = ids

    @classmethod
    def of(cls, keys: np.ndarray, ids: np.ndarray) -> _SortedRun:
        order = np.argsort(keys, kind="stable")
        return cls(keys[order], ids[order].astype(np.int32))

    def find(self, sorted_keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Insertion positions of ``sorted_keys`` and a mask of those present."""
        pos = np.searchsorted(self.keys, sorted_keys)
        if self.keys.size == 0:
            return pos, np.zeros(sorted_keys.size, dtype=bool)
        hit = self.keys[np.minimum(pos, self.keys.size - 1)]
        if hit.dtype.kind == "V":
            n_words = hit.dtype.itemsize // 8
            found = np.all(
                hit.view(np.uint64).reshape(-1, n_words)
                == sorted_keys.view(np.uint64).reshape(-1, n_words),
                axis=1,
            )
        else:
            found = hit == sorted_keys
        return pos, found

    def merged(self, keys: np.ndarray, ids: np.ndarray) -> _SortedRun:
        """This run with sorted ``keys`` (absent from it) merged in."""
        pos, _ = self.find(keys)
        n, k = self.keys.size, keys.size
        at = pos + np.arange(k)
        out = np.empty(n + k, dtype=self.keys.dtype)
        out_ids = np.empty(n + k, dtype=np.int32)
        old = np.ones(n + k, dtype=bool)
        old[at] = False
        out[at] = keys
        out[old] = self.keys
        out_ids[at] = ids
        out_ids[old] = self.ids
        return _SortedRun(out, out_ids)


class _Visited:
    """Keys of all states found so far, with their state indices.

    Two sorted runs, a large one and a small one that takes the new keys of
    each level (a two-level log-structured merge, O'Neil et al. 1996): merging
    every level into one array would cost O(visited) per level, quadratic on
    thin, deep state spaces with a handful of new states per level. The small
    run is folded into the large one when it outgrows 2 sqrt(visited) (and a
    floor), so the merges cost O(n^1.5) in all and each level O(sqrt n).
    """

    SMALL_FLOOR = 256

    def __init__(self, keys: np.ndarray, ids: np.ndarray) -> None:
        self.big = _SortedRun.of(keys, ids)
        self.small = _SortedRun(keys[:0].copy(), np.empty(0, dtype=np.int32))

    @property
    def size(self) -> int:
        return self.big.keys.size + self.small.keys.size

    def find(self, sorted_keys: np.ndarray) -> np.ndarray:
        """State index of each of ``sorted_keys``, -1 where it is new."""
        ids = np.full(sorted_keys.size, -1, dtype=np.int32)
        for run in (self.big, self.small):
            if run.keys.size:
                pos, found = run.find(sorted_keys)
                ids[found] = run.ids[pos[found]]
        return ids

    def add(self, sorted_keys: np.ndarray, ids: np.ndarray) -> None:
        """Add sorted keys known to be absent, with their state indices."""
        self.small = self.small.merged(sorted_keys, ids)
        limit = max(self.SMALL_FLOOR, 2 * int(np.sqrt(self.size)))
        if self.small.keys.size > limit:
            self.big = self.big.merged(self.small.keys, self.small.ids)
            self.small = _SortedRun(self.small.keys[:0].copy(), np.empty(0, dtype=np.int32))


def explore(
    net: CompiledNet,
    max_states: int = 5_000_000,
    progress: Callable[[int, int], None] | None = None,
    on_limit: Literal["raise", "partial"] = "partial",
) -> StateSpace:
    """Build the reachability graph of ``net`` from its initial marking.

    Args:
        net: the compiled net (inhibitor arcs and the strict capacity rule are honoured).
        max_states: stop once this many markings are found; the result then
            holds exactly ``max_states`` states and ``complete`` is False.
        progress: called after every BFS level as ``progress(n_states, n_edges)``.
        on_limit: ``"partial"`` returns the partial graph, ``"raise"`` raises
            :class:`StateLimitReached` carrying it in ``.partial``.

    Returns:
        The :class:`StateSpace`.

    Raises:
        ValueError: ``max_states`` < 1 or ``on_limit`` unknown.
        StateLimitReached: the limit was hit and ``on_limit == "raise"``.
    """
    if not 1 <= int(max_states) < 2**31:
        raise ValueError(f"max_states must be between 1 and 2**31 - 1, got {max_states}")
    if on_limit not in ("raise", "partial"):
        raise ValueError(f"on_limit must be 'raise' or 'partial', got {on_limit!r}")
    max_states = int(max_states)
    n_p, n_t = net.n_places, net.n_transitions
    c = np.asarray(net.incidence, dtype=np.int64)
    arcs = _Arcs.of(net)
    m0 = np.asarray(net.m0, dtype=np.int64)
    t_dtype = np.int16 if n_t < 2**15 else np.int32

    dtype = _dtype_for(int(m0.max()) if n_p else 0)
    codec = KeyCodec.initial(key_places(net), m0)
    deltas = [codec.delta(c[:, t]) for t in range(n_t)]

    # The frontier is kept twice: by place (rows contiguous) for the per-place
    # enabling tests, and by state (rows contiguous) for gathering parents.
    f_rows = m0.astype(dtype).reshape(1, n_p)
    frontier = _by_place(f_rows)
    f_keys = codec.encode(frontier)
    f_ids = np.zeros(1, dtype=np.int32)
    visited = _Visited(f_keys, f_ids)
    # Results grow in place (realloc), so no second copy of them is ever held.
    mk = _Buffer(dtype, n_p)
    mk.append(f_rows)
    src_buf, dst_buf = _Buffer(np.int32), _Buffer(np.int32)
    tr_buf, parent_buf = _Buffer(t_dtype), _Buffer(np.int64)
    parent_buf.append(np.full(1, -1, dtype=np.int64))
    n_states, n_edges = 1, 0
    n_expanded = 0
    complete = True

    while frontier.shape[1]:
        k = frontier.shape[1]
        fmax = frontier.max(axis=1).astype(np.int64)
        enabled: list[tuple[int, np.ndarray]] = []
        need: dict[int, int] = {}
        cache: dict[tuple[int, int, int], np.ndarray] = {}
        dtype_max = int(np.iinfo(dtype).max)
        for t in range(n_t):
            idx = _enabled_rows(frontier, arcs, t, cache)
            if idx is None:
                idx = np.arange(k)
            if idx.size == 0:
                continue
            enabled.append((t, idx))
            for p, inc in arcs.grow[t]:
                limit = min(codec.max_value.get(p, dtype_max), dtype_max)
                if fmax[p] + inc > limit:
                    v = int(frontier[p, idx].max()) + inc
                    if v > limit:
                        need[p] = max(need.get(p, 0), v)
        del cache
        if need:
            # Widen before generating keys, so every successor fits its fields.
            top = max(need.values())
            if top > np.iinfo(dtype).max:
                dtype = _dtype_for(2 * top)
                frontier = frontier.astype(dtype)
                f_rows = f_rows.astype(dtype)
                mk.astype(dtype)
            wider = codec.widened(need)
            if wider.n_words != codec.n_words or not np.array_equal(wider.widths, codec.widths):
                codec = wider
                deltas = [codec.delta(c[:, t]) for t in range(n_t)]
                f_keys = codec.encode(frontier)
                all_keys = _encode_rows(codec, mk.a[: mk.n])
                visited = _Visited(all_keys, np.arange(n_states, dtype=np.int32))

        if not enabled:
            n_expanded = n_states
            break
        # Expand the level in batches of rows holding at most `cap` edges: the
        # edge index then packs beside the key in one word (statespace_sort),
        # and temporaries stay bounded. States found by one batch are in the
        # visited set before the next batch looks its successors up.
        cap = _BATCH_EDGES
        if codec.n_words == 1 and codec.key_bits + 16 <= 64:
            cap = min(cap, 1 << (64 - codec.key_bits))
        deg = np.zeros(k, dtype=np.int64)
        for _, idx in enabled:
            deg[idx] += 1
        cum = np.cumsum(deg)
        bounds = [0]
        while bounds[-1] < k:
            base = cum[bounds[-1] - 1] if bounds[-1] else 0
            nxt = int(np.searchsorted(cum, base + cap, side="right"))
            bounds.append(min(k, max(nxt, bounds[-1] + 1)))
        f_base = int(f_ids[0])
        level_start = n_states
        new_rows_parts, new_keys_parts = [], []
        for r0, r1 in itertools.pairwise(bounds):
            batch = []
            for t, idx in enabled:
                lo, hi = np.searchsorted(idx, (r0, r1))
                if hi > lo:
                    batch.append((t, idx[lo:hi]))
            if not batch:
                continue
            rows, keys, edges, truncated = _expand_batch(
                f_rows,
                f_keys,
                batch,
                r0,
                r1,
                codec,
                deltas,
                visited,
                n_states,
                max_states - n_states,
                c,
                dtype,
                t_dtype,
            )
            src, dst, trs, rep_edges = edges
            parent_buf.append(n_edges + rep_edges)
            src_buf.append(src + f_base)
            dst_buf.append(dst)
            tr_buf.append(trs)
            n_edges += src.size
            new_rows_parts.append(rows)
            new_keys_parts.append(keys)
            mk.append(rows)
            n_states += rows.shape[0]
            if truncated:
                complete = False
                # Rows before this batch are fully expanded; the rest are not.
                n_expanded = f_base + r0
                break
        del enabled
        if not complete:
            if progress is not None:
                progress(n_states, n_edges)
            break
        n_expanded = level_start
        if new_rows_parts:
            f_rows = np.concatenate(new_rows_parts, axis=0)
            f_keys = np.concatenate(new_keys_parts)
        else:
            f_rows = f_rows[:0]
            f_keys = f_keys[:0]
        frontier = _by_place(f_rows)
        f_ids = np.arange(level_start, n_states, dtype=np.int32)
        if progress is not None:
            progress(n_states, n_edges)
    else:
        n_expanded = n_states

    del frontier, f_rows, f_keys, visited
    ss = StateSpace(
        net=net,
        markings=mk.take(),
        src=src_buf.take(),
        dst=dst_buf.take(),
        transition=tr_buf.take(),
        complete=complete,
        parent_edge=parent_buf.take(),
        n_expanded=n_expanded,
    )
    if not complete and on_limit == "raise":
        raise StateLimitReached(max_states, partial=ss)
    return ss


def _expand_batch(
    f_rows: np.ndarray,
    f_keys: np.ndarray,
    batch: list[tuple[int, np.ndarray]],
    r0: int,
    r1: int,
    codec: KeyCodec,
    deltas: list[np.ndarray],
    visited: _Visited,
    n_states: int,
    room: int,
    c: np.ndarray,
    dtype: np.dtype,
    t_dtype: type,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...], bool]:
    """Successors of frontier rows r0..r1-1 along the enabled (t, rows) pairs in ``batch``.

    New states get the indices n_states, n_states+1, ... (at most ``room`` of
    them) and are added to ``visited``.

    Returns:
        (the new markings as (n_new, n_places) rows, their keys, (src rows relative to the
        frontier, dst, transition, batch-local index of each new state's
        first edge), whether new states had to be dropped for lack of room).
    """
    sizes = np.array([idx.size for _, idx in batch], dtype=np.int64)
    par = np.concatenate([idx for _, idx in batch]).astype(np.int32)
    trs = np.repeat(np.array([t for t, _ in batch], dtype=t_dtype), sizes)
    if codec.n_words == 1:
        succ = np.empty(par.size, dtype=np.uint64)
        at = 0
        for t, idx in batch:
            np.add(f_keys[idx], deltas[t][0], out=succ[at : at + idx.size])
            at += idx.size
    else:
        succ = np.concatenate([codec.add(f_keys[idx], deltas[t]) for t, idx in batch])
    uniq, rep, spread = group_keys(succ, codec.key_bits)
    del succ
    ids = visited.find(uniq)
    found = ids >= 0
    new = np.flatnonzero(~found)
    truncated = new.size > room
    if truncated:
        new = new[:room]
        ids[~found] = -1
    ids[new] = n_states + np.arange(new.size, dtype=np.int32)
    dst = spread(ids)
    del spread
    # Reorder the edges from (transition, source) to (source, transition)
    # order with a counting sort, so that src is sorted and (indptr, dst) is
    # the graph's CSR form for the property algorithms.
    k = r1 - r0
    out_deg = np.bincount(par - r0, minlength=k)
    slot = np.zeros(k, dtype=np.int64)
    np.cumsum(out_deg[:-1], out=slot[1:])
    perm = np.empty(par.size, dtype=np.int64)
    at = 0
    for _, idx in batch:
        s_idx = slot[idx - r0]
        perm[at : at + idx.size] = s_idx
        slot[idx - r0] = s_idx + 1
        at += idx.size
    del par, slot
    dst_s = np.empty_like(dst)
    dst_s[perm] = dst
    trs_s = np.empty_like(trs)
    trs_s[perm] = trs
    rep_edges = perm[rep[new]]
    del perm, dst, trs
    par = np.repeat(np.arange(r0, r1, dtype=np.int32), out_deg)
    if truncated:
        # Drop edges to the states that did not fit; renumber the kept ones.
        keep = dst_s >= 0
        rep_edges = (np.cumsum(keep) - 1)[rep_edges]
        par, trs_s, dst_s = par[keep], trs_s[keep], dst_s[keep]
    # New states: parent column plus the incidence column, in wrapping
    # unsigned arithmetic (the true result is known to fit the dtype).
    c_wrap = (c.T % (1 << (8 * dtype.itemsize))).astype(dtype)
    new_rows = f_rows[par[rep_edges]] + c_wrap[trs_s[rep_edges]]
    keys = uniq[new]
    visited.add(keys, ids[new])
    return new_rows, keys, (par, dst_s, trs_s, rep_edges), truncated


def _by_place(rows: np.ndarray) -> np.ndarray:
    """(k, n_places) -> C-contiguous (n_places, k), transposed in cache-sized blocks
    (several times faster than numpy's plain transposing copy for large k)."""
    k = rows.shape[0]
    out = np.empty((rows.shape[1], k), dtype=rows.dtype)
    for a in range(0, k, 4096):
        out[:, a : a + 4096] = rows[a : a + 4096].T
    return out


class _Buffer:
    """A growing array (rows appended at the end) that resizes in place.

    ``ndarray.resize`` reallocates, which for large blocks moves pages
    (mremap) instead of copying them; growth by 1/4 keeps the over-allocation
    small, and :meth:`take` trims it.
    """

    def __init__(self, dtype: type | np.dtype, width: int | None = None) -> None:
        self.width = width
        self.n = 0
        self.a = np.empty(self._shape(1 << 12), dtype=dtype)

    def _shape(self, rows: int) -> tuple[int, ...]:
        return (rows,) if self.width is None else (rows, self.width)

    def append(self, x: np.ndarray) -> None:
        m = x.shape[0]
        if self.n + m > self.a.shape[0]:
            cap = max(self.n + m, self.a.shape[0] + self.a.shape[0] // 4)
            self.a.resize(self._shape(cap), refcheck=False)
        self.a[self.n : self.n + m] = x
        self.n += m

    def astype(self, dtype: np.dtype) -> None:
        self.a = self.a[: self.n].astype(dtype)

    def take(self) -> np.ndarray:
        self.a.resize(self._shape(self.n), refcheck=False)
        out, self.a = self.a, np.empty(self._shape(0), dtype=self.a.dtype)
        return out


def _encode_rows(codec: KeyCodec, rows: np.ndarray) -> np.ndarray:
    """Keys of markings given as (k, n_places) rows, in blocks."""
    parts = [
        codec.encode(_by_place(rows[a : a + (1 << 18)])) for a in range(0, rows.shape[0], 1 << 18)
    ]
    return np.concatenate(parts) if parts else codec.encode(_by_place(rows))
