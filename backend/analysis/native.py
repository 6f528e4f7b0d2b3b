"""The C kernels of the reachability analysis (``_reach.c``), through ctypes.

The library is built with the package (``pip install -e .`` compiles it as an
optional extension). :func:`library` returns None when it is missing (no C
compiler at install, or a source tree never installed), and every caller
then runs its numba or numpy fallback: same results, slower start. Setting
``RTM_NATIVE=0`` forces the fallbacks (tests compare the two).

Why C and not only numba: loading numba and its cached machine code costs a
process about a second, several times the whole search of a net with half
a million markings; a shared library loads in about a millisecond.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import os
from functools import cache
from pathlib import Path

import numpy as np

__all__ = [
    "NativeError",
    "enabled_together",
    "library",
    "liveness_facts",
    "load_extension",
    "scc",
]

_I64 = ctypes.c_int64
_P = ctypes.c_void_p


class NativeError(MemoryError):
    """A C kernel could not allocate its scratch memory."""


def c_struct_fields(pointers: str, integers: str) -> list[tuple[str, type]]:
    """ctypes ``_fields_`` of a C struct: its pointer members, then its int64
    members, each named in the struct's order."""
    return [(name, _P) for name in pointers.split()] + [(name, _I64) for name in integers.split()]


class Net(ctypes.Structure):
    """``rtm_net`` of _reach.c: the net's CSR arrays and the key layout."""

    _fields_ = c_struct_fields(
        (
            "field_word field_max word_ptr word_places field_shift pre_ptr pre_idx "
            "pre_w inh_ptr inh_idx inh_w cap_ptr cap_idx cap_lim d_ptr d_idx d_val "
            "dk_ptr dk_word dk_val cons_ptr cons_t free_t fast ft_ptr ft_word fg_ptr "
            "fg_word ft_mask fg_mask ft_val comp_ptr comp_places comp_word comp_shift comp_mask"
        ),
        "n_free n_places n_transitions n_words decode_always n_comp",
    )


class Buffers(ctypes.Structure):
    """``rtm_buffers`` of _reach.c: the search's growing arrays and their capacities."""

    _fields_ = c_struct_fields(
        "keys table src dst trans parent counters bounds need rowptr",
        "key_rows table_size edge_room trans_bytes max_states key_words grows_here pause_at",
    )


def load_extension(stem: str) -> ctypes.CDLL | None:
    """The C library ``stem`` built beside this module (``_reach``,
    ``_cover``), or None (not built, or ``RTM_NATIVE=0``)."""
    if os.environ.get("RTM_NATIVE", "1") == "0":
        return None
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"{stem}{suffix}"
        if path.exists():
            try:
                return ctypes.CDLL(str(path))
            except OSError:
                return None
    return None


@cache
def library() -> ctypes.CDLL | None:
    """The loaded C library, or None (not built, or ``RTM_NATIVE=0``)."""
    lib = load_extension("_reach")
    if lib is None:
        return None
    lib.rtm_bfs.argtypes = [ctypes.POINTER(Net), ctypes.POINTER(Buffers)]
    lib.rtm_bfs.restype = _I64
    lib.rtm_bounds.argtypes = [ctypes.POINTER(Net), _P, _I64, _P, _P]
    lib.rtm_bounds.restype = None
    lib.rtm_rebuild_table.argtypes = [_P, _I64, _I64, _P, _I64]
    lib.rtm_rebuild_table.restype = None
    lib.rtm_reserve.argtypes = [ctypes.POINTER(Buffers), _I64, _I64, _I64, _I64]
    lib.rtm_reserve.restype = _I64
    lib.rtm_shrink.argtypes = [ctypes.POINTER(Buffers), _I64, _I64]
    lib.rtm_shrink.restype = None
    lib.rtm_release.argtypes = [ctypes.POINTER(Buffers)]
    lib.rtm_release.restype = None
    lib.rtm_csr_ptr.argtypes = [_I64, _P, _I64, _P]
    lib.rtm_csr_ptr.restype = None
    lib.rtm_scc.argtypes = [_I64, _P, _P, _I64, _P, _P, _P]
    lib.rtm_scc.restype = _I64
    lib.rtm_liveness.argtypes = [_I64, _I64, _I64, _P, _P, _P, _I64, _P, _P, _P, _P, _P, _P, _P]
    lib.rtm_liveness.restype = _I64
    lib.rtm_enabled_together.argtypes = [_I64, _I64, _P, _P, _I64, _I64, _P, _P, _P, _P, _P]
    lib.rtm_enabled_together.restype = _I64
    return lib


def ptr(a: np.ndarray) -> int:
    """Address of a C-contiguous array's data (the caller keeps ``a`` alive)."""
    assert a.flags.c_contiguous
    return a.ctypes.data


def csr_ptr(src: np.ndarray, n_states: int) -> np.ndarray:
    """(n_states + 1,) int64 row pointers of edges sorted by source (one C
    pass; np.bincount would first copy src to int64)."""
    out = np.empty(n_states + 1, dtype=np.int64)
    lib = library()
    if lib is None:
        out[0] = 0
        np.cumsum(np.bincount(src, minlength=n_states), out=out[1:])
        return out
    src = np.ascontiguousarray(src, dtype=np.int32)
    lib.rtm_csr_ptr(src.size, ptr(src), n_states, ptr(out))
    return out


def scc(
    n_states: int, indptr: np.ndarray, dst: np.ndarray, rooted: bool = False
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Strongly connected components by the C iterative Tarjan.

    ``rooted``: every state is reachable from state 0 (a complete
    reachability graph); the component of 0 is then found first, as the
    states that reach 0, by a breadth-first search over the reversed edges
    (``reach_root`` in _reach.c), and the depth-first walk does the rest.

    Returns ``(n, label, members, comp_ptr)``: label (int32) per state, and
    the states of component c as ``members[comp_ptr[c]:comp_ptr[c + 1]]``.
    """
    lib = library()
    assert lib is not None
    dst = np.ascontiguousarray(dst, dtype=np.int32)
    label = np.empty(n_states, dtype=np.int32)
    members = np.empty(n_states, dtype=np.int32)
    comp_ptr = np.empty(n_states + 1, dtype=np.int64)
    n = lib.rtm_scc(
        n_states, ptr(indptr), ptr(dst), int(rooted), ptr(label), ptr(members), ptr(comp_ptr)
    )
    if n < 0:
        raise NativeError("no memory for the strongly connected components")
    return int(n), label, members, comp_ptr[: n + 1]


def liveness_facts(
    n_states: int,
    n_transitions: int,
    indptr: np.ndarray,
    dst: np.ndarray,
    trans: np.ndarray,
    comps: tuple[int, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(bottom, fires, cyclic, per_t)`` of :c:func:`rtm_liveness` (bools and int64)."""
    lib = library()
    assert lib is not None
    n_comp, label, members, comp_ptr = comps
    trans = np.ascontiguousarray(trans)
    bottom = np.empty(n_comp, dtype=np.uint8)
    fires = np.empty(n_transitions, dtype=np.uint8)
    cyclic = np.empty(n_transitions, dtype=np.uint8)
    per_t = np.empty(n_transitions, dtype=np.int64)
    code = lib.rtm_liveness(
        n_states,
        n_comp,
        n_transitions,
        ptr(indptr),
        ptr(np.ascontiguousarray(dst, dtype=np.int32)),
        ptr(trans),
        trans.itemsize,
        ptr(label),
        ptr(members),
        ptr(comp_ptr),
        ptr(bottom),
        ptr(fires),
        ptr(cyclic),
        ptr(per_t),
    )
    if code < 0:
        raise NativeError("no memory for the liveness levels")
    return bottom.view(bool), fires.view(bool), cyclic.view(bool), per_t


def enabled_together(
    n_states: int,
    n_transitions: int,
    indptr: np.ndarray,
    trans: np.ndarray,
    pairs: list[tuple[int, int]],
) -> np.ndarray:
    """For each pair of transition indices, the first state enabling both, or -1."""
    lib = library()
    assert lib is not None
    pa = np.array([a for a, _ in pairs], dtype=np.int64)
    pb = np.array([b for _, b in pairs], dtype=np.int64)
    ends = np.concatenate([pa, pb])
    order = np.argsort(ends, kind="stable")
    pt_pair = (order % max(len(pairs), 1)).astype(np.int64)
    pt_ptr = np.zeros(n_transitions + 1, dtype=np.int64)
    np.cumsum(np.bincount(ends, minlength=n_transitions), out=pt_ptr[1:])
    first = np.empty(len(pairs), dtype=np.int64)
    trans = np.ascontiguousarray(trans)
    code = lib.rtm_enabled_together(
        n_states,
        n_transitions,
        ptr(indptr),
        ptr(trans),
        trans.itemsize,
        len(pairs),
        ptr(pa),
        ptr(pb),
        ptr(pt_ptr),
        ptr(pt_pair),
        ptr(first),
    )
    if code < 0:
        raise NativeError("no memory for the conflict check")
    return first
