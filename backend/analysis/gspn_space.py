"""Reachability graph of a GSPN with tangible and vanishing markings.

A vectorised breadth-first search over :class:`GspnModel`: each frontier is a
(k, P) batch; successors come from one numpy expression per batch. A marking
is *vanishing* when an immediate transition is enabled (Ajmone Marsan et al.
1995, section 6.1); then only the enabled immediate transitions of the highest
priority fire, with probability weight / sum of weights. Otherwise it is
*tangible* and its enabled timed transitions (rate > 0) fire with their rates.

Visited markings are packed into uint64 keys (a few bits per place, widened on
demand). Packing is linear, so a firing adds a fixed key delta and successor
keys come without building the successor markings; only new markings are
materialised. Keys live in a vectorised open-addressing hash set (linear
probing, Fibonacci hashing; Knuth 1998, 6.4). Nets whose fields need more
than 63 bits fall back to raw-byte keys kept in sorted runs merged like a
binary counter. States get ids in discovery order, so edges come out sorted
by source: the CSR form needs no sort. Token counts are stored as int8 while
they stay below 128.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.analysis.gspn_model import GspnModel
from backend.analysis.statespace_limit import StateLimitReached

__all__ = ["GspnGraph", "StateLimitReached", "explore"]


@dataclass(frozen=True, eq=False)
class GspnGraph:
    """All reachable markings and the edges between them.

    Attributes:
        markings: (n, P) int8 (token counts below 128) or int32, in discovery
            (BFS) order; row 0 is m0.
        vanishing: bool (n,).
        src, dst: int32 (E,), edges sorted by ``src``.
        value: float (E,), the rate (tangible source) or probability (vanishing source).
        transition: int16 (E,), the transition index of each edge.
    """

    model: GspnModel
    markings: np.ndarray
    vanishing: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    value: np.ndarray
    transition: np.ndarray

    @property
    def n(self) -> int:
        return self.markings.shape[0]


class _KeySet:
    """Sorted runs of (key, id) with binary-counter merging."""

    def __init__(self) -> None:
        self.runs: list[tuple[np.ndarray, np.ndarray]] = []

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        ids = np.full(keys.shape[0], -1, dtype=np.int64)
        for rk, rid in self.runs:
            pos = np.searchsorted(rk, keys)
            pos[pos == rk.shape[0]] = 0
            hit = rk[pos] == keys
            ids[hit] = rid[pos[hit]]
        return ids

    def add(self, keys: np.ndarray, ids: np.ndarray) -> None:
        order = np.argsort(keys, kind="stable")
        run = (keys[order], ids[order])
        while self.runs and self.runs[-1][0].shape[0] <= 2 * run[0].shape[0]:
            k2, i2 = self.runs.pop()
            k = np.concatenate([k2, run[0]])
            i = np.concatenate([i2, run[1]])
            o = np.argsort(k, kind="stable")
            run = (k[o], i[o])
        self.runs.append(run)


_EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)
_FIB = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio (Knuth 1998, 6.4)


class _HashSet:
    """Open addressing with linear probing on uint64 keys, probed for a whole
    batch at once: about 1.5 random reads per lookup at load <= 1/2, where
    the sorted runs cost a binary search per run."""

    def __init__(self, bits: int = 16) -> None:
        self._alloc(bits)
        self.count = 0

    def _alloc(self, bits: int) -> None:
        self.bits = bits
        self.mask = np.uint64((1 << bits) - 1)
        self.keys = np.full(1 << bits, _EMPTY, dtype=np.uint64)
        self.ids = np.zeros(1 << bits, dtype=np.int32)

    def _slot(self, keys: np.ndarray) -> np.ndarray:
        return (keys * _FIB) >> np.uint64(64 - self.bits)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        ids = np.full(keys.shape[0], -1, dtype=np.int64)
        pending = np.arange(keys.shape[0])
        slot = self._slot(keys)
        while pending.size:
            s = slot[pending]
            found = self.keys[s]
            hit = found == keys[pending]
            ids[pending[hit]] = self.ids[s[hit]]
            go_on = ~hit & (found != _EMPTY)
            pending = pending[go_on]
            slot[pending] = (slot[pending] + np.uint64(1)) & self.mask
        return ids

    def add(self, keys: np.ndarray, ids: np.ndarray) -> None:
        """Insert keys known to be absent and distinct."""
        if 2 * (self.count + keys.shape[0]) > (1 << self.bits):
            old_k, old_i = self.keys, self.ids
            live = old_k != _EMPTY
            bits = self.bits
            while 2 * (self.count + keys.shape[0]) > (1 << bits):
                bits += 1
            self._alloc(bits)
            self._insert(old_k[live], old_i[live])
        self._insert(keys, ids)
        self.count += keys.shape[0]

    def _insert(self, keys: np.ndarray, ids: np.ndarray) -> None:
        pending = np.arange(keys.shape[0])
        slot = self._slot(keys)
        while pending.size:
            s = slot[pending]
            free = self.keys[s] == _EMPTY
            cand, cs = pending[free], s[free]
            taken, first = np.unique(cs, return_index=True)  # one winner per free slot
            win = cand[first]
            self.keys[taken] = keys[win]
            self.ids[taken] = ids[win]
            placed = np.zeros(keys.shape[0], dtype=bool)
            placed[win] = True
            pending = pending[~placed[pending]]
            slot[pending] = (slot[pending] + np.uint64(1)) & self.mask


class _Packer:
    """Pack markings into uint64 keys with per-place bit widths, widened on demand."""

    def __init__(self, n_places: int, m0: np.ndarray) -> None:
        self.bits = np.array([max(1, int(v).bit_length()) for v in m0], dtype=np.int64)
        self._layout()

    def _layout(self) -> None:
        self.shift = np.concatenate([[0], np.cumsum(self.bits)[:-1]]).astype(np.uint64)
        self.total = int(self.bits.sum())

    def fits(self, m: np.ndarray) -> bool:
        return bool((m.max(axis=0, initial=0) < (1 << self.bits)).all())

    def widen(self, m: np.ndarray) -> None:
        """Grow the fields that overflow; one spare bit each while 63 bits suffice."""
        need = np.array([int(v).bit_length() for v in m.max(axis=0)], dtype=np.int64)
        over = need > self.bits
        roomy = np.where(over, need + 1, self.bits)
        self.bits = roomy if roomy.sum() <= 63 else np.maximum(self.bits, need)
        self._layout()

    def pack(self, m: np.ndarray) -> np.ndarray:
        if self.total > 63:
            # Fallback: compare whole rows as raw bytes.
            mc = np.ascontiguousarray(m, dtype=np.int32)
            return mc.view(np.dtype((np.void, mc.shape[1] * 4))).ravel()
        key = np.zeros(m.shape[0], dtype=np.uint64)
        for p in range(m.shape[1]):
            key |= m[:, p].astype(np.uint64) << self.shift[p]
        return key


def explore(
    model: GspnModel,
    max_states: int | None = None,
    stop: np.ndarray | None = None,
    chunk: int = 1 << 17,
) -> GspnGraph:
    """Breadth-first reachability graph of ``model`` from m0.

    Markings covering ``stop`` (a token vector) are not expanded: they are
    tangible and absorbing (task completion).

    Raises:
        StateLimitReached: when more than ``max_states`` markings are found.
    """
    net = model.net
    n_p = net.n_places
    inc_t = np.ascontiguousarray(net.incidence.T.astype(np.int32))
    imm = ~model.timed
    live_timed = model.timed & (model.rate > 0)
    prio = np.where(imm, model.priority, -1)

    cap = 1024
    packer = _Packer(n_p, net.m0)
    # Token counts below 128 (the usual case) are stored as int8: a quarter of the memory.
    states = np.zeros((cap, n_p), dtype=np.int8 if packer.bits.max() <= 7 else np.int32)
    states[0] = net.m0
    keys_all = np.zeros(cap, dtype=np.uint64)
    n = 1
    inc_pos = np.clip(net.incidence, 0, None).max(axis=1, initial=0)

    def rekey() -> tuple[_KeySet | _HashSet, np.ndarray | None]:
        """Keys of all states in the current layout, and the per-transition key delta."""
        keys = packer.pack(states[:n])
        if packer.total > 63:  # raw-byte keys: sorted runs
            ks: _KeySet | _HashSet = _KeySet()
            ks.add(keys, np.arange(n, dtype=np.int64))
            return ks, None
        ks = _HashSet()
        ks.add(keys, np.arange(n, dtype=np.int64))
        keys_all[:n] = keys
        # Packing is linear while no field overflows, so a firing adds a fixed
        # key delta (mod 2^64: negative token changes wrap and come back).
        shifts = [1 << int(sh) for sh in packer.shift]
        d = [
            sum(int(net.incidence[p, t]) * shifts[p] for p in range(n_p)) % (1 << 64)
            for t in range(net.n_transitions)
        ]
        return ks, np.array(d, dtype=np.uint64)

    seen, dkey = rekey()
    vanishing: list[np.ndarray] = []
    out_src: list[np.ndarray] = []
    out_dst: list[np.ndarray] = []
    out_val: list[np.ndarray] = []
    out_tr: list[np.ndarray] = []
    head = 0
    while head < n:
        end = min(n, head + chunk)
        front = states[head:end]
        en = model.enabled(front)
        if stop is not None:
            en[np.all(front >= stop, axis=1)] = False
        en_imm = en & imm
        is_van = en_imm.any(axis=1)
        vanishing.append(is_van)
        if is_van.any():
            top = np.where(en_imm, prio, -1).max(axis=1)
            fire_v = en_imm & (prio[None, :] == top[:, None])
            fire = np.where(is_van[:, None], fire_v, en & live_timed)
        else:
            fire = en & live_timed
        rows, cols = np.nonzero(fire)
        val = model.rate[cols]
        v_edge = is_van[rows]
        if v_edge.any():
            w = np.where(fire_v, model.weight[None, :], 0.0)
            wsum = w.sum(axis=1)
            val[v_edge] = model.weight[cols[v_edge]] / wsum[rows[v_edge]]
        for t in np.flatnonzero(model.infinite):
            sel = np.flatnonzero((cols == t) & ~v_edge)
            if sel.size:
                val[sel] *= model.degree(front[rows[sel]], t)
        # Widen the key fields first if a successor may not fit (conservative test).
        if rows.size and (front.max(axis=0) + inc_pos >= (1 << packer.bits)).any():
            succ = front[rows] + inc_t[cols]
            if not packer.fits(succ):
                packer.widen(succ)
                if packer.bits.max() > 7 and states.dtype != np.int32:
                    states = states.astype(np.int32)
                    front = states[head:end]
                seen, dkey = rekey()
            del succ
        if dkey is not None:
            keys = keys_all[head:end][rows] + dkey[cols]
        else:
            keys = packer.pack(front[rows] + inc_t[cols])
        ids = seen.lookup(keys)
        miss = np.flatnonzero(ids < 0)
        if miss.size:
            new_keys, first, inverse = np.unique(keys[miss], return_index=True, return_inverse=True)
            k = new_keys.shape[0]
            if max_states is not None and n + k > max_states:
                raise StateLimitReached(max_states)
            new_ids = np.arange(n, n + k, dtype=np.int64)
            ids[miss] = new_ids[inverse]
            # New ids follow key order within a batch: deterministic, and
            # id n + j is the marking of new_keys[j].
            pick = miss[first]
            while n + k > cap:
                cap *= 2
                grown = np.zeros((cap, n_p), dtype=states.dtype)
                grown[:n] = states[:n]
                states = grown
                grown_keys = np.zeros(cap, dtype=np.uint64)
                grown_keys[:n] = keys_all[:n]
                keys_all = grown_keys
                front = states[head:end]
            states[n : n + k] = front[rows[pick]] + inc_t[cols[pick]]
            if dkey is not None:
                keys_all[n : n + k] = new_keys
            n += k
            seen.add(new_keys, new_ids)
        out_src.append((rows + head).astype(np.int32))
        out_dst.append(ids.astype(np.int32))
        out_val.append(val)
        out_tr.append(cols.astype(np.int16))
        head = end

    def cat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
        out = np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype)
        parts.clear()  # one field at a time keeps the peak at one extra field
        return out

    if cap > n + n // 4:
        states = states[:n].copy()
    return GspnGraph(
        model=model,
        markings=states[:n],
        vanishing=cat(vanishing, bool),
        src=cat(out_src, np.int32),
        dst=cat(out_dst, np.int32),
        value=cat(out_val, float),
        transition=cat(out_tr, np.int16),
    )
