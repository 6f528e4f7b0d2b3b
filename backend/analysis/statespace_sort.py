"""Grouping equal successor keys of one BFS level: the search's hot spot.

``group_keys`` returns the distinct keys in ascending order, one edge per key
and every edge's group. numpy's ``argsort`` on 64-bit keys is several times
slower than its vectorised ``sort``, so when the keys use few bits the edge
index is packed into the low bits of the same word and a plain ``np.sort``
does the work (ties then break by edge index, as a stable sort would). Levels
too large for one word are cut into chunks that do fit; the chunks' sorted
distinct keys are then merged with a stable argsort, which only has to merge
a few sorted runs (timsort).
"""

from __future__ import annotations

import numpy as np


def group_keys(keys: np.ndarray, key_bits: int) -> tuple[np.ndarray, np.ndarray, Spread | _Chained]:
    """Distinct keys, a representative index per key, and the group of each key.

    Args:
        keys: (E,) uint64 keys, each below ``2**key_bits``, or a void dtype
            (multi-word keys, compared bytewise).
        key_bits: bits the uint64 keys use (ignored for void keys).

    Returns:
        ``(uniq, rep, spread)`` with ``uniq`` sorted ascending, ``keys[rep] == uniq``
        (``rep`` is the first occurrence) and ``spread(uniq) == keys``:
        ``spread`` maps per-group values onto the keys.

    >>> u, r, spread = group_keys(np.array([5, 3, 5, 9], dtype=np.uint64), 4)
    >>> u.tolist(), r.tolist(), spread.inverse().tolist()
    ([3, 5, 9], [1, 0, 3], [1, 0, 1, 2])
    """
    n = keys.size
    if n == 0:
        return (
            keys[:0],
            np.zeros(0, dtype=np.int64),
            Spread(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)),
        )
    if keys.dtype != np.uint64:
        return _group_argsort(keys)
    idx_bits = max(1, (n - 1).bit_length())
    if key_bits + idx_bits <= 64:
        return _group_packed(keys, idx_bits)
    chunk_bits = 64 - key_bits
    if chunk_bits < 16:
        return _group_argsort(keys)
    size = 1 << chunk_bits
    uniqs, reps, spreads = [], [], []
    for start in range(0, n, size):
        u, r, spread = _group_packed(keys[start : start + size], chunk_bits)
        uniqs.append(u)
        reps.append(r + start)
        spreads.append(spread)
    all_u = np.concatenate(uniqs)
    all_r = np.concatenate(reps)
    g_u, g_r, g_spread = _group_argsort(all_u)
    # The first occurrence among chunk representatives is the global first
    # one, since chunks are in edge order and the stable sort keeps that order.
    return g_u, all_r[g_r], _Chained(g_spread, spreads)


class Spread:
    """Maps one value per group back onto the keys: ``spread(v)[e] == v[group of e]``.

    Kept as (order, group starts) rather than an inverse index, so the one
    random-access pass happens on the caller's (often narrower) values.
    """

    def __init__(self, order: np.ndarray, starts: np.ndarray) -> None:
        self.order = order
        self.starts = starts

    @property
    def size(self) -> int:
        return int(self.order.size)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        out = np.empty(self.order.size, dtype=values.dtype)
        out[self.order] = np.repeat(values, np.diff(self.starts, append=self.order.size))
        return out

    def inverse(self) -> np.ndarray:
        return self(np.arange(self.starts.size, dtype=np.int64))


class _Chained:
    """Spread to the chunks' distinct keys, then from each chunk to its keys."""

    def __init__(self, outer: Spread, inner: list[Spread]) -> None:
        self.outer = outer
        self.inner = inner

    @property
    def size(self) -> int:
        return sum(sp.size for sp in self.inner)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        per_chunk_key = self.outer(values)
        out = np.empty(self.size, dtype=values.dtype)
        at = lo = 0
        for sp in self.inner:
            n_u = sp.starts.size
            out[at : at + sp.size] = sp(per_chunk_key[lo : lo + n_u])
            at += sp.size
            lo += n_u
        return out

    def inverse(self) -> np.ndarray:
        return self(np.arange(self.outer.starts.size, dtype=np.int64))


def _group_packed(keys: np.ndarray, idx_bits: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = keys.size
    shift = np.uint64(idx_bits)
    packed = keys << shift
    packed |= np.arange(n, dtype=np.uint64)
    packed.sort()
    order = (packed & np.uint64((1 << idx_bits) - 1)).astype(np.int64)
    packed >>= shift
    return _finish(packed, order)


def _group_argsort(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    order = np.argsort(keys, kind="stable")
    return _finish(keys[order], order)


def _finish(s: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = s.size
    first = np.empty(n, dtype=bool)
    first[0] = True
    if s.dtype.kind == "V":
        w = s.view(np.uint64).reshape(n, -1)
        np.any(w[1:] != w[:-1], axis=1, out=first[1:])
    else:
        np.not_equal(s[1:], s[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    return s[starts], order[starts], Spread(order, starts)
