"""The C search's buffers (:mod:`backend.analysis.native_buffers`): growth
keeps what they hold, the grown hash table is a valid linear-probing table
of the same slots, and arrays over the memory keep it alive."""

from __future__ import annotations

import gc

import numpy as np

from backend.analysis import native
from backend.analysis.explore_compiled import rebuild_table
from backend.analysis.native_buffers import SearchMemory
from backend.analysis.reachability import explore
from backend.petri import CompiledNet
from tests.analysis.reach_netgen import philosophers


def _memory() -> SearchMemory:
    lib = native.library()
    assert lib is not None, "the C library is built with the package"
    return SearchMemory(lib, np.dtype(np.int16))


def _home(slot: np.ndarray, size: int) -> np.ndarray:
    """Home slot of each stored slot value: the hash's top log2(size) bits,
    kept in the slot's tag (_reach.c)."""
    return (slot >> np.uint64(64 - int(size).bit_length() + 1)).astype(np.int64)


def _valid_linear_probing(table: np.ndarray) -> bool:
    """Every stored slot is reached from its home without crossing an empty
    slot (Knuth 1998, sec. 6.4, algorithm L): what a lookup needs."""
    size = table.size
    full = table != 0
    for i in np.flatnonzero(full):
        h = int(_home(table[i : i + 1], size)[0])
        path = np.arange(h, h + ((i - h) % size) + 1) % size
        if not full[path].all():
            return False
    return True


def test_growth_keeps_keys_edges_and_the_table() -> None:
    mem = _memory()
    mem.reserve(2, 100, 1_000, 1 << 8)
    a = mem.arrays()
    rng = np.random.default_rng(7)
    n = 150  # more keys than the first table holds at 70 %: it must grow
    keys = rng.integers(0, 2**63, size=(n, 2), dtype=np.int64).view(np.uint64)
    mem.reserve(2, n, 1_000, 1 << 8)
    a = mem.arrays()
    a["keys"][:n] = keys
    a["dst"][:1_000] = np.arange(1_000, dtype=np.int32)
    a["trans"][:1_000] = np.arange(1_000, dtype=np.int16) % 77
    rebuild_table(a["keys"], n, a["table"])
    before = np.sort(a["table"][a["table"] != 0])
    assert before.size == n and _valid_linear_probing(a["table"])
    for size in (1 << 9, 1 << 12):
        mem.reserve(2, 50_000, 3_000_000, size)  # pages moved, not copied: same contents
        a = mem.arrays()
        assert a["table"].size == size and _valid_linear_probing(a["table"])
        assert (np.sort(a["table"][a["table"] != 0]) == before).all()
        assert (a["keys"][:n] == keys).all()
        assert (a["dst"][:1_000] == np.arange(1_000)).all()
        assert (a["trans"][:1_000] == np.arange(1_000) % 77).all()
    # a rebuild from the keys gives the same slots the growth placed
    rebuilt = np.zeros_like(a["table"])
    rebuild_table(a["keys"], n, rebuilt)
    assert (np.sort(rebuilt[rebuilt != 0]) == before).all()
    mem.shrink(n, 1_000)
    a = mem.arrays()
    assert a["keys"].shape == (n, 2) and a["dst"].size == 1_000 and a["table"].size == 0
    assert (a["keys"] == keys).all() and (a["dst"] == np.arange(1_000)).all()


def test_arrays_keep_the_search_memory_alive() -> None:
    cn = CompiledNet.from_net(philosophers(7))  # 2,187 markings, past the first buffers
    ss = explore(cn)
    dst, trans = ss.dst, ss.transition
    expected = (dst.copy(), trans.copy())
    del ss
    gc.collect()
    for _ in range(3):  # other searches map and unmap memory meanwhile
        explore(CompiledNet.from_net(philosophers(8)))
    assert (dst == expected[0]).all() and (trans == expected[1]).all()
