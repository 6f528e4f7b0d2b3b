"""Reachability graph of a GSPN with tangible and vanishing markings.

A compiled breadth-first search (numba) over :class:`GspnModel` on the sparse
successor kernel of :class:`~backend.petri.compiled.CompiledNet` and the key
scheme of the reachability search (:mod:`backend.analysis.statespace_keys`,
the hash set of :mod:`backend.analysis.explore_numba`). A marking is
*vanishing* when an immediate transition is enabled (Ajmone Marsan et al.
1995, section 6.1); then only the enabled immediate transitions of the
highest priority fire, with probability weight / sum of weights. Otherwise
it is *tangible* and its enabled timed transitions (rate > 0) fire with
their rates (times the enabling degree under infinite-server semantics).

Markings are packed into 64-bit words, one bit field per place sized by the
largest count seen (widened on the fly and the stored keys re-encoded); a
successor key is the parent key plus the packed column C[:, t]. States are
numbered in discovery order and expanded in that order, so the edges of
state s are the slice ``ptr[s]:ptr[s+1]`` of flat arrays: the graph comes
out in compressed-row form, no sort and no source array needed.

A net whose transitions are all timed (rates > 0), searched without a stop
marking, has no vanishing marking: its graph is the plain reachability
graph, and :func:`explore` takes it from the reachability search of
:mod:`backend.analysis.reachability` (the C kernel), which numbers states
and orders edges the same way, and adds the rates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from backend.analysis.explore_numba import (
    INDEX_MASK,
    _hash,
    _overflows,
    _probe,
    _slot,
    rebuild_table,
)
from backend.analysis.gspn_model import GspnModel
from backend.analysis.reachability import StateSpace
from backend.analysis.reachability import explore as explore_reachable
from backend.analysis.statespace_keys import KeyCodec
from backend.analysis.statespace_limit import StateLimitReached

__all__ = ["GspnGraph", "StateLimitReached", "explore"]

# Kernel exit codes (as in explore_numba.bfs).
_DONE, _GROW, _WIDEN, _LIMIT = 0, 1, 2, 3
# States per block, and successors per block (bounds the block's buffers).
_BLOCK_STATES, _BLOCK_EDGES = 128, 1 << 12


@dataclass(frozen=True, eq=False)
class GspnGraph:
    """All reachable markings and the edges between them.

    Attributes:
        markings: (n, P) int8 (token counts below 128) or int32, in discovery
            (BFS) order; row 0 is m0.
        vanishing: bool (n,).
        ptr: int64 (n + 1,), the edges of state s are ``ptr[s]:ptr[s+1]``.
        dst: int32 (E,), the target state of each edge.
        value: float (E,), the rate (tangible source) or probability (vanishing source).
        transition: int16 or int32 (E,), the transition index of each edge.
    """

    model: GspnModel
    markings: np.ndarray
    vanishing: np.ndarray
    ptr: np.ndarray
    dst: np.ndarray
    value: np.ndarray
    transition: np.ndarray

    @property
    def n(self) -> int:
        return self.markings.shape[0]

    @cached_property
    def src(self) -> np.ndarray:
        """int32 (E,): the source state of each edge (sorted)."""
        return np.repeat(np.arange(self.n, dtype=np.int32), np.diff(self.ptr))


@njit(cache=True)
def _expand(
    keys,
    table,
    ptr,
    dst,
    value,
    trans,
    vanishing,
    counters,
    field_word,
    field_shift,
    field_max,
    pre_ptr,
    pre_idx,
    pre_w,
    inh_ptr,
    inh_idx,
    inh_w,
    cap_ptr,
    cap_idx,
    cap_lim,
    d_ptr,
    d_idx,
    d_val,
    dkey,
    timed,
    rate,
    infinite,
    weight,
    priority,
    stop,
    has_stop,
    max_states,
    need,
):
    """Expand states from ``counters[1]`` (head) until the queue is empty or a
    buffer is full; ``counters`` = [n_states, head, n_edges, spare].

    States are taken in blocks: first every successor key of the block is
    computed, then the hash slot of each is touched (independent loads the
    processor overlaps, where one probe after another waits for each cache
    miss in turn), then the keys are looked up and inserted in order, so the
    numbering is the plain BFS one.

    Returns DONE, GROW (buffers or the table need room for a block),
    WIDEN (``need[p]`` holds the count a field must hold) or LIMIT (more than
    ``max_states`` markings); on GROW and WIDEN nothing of the block at head
    has been written.
    """
    n, head, n_edges = counters[0], counters[1], counters[2]
    n_words = keys.shape[1]
    n_p = field_max.size
    n_t = pre_ptr.size - 1
    block = max(1, min(_BLOCK_STATES, _BLOCK_EDGES // max(n_t, 1)))
    mask = np.uint64(table.size - 1)
    m = np.zeros(n_p, dtype=np.int64)
    b_cnt = np.zeros(block + 1, dtype=np.int64)
    b_van = np.zeros(block, dtype=np.bool_)
    b_t = np.empty(block * n_t, dtype=np.int64)
    b_val = np.empty(block * n_t, dtype=np.float64)
    b_key = np.empty((block * n_t, n_words), dtype=np.uint64)
    b_hash = np.empty(block * n_t, dtype=np.uint64)
    touched = np.uint64(0)
    while head < n:
        stop_at = min(n, head + block)
        room = (stop_at - head) * n_t
        if (
            n + room > keys.shape[0]
            or n_edges + room > dst.size
            or 10 * (n + room) > 7 * table.size
        ):
            counters[0], counters[1], counters[2] = n, head, n_edges
            return _GROW
        # 1. Fire lists, values and successor keys of the block.
        k = 0
        widen = False
        for i in range(stop_at - head):
            s = head + i
            b_cnt[i] = k
            for p in range(n_p):
                m[p] = np.int64(
                    (keys[s, field_word[p]] >> field_shift[p]) & np.uint64(field_max[p])
                )
            stopped = False
            if has_stop:
                stopped = True
                for p in range(n_p):
                    if m[p] < stop[p]:
                        stopped = False
                        break
            is_van = False
            if not stopped:
                top = np.int64(0)
                for t in range(n_t):
                    if timed[t] and (is_van or rate[t] <= 0.0):
                        continue  # vanishing: immediate only; a zero-share exit never fires
                    # Written out here and in explore_numba.bfs: as one shared njit
                    # helper (inlined or not) this test made the search ~1.7x slower.
                    ok = True
                    for a in range(pre_ptr[t], pre_ptr[t + 1]):
                        if m[pre_idx[a]] < pre_w[a]:
                            ok = False
                            break
                    if ok:
                        for a in range(inh_ptr[t], inh_ptr[t + 1]):
                            if m[inh_idx[a]] >= inh_w[a]:
                                ok = False
                                break
                    if ok:
                        for a in range(cap_ptr[t], cap_ptr[t + 1]):
                            if m[cap_idx[a]] > cap_lim[a]:
                                ok = False
                                break
                    if not ok:
                        continue
                    if not timed[t]:
                        # An enabled immediate transition: the marking is vanishing
                        # and only its highest priority level fires.
                        if not is_van or priority[t] > top:
                            is_van = True
                            top = priority[t]
                            k = b_cnt[i]
                        elif priority[t] < top:
                            continue
                    b_t[k] = t
                    k += 1
            b_van[i] = is_van
            wsum = 0.0
            if is_van:
                for j in range(b_cnt[i], k):
                    wsum += weight[b_t[j]]
            for j in range(b_cnt[i], k):
                t = b_t[j]
                # A successor must fit its fields before anything is written.
                if _overflows(m, t, d_ptr, d_idx, d_val, field_max, need):
                    widen = True
                if is_van:
                    b_val[j] = weight[t] / wsum
                else:
                    val = rate[t]
                    if infinite[t]:
                        deg = np.int64(2**62)
                        for a in range(pre_ptr[t], pre_ptr[t + 1]):
                            q = m[pre_idx[a]] // pre_w[a]
                            if q < deg:
                                deg = q
                        val *= deg
                    b_val[j] = val
                for w in range(n_words):
                    b_key[j, w] = keys[s, w] + dkey[t, w]
        b_cnt[stop_at - head] = k
        if widen:
            counters[0], counters[1], counters[2] = n, head, n_edges
            return _WIDEN
        # 2. Touch every slot and the key it names first: the cache misses overlap.
        for j in range(k):
            hv = _hash(b_key, j, n_words)
            b_hash[j] = hv
            r = table[hv & mask]
            if r != 0:
                touched += keys[np.int64(r & INDEX_MASK) - 1, 0]
        # 3. Look up and insert in order.
        for i in range(stop_at - head):
            s = head + i
            for j in range(b_cnt[i], b_cnt[i + 1]):
                hv = b_hash[j]
                found, h = _probe(table, keys, b_key, j, hv, mask)
                if found < 0:
                    if n >= max_states:
                        counters[0], counters[1], counters[2] = n, s, n_edges
                        return _LIMIT
                    for w in range(n_words):
                        keys[n, w] = b_key[j, w]
                    table[h] = _slot(hv, n)
                    found = n
                    n += 1
                dst[n_edges] = found
                value[n_edges] = b_val[j]
                trans[n_edges] = b_t[j]
                n_edges += 1
            vanishing[s] = b_van[i]
            ptr[s + 1] = n_edges
        head = stop_at
    counters[0], counters[1], counters[2] = n, head, n_edges
    counters[3] = np.int64(touched & np.uint64(1))  # keeps the touching loads
    return _DONE


class _Search:
    """One run of :func:`_expand` with its growing buffers."""

    def __init__(self, model: GspnModel, max_states: int, stop: np.ndarray | None) -> None:
        net = model.net
        self.model = model
        self.max_states = max_states
        n_p = net.n_places
        self.codec = KeyCodec.initial(np.arange(n_p, dtype=np.int64), np.asarray(net.m0))
        self._layout()
        self.keys = np.zeros((1 << 12, self.codec.n_words), dtype=np.uint64)
        self.keys[0] = self._encode(np.asarray(net.m0, dtype=np.int64)[:, None])[0]
        self.table = np.zeros(1 << 13, dtype=np.uint64)
        rebuild_table(self.keys, 1, self.table)
        first = 1 << 14
        self.ptr = np.zeros(1 << 12, dtype=np.int64)
        self.vanishing = np.zeros(1 << 12, dtype=np.bool_)
        self.dst = np.zeros(first, dtype=np.int32)
        self.value = np.zeros(first, dtype=np.float64)
        self.trans = np.zeros(first, dtype=np.int16 if net.n_transitions < 2**15 else np.int32)
        self.counters = np.array([1, 0, 0, 0], dtype=np.int64)
        self.has_stop = stop is not None
        self.stop = np.zeros(n_p, np.int64) if stop is None else np.asarray(stop, np.int64)

    def _encode(self, cols: np.ndarray) -> np.ndarray:
        return self.codec.encode(cols).view(np.uint64).reshape(-1, self.codec.n_words)

    def _layout(self) -> None:
        """Field arrays of the current codec and the packed column of every transition."""
        c = self.codec
        net = self.model.net
        self.field_word = c.word.astype(np.int64)
        self.field_shift = c.shift.astype(np.uint64)
        self.field_max = np.array([c.max_value[p] for p in range(net.n_places)], dtype=np.int64)
        self.dkey = np.zeros((net.n_transitions, c.n_words), dtype=np.uint64)
        d = net.delta
        for t in range(net.n_transitions):
            col = np.zeros(net.n_places, dtype=np.int64)
            idx, val = d.row(t)
            col[idx] = val
            self.dkey[t] = c.delta(col)

    def _grow(self) -> None:
        n, _, n_edges = (int(x) for x in self.counters[:3])
        n_t = self.model.net.n_transitions
        # Room for one block of the kernel (see _expand).
        block = max(1, min(_BLOCK_STATES, _BLOCK_EDGES // max(n_t, 1))) * n_t
        room = n_edges + block + 1
        if room > self.dst.size:
            # Edges per state so far predict the rest: grow by half at least.
            size = max(room, self.dst.size + self.dst.size // 2)
            for name in ("dst", "value", "trans"):
                getattr(self, name).resize(size, refcheck=False)
        room = n + block + 16
        if room > self.keys.shape[0]:
            size = max(room, 2 * self.keys.shape[0])
            self.keys.resize((size, self.codec.n_words), refcheck=False)
            self.ptr.resize(size + 1, refcheck=False)
            self.vanishing.resize(size, refcheck=False)
        if 10 * room > 7 * self.table.size:
            size = self.table.size
            while 10 * room > 7 * size:
                size *= 2
            self.table = np.empty(0, dtype=np.uint64)  # free the old one first
            self.table = np.empty(size, dtype=np.uint64)
            rebuild_table(self.keys, n, self.table)

    def _widen(self, need: np.ndarray) -> None:
        n = int(self.counters[0])
        places = np.flatnonzero(need > self.field_max)
        rows = self.decode(n)
        self.codec = self.codec.widened({int(p): int(need[p]) for p in places})
        keys = np.zeros((max(self.keys.shape[0], n), self.codec.n_words), dtype=np.uint64)
        keys[:n] = self._encode(np.ascontiguousarray(rows.T))
        self.keys = keys
        self._layout()
        self.table = np.empty(self.table.size, dtype=np.uint64)
        rebuild_table(self.keys, n, self.table)

    def run(self) -> None:
        net, model = self.model.net, self.model
        pre, inh, cap, d = net.pre_csr, net.inhibit_csr, net.cap, net.delta
        i64 = np.int64
        arrays = [
            a.astype(i64) for rel in (pre, inh, cap, d) for a in (rel.ptr, rel.index, rel.value)
        ]
        rates = [
            np.ascontiguousarray(model.timed, dtype=np.bool_),
            np.ascontiguousarray(model.rate, dtype=np.float64),
            np.ascontiguousarray(model.infinite, dtype=np.bool_),
            np.ascontiguousarray(model.weight, dtype=np.float64),
            np.ascontiguousarray(model.priority, dtype=np.int64),
        ]
        while True:
            need = np.zeros(net.n_places, dtype=np.int64)
            code = _expand(
                self.keys,
                self.table,
                self.ptr,
                self.dst,
                self.value,
                self.trans,
                self.vanishing,
                self.counters,
                self.field_word,
                self.field_shift,
                self.field_max,
                *arrays,
                self.dkey,
                *rates,
                self.stop,
                self.has_stop,
                self.max_states,
                need,
            )
            if code == _DONE:
                return
            if code == _LIMIT:
                raise StateLimitReached(self.max_states)
            if code == _GROW:
                self._grow()
            else:
                self._widen(need)

    def decode(self, n: int) -> np.ndarray:
        """Markings (n, P) of states 0..n-1, int8 while every count is below 128."""
        small = int(self.field_max.max(initial=0)) < 128
        out = np.empty((n, self.model.net.n_places), dtype=np.int8 if small else np.int32)
        for p in range(out.shape[1]):
            field = self.keys[:n, self.field_word[p]] >> self.field_shift[p]
            out[:, p] = field & np.uint64(self.field_max[p])
        return out

    def graph(self) -> GspnGraph:
        n, _, n_edges = (int(x) for x in self.counters[:3])
        self.table = np.empty(0, dtype=np.uint64)  # free the hash set first
        markings = self.decode(n)
        self.keys = np.empty((0, 1), dtype=np.uint64)
        for name in ("dst", "value", "trans"):
            getattr(self, name).resize(n_edges, refcheck=False)
        self.ptr.resize(n + 1, refcheck=False)
        self.vanishing.resize(n, refcheck=False)
        return GspnGraph(
            self.model, markings, self.vanishing, self.ptr, self.dst, self.value, self.trans
        )


def explore(
    model: GspnModel,
    max_states: int | None = None,
    stop: np.ndarray | None = None,
) -> GspnGraph:
    """Breadth-first reachability graph of ``model`` from m0.

    Markings covering ``stop`` (a token vector) are not expanded: they are
    tangible and absorbing (task completion).

    A GSPN whose transitions are all timed with positive rates, searched
    without ``stop``, has no vanishing marking and fires every enabled
    transition: its graph is the plain reachability graph, so it is built by
    the reachability search (the C kernel when loaded), which numbers the
    states and orders the edges as this module's search does.

    Raises:
        StateLimitReached: when more than ``max_states`` markings are found.
    """
    limit = np.iinfo(np.int32).max - 1 if max_states is None else int(max_states)
    timed_only = bool(np.all(model.timed)) and bool(np.all(model.rate > 0))
    if stop is None and timed_only and 1 <= limit < 2**31:
        return _timed_graph(model, limit)
    search = _Search(model, limit, stop)
    search.run()
    return search.graph()


def _timed_graph(model: GspnModel, max_states: int) -> GspnGraph:
    """The graph of a GSPN without immediate or zero-rate transitions, from
    the reachability search, with each edge's rate."""
    from backend.analysis.native import csr_ptr

    net = model.net
    ss = explore_reachable(net, max_states=max_states)
    if not ss.complete:
        raise StateLimitReached(max_states)
    n = ss.n_states
    small = int(ss.place_maxima.max(initial=0)) < 128
    markings = ss.markings_as(np.int8 if small else np.int32)
    ptr = ss.indptr if ss.indptr is not None else csr_ptr(ss.src, n)
    trans = ss.transition.astype(np.int16 if net.n_transitions < 2**15 else np.int32, copy=False)
    value = _edge_rates(model, trans, ss, markings)
    vanishing = np.zeros(n, dtype=np.bool_)
    return GspnGraph(model, markings, vanishing, ptr, ss.dst, value, trans)


def _edge_rates(
    model: GspnModel, trans: np.ndarray, ss: StateSpace, markings: np.ndarray
) -> np.ndarray:
    """Each edge's rate, as :func:`_expand` gives it: its transition's rate,
    times the enabling degree in the source marking under infinite-server
    semantics (:meth:`GspnModel.timed_rates`, the edges grouped by transition)."""
    value = np.asarray(model.rate, dtype=np.float64)[trans]
    edges = np.flatnonzero(np.asarray(model.infinite)[trans])
    if not edges.size:
        return value
    src = ss.src
    edges = edges[np.argsort(trans[edges], kind="stable")]
    ts, starts = np.unique(trans[edges], return_index=True)
    ends = [*starts[1:].tolist(), edges.size]
    for t, a, b in zip(ts.tolist(), starts.tolist(), ends, strict=True):
        group = edges[a:b]
        value[group] = model.timed_rates(markings[src[group]], t)
    return value
