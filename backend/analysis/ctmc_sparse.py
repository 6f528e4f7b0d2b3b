"""Compiled sparse kernels of the CTMC solver: generator assembly, the
transposed off-diagonal part, SOR sweeps and the residual.

Q is kept as scipy CSR (int32 indices, float64 values). The steady-state
solver works on A = Q^T without its diagonal, in compressed rows, and on
d = -diag(Q): a Gauss-Seidel / SOR sweep over pi Q = 0 updates
x_i = sum_{j != i} q_ji x_j / (-q_ii) in place (Stewart 1994, section 3.3).

When A has at most 65,536 distinct values (the usual GSPN case: a handful
of rates, times enabling degrees) its values are stored as uint8 or uint16
codes into a table of the distinct values, the "compact MSR" storage of
the PRISM sparse engine (Kwiatkowska, Mehmood, Norman and Parker 2002):
a sweep then reads 5 or 6 bytes per entry instead of 12, and a sweep is
memory-bound.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# Distinct values up to which A's values are stored as codes.
MAX_CODES = 1 << 16


@njit(cache=True)
def assemble_generator(ptr, dst, rate, n):
    """CSR arrays of Q from rate edges in compressed rows.

    ``ptr`` (n + 1), ``dst``, ``rate``: the edges of state i are
    ``ptr[i]:ptr[i+1]``, in any order. Duplicates are summed, self-loops
    dropped (on the diagonal they cancel), each row sorted with its
    diagonal -sum of its rates; a row without other targets stays empty
    (an absorbing or looping state).

    Returns:
        (indptr int64, indices int32, data float64), trimmed by the caller.
    """
    indptr = np.zeros(n + 1, dtype=np.int64)
    size = ptr[n] + n
    indices = np.empty(size, dtype=np.int32)
    data = np.empty(size, dtype=np.float64)
    k = 0
    for i in range(n):
        a, b = ptr[i], ptr[i + 1]
        start = k
        total = 0.0
        for e in range(a, b):
            j = dst[e]
            if j == i:
                continue
            # Insertion into the sorted row (rows hold a few entries).
            pos = k
            while pos > start and indices[pos - 1] > j:
                pos -= 1
            if pos > start and indices[pos - 1] == j:
                data[pos - 1] += rate[e]
            else:
                for q in range(k, pos, -1):
                    indices[q] = indices[q - 1]
                    data[q] = data[q - 1]
                indices[pos] = j
                data[pos] = rate[e]
                k += 1
            total += rate[e]
        if k > start:
            pos = k
            while pos > start and indices[pos - 1] > i:
                pos -= 1
            for q in range(k, pos, -1):
                indices[q] = indices[q - 1]
                data[q] = data[q - 1]
            indices[pos] = i
            data[pos] = -total
            k += 1
        indptr[i + 1] = k
    return indptr, indices, data


@njit(cache=True)
def _code_map(max_codes):
    """An empty open-addressing map from value bit patterns to codes, with
    room for ``max_codes`` (load at most 1/4): (slot_key, slot_code, table)."""
    size = 1
    while size < 4 * max_codes:
        size *= 2
    slot_key = np.zeros(size, dtype=np.uint64)
    slot_code = np.full(size, -1, dtype=np.int64)
    table = np.empty(max_codes, dtype=np.float64)
    return slot_key, slot_code, table


@njit(cache=True, inline="always")
def _slot_of(slot_key, slot_code, x):
    """The slot of bit pattern ``x``: its own, or the empty one it would take."""
    mask = np.uint64(slot_key.size - 1)
    h = ((x * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(40)) & mask
    while slot_code[h] >= 0 and slot_key[h] != x:
        h = (h + np.uint64(1)) & mask
    return h


@njit(cache=True)
def _transpose_counts(indptr, indices, data, n, max_codes):
    """The first pass of the transpose: A's row pointers, d, and (when
    ``max_codes`` > 0) the map of A's distinct values; ``ok`` is False when
    there are more than ``max_codes`` of them."""
    count = np.zeros(n + 1, dtype=np.int64)
    diag = np.zeros(n, dtype=np.float64)
    slot_key, slot_code, table = _code_map(max(max_codes, 1))
    bits = data.view(np.uint64)
    n_codes = 0
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            if j == i:
                diag[i] = -data[e]
                continue
            count[j + 1] += 1
            if max_codes == 0:
                continue
            h = _slot_of(slot_key, slot_code, bits[e])
            if slot_code[h] < 0:
                if n_codes == max_codes:
                    return count, diag, slot_key, slot_code, table[:0], False
                slot_key[h] = bits[e]
                slot_code[h] = n_codes
                table[n_codes] = data[e]
                n_codes += 1
    for j in range(n):
        count[j + 1] += count[j]
    return count, diag, slot_key, slot_code, table[:n_codes], True


@njit(cache=True)
def _transpose_fill(indptr, indices, data, n, a_ptr, slot_key, slot_code, a_idx, codes, a_val):
    """The second pass: A's column indices, and its value codes (``codes``
    not empty) or values, by a counting sort over the rows of Q; rows of A
    come out sorted because rows of Q are visited in order."""
    bits = data.view(np.uint64)
    coded = codes.size > 0
    fill = a_ptr[:n].copy()
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            if j != i:
                f = fill[j]
                a_idx[f] = i
                if coded:
                    codes[f] = slot_code[_slot_of(slot_key, slot_code, bits[e])]
                else:
                    a_val[f] = data[e]
                fill[j] = f + 1


def transpose_offdiagonal(indptr, indices, data, n):
    """A = Q^T without the diagonal (CSR) and d = -diag(Q):
    ``(a_ptr, a_idx, a_val, d)``, by a counting sort by column."""
    indptr = np.asarray(indptr, dtype=np.int64)
    a_ptr, diag, slot_key, slot_code, _, _ = _transpose_counts(indptr, indices, data, n, 0)
    nnz = int(a_ptr[n])
    a_idx = np.empty(nnz, dtype=np.int32)
    a_val = np.empty(nnz, dtype=np.float64)
    no_codes = np.empty(0, dtype=np.uint8)
    _transpose_fill(indptr, indices, data, n, a_ptr, slot_key, slot_code, a_idx, no_codes, a_val)
    return a_ptr, a_idx, a_val, diag


def coded_transpose(indptr, indices, data, n, max_codes=MAX_CODES):
    """A = Q^T without its diagonal, its values as codes, and d = -diag(Q):
    ``(a_ptr, a_idx, codes, table, d)`` with ``table[codes[e]]`` the value of
    entry e (uint8 codes when at most 256 values are distinct), or None when
    more than ``max_codes`` are. The same A, entry for entry, as
    :func:`transpose_offdiagonal`, without its float64 copy of A's values."""
    indptr = np.asarray(indptr, dtype=np.int64)
    a_ptr, diag, slot_key, slot_code, table, ok = _transpose_counts(
        indptr, indices, data, n, max_codes
    )
    if not ok:
        return None
    nnz = int(a_ptr[n])
    a_idx = np.empty(nnz, dtype=np.int32)
    codes = np.empty(nnz, dtype=np.uint8 if table.size <= 256 else np.uint16)
    no_values = np.empty(0, dtype=np.float64)
    _transpose_fill(indptr, indices, data, n, a_ptr, slot_key, slot_code, a_idx, codes, no_values)
    return a_ptr, a_idx, codes, table, diag


@njit(cache=True, inline="always")
def _row_dot(a_ptr, a_idx, a_val, codes, table, x, i):
    """(A x)_i, the values read through their codes when ``codes`` is not empty."""
    acc = 0.0
    if codes.size:
        for e in range(a_ptr[i], a_ptr[i + 1]):
            acc += table[codes[e]] * x[a_idx[e]]
    else:
        for e in range(a_ptr[i], a_ptr[i + 1]):
            acc += a_val[e] * x[a_idx[e]]
    return acc


@njit(cache=True)
def sor_sweeps(a_ptr, a_idx, a_val, codes, table, diag, x, omega, k):
    """k SOR sweeps x_i <- (1 - omega) x_i + omega (A x)_i / d_i in place
    (Stewart 1994, section 3.3), then x normalised to sum 1.

    The iteration is linear and homogeneous, so normalising once per call
    instead of once per sweep changes only the rounding. ``a_val`` holds
    A's values, or is empty and ``codes`` index ``table``.
    """
    n = x.shape[0]
    for _ in range(k):
        for i in range(n):
            acc = _row_dot(a_ptr, a_idx, a_val, codes, table, x, i)
            x[i] = (1.0 - omega) * x[i] + omega * (acc / diag[i])
    total = 0.0
    for i in range(n):
        total += x[i]
    inv = 1.0 / total
    for i in range(n):
        x[i] *= inv


@njit(cache=True, parallel=True)
def residual_l1(a_ptr, a_idx, a_val, codes, table, diag, x):
    """||x Q||_1 = sum_i |(A x)_i - d_i x_i|, rows in parallel."""
    n = x.shape[0]
    out = 0.0
    for i in prange(n):
        out += abs(_row_dot(a_ptr, a_idx, a_val, codes, table, x, i) - diag[i] * x[i])
    return out


@njit(cache=True)
def open_components(indptr, indices, data, label, n_comp):
    """Which strongly connected components have a positive rate leaving them."""
    out = np.zeros(n_comp, dtype=np.bool_)
    for i in range(indptr.size - 1):
        c = label[i]
        if out[c]:
            continue
        for e in range(indptr[i], indptr[i + 1]):
            if data[e] > 0 and label[indices[e]] != c:
                out[c] = True
                break
    return out
