"""Compact, exact keys for markings, used by the reachability search to dedupe states.

A marking is packed into one or more 64-bit words: every *key place* gets a
bit field wide enough for the largest count seen so far (widened on the fly
by :class:`KeyCodec.widened`), fields never straddle a word, so firing a
transition t is one word-wise addition of the packed column ``C[:, t]``
(modulo 2**64, exact because every field stays inside its width).

Not every place needs a field. Every reachable marking satisfies
m = m0 + C sigma (state equation, Murata 1989, eq. (6)), so for any P-flow
y (y^T C = 0, Murata 1989, sec. V-B) y . m = y . m0. If a place q has a
flow with y_q != 0 whose other entries lie on the key places, the key
places determine m(q), and q can be left out of the key without merging two
distinct reachable markings. :func:`key_places` takes the pivot places of
the exact sparse elimination of :mod:`backend.analysis.flow_basis`: every
other place is the free place of one basis flow whose other entries are all
pivots, so rank(C) fields are enough, found in time linear in the arcs on
chain-like nets and without a dense matrix. The dining philosophers (5N
places) need only 3N one-bit fields this way.
"""

from __future__ import annotations

import numpy as np

from backend.analysis.flow_basis import p_flow_basis
from backend.petri.compiled import CompiledNet

WORD_BITS = 64


def key_places(net: CompiledNet) -> np.ndarray:
    """Indices of places whose counts determine every reachable marking.

    The pivot places of the exact elimination of y^T C = 0
    (:func:`~backend.analysis.flow_basis.p_flow_basis`): rank(C) of them.
    Places whose incidence row is zero are free there (their unit vector is
    a flow: they never change). When the elimination outgrows its budget,
    every place that changes is kept, which is always safe.

    Args:
        net: the compiled net.

    Returns:
        Sorted int64 array of place indices.
    """
    basis = p_flow_basis(net)
    if basis is None:
        return np.unique(net.delta.index).astype(np.int64)
    return basis.pivots.astype(np.int64)


class KeyCodec:
    """Bit-field layout of the key places over ``n_words`` 64-bit words.

    Args:
        places: indices of the key places (into the full marking vector).
        widths: bits per key place, each in 1..64.
    """

    def __init__(self, places: np.ndarray, widths: np.ndarray) -> None:
        self.places = np.asarray(places, dtype=np.int64)
        self.widths = np.asarray(widths, dtype=np.int64)
        self.word = np.zeros(self.places.size, dtype=np.int64)
        self.shift = np.zeros(self.places.size, dtype=np.uint64)
        used = _best_fit(self.widths, self.word, self.shift)
        self.n_words = max(1, len(used))
        self.key_bits = used[0] if len(used) == 1 else WORD_BITS  # bits a 1-word key uses
        self.max_value = {
            int(p): (1 << int(w)) - 1 for p, w in zip(self.places, self.widths, strict=True)
        }
        self.dtype = (
            np.dtype(np.uint64) if self.n_words == 1 else np.dtype((np.void, 8 * self.n_words))
        )

    @property
    def field_max(self) -> np.ndarray:
        """Largest count each key place's field holds (int64, so at most 2**63 - 1)."""
        w = np.minimum(self.widths, 63).astype(np.uint64)
        return ((np.uint64(1) << w) - np.uint64(1)).astype(np.int64)

    @classmethod
    def initial(cls, places: np.ndarray, m0: np.ndarray) -> KeyCodec:
        widths = [max(1, int(m0[p]).bit_length()) for p in places]
        return cls(places, np.array(widths, dtype=np.int64))

    def widened(self, need: dict[int, int]) -> KeyCodec:
        """A codec whose field for place p holds ``need[p]`` (plus one spare bit
        when a field grows a second time, so growth costs O(log bound) re-encodings)."""
        widths = self.widths.copy()
        for i, p in enumerate(self.places):
            v = need.get(int(p))
            if v is not None and v > self.max_value[int(p)]:
                widths[i] = min(WORD_BITS, max(int(v).bit_length(), widths[i] + 1))
        return KeyCodec(self.places, widths)

    def encode(self, cols: np.ndarray) -> np.ndarray:
        """Keys of the markings stored column-wise in ``cols`` (n_places, k)."""
        k = cols.shape[1]
        words = np.zeros((k, self.n_words), dtype=np.uint64)
        tmp = np.empty(k, dtype=np.uint64)
        for i, p in enumerate(self.places):
            np.left_shift(cols[p].astype(np.uint64), self.shift[i], out=tmp)
            words[:, self.word[i]] |= tmp
        return self._as_keys(words)

    def delta(self, column: np.ndarray) -> np.ndarray:
        """Word-wise packed change of one transition column (mod 2**64)."""
        acc = [0] * self.n_words
        for i, p in enumerate(self.places):
            v = int(column[p])
            if v:
                acc[int(self.word[i])] += v << int(self.shift[i])
        return np.array([a % (1 << WORD_BITS) for a in acc], dtype=np.uint64)

    def add(self, keys: np.ndarray, delta: np.ndarray) -> np.ndarray:
        if self.n_words == 1:
            return keys + delta[0]
        words = keys.view(np.uint64).reshape(-1, self.n_words) + delta
        return self._as_keys(words)

    def _as_keys(self, words: np.ndarray) -> np.ndarray:
        if self.n_words == 1:
            return words[:, 0].copy()
        return np.ascontiguousarray(words).view(self.dtype).ravel()


def _best_fit(widths: np.ndarray, word: np.ndarray, shift: np.ndarray) -> list[int]:
    """Place fields of ``widths`` bits into 64-bit words, widest first; fills
    ``word``/``shift`` and returns the bits used per word.

    Each field goes to the fullest word it still fits (best fit, Johnson 1974's
    bin packing), from buckets of words by free room, so a layout costs
    O(fields x 64) at worst and O(fields) for a run of equal widths; a field
    never straddles two words.
    """
    used: list[int] = []
    room: list[list[int]] = [[] for _ in range(WORD_BITS + 1)]  # words by free bits
    order = np.argsort(-widths, kind="stable")
    i = 0
    while i < order.size:
        w = int(widths[order[i]])
        j = i
        while j < order.size and int(widths[order[j]]) == w:
            j += 1
        k = i
        while k < j:  # reuse partly filled words, fullest first
            free = next((f for f in range(w, WORD_BITS + 1) if room[f]), None)
            if free is None:
                break
            wd = room[free].pop()
            word[order[k]], shift[order[k]] = wd, used[wd]
            used[wd] += w
            if WORD_BITS - used[wd]:
                room[WORD_BITS - used[wd]].append(wd)
            k += 1
        per = WORD_BITS // w  # the rest: fresh words of `per` fields each
        rest = order[k:j]
        first = len(used)
        slot = np.arange(rest.size)
        word[rest] = first + slot // per
        shift[rest] = ((slot % per) * w).astype(np.uint64)
        n_new = -(-rest.size // per)
        used.extend([per * w] * n_new)
        if n_new and rest.size % per:
            used[-1] = (rest.size % per) * w
        for wd in range(first, first + n_new):
            if WORD_BITS - used[wd]:
                room[WORD_BITS - used[wd]].append(wd)
        i = j
    return used
