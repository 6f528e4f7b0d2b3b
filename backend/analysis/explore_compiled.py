"""Compiled breadth-first reachability search on the sparse kernel.

The search is the one explicit model checkers run (LoLA, TAPAAL verifypn,
LTSmin): a FIFO queue of states, each marking packed into a few 64-bit words
(the layout of :meth:`KeyCodec.for_net`: one field per state-machine
component holding the position of its token, and one bit field per other
place, sized by its proven bound or the largest count seen so far, so a
safe place takes one bit), an open-addressing hash set of the packed markings
(linear probing; Knuth 1998, sec. 6.4; a slot is the state's index with a
hash tag, 8 bytes whatever the key width) and edges appended to flat arrays.

On a small net every transition is tested per state; on a large one only
those that can be enabled: the consumers of the marked places (the CSC of
``pre``) plus the transitions without inputs, so a state costs O(its marked
places' arcs), not O(T). A transition whose places all have one-bit fields
or lie in components, and whose arcs have weight 1, is tested by masks on
the key, as in a 1-safe net's bit-vector search (:func:`_mask_tests`). A
successor key is the parent key plus the packed column C[:, t] (weighted
by the places' component positions) on the words t touches
(word-wise, modulo 2**64; exact while every field holds its count), so the
per-transition table is linear in the arcs. When a count would outgrow its
field the kernel stops before the state that needs it, the layout widens
(:meth:`KeyCodec.widened`), the stored keys are re-encoded and the search
resumes where it stopped.

States are numbered in discovery order, so state indices grow with BFS depth
and ``parent`` is a shortest-path tree; edges come out sorted by source
state, i.e. in CSR order. The kernel is C (``_reach.c`` through
:mod:`backend.analysis.native`) when the library is built, else numba
(:mod:`backend.analysis.explore_numba`, cached on disk); both give the same
states, edges and numbering.
"""

from __future__ import annotations

import ctypes

import numpy as np

from backend.analysis import native
from backend.analysis.native_buffers import SearchMemory
from backend.analysis.statespace_keys import KeyCodec
from backend.petri.compiled import CompiledNet

# Kernel exit codes (the same in both kernels; only the C one pauses).
DONE, GROW, WIDEN, LIMIT, PAUSE = 0, 1, 2, 3, 5
# States the C search finds between two hand-backs (progress, call-off):
# about half a second of search.
PAUSE_STATES = 1 << 20
SMALL_NET = 128  # transitions up to which every one is tested per state
REENCODE_COUNTS = 1 << 22  # place counts decoded at once when the key layout widens


def rebuild_table(keys: np.ndarray, n: int, table: np.ndarray) -> None:
    """Insert states 0..n-1 into the empty hash ``table`` (C, else numba)."""
    lib = native.library()
    if lib is None:
        from backend.analysis.explore_numba import rebuild_table as numba_rebuild

        numba_rebuild(keys, n, table)
        return
    lib.rtm_rebuild_table(native.ptr(keys), n, keys.shape[1], native.ptr(table), table.size)


class CompiledSearch:
    """One run of :func:`bfs` over a compiled net, with its growing buffers."""

    def __init__(self, net: CompiledNet, max_states: int, first_edges: int = 1 << 14) -> None:
        self.net = net
        self.max_states = max_states
        self.codec = KeyCodec.for_net(net)
        self.slots = 1 << 13
        t_dtype = np.int16 if net.n_transitions < 2**15 else np.int32
        lib = native.library()
        # The C search grows its buffers in C memory (native_buffers); the
        # numba one in numpy arrays, copied into larger ones as they fill.
        self.memory = None if lib is None else SearchMemory(lib, t_dtype)
        self.src: np.ndarray | None = None  # the C search keeps row pointers instead
        # CSR row pointers of the graph, written by the C kernel as it expands
        # states (None from the numba kernel: computed from src instead).
        self.rowptr: np.ndarray | None = None
        if self.memory is not None:
            self.memory.reserve(self.codec.n_words, 1 << 12, first_edges, self.slots)
            self._take_arrays()
        else:
            self.keys = np.zeros((1 << 12, self.codec.n_words), dtype=np.uint64)
            self.table = np.zeros(self.slots, dtype=np.uint64)
            self.src = np.zeros(first_edges, dtype=np.int32)
            self.dst = np.zeros(first_edges, dtype=np.int32)
            self.trans = np.zeros(first_edges, dtype=t_dtype)
            self.parent = np.full(1 << 12, -1, dtype=np.int64)
        self.keys[0] = self._encode(np.asarray(net.m0, dtype=np.int64)[:, None])[0]
        self.parent[0] = -1
        rebuild_table(self.keys, 1, self.table)
        self.bounds = np.asarray(net.m0, dtype=np.int64).copy()
        self.counters = np.array([1, 0, 0, int(np.sum(net.m0))], dtype=np.int64)
        free = np.flatnonzero(np.diff(net.pre_csr.ptr) == 0).astype(np.int64)
        self.free_t = free
        self._layout()

    def _take_arrays(self) -> None:
        """The buffers' arrays over the C memory, after it grew or shrank."""
        assert self.memory is not None
        arrays = self.memory.arrays()
        self.keys, self.parent, self.rowptr = arrays["keys"], arrays["parent"], arrays["rowptr"]
        self.dst, self.trans, self.table = arrays["dst"], arrays["trans"], arrays["table"]

    def _encode(self, cols: np.ndarray) -> np.ndarray:
        words = self.codec.encode(cols)
        return words.view(np.uint64).reshape(-1, self.codec.n_words)

    def _layout(self) -> None:
        """Field arrays of the current codec and the packed column of every transition."""
        c = self.codec
        self.field_word, self.field_shift, weight, self.field_max = c.place_fields(
            self.net.n_places
        )
        # The counted places by word (what decoding a word reads) ...
        order = np.argsort(c.word, kind="stable")
        self.word_places = c.places[order].astype(np.int64)
        self.word_ptr = np.zeros(c.n_words + 1, dtype=np.int64)
        np.cumsum(np.bincount(c.word, minlength=c.n_words), out=self.word_ptr[1:])
        # ... and the components: field k's code i stands for comp_places[comp_ptr[k] + i].
        sizes = [comp.size for comp in c.components]
        self.comp_ptr = np.r_[0, np.cumsum(sizes, dtype=np.int64)].astype(np.int64)
        self.comp_places = np.concatenate([*c.components, np.zeros(0, np.int64)])
        self.comp_word = c.comp_word.astype(np.int64)
        self.comp_shift = c.comp_shift.astype(np.uint64)
        self.comp_mask = c.comp_mask
        self.dk_ptr, self.dk_word, self.dk_val = _key_deltas(
            self.net, self.field_word, self.field_shift, weight, c.n_words
        )
        self.masks = _mask_tests(
            self.net, self.field_word, self.field_shift, weight, self.field_max, c
        )

    def _grow(self) -> None:
        """Room for the numba search to expand one more state (the C one
        grows its own blocks to the same sizes: make_room in _reach.c)."""
        n, _, n_edges, _ = (int(x) for x in self.counters[:4])
        edge_room = self.dst.size
        if n_edges + self.net.n_transitions + 1 > edge_room:
            edge_room = max(n_edges + self.net.n_transitions + 1, 4 * edge_room)
        key_rows = self.keys.shape[0]
        room = n + self.net.n_transitions + 16
        if room > key_rows:
            key_rows = max(room, 4 * key_rows)
        slots = self.slots
        while 10 * room > 7 * slots:
            slots *= 2
        if edge_room > self.dst.size:
            for name in ("src", "dst", "trans"):
                setattr(self, name, _enlarged(getattr(self, name), n_edges, edge_room))
        if key_rows > self.keys.shape[0]:
            self.keys = _enlarged(self.keys, n, key_rows)
            self.parent = _enlarged(self.parent, n, key_rows)
        if slots > self.slots:
            self.slots = slots
            self.table = np.empty(0, dtype=np.uint64)  # free the old one first
            self.table = np.empty(self.slots, dtype=np.uint64)
            rebuild_table(self.keys, n, self.table)

    def _widen(self, need: np.ndarray) -> None:
        n = int(self.counters[0])
        places = np.flatnonzero(need > self.field_max)
        codec = self.codec.widened({int(p): int(need[p]) for p in places})
        keys = np.zeros((max(self.keys.shape[0], n), codec.n_words), dtype=np.uint64)
        # Re-encoded in blocks: the decoded rows of every state at once would
        # take n_states x n_places words.
        block = max(1, REENCODE_COUNTS // max(1, self.net.n_places))
        for a in range(0, n, block):
            rows = self.decode(np.arange(a, min(n, a + block)))  # by the old layout
            keys[a : a + rows.shape[0]] = (
                codec.encode(_by_place(rows)).view(np.uint64).reshape(-1, codec.n_words)
            )
        self.codec = codec
        if self.memory is not None:
            self.memory.reserve(codec.n_words, keys.shape[0], 0, 0)  # rows of the new width
            self._take_arrays()
            self.keys[:n] = keys[:n]
        else:
            self.keys = keys
            self.table = np.empty(self.slots, dtype=np.uint64)
        self._layout()
        rebuild_table(self.keys, n, self.table)

    def run(self, progress=None) -> bool:
        """Search to the end or the state limit; True when complete.

        ``progress(n_states, n_edges)`` is called whenever the kernel hands
        back to grow its buffers (numba) or to pause (C)."""
        net = self.net
        pre, inh, cap, d, cons = net.pre_csr, net.inhibit_csr, net.cap, net.delta, net.consumers
        i64 = np.int64
        # ptr, index, value of each CSR table, in the order the kernels take them
        arrays = [a.astype(i64) for m in (pre, inh, cap, d) for a in (m.ptr, m.index, m.value)]
        cons_ptr, cons_t = cons.ptr.astype(i64), cons.index.astype(i64)
        lib = native.library()
        while True:
            need = np.zeros(net.n_places, dtype=np.int64)
            if lib is not None:
                code = self._native_bfs(lib, arrays, cons_ptr, cons_t, need)
            else:
                from backend.analysis.explore_numba import bfs  # numba: only as the fallback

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
                    self.comp_ptr,
                    self.comp_places,
                    self.comp_word,
                    self.comp_shift,
                    self.comp_mask,
                    *arrays,
                    self.dk_ptr,
                    self.dk_word,
                    self.dk_val,
                    cons_ptr,
                    cons_t,
                    self.free_t,
                    self.max_states,
                    self.bounds,
                    need,
                )
            if code in (DONE, LIMIT) and lib is not None:
                self._native_bounds(lib, code)
            if code == DONE:
                return True
            if code == LIMIT:
                return False
            if code == GROW and self.memory is not None:
                # the C search grows its own blocks: it hands GROW back only
                # when rtm_reserve could not map more memory
                raise native.NativeError(
                    f"no memory to grow the reachability search past "
                    f"{int(self.counters[0]):,} markings"
                )
            if code in (GROW, PAUSE):
                if code == GROW:
                    self._grow()
                if progress is not None:
                    progress(int(self.counters[0]), int(self.counters[2]))
            elif code == WIDEN:
                self._widen(need)
            else:
                raise native.NativeError("no memory for the reachability search's scratch arrays")

    def _native_bfs(self, lib, arrays, cons_ptr, cons_t, need) -> int:
        """One call of the C kernel (``rtm_bfs``) on the current buffers."""
        p = native.ptr
        layout = [self.field_word, self.field_max, self.word_ptr, self.word_places]
        net_arrays = [*layout, self.field_shift, *arrays, self.dk_ptr, self.dk_word]
        net_arrays += [self.dk_val, cons_ptr, cons_t, self.free_t, *self.masks]
        net_arrays += [self.comp_ptr, self.comp_places, self.comp_word, self.comp_shift]
        net_arrays += [self.comp_mask]
        c_net = native.Net(
            *(p(a) for a in net_arrays),
            self.free_t.size,
            self.net.n_places,
            self.net.n_transitions,
            self.codec.n_words,
            int(self.net.n_transitions > SMALL_NET or not self.masks[0].all()),
            len(self.codec.components),
        )
        # The growing blocks are the SearchMemory's own: the kernel grows them
        # itself (grows_here), handing back only to widen, at the end, and
        # every PAUSE_STATES states for progress (and for a caller to call
        # the search off).
        assert self.memory is not None
        c_buf = self.memory.buf
        c_buf.counters, c_buf.bounds, c_buf.need = p(self.counters), p(self.bounds), p(need)
        c_buf.src, c_buf.max_states, c_buf.grows_here = None, self.max_states, 1
        c_buf.pause_at = int(self.counters[0]) + PAUSE_STATES
        self._c_net = (c_net, net_arrays)  # the arrays stay alive with the struct
        code = int(lib.rtm_bfs(c_net, ctypes.byref(c_buf)))
        self.slots = int(c_buf.table_size)
        self._take_arrays()
        return code

    def _native_bounds(self, lib, code: int) -> None:
        """Place bounds and the largest total over the expanded states (the
        C search leaves them to this pass; the numba one tracks them)."""
        n, head = int(self.counters[0]), int(self.counters[1])
        upto = n if code == DONE else min(n, head + 1)
        total = np.array([self.counters[3]], dtype=np.int64)
        c_net = self._c_net[0]
        p = native.ptr
        lib.rtm_bounds(c_net, p(self.keys), upto, p(self.bounds), p(total))
        if total[0] < 0:
            raise native.NativeError("no memory for the place bounds")
        self.counters[3] = total[0]

    def trim(self) -> None:
        """Cut the buffers to the states and edges found; drop the hash table."""
        n, n_edges = int(self.counters[0]), int(self.counters[2])
        if self.memory is not None:
            assert self.rowptr is not None
            head = int(self.counters[1])
            # States from head on have no edges (head's own when it was cut
            # short by the limit are all in: rowptr[head] was set for it).
            self.rowptr[min(head + (head < n), n) : n + 1] = n_edges
            self.memory.shrink(n, n_edges)
            self._take_arrays()
            return
        for name in ("src", "dst", "trans"):
            getattr(self, name).resize(n_edges, refcheck=False)
        self.keys.resize((n, self.codec.n_words), refcheck=False)
        self.parent.resize(n, refcheck=False)
        self.table = np.empty(0, dtype=np.uint64)

    def find(self, v: np.ndarray) -> int | None:
        """State index of marking vector ``v``, or None."""
        if (v > self.field_max).any() or not self.codec.holds(v):
            return None
        key = self._encode(np.asarray(v, dtype=np.int64)[:, None])[0]
        hits = np.flatnonzero(np.all(self.keys[: int(self.counters[0])] == key, axis=1))
        return int(hits[0]) if hits.size else None

    def decode(self, rows: np.ndarray) -> np.ndarray:
        """Markings (len(rows), n_places) int64 of the given states."""
        rows = np.asarray(rows)
        out = np.empty((rows.shape[0], self.net.n_places), dtype=np.int64)
        self._write_markings(self.keys[rows], out)
        return out

    def decode_range(self, start: int, out: np.ndarray) -> None:
        """Markings of states ``start .. start + len(out) - 1`` written into
        ``out`` (len(out), n_places), from a slice of the keys: no copy of
        them (the counts must fit ``out``'s dtype: the bounds say which does)."""
        self._write_markings(self.keys[start : start + out.shape[0]], out)

    def _write_markings(self, keys: np.ndarray, out: np.ndarray) -> None:
        """The markings of ``keys`` into ``out`` (zeroed first), field by field."""
        out[:] = 0
        for p in self.codec.places.tolist():
            field = keys[:, self.field_word[p]] >> self.field_shift[p]
            out[:, p] = field & np.uint64(self.field_max[p])
        rows = np.arange(out.shape[0])
        for k in range(len(self.codec.components)):
            code = (keys[:, self.comp_word[k]] >> self.comp_shift[k]) & self.comp_mask[k]
            out[rows, self.comp_places[self.comp_ptr[k] + code.astype(np.int64)]] = 1

    def marked(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-zero counts of the given states, ``(position in rows,
        place, count)`` int64, sorted by position then place: a marking's
        cost is its counted places and components, never all places."""
        counts, held = self._fields(rows)
        r, j = np.nonzero(counts)
        at = np.r_[r, np.repeat(np.arange(held.shape[0]), held.shape[1])]
        place = np.r_[self.codec.places[j], held.ravel()]
        count = np.r_[counts[r, j], np.ones(held.size, dtype=np.int64)]
        order = np.lexsort((place, at))
        return at[order], place[order], count[order]

    def _fields(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The fields of the given states: the counted places' counts
        (len(rows), len(codec.places)), and per component the place holding
        its token (len(rows), n_components), int64."""
        keys = self.keys[rows]
        c = self.codec.places
        counts = (keys[:, self.field_word[c]] >> self.field_shift[c]) & self.field_max[c].astype(
            np.uint64
        )
        held = np.empty((keys.shape[0], len(self.codec.components)), dtype=np.int64)
        for k in range(held.shape[1]):
            code = (keys[:, self.comp_word[k]] >> self.comp_shift[k]) & self.comp_mask[k]
            held[:, k] = self.comp_places[self.comp_ptr[k] + code.astype(np.int64)]
        return counts.astype(np.int64), held


def _enlarged(a: np.ndarray, used: int, rows: int) -> np.ndarray:
    """``a`` with room for ``rows`` rows, its first ``used`` copied. The new
    array comes from calloc: its pages are mapped only when written, so a
    buffer grown four times costs memory only for what the search fills
    (ndarray.resize would zero, i.e. touch, the whole tail at once)."""
    out = np.zeros((rows, *a.shape[1:]), dtype=a.dtype)
    out[:used] = a[:used]
    return out


def _by_place(rows: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(rows.T)


def _key_deltas(
    net: CompiledNet,
    field_word: np.ndarray,
    field_shift: np.ndarray,
    weight: np.ndarray,
    n_words: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per transition, the packed change of its key on the words it touches.

    CSR over transitions: ``dk_word[dk_ptr[t]:dk_ptr[t+1]]`` are the words
    whose fields t changes, ``dk_val`` the word-wise sum of ``weight(p) *
    C[p, t] << shift(p)`` modulo 2**64 (two's complement, so a negative
    change wraps back exactly; the weights are
    :meth:`KeyCodec.place_fields`'s). Memory is linear in the arcs, never
    transitions x words.
    """
    d = net.delta
    t = d.rows.astype(np.int64)
    word = field_word[d.index]
    val = (d.value.astype(np.int64) * weight[d.index]).view(np.uint64) << field_shift[d.index]
    group = t * n_words + word
    order = np.argsort(group, kind="stable")
    group, val = group[order], val[order]
    starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]]) if group.size else group
    sums = np.add.reduceat(val, starts) if group.size else val
    keep = sums != 0
    g = group[starts][keep]
    ptr = np.zeros(net.n_transitions + 1, dtype=np.int64)
    np.cumsum(np.bincount(g // n_words, minlength=net.n_transitions), out=ptr[1:])
    return ptr, (g % n_words).astype(np.int64), sums[keep].astype(np.uint64)


def _mask_tests(
    net: CompiledNet,
    field_word: np.ndarray,
    field_shift: np.ndarray,
    weight: np.ndarray,
    field_max: np.ndarray,
    codec: KeyCodec,
) -> tuple[np.ndarray, ...]:
    """Bit-mask enabledness tests for the transitions of a safe part of the net.

    A transition qualifies (``fast[t]``) when it has no inhibitor or
    capacity arc, every input arc has weight 1 and every place it changes,
    or reads, has a one-bit field or lies in a state-machine component, and
    each change is +-1. Then t is enabled iff all its input bits are set and
    each component it takes from holds its input's code (per word: ``key &
    mask == value``), as in a 1-safe net's bit-vector search, and its firing
    overflows a field exactly when a counted place it adds a token to is
    already marked (``key & grow != 0``): the search then takes the general
    rule, which widens. A component never overflows (its token only moves).

    Returns ``(fast, ft_ptr, ft_word, fg_ptr, fg_word, ft_mask, fg_mask,
    ft_val)``, the masks and values as CSR over transitions by word.
    """
    n_t = net.n_transitions
    in_comp = np.zeros(net.n_places, dtype=bool)
    mask = field_max.astype(np.uint64)  # a counted place's field: here one bit
    for k, c in enumerate(codec.components):
        in_comp[c] = True
        mask[c] = codec.comp_mask[k]
    one_bit = (field_max == 1) | in_comp
    pre, d = net.pre_csr, net.delta
    pre_t, d_t = pre.rows.astype(np.int64), d.rows.astype(np.int64)
    slow = np.zeros(n_t, dtype=bool)
    slow[pre_t[(pre.value != 1) | ~one_bit[pre.index]]] = True
    slow[d_t[(np.abs(d.value) != 1) | ~one_bit[d.index]]] = True
    slow[np.flatnonzero(np.diff(net.inhibit_csr.ptr))] = True
    slow[np.flatnonzero(np.diff(net.cap.ptr))] = True
    grow = (d.value > 0) & ~in_comp[d.index]

    def by_word(t: np.ndarray, places: np.ndarray, code: np.ndarray) -> tuple[np.ndarray, ...]:
        span = int(field_word.max(initial=0)) + 1
        key = t * span + field_word[places]
        bits = mask[places] << field_shift[places]
        vals = code.astype(np.uint64) << field_shift[places]
        order = np.argsort(key, kind="stable")
        key, bits, vals = key[order], bits[order], vals[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if key.size else key
        masks = np.bitwise_or.reduceat(bits, starts) if key.size else bits
        values = np.bitwise_or.reduceat(vals, starts) if key.size else vals
        k = key[starts] if key.size else key
        ptr = np.zeros(n_t + 1, dtype=np.int64)
        np.cumsum(np.bincount(k // span, minlength=n_t), out=ptr[1:])
        return ptr, (k % span).astype(np.int64), masks.astype(np.uint64), values.astype(np.uint64)

    # An input's test value: its bit set, or its component's field at its code.
    inputs = pre.index.astype(np.int64)
    ft_ptr, ft_word, ft_mask, ft_val = by_word(
        pre_t, inputs, np.where(in_comp[inputs], weight[inputs], 1)
    )
    grown = d.index[grow].astype(np.int64)
    fg_ptr, fg_word, fg_mask, _ = by_word(d_t[grow], grown, np.ones(grown.size, np.int64))
    fast = (~slow).astype(np.uint8)
    return fast, ft_ptr, ft_word, fg_ptr, fg_word, ft_mask, fg_mask, ft_val
