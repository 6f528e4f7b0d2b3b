"""The numba kernels of the compiled reachability search: the fallback when
the C library (:mod:`backend.analysis.native`) is not built.

:func:`bfs` is the search :mod:`backend.analysis.explore_compiled` drives
(that module's docstring describes it); ``backend/analysis/_reach.c`` is the
same search in C, argument for argument. Kernels are compiled once and
cached on disk (``cache=True``), so a second process starts warm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Kernel exit codes.
DONE, GROW, WIDEN, LIMIT = 0, 1, 2, 3
TAG_MASK = np.uint64(0xFFFFFFFF00000000)
INDEX_MASK = np.uint64(0xFFFFFFFF)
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


@njit(cache=True, inline="always")
def _slot(h: np.uint64, s: int) -> np.uint64:
    """Table entry of state ``s``: the high half of its hash as a tag, s + 1 below."""
    return (h & TAG_MASK) | np.uint64(s + 1)


@njit(cache=True)
def rebuild_table(keys: np.ndarray, n: int, table: np.ndarray) -> None:
    """Insert states 0..n-1 into an empty ``table`` (size a power of two).

    A slot is one word whatever the key width: the state index + 1 in the low
    half (0 = empty) and the hash's high half as a tag, so a probe compares
    the stored key only when the tags agree, and the table costs 8 bytes per
    slot even when a key spans many words.
    """
    table[:] = 0
    n_words = keys.shape[1]
    mask = np.uint64(table.size - 1)
    for s in range(n):
        hv = _hash(keys, s, n_words)
        h = hv & mask
        while table[h] != 0:
            h = (h + np.uint64(1)) & mask
        table[h] = _slot(hv, s)


@njit(cache=True, inline="always")
def _overflows(m, t, d_ptr, d_idx, d_val, field_max, need):
    """Whether firing ``t`` at ``m`` puts more tokens on a place than its bit
    field holds; ``need[p]`` is raised to the count each such place reaches."""
    over = False
    for a in range(d_ptr[t], d_ptr[t + 1]):
        p = d_idx[a]
        v = m[p] + d_val[a]
        if v > field_max[p]:
            if v > need[p]:
                need[p] = v
            over = True
    return over


@njit(cache=True, inline="always")
def _probe(table, keys, key, row, hv, mask):
    """Find row ``row`` of ``key`` (hash ``hv``) in ``table`` by linear probing.

    Returns (state index or -1, slot): the slot holds that state, or is the
    empty one where the key goes in. The stored key is compared only when
    the tags agree (see :func:`rebuild_table`).
    """
    tag = hv & TAG_MASK
    h = hv & mask
    while True:
        r = table[h]
        if r == 0:
            return np.int64(-1), h
        if (r & TAG_MASK) == tag:
            j = np.int64(r & INDEX_MASK) - 1
            same = True
            for w in range(keys.shape[1]):
                if keys[j, w] != key[row, w]:
                    same = False
                    break
            if same:
                return j, h
        h = (h + np.uint64(1)) & mask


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
    comp_ptr,
    comp_places,
    comp_word,
    comp_shift,
    comp_mask,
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
    dk_ptr,
    dk_word,
    dk_val,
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
    mask = np.uint64(table.size - 1)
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
        # Decode the marked places of s (zero words are skipped: they hold
        # no counted place's token).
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
        # A state-machine component's field is the code of its one marked place.
        for k in range(comp_word.size):
            at = np.int64((keys[s, comp_word[k]] >> comp_shift[k]) & comp_mask[k])
            p = comp_places[comp_ptr[k] + at]
            m[p] = 1
            touched[n_touched] = p
            n_touched += 1
            total += 1
            if bounds[p] < 1:
                bounds[p] = 1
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
            or 10 * (n + n_cand) > 7 * table.size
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
            # Written out, like the GSPN search, where a shared helper measured slower.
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
            if _overflows(m, t, d_ptr, d_idx, d_val, field_max, need):
                widen = True
            if widen:
                continue
            # The successor's key: the parent's plus the packed change of
            # t on the words its arcs touch (sparse: no T x words table).
            for w in range(n_words):
                succ[0, w] = keys[s, w]
            for a in range(dk_ptr[t], dk_ptr[t + 1]):
                succ[0, dk_word[a]] += dk_val[a]
            hv = _hash(succ, 0, n_words)
            found, h = _probe(table, keys, succ, 0, hv, mask)
            if found < 0:
                if n >= max_states:
                    truncated = True
                    continue
                for w in range(n_words):
                    keys[n, w] = succ[0, w]
                table[h] = _slot(hv, n)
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


@njit(cache=True)
def table_lookup(table: np.ndarray, keys: np.ndarray, key: np.ndarray) -> int:
    """State index of packed ``key`` in ``table`` (over the rows of ``keys``), or -1."""
    n_words = key.size
    mask = np.uint64(table.size - 1)
    row = key.reshape(1, n_words)
    return _probe(table, keys, row, 0, _hash(row, 0, n_words), mask)[0]
