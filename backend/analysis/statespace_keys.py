"""Compact, exact keys for markings, used by the reachability search to dedupe states.

A marking is packed into one or more 64-bit words: every *key place* gets a
bit field wide enough for the largest count seen so far (widened on the fly
by :class:`KeyCodec.widened`), fields never straddle a word, so firing a
transition t is one word-wise addition of the packed column ``C[:, t]``
(modulo 2**64, exact because every field stays inside its width).

Not every place needs a field. Every reachable marking satisfies
m = m0 + C sigma (state equation, Murata 1989, eq. (6)), so for any P-invariant
y (y^T C = 0, Murata 1989, sec. V-B) y . m = y . m0. If a place q has an
invariant with y_q != 0 whose other entries lie on the key places, the key
places determine m(q), and q can be left out of the key without merging two
distinct reachable markings. :func:`key_places` finds a row basis of C with a
pivoted QR and then *proves* each dropped place's relation in exact integer
arithmetic; a place whose relation cannot be proved stays in the key. The
dining philosophers (5N places) need only 3N one-bit fields this way.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from backend.petri.compiled import CompiledNet

WORD_BITS = 64


def key_places(net: CompiledNet) -> np.ndarray:
    """Indices of places whose counts determine every reachable marking.

    Places whose incidence row is zero never change and are dropped. Among
    the others, a pivoted QR of C^T picks a maximal independent set of rows;
    each remaining place q is written as a rational combination of those rows
    (least squares), the coefficients are rationalised and the integer
    P-invariant ``L e_q - sum a_s e_s`` is checked exactly against C. Places
    whose check fails are kept, so the result is always safe.

    Args:
        net: the compiled net.

    Returns:
        Sorted int64 array of place indices.
    """
    c = np.asarray(net.incidence, dtype=np.int64)
    changing = np.flatnonzero(np.any(c != 0, axis=1))
    if changing.size <= 1:
        return changing.astype(np.int64)
    import scipy.linalg  # only here: the compiled search itself needs no scipy

    cf = c[changing].astype(np.float64)
    _, r_mat, piv = scipy.linalg.qr(cf.T, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r_mat))
    tol = (diag.max() if diag.size else 0.0) * max(cf.shape) * np.finfo(float).eps * 16
    rank = int(np.count_nonzero(diag > tol))
    basis = changing[piv[:rank]]
    rest = changing[piv[rank:]]
    keep = [int(p) for p in basis]
    if rest.size:
        coef, *_ = np.linalg.lstsq(c[basis].astype(np.float64).T, c[rest].astype(np.float64).T)
        # Usual case: integer coefficients (e.g. +-1), checked exactly in one
        # matrix product; the others go through exact rational arithmetic.
        rounded = np.rint(coef)
        integral = np.all(np.abs(coef - rounded) < 1e-9, axis=0) & np.all(
            np.abs(rounded) < 2**20, axis=0
        )
        exact = np.all(rounded.astype(np.int64).T @ c[basis] == c[rest], axis=1)
        for j, q in enumerate(rest):
            if integral[j] and exact[j]:
                continue
            if not _relation_holds(c, basis, int(q), coef[:, j]):
                keep.append(int(q))
    return np.array(sorted(keep), dtype=np.int64)


def _relation_holds(c: np.ndarray, basis: np.ndarray, q: int, coef: np.ndarray) -> bool:
    """Exact check that L * C[q] == sum_s n_s * C[s] for the rationalised coefficients."""
    nz = np.flatnonzero(np.abs(coef) > 1e-9)
    fracs = [Fraction(float(coef[i])).limit_denominator(1_000_000) for i in nz]
    den = 1
    for f in fracs:
        den = math.lcm(den, f.denominator)
    lhs = [den * int(v) for v in c[q]]
    rhs = [0] * c.shape[1]
    for i, f in zip(nz, fracs, strict=True):
        n = f.numerator * (den // f.denominator)
        row = c[basis[i]]
        for t in np.flatnonzero(row):
            rhs[t] += n * int(row[t])
    return lhs == rhs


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
