"""The compiled Karp-Miller construction (``_cover.c``), through ctypes.

The kernel builds the coverability tree of :mod:`backend.analysis.coverability`
node for node (the Python loop there is the reference and the fallback) on
the sparse compiled net, storing each distinct marking once as its marked
places (see the C file's header for the memory layout). :func:`library` is
None when the library was not built (no C compiler at install) or
``RTM_NATIVE=0``; :func:`coverability_arrays` then must not be called.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numpy as np

from backend.analysis import native
from backend.petri.compiled import NO_CAPACITY, CompiledNet

__all__ = ["OMEGA_VALUE", "TreeArrays", "coverability_arrays", "library"]

OMEGA_VALUE = 1 << 62
"""Omega in the kernel's int64 counts (``OMEGA_VALUE`` of _cover.c)."""

# Node ids are int32 in the kernel.
MAX_NODES = (1 << 31) - 1
# Transitions up to which the kernel tests every one at every node; past it,
# only the consumers of the marked places and the transitions without inputs.
SMALL_NET = 128

_PROGRESS = ctypes.CFUNCTYPE(None, ctypes.c_int64, ctypes.c_int64)


class _Net(ctypes.Structure):
    """``rtm_cover_net`` of _cover.c: CompiledNet's CSR arrays, m0, the exact places."""

    _fields_ = native.c_struct_fields(
        "pre_ptr inh_ptr cap_ptr d_ptr pre_idx inh_idx cap_idx d_idx "
        "pre_w inh_w cap_lim d_val exact m0 cons_ptr cons_t free_t",
        "n_places n_transitions n_free small_net",
    )


class TreeArrays(NamedTuple):
    """The tree as the kernel leaves it.

    Node i has ``parent[i]`` (-1 for the root), ``via[i]`` (transition index,
    -1 for the root), ``depth[i]``, ``kind[i]`` (0 new, 1 duplicate,
    2 terminal) and the marking ``mark[i]``, a row of the distinct markings:
    row r holds the counts ``values[row_ptr[r]:row_ptr[r+1]]`` (OMEGA_VALUE
    for omega) of the places ``places[...]`` of the same slice, and
    ``row_first[r]`` is the first node with that marking.
    """

    parent: np.ndarray
    via: np.ndarray
    depth: np.ndarray
    mark: np.ndarray
    kind: np.ndarray
    row_ptr: np.ndarray
    row_first: np.ndarray
    places: np.ndarray
    values: np.ndarray
    complete: bool


@cache
def library() -> ctypes.CDLL | None:
    """The loaded ``_cover`` library, or None (not built, or ``RTM_NATIVE=0``)."""
    lib = native.load_extension("_cover")
    if lib is None:
        return None
    p = ctypes.c_void_p
    lib.rtm_cover_build.argtypes = [ctypes.POINTER(_Net), ctypes.c_int64, _PROGRESS]
    lib.rtm_cover_build.restype = p
    lib.rtm_cover_sizes.argtypes = [p, p]
    lib.rtm_cover_sizes.restype = None
    lib.rtm_cover_copy.argtypes = [p] * 10
    lib.rtm_cover_copy.restype = None
    lib.rtm_cover_free.argtypes = [p]
    lib.rtm_cover_free.restype = None
    return lib


def exact_places(net: CompiledNet) -> np.ndarray:
    """Places the omega rule compares by equality and never raises: those with
    a capacity and those read by inhibitor arcs (coverability's docstring)."""
    exact = net.capacity != NO_CAPACITY
    exact[net.inhibit_csr.index] = True
    return exact


def _c_net(net: CompiledNet, held: list[np.ndarray]) -> _Net:
    """The ``rtm_cover_net`` of ``net``: its CSR arrays as C reads them (int64
    row pointers and values, int32 places); the arrays converted on the
    way are appended to ``held``, which the caller keeps alive."""

    def keep(a: np.ndarray, dtype: type) -> int:
        a = np.ascontiguousarray(a, dtype=dtype)
        held.append(a)
        return native.ptr(a)

    fields: dict[str, int] = {}
    for name, rel, value in (
        ("pre", net.pre_csr, "w"),
        ("inh", net.inhibit_csr, "w"),
        ("cap", net.cap, "lim"),
        ("d", net.delta, "val"),
    ):
        fields[f"{name}_ptr"] = keep(rel.ptr, np.int64)
        fields[f"{name}_idx"] = keep(rel.index, np.int32)
        fields[f"{name}_{value}"] = keep(rel.value, np.int64)
    fields["exact"] = keep(exact_places(net).astype(np.uint8), np.uint8)
    fields["m0"] = keep(net.m0, np.int64)
    fields["cons_ptr"] = keep(net.consumers.ptr, np.int64)
    fields["cons_t"] = keep(net.consumers.index, np.int32)
    free = np.flatnonzero(np.diff(net.pre_csr.ptr) == 0)
    fields["free_t"] = keep(free, np.int32)
    return _Net(
        **fields,
        n_places=net.n_places,
        n_transitions=net.n_transitions,
        n_free=free.size,
        small_net=SMALL_NET,
    )


def coverability_arrays(
    net: CompiledNet, max_nodes: int, progress: Callable[[int, int], None] | None = None
) -> TreeArrays:
    """Run the C construction on ``net`` (at most ``max_nodes`` nodes).

    Raises:
        native.NativeError: the kernel ran out of memory.
    """
    lib = library()
    assert lib is not None
    held: list[np.ndarray] = []
    c_net = _c_net(net, held)
    callback = _PROGRESS(progress) if progress is not None else _PROGRESS()
    handle = lib.rtm_cover_build(ctypes.byref(c_net), min(max_nodes, MAX_NODES), callback)
    if not handle:
        raise native.NativeError("no memory for the coverability tree")
    try:
        sizes = np.zeros(4, dtype=np.int64)
        lib.rtm_cover_sizes(handle, native.ptr(sizes))
        n_nodes, n_rows, n_entries, complete = (int(v) for v in sizes)
        out = TreeArrays(
            parent=np.empty(n_nodes, dtype=np.int32),
            via=np.empty(n_nodes, dtype=np.int32),
            depth=np.empty(n_nodes, dtype=np.int32),
            mark=np.empty(n_nodes, dtype=np.int32),
            kind=np.empty(n_nodes, dtype=np.uint8),
            row_ptr=np.empty(n_rows + 1, dtype=np.int64),
            row_first=np.empty(n_rows, dtype=np.int32),
            places=np.empty(n_entries, dtype=np.int32),
            values=np.empty(n_entries, dtype=np.int64),
            complete=bool(complete),
        )
        # The arrays in rtm_cover_copy's order, which is the fields' order.
        lib.rtm_cover_copy(handle, *(native.ptr(a) for a in out[:-1]))
    finally:
        lib.rtm_cover_free(handle)
    return out
