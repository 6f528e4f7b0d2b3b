"""The C kernels (backend/analysis/_reach.c) against independent methods:
the numba search they replace, scipy's strongly connected components, and
the numpy liveness and conflict code that runs when the library is absent.

The library must be built here (``pip install -e .`` compiles it); a test
that found it missing would compare the fallback with itself, so that fails.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from backend.analysis import conflicts, native, properties, reachability
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.net import PetriNet
from tests.analysis import reach_netgen as netgen
from tests.petri.test_kernel_differential import bounded_nets, component_nets

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


def test_the_library_is_built() -> None:
    assert native.library() is not None


def _explore(net: PetriNet, use_c: bool, monkeypatch: pytest.MonkeyPatch, **kw):
    with monkeypatch.context() as m:
        m.setattr(reachability, "_SMALL_WORK", 0)  # the compiled search, even on tiny nets
        m.setattr(reachability, "_SMALL_WORK_C", 0)
        if not use_c:
            m.setattr(native, "library", lambda: None)
        return reachability.explore(CompiledNet.from_net(net), **kw)


def _same_search(net: PetriNet, monkeypatch: pytest.MonkeyPatch, **kw) -> None:
    c = _explore(net, True, monkeypatch, **kw)
    nb = _explore(net, False, monkeypatch, **kw)
    assert (c.n_states, c.n_edges, c.complete, c.expanded) == (
        nb.n_states,
        nb.n_edges,
        nb.complete,
        nb.expanded,
    )
    for a, b in (
        (c.src, nb.src),
        (c.dst, nb.dst),
        (c.transition, nb.transition),
        (c.parent_edge, nb.parent_edge),
        (c.markings, nb.markings),
        (c.place_maxima, nb.place_maxima),
    ):
        assert np.array_equal(a, b)
    assert c.max_total == nb.max_total
    # The row pointers the C search writes as it goes are those of its edges.
    counts = np.r_[0, np.cumsum(np.bincount(nb.src, minlength=nb.n_states))]
    assert nb.indptr is None
    assert np.array_equal(c.indptr, counts)
    assert np.array_equal(native.csr_ptr(nb.src, nb.n_states), counts)


@SETTINGS
@given(bounded_nets())
def test_c_search_equals_the_numba_search(net: PetriNet) -> None:
    """State for state and edge for edge, with weights, inhibitors, capacities
    and fields widened on the way."""
    with pytest.MonkeyPatch.context() as mp:
        _same_search(net, mp)


@SETTINGS
@given(component_nets())
def test_c_search_equals_the_numba_search_with_state_machine_components(
    drawn: tuple[PetriNet, list[list[str]], list[str]],
) -> None:
    """The same, on nets whose keys hold a field per state machine (weights,
    inhibitors, capacities and synchronisations on their places)."""
    with pytest.MonkeyPatch.context() as mp:
        _same_search(drawn[0], mp)


@pytest.mark.parametrize("limit", [1, 7, 40, 10_000])
def test_c_search_equals_the_numba_search_on_safe_nets_and_at_the_limit(
    limit: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Philosophers take the bit-mask path; the counter net widens its fields.
    counter = netgen.filling(60)  # a source filling p: its field widens twice
    for net in (netgen.philosophers(4), netgen.ring(150), counter):
        _same_search(net, monkeypatch, max_states=limit)


def _random_graph(rng: np.random.Generator, n: int, n_edges: int):
    src = np.sort(rng.integers(0, n, size=n_edges)).astype(np.int32)
    dst = rng.integers(0, n, size=n_edges).astype(np.int32)
    return src, dst


@pytest.mark.parametrize("rooted", [False, True])
@pytest.mark.parametrize("seed", range(8))
def test_tarjan_partition_equals_scipy(seed: int, rooted: bool) -> None:
    """Plain Tarjan on any graph; with ``rooted``, on graphs where every state
    is reachable from state 0 (a chain 0 -> 1 -> ... added), the component of
    0 found first by the search over the reversed edges."""
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    src, dst = _random_graph(rng, n, int(rng.integers(0, 3 * n)))
    if rooted:
        chain = np.arange(n - 1, dtype=np.int32)
        if seed % 2:  # and a way back to 0 from the end, so 0's component is big
            chain = np.r_[chain, n - 1]
        src, dst = np.r_[src, chain], np.r_[dst, (chain + 1) % n]
        order = np.argsort(src, kind="stable")
        src, dst = src[order].astype(np.int32), dst[order].astype(np.int32)
    k, label, members, comp_ptr = native.scc(n, native.csr_ptr(src, n), dst, rooted=rooted)
    g = scipy.sparse.csr_array((np.ones(src.size), (src, dst)), shape=(n, n))
    k2, label2 = connected_components(g, directed=True, connection="strong")
    assert k == k2
    # Same partition: the labels map one to one.
    pairs = set(zip(label.tolist(), label2.tolist(), strict=True))
    assert len(pairs) == k
    # Members list each component's states together.
    for c in range(k):
        assert set(members[comp_ptr[c] : comp_ptr[c + 1]].tolist()) == set(
            np.flatnonzero(label == c).tolist()
        )


def _figures(ss) -> tuple:
    return (
        properties.liveness_levels(ss),
        properties.home_states(ss).tolist(),
        properties.reversibility(ss),
        properties.dead_states(ss).tolist(),
    )


@SETTINGS
@given(bounded_nets())
def test_liveness_homes_and_conflicts_equal_the_numpy_code(net: PetriNet) -> None:
    with pytest.MonkeyPatch.context() as mp:
        ss = _explore(net, True, mp)
        got = _figures(ss)
        doc = NetDocument(net=net)
        got_c = [c.to_dict() for c in conflicts.conflict_sets(doc, state_space=ss)]
        mp.setattr(native, "library", lambda: None)
        properties._cache.clear()
        ss2 = _explore(net, False, mp)
        assert got == _figures(ss2)
        assert got_c == [c.to_dict() for c in conflicts.conflict_sets(doc, state_space=ss2)]


def test_enabled_together_finds_the_first_common_state() -> None:
    # States 0..3; out-edges of each state labelled by transitions.
    labels = {0: [0], 1: [0, 1], 2: [1, 2], 3: [0, 2]}
    src = np.array([s for s, ts in labels.items() for _ in ts], dtype=np.int32)
    tr = np.array([t for ts in labels.values() for t in ts], dtype=np.int16)
    first = native.enabled_together(4, 3, native.csr_ptr(src, 4), tr, [(0, 1), (1, 2), (0, 2)])
    assert first.tolist() == [1, 2, 3]
    assert native.enabled_together(4, 3, native.csr_ptr(src, 4), tr, [(2, 0)]).tolist() == [3]
