"""Compiled breadth-first reachability search (numba) on the sparse kernel.

The search is the one explicit model checkers run (LoLA, TAPAAL verifypn,
LTSmin): a FIFO queue of states, each marking packed into a few 64-bit words
(one bit field per place, sized by the largest count seen so far, so a safe
place takes one bit), an open-addressing hash set of the packed markings
(linear probing; Knuth 1998, sec. 6.4) and edges appended to flat arrays.

On a small net every transition is tested per state; on a large one only
those that can be enabled: the consumers of the marked places (the CSC of
``pre``) plus the transitions without inputs, so a state costs O(its marked
places' arcs), not O(T). A
successor key is the parent key plus the packed column C[:, t] (word-wise,
modulo 2**64; exact while every field holds its count). When a count would
outgrow its field the kernel stops before the state that needs it, the
layout widens (:meth:`KeyCodec.widened`), the stored keys are re-encoded and
the search resumes where it stopped.

States are numbered in discovery order, so state indices grow with BFS depth
and ``parent`` is a shortest-path tree; edges come out sorted by source
state, i.e. in CSR order. Kernels are compiled once and
cached on disk (``cache=True``), so a second process starts warm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.analysis.statespace_keys import KeyCodec
from backend.petri.compiled import CompiledNet

# Kernel exit codes.
DONE, GROW, WIDEN, LIMIT = 0, 1, 2, 3
SMALL_NET = 128  # transitions up to which every one is tested per state


@njit(cache=True, inline="always")
def _hash(keys: np.ndarray, row: int, n_words: int) -> np.uint64:
    h = np.uint64(0x9E3779B97F4A7C15)
    for w in range(n_words):
        x = keys[row, w] ^ h
        x ^= x >> np.uint64(33)
        x *= np.uint64(0xFF51AFD7ED558CCD)
        x ^= x >> np.uint64(33)
        x *= np.uint64(0xC4CEB9FE1A85EC53)
        x ^= x >> np.uint64(33)
        h = x
    return h


@njit(cache=True)
def rebuild_table(keys: np.ndarray, n: int, table: np.ndarray) -> None:
    """Insert states 0..n-1 into an empty ``table`` (rows a power of two).

    A slot holds the key words and, in the last column, the state index + 1
    (0 = empty): one probe reads one cache line, as in a table of keys.
    """
    table[:] = 0
    n_words = keys.shape[1]
    mask = np.uint64(table.shape[0] - 1)
    for s in range(n):
        h = _hash(keys, s, n_words) & mask
        while table[h, n_words] != 0:
            h = (h + np.uint64(1)) & mask
        for w in range(n_words):
            table[h, w] = keys[s, w]
        table[h, n_words] = s + 1


@njit(cache=True)
def bfs(
    keys,
    table,
    src,
    dst,
    trans,
    parent,
    counters,
    field_word,
    field_shift,
    field_max,
    word_ptr,
    word_places,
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
    cons_ptr,
    cons_t,
    free_t,
    max_states,
    bounds,
    need,
):
    """Expand states from ``counters[1]`` (head) until the queue is empty or a
    buffer is full; ``counters`` = [n_states, head, n_edges, max_total, widen place].

    Returns an exit code: DONE, GROW (a buffer or the table needs room; the
    state at ``head`` is not expanded yet), WIDEN (``need[p]`` holds the count
    a field must hold), LIMIT (``max_states`` met; ``head`` is the first state
    not fully expanded).
    """
    n, head, n_edges = counters[0], counters[1], counters[2]
    max_total = counters[3]
    n_words = keys.shape[1]
    n_p = bounds.size
    n_t = pre_ptr.size - 1
    mask = np.uint64(table.shape[0] - 1)
    m = np.zeros(n_p, dtype=np.int64)
    touched = np.empty(n_p, dtype=np.int64)
    stamp = np.full(n_t, -1, dtype=np.int64)
    cand = np.empty(n_t, dtype=np.int64)
    # Testing every transition beats gathering candidates on small nets.
    all_candidates = n_t <= SMALL_NET
    succ = np.empty((1, n_words), dtype=np.uint64)
    code = DONE
    while head < n:
        s = head
        # Decode the marked places of s (zero words are skipped).
        n_touched = 0
        total = 0
        for w in range(n_words):
            x = keys[s, w]
            if x == 0:
                continue
            for a in range(word_ptr[w], word_ptr[w + 1]):
                p = word_places[a]
                v = np.int64((x >> field_shift[p]) & np.uint64(field_max[p]))
                if v:
                    m[p] = v
                    touched[n_touched] = p
                    n_touched += 1
                    total += v
                    if v > bounds[p]:
                        bounds[p] = v
        if total > max_total:
            max_total = total
        # Candidates: every transition of a small net; otherwise the consumers
        # of the marked places and the input-free transitions.
        n_cand = 0
        if all_candidates:
            n_cand = n_t
        for i in range(n_touched if not all_candidates else 0):
            p = touched[i]
            for a in range(cons_ptr[p], cons_ptr[p + 1]):
                t = cons_t[a]
                if stamp[t] != s:
                    stamp[t] = s
                    cand[n_cand] = t
                    n_cand += 1
        for i in range(free_t.size if not all_candidates else 0):
            cand[n_cand] = free_t[i]
            n_cand += 1
        # Room for every candidate's edge and state, or hand back to grow.
        if (
            n + n_cand > keys.shape[0]
            or n_edges + n_cand > src.size
            or 10 * (n + n_cand) > 7 * table.shape[0]
        ):
            code = GROW
            for i in range(n_touched):
                m[touched[i]] = 0
            break
        n0, e0 = n, n_edges
        truncated = False
        widen = False
        for i in range(n_cand):
            t = i if all_candidates else cand[i]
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
            for a in range(d_ptr[t], d_ptr[t + 1]):
                p = d_idx[a]
                v = m[p] + d_val[a]
                if v > field_max[p]:
                    if v > need[p]:
                        need[p] = v
                    widen = True
            if widen:
                continue
            for w in range(n_words):
                succ[0, w] = keys[s, w] + dkey[t, w]
            h = _hash(succ, 0, n_words) & mask
            found = -1
            while True:
                r = table[h, n_words]
                if r == 0:
                    break
                same = True
                for w in range(n_words):
                    if table[h, w] != succ[0, w]:
                        same = False
                        break
                if same:
                    found = np.int64(r) - 1
                    break
                h = (h + np.uint64(1)) & mask
            if found < 0:
                if n >= max_states:
                    truncated = True
                    continue
                for w in range(n_words):
                    keys[n, w] = succ[0, w]
                    table[h, w] = succ[0, w]
                table[h, n_words] = n + 1
                parent[n] = n_edges
                found = n
                n += 1
            src[n_edges] = s
            dst[n_edges] = found
            trans[n_edges] = t
            n_edges += 1
        for i in range(n_touched):
            m[touched[i]] = 0
        if widen:
            # Undo this state's expansion; the caller widens, re-encodes
            # and rebuilds the table from the states before n0.
            n, n_edges = n0, e0
            code = WIDEN
            break
        head += 1
        if truncated:
            head -= 1
            code = LIMIT
            break
    counters[0], counters[1], counters[2], counters[3] = n, head, n_edges, max_total
    return code


class CompiledSearch:
    """One run of :func:`bfs` over a compiled net, with its growing buffers."""

    def __init__(self, net: CompiledNet, max_states: int, first_edges: int = 1 << 14) -> None:
        self.net = net
        self.max_states = max_states
        n_p = net.n_places
        self.codec = KeyCodec.initial(np.arange(n_p, dtype=np.int64), np.asarray(net.m0))
        self.keys = np.zeros((1 << 12, self.codec.n_words), dtype=np.uint64)
        self.keys[0] = self._encode(np.asarray(net.m0, dtype=np.int64)[:, None])[0]
        self.table = np.zeros((1 << 13, self.codec.n_words + 1), dtype=np.uint64)
        rebuild_table(self.keys, 1, self.table)
        t_dtype = np.int16 if net.n_transitions < 2**15 else np.int32
        self.src = np.zeros(first_edges, dtype=np.int32)
        self.dst = np.zeros(first_edges, dtype=np.int32)
        self.trans = np.zeros(first_edges, dtype=t_dtype)
        self.parent = np.full(1 << 12, -1, dtype=np.int64)
        self.bounds = np.asarray(net.m0, dtype=np.int64).copy()
        self.counters = np.array([1, 0, 0, int(np.sum(net.m0))], dtype=np.int64)
        free = np.flatnonzero(np.diff(net.pre_csr.ptr) == 0).astype(np.int64)
        self.free_t = free
        self._layout()

    def _encode(self, cols: np.ndarray) -> np.ndarray:
        words = self.codec.encode(cols)
        return words.view(np.uint64).reshape(-1, self.codec.n_words)

    def _layout(self) -> None:
        """Field arrays of the current codec and the packed column of every transition."""
        c = self.codec
        n_p = self.net.n_places
        self.field_word = c.word.astype(np.int64)
        self.field_shift = c.shift.astype(np.uint64)
        self.field_max = np.array([c.max_value[p] for p in range(n_p)], dtype=np.int64).reshape(n_p)
        order = np.argsort(self.field_word, kind="stable")
        self.word_places = order.astype(np.int64)
        self.word_ptr = np.zeros(c.n_words + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.field_word, minlength=c.n_words), out=self.word_ptr[1:])
        d = self.net.delta
        rows = d.rows
        acc = np.zeros((self.net.n_transitions, c.n_words), dtype=object)
        for t, p, v in zip(rows.tolist(), d.index.tolist(), d.value.tolist(), strict=True):
            acc[t, int(self.field_word[p])] += v << int(self.field_shift[p])
        self.dkey = (acc % (1 << 64)).astype(np.uint64) if acc.size else acc.astype(np.uint64)

    def _grow(self) -> None:
        n, _, n_edges, _ = (int(x) for x in self.counters[:4])
        room = n_edges + self.net.n_transitions + 1
        if room > self.src.size:
            size = max(room, self.src.size + self.src.size // 2)
            for name in ("src", "dst", "trans"):
                a = getattr(self, name)
                a.resize(size, refcheck=False)
        room = n + self.net.n_transitions + 16
        if room > self.keys.shape[0]:
            size = max(room, 2 * self.keys.shape[0])
            self.keys.resize((size, self.codec.n_words), refcheck=False)
            self.parent.resize(size, refcheck=False)
        if 10 * room > 7 * self.table.shape[0]:
            size = self.table.shape[0]
            while 10 * room > 7 * size:
                size *= 2
            self.table = np.empty(0, dtype=np.uint64)  # free the old one first
            self.table = np.empty((size, self.codec.n_words + 1), dtype=np.uint64)
            rebuild_table(self.keys, n, self.table)

    def _widen(self, need: np.ndarray) -> None:
        n = int(self.counters[0])
        places = np.flatnonzero(need > self.field_max)
        rows = self.decode(np.arange(n))
        self.codec = self.codec.widened({int(p): int(need[p]) for p in places})
        keys = np.zeros((max(self.keys.shape[0], n), self.codec.n_words), dtype=np.uint64)
        keys[:n] = self._encode(_by_place(rows))
        self.keys = keys
        self._layout()
        self.table = np.empty((self.table.shape[0], self.codec.n_words + 1), dtype=np.uint64)
        rebuild_table(self.keys, n, self.table)

    def run(self, progress=None) -> bool:
        """Search to the end or the state limit; True when complete.

        ``progress(n_states, n_edges)`` is called whenever the kernel hands
        back to grow its buffers."""
        net = self.net
        pre, inh, cap, d, cons = net.pre_csr, net.inhibit_csr, net.cap, net.delta, net.consumers
        i64 = np.int64
        arrays = [
            pre.ptr.astype(i64),
            pre.index.astype(i64),
            pre.value.astype(i64),
            inh.ptr.astype(i64),
            inh.index.astype(i64),
            inh.value.astype(i64),
            cap.ptr.astype(i64),
            cap.index.astype(i64),
            cap.value.astype(i64),
            d.ptr.astype(i64),
            d.index.astype(i64),
            d.value.astype(i64),
        ]
        cons_ptr, cons_t = cons.ptr.astype(i64), cons.index.astype(i64)
        while True:
            need = np.zeros(net.n_places, dtype=np.int64)
            code = bfs(
                self.keys,
                self.table,
                self.src,
                self.dst,
                self.trans,
                self.parent,
                self.counters,
                self.field_word,
                self.field_shift,
                self.field_max,
                self.word_ptr,
                self.word_places,
                *arrays,
                self.dkey,
                cons_ptr,
                cons_t,
                self.free_t,
                self.max_states,
                self.bounds,
                need,
            )
            if code == DONE:
                return True
            if code == LIMIT:
                return False
            if code == GROW:
                self._grow()
                if progress is not None:
                    progress(int(self.counters[0]), int(self.counters[2]))
            elif code == WIDEN:
                self._widen(need)

    def trim(self) -> None:
        """Cut the buffers to the states and edges found; drop the hash table."""
        n, n_edges = int(self.counters[0]), int(self.counters[2])
        for name in ("src", "dst", "trans"):
            getattr(self, name).resize(n_edges, refcheck=False)
        self.keys.resize((n, self.codec.n_words), refcheck=False)
        self.parent.resize(n, refcheck=False)
        self.table = np.empty((0, 1), dtype=np.uint64)

    def find(self, v: np.ndarray) -> int | None:
        """State index of marking vector ``v``, or None."""
        if (v > self.field_max).any():
            return None
        key = self._encode(np.asarray(v, dtype=np.int64)[:, None])[0]
        hits = np.flatnonzero(np.all(self.keys[: int(self.counters[0])] == key, axis=1))
        return int(hits[0]) if hits.size else None

    def decode(self, rows: np.ndarray) -> np.ndarray:
        """Markings (len(rows), n_places) int64 of the given states."""
        keys = self.keys[rows]
        out = np.empty((keys.shape[0], self.net.n_places), dtype=np.int64)
        for p in range(self.net.n_places):
            out[:, p] = (keys[:, self.field_word[p]] >> self.field_shift[p]) & np.uint64(
                self.field_max[p]
            )
        return out


def _by_place(rows: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(rows.T)


@njit(cache=True)
def table_lookup(table: np.ndarray, key: np.ndarray) -> int:
    """State index of packed ``key`` in ``table``, or -1."""
    n_words = key.size
    mask = np.uint64(table.shape[0] - 1)
    h = _hash(key.reshape(1, n_words), 0, n_words) & mask
    while table[h, n_words] != 0:
        same = True
        for w in range(n_words):
            if table[h, w] != key[w]:
                same = False
                break
        if same:
            return np.int64(table[h, n_words]) - 1
        h = (h + np.uint64(1)) & mask
    return -1
