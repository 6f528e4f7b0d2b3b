"""The growing buffers of the C reachability search, in C heap memory.

The search's keys, parent edges, row pointers, edge targets and labels and
its hash table grow as states are found. Held in numpy arrays, each growth
copies the used part into a new array and rebuilds the table from every key;
on the philosophers net with half a million markings that was about a
quarter of the search. Here they are blocks of ``_reach.c``'s heap grown by
``rtm_reserve``: realloc moves a large block by remapping its pages (no copy,
and the new room is not touched until the search writes it), and the table
is rehashed from its own slots, whose tags hold the bits that place them.

Python sees the blocks through numpy arrays that keep the blocks alive (an
array's base is a :class:`_Block`, which holds the :class:`SearchMemory`), so
the memory is freed when the last array over it goes, never before.
"""

from __future__ import annotations

import ctypes

import numpy as np

from backend.analysis import native


class SearchMemory:
    """The ``rtm_buffers`` blocks of one search, owned by the C library."""

    def __init__(self, lib: ctypes.CDLL, trans_dtype: np.dtype) -> None:
        self._lib = lib
        self.trans_dtype = np.dtype(trans_dtype)
        self.buf = native.Buffers()
        self.buf.trans_bytes = self.trans_dtype.itemsize

    def reserve(self, n_words: int, key_rows: int, edge_room: int, table_size: int) -> None:
        """Room for ``key_rows`` keys of ``n_words`` words, ``edge_room``
        edges and a table of ``table_size`` slots (see ``rtm_reserve``)."""
        if self._lib.rtm_reserve(ctypes.byref(self.buf), n_words, key_rows, edge_room, table_size):
            raise native.NativeError(
                f"no memory for {key_rows:,} states and {edge_room:,} edges of the search"
            )

    def shrink(self, n_states: int, n_edges: int) -> None:
        """Cut to ``n_states`` states and ``n_edges`` edges; free the table."""
        self._lib.rtm_shrink(ctypes.byref(self.buf), n_states, n_edges)

    def arrays(self) -> dict[str, np.ndarray]:
        """Arrays over the blocks as they are now (a later reserve or shrink
        may move a block: take them again after either)."""
        b = self.buf
        rows = b.key_rows
        return {
            "keys": self._view(b.keys, np.uint64, (rows, b.key_words)),
            "parent": self._view(b.parent, np.int64, (rows,)),
            "rowptr": self._view(b.rowptr, np.int64, (rows + 1,)),
            "dst": self._view(b.dst, np.int32, (b.edge_room,)),
            "trans": self._view(b.trans, self.trans_dtype, (b.edge_room,)),
            "table": self._view(b.table, np.uint64, (b.table_size,)),
        }

    def _view(self, address: int | None, dtype, shape: tuple[int, ...]) -> np.ndarray:
        if not address or 0 in shape:
            return np.zeros(shape, dtype=dtype)
        return np.asarray(_Block(self, address, np.dtype(dtype), shape))

    def __del__(self) -> None:
        lib = getattr(self, "_lib", None)
        if lib is not None:
            lib.rtm_release(ctypes.byref(self.buf))


class _Block:
    """One block of a :class:`SearchMemory` seen as an array: numpy keeps this
    object as the array's base, and with it the memory."""

    def __init__(
        self, owner: SearchMemory, address: int, dtype: np.dtype, shape: tuple[int, ...]
    ) -> None:
        self.owner = owner
        self.__array_interface__ = {
            "data": (address, False),
            "typestr": dtype.str,
            "shape": shape,
            "version": 3,
        }
