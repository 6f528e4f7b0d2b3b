"""explore() against closed forms and an independent plain-Python BFS that uses
the reference firing rule (backend.petri.semantics) on the name-keyed net."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis import reachability
from backend.analysis.reachability import StateLimitReached, explore, find_state
from backend.analysis.statespace_keys import KeyCodec, key_places
from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition
from tests.analysis import reach_netgen as netgen
from tests.conftest import MCC_SMALL

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True)


def edge_triples(ss) -> Counter:
    m = ss.markings.astype(np.int64)
    names = ss.net.transition_ids
    return Counter(
        (tuple(m[s]), names[t], tuple(m[d]))
        for s, t, d in zip(ss.src.tolist(), ss.transition.tolist(), ss.dst.tolist(), strict=True)
    )


def assert_same_as_reference(net: PetriNet) -> None:
    ss = explore(CompiledNet.from_net(net))
    depth, edges = netgen.reference_graph(net)
    rows = [tuple(r) for r in ss.markings.astype(np.int64).tolist()]
    assert ss.complete
    assert len(set(rows)) == len(rows), "duplicate markings in the state space"
    assert set(rows) == set(depth)
    assert rows[0] == tuple(int(v) for v in CompiledNet.from_net(net).m0)
    assert ss.n_edges == len(edges)
    assert edge_triples(ss) == Counter(edges)
    assert np.all(np.diff(ss.src) >= 0), "edges must come in CSR (source) order"
    # BFS numbering: depth never decreases with the state index, and the
    # parent tree reproduces the reference depths.
    depths = [depth[r] for r in rows]
    assert depths == sorted(depths)
    for i in range(1, ss.n_states):
        e = int(ss.parent_edge[i])
        assert int(ss.dst[e]) == i
        assert depth[rows[int(ss.src[e])]] == depths[i] - 1
    out = {r for r, _, _ in edges}
    dead_ref = {r for r in depth if r not in out}
    dead = {rows[i] for i in range(ss.n_states) if i not in set(ss.src.tolist())}
    assert dead == dead_ref


@pytest.mark.parametrize("k", [1, 2, 5, 10])
def test_independent_cycles_have_two_to_the_k_markings(k: int) -> None:
    ss = explore(CompiledNet.from_net(netgen.cycles(k)))
    assert ss.complete
    assert ss.n_states == 2**k
    assert ss.n_edges == k * 2**k  # exactly one transition of each cycle is enabled
    assert len({r.tobytes() for r in ss.markings}) == 2**k


@pytest.mark.parametrize("n", range(2, 9))
def test_philosophers_have_three_to_the_n_markings(n: int) -> None:
    ss = explore(CompiledNet.from_net(netgen.philosophers(n)))
    assert ss.complete
    assert ss.n_states == 3**n
    assert len({r.tobytes() for r in ss.markings}) == 3**n
    # Place invariants of the model hold on every reachable marking.
    m = ss.markings.astype(np.int64)
    col = ss.net.place_index
    for i in range(1, n + 1):
        local = sum(m[:, col[f"{k}_{i}"]] for k in ("Think", "Catch1", "Catch2", "Eat"))
        assert (local == 1).all()


@pytest.mark.parametrize("n", [2, 3, 4])
def test_philosophers_match_reference_bfs(n: int) -> None:
    assert_same_as_reference(netgen.philosophers(n))


def test_row_zero_is_m0_and_markings_are_name_keyed() -> None:
    net = netgen.philosophers(3)
    ss = explore(CompiledNet.from_net(net))
    assert ss.marking(0) == Marking(net.initial_marking())
    assert find_state(ss, Marking(net.initial_marking())) == 0
    assert find_state(ss, Marking({"Eat_1": 5})) is None
    assert find_state(ss, Marking({"nowhere": 1})) is None
    for i in (1, ss.n_states - 1):
        assert find_state(ss, ss.marking(i)) == i


def test_ring_needs_more_than_one_key_word() -> None:
    # 70 places, rank 69: 69 one-bit fields do not fit one 64-bit word.
    net = netgen.ring(70)
    cn = CompiledNet.from_net(net)
    places = key_places(cn)
    assert places.size == 69
    assert KeyCodec.initial(places, cn.m0).n_words == 2
    assert_same_as_reference(net)


def test_key_places_drop_only_provably_determined_places() -> None:
    # Philosophers: 2n independent P-invariants, so 3n key places out of 5n.
    cn = CompiledNet.from_net(netgen.philosophers(6))
    assert key_places(cn).size == 18
    assert np.linalg.matrix_rank(cn.incidence.astype(float)) == 18


def test_counts_grow_past_uint8_and_widen_fields() -> None:
    # A source transition filling a place of capacity 300, next to a ring that
    # moves that place's tokens on: forces field widening and a uint16 dtype.
    net = netgen.filling(300)
    ss = explore(CompiledNet.from_net(net))
    assert ss.complete
    assert ss.markings.dtype == np.uint16
    # Reachable: p + q <= 300 is not enforced (drop removes from q), so every
    # pair (p, q) with p <= 300, q <= 2 is reachable.
    assert ss.n_states == 301 * 3
    assert_same_as_reference(net)


def test_widening_re_encodes_in_blocks(monkeypatch: pytest.MonkeyPatch) -> None:
    """The stored keys are re-encoded a few states at a time when a field
    widens (here 3 states per block), and the graph is still the reference."""
    from backend.analysis import explore_compiled

    monkeypatch.setattr(explore_compiled, "REENCODE_COUNTS", 6)  # 2 places: 3 states
    monkeypatch.setattr(reachability, "_SMALL_WORK_C", 0)
    monkeypatch.setattr(reachability, "_SMALL_WORK", 0)
    net = netgen.filling(40)
    ss = explore(CompiledNet.from_net(net))
    assert ss._packed is not None and ss.n_states == 41 * 3
    assert ss._packed.search.codec.widths.tolist() == [6, 2]  # p widened to hold 40, q 2
    assert_same_as_reference(net)


def test_weights_inhibitors_and_capacities_match_reference() -> None:
    net = PetriNet(
        places=[
            Place(id="a", initial_tokens=4),
            Place(id="b", capacity=3),
            Place(id="c", initial_tokens=1),
            Place(id="d"),
        ],
        transitions=[Transition(id=t) for t in ("t1", "t2", "t3", "t4")],
        arcs=[
            Arc(source="a", target="t1", weight=2),
            Arc(source="t1", target="b", weight=2),
            Arc(source="b", target="t2"),
            Arc(source="t2", target="a"),
            Arc(source="c", target="t3"),
            Arc(source="t3", target="d"),
            Arc(source="b", target="t3", kind=ArcKind.INHIBITOR, weight=2),
            Arc(source="d", target="t4"),
            Arc(source="t4", target="c"),
            Arc(source="t4", target="a"),
            Arc(source="a", target="t4", kind=ArcKind.INHIBITOR, weight=6),
        ],
    )
    assert_same_as_reference(net)


def unbounded_net() -> PetriNet:
    return PetriNet(
        places=[Place(id="p", initial_tokens=1), Place(id="q")],
        transitions=[Transition(id="t")],
        arcs=[
            Arc(source="p", target="t"),
            Arc(source="t", target="p"),
            Arc(source="t", target="q"),
        ],
    )


def test_state_limit_returns_partial_graph() -> None:
    cn = CompiledNet.from_net(unbounded_net())
    ss = explore(cn, max_states=1000)
    assert not ss.complete
    assert ss.n_states == 1000
    assert ss.n_expanded < ss.n_states
    m = ss.markings.astype(np.int64)
    # Every recorded edge is a real firing.
    assert (m[ss.dst] == m[ss.src] + cn.incidence[:, ss.transition.astype(np.int64)].T).all()
    assert sorted(m[:, 1].tolist()) == list(range(1000))


def test_state_limit_raises_with_partial() -> None:
    cn = CompiledNet.from_net(netgen.philosophers(6))
    with pytest.raises(StateLimitReached) as info:
        explore(cn, max_states=100, on_limit="raise")
    assert info.value.partial.n_states == 100
    assert not info.value.partial.complete
    assert "max_states=100" in str(info.value)


def test_limit_equal_to_state_count_is_complete() -> None:
    ss = explore(CompiledNet.from_net(netgen.philosophers(3)), max_states=27)
    assert ss.complete and ss.n_states == 27


def test_bad_arguments_are_named() -> None:
    cn = CompiledNet.from_net(netgen.cycles(1))
    with pytest.raises(ValueError, match="max_states"):
        explore(cn, max_states=0)
    with pytest.raises(ValueError, match="on_limit"):
        explore(cn, on_limit="stop")  # type: ignore[arg-type]


def test_progress_is_called_per_level() -> None:
    calls = []
    ss = explore(CompiledNet.from_net(netgen.ring(5)), progress=lambda s, e: calls.append((s, e)))
    assert calls[-1] == (ss.n_states, ss.n_edges)
    assert [s for s, _ in calls] == sorted(s for s, _ in calls)


def test_net_without_transitions() -> None:
    net = PetriNet(places=[Place(id="p", initial_tokens=2)])
    ss = explore(CompiledNet.from_net(net))
    assert (ss.n_states, ss.n_edges, ss.complete) == (1, 0, True)


@st.composite
def bounded_nets(draw) -> PetriNet:
    """Random nets up to 5 places / 5 transitions that are bounded by construction:
    either conservative (each transition gives back as many tokens as it takes)
    or with a capacity on every place; weights up to 3, optional inhibitor arcs."""
    n_p = draw(st.integers(1, 5))
    n_t = draw(st.integers(1, 5))
    conservative = draw(st.booleans())
    names = [f"p{i}" for i in range(n_p)]
    caps = [None] * n_p if conservative else [draw(st.integers(1, 4)) for _ in names]
    places = [
        Place(id=p, capacity=cap, initial_tokens=draw(st.integers(0, 2 if cap is None else cap)))
        for p, cap in zip(names, caps, strict=True)
    ]
    transitions, arcs = [], []
    for j in range(n_t):
        t = f"t{j}"
        transitions.append(Transition(id=t))
        ins = draw(st.dictionaries(st.sampled_from(names), st.integers(1, 3), max_size=3))
        if conservative:
            total = sum(ins.values())
            outs: dict[str, int] = {}
            for _ in range(total):
                p = draw(st.sampled_from(names))
                outs[p] = outs.get(p, 0) + 1
        else:
            outs = draw(st.dictionaries(st.sampled_from(names), st.integers(1, 3), max_size=3))
        arcs += [Arc(source=p, target=t, weight=w) for p, w in ins.items()]
        arcs += [Arc(source=t, target=p, weight=w) for p, w in outs.items()]
        if draw(st.booleans()):
            p = draw(st.sampled_from(names))
            arcs.append(
                Arc(source=p, target=t, kind=ArcKind.INHIBITOR, weight=draw(st.integers(1, 3)))
            )
    return PetriNet(places=places, transitions=transitions, arcs=arcs)


@SETTINGS
@given(bounded_nets())
def test_random_bounded_nets_match_reference(net: PetriNet) -> None:
    assert_same_as_reference(net)


@pytest.mark.parametrize("batch", [1, 7, 64])
def test_small_batches_give_the_same_graph(batch: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Levels are expanded in row batches of at most `batch` edges (one row at
    # least); states found by one batch must be seen by the next.
    monkeypatch.setattr(reachability, "_BATCH_EDGES", batch)
    assert_same_as_reference(netgen.philosophers(3))
    assert_same_as_reference(netgen.ring(70))
    ss = explore(CompiledNet.from_net(netgen.philosophers(4)), max_states=50)
    assert ss.n_states == 50 and not ss.complete
    m = ss.markings.astype(np.int64)
    inc = ss.net.incidence[:, ss.transition.astype(np.int64)].T
    assert (m[ss.dst] == m[ss.src] + inc).all()
    assert np.all(np.diff(ss.src) >= 0)
    # Every state below n_expanded has all its reference successors recorded.
    net = netgen.philosophers(4)
    _, edges = netgen.reference_graph(net)
    rows = [tuple(r) for r in m.tolist()]
    expected = Counter((a, t, b) for a, t, b in edges if a in set(rows[: ss.n_expanded]))
    got = Counter(
        (rows[s], ss.net.transition_ids[t], rows[d])
        for s, t, d in zip(ss.src.tolist(), ss.transition.tolist(), ss.dst.tolist(), strict=True)
        if s < ss.n_expanded
    )
    assert got == expected


@pytest.mark.parametrize("name", MCC_SMALL)
def test_mcc_reference_nets_match_plain_bfs(name: str) -> None:
    net = netgen.mcc_net(name)
    ss = explore(CompiledNet.from_net(net))
    depth, edges = netgen.reference_graph_plain(net)
    rows = [tuple(r) for r in ss.markings.astype(np.int64).tolist()]
    assert ss.complete
    assert len(set(rows)) == len(rows)
    assert set(rows) == set(depth)
    assert edge_triples(ss) == Counter(edges)
    assert [depth[r] for r in rows] == sorted(depth[r] for r in rows)


def test_mcc_philosophers_10_has_three_to_the_ten_markings() -> None:
    ss = explore(CompiledNet.from_net(netgen.mcc_net("Philosophers-PT-000010")))
    assert ss.complete and ss.n_states == 3**10


def test_key_places_with_a_fractional_invariant() -> None:
    # t takes 2 from a and gives 1 to b: 2 b + a is invariant, so one key place
    # is enough, but writing the dropped place needs a coefficient 1/2 or 2.
    net = PetriNet(
        places=[Place(id="a", initial_tokens=6), Place(id="b")],
        transitions=[Transition(id="t"), Transition(id="u")],
        arcs=[
            Arc(source="a", target="t", weight=2),
            Arc(source="t", target="b"),
            Arc(source="b", target="u"),
            Arc(source="u", target="a", weight=2),
        ],
    )
    cn = CompiledNet.from_net(net)
    assert key_places(cn).size == 1
    assert_same_as_reference(net)
    assert explore(cn).n_states == 4


def test_net_without_places() -> None:
    # A transition with no arcs is always enabled and changes nothing: one
    # state with a self-loop.
    ss = explore(CompiledNet.from_net(PetriNet(transitions=[Transition(id="t")])))
    assert (ss.n_states, ss.n_edges, ss.markings.shape) == (1, 1, (1, 0))
    assert (int(ss.src[0]), int(ss.dst[0])) == (0, 0)


def test_unbounded_counter_upgrades_dtype_under_the_limit() -> None:
    net = PetriNet(
        places=[Place(id="p")], transitions=[Transition(id="t")], arcs=[Arc(source="t", target="p")]
    )
    ss = explore(CompiledNet.from_net(net), max_states=70_000)
    assert not ss.complete and ss.n_states == 70_000
    assert ss.markings.dtype == np.uint32
    assert np.array_equal(ss.markings[:, 0], np.arange(70_000))


def test_hash_table_agrees_with_a_dict() -> None:
    """The numba search's open-addressing table finds exactly the states a
    dict of every packed key finds, for keys of one and of three words."""
    from backend.analysis.explore_numba import rebuild_table, table_lookup

    rng = np.random.default_rng(7)
    for n_words in (1, 3):
        keys = rng.integers(0, 2**63, size=(5000, n_words), dtype=np.int64).astype(np.uint64)
        keys = np.unique(keys, axis=0)
        n = keys.shape[0] // 2
        table = np.zeros(1 << 13, dtype=np.uint64)
        rebuild_table(keys, n, table)
        seen = {tuple(k): i for i, k in enumerate(keys[:n].tolist())}
        probe = keys[rng.permutation(keys.shape[0])]
        got = [table_lookup(table, keys, probe[i]) for i in range(probe.shape[0])]
        assert got == [seen.get(tuple(k), -1) for k in probe.tolist()]


def test_key_layout_packs_fields_without_overlap() -> None:
    """Every field lies inside one word, no two fields share a bit, and a run
    of one-bit fields fills whole words (64 per word)."""
    rng = np.random.default_rng(3)
    for widths in (np.ones(1000, dtype=np.int64), rng.integers(1, 40, size=300)):
        c = KeyCodec(np.arange(widths.size), widths)
        bits = np.zeros((c.n_words, 64), dtype=np.int64)
        for w, sh, width in zip(c.word, c.shift.astype(np.int64), widths, strict=True):
            assert sh + width <= 64
            bits[w, sh : sh + width] += 1
        assert bits.max() == 1
        # Best fit never leaves two words each at most half full.
        assert c.n_words <= 2 * -(-int(widths.sum()) // 64)
    assert KeyCodec(np.arange(1000), np.ones(1000, dtype=np.int64)).n_words == 16


def test_key_changes_are_sparse_in_the_words() -> None:
    """A path of 2,000 places whose token leaves at the end (so no
    state-machine component holds it: a bit field per place) spans 32 key
    words, yet each transition's packed change lists only the words its two
    arcs touch, and the search is exact."""
    from backend.analysis.explore_compiled import CompiledSearch

    n = 2000
    net = PetriNet(
        places=[Place(id=f"r{i}", initial_tokens=int(i == 0)) for i in range(n)],
        transitions=[Transition(id=f"s{i}") for i in range(n)],
        arcs=[Arc(source=f"r{i}", target=f"s{i}") for i in range(n)]
        + [Arc(source=f"s{i}", target=f"r{i + 1}") for i in range(n - 1)],
    )
    cn = CompiledNet.from_net(net)
    search = CompiledSearch(cn, max_states=10_000)
    assert search.codec.components == () and search.codec.n_words == 32
    assert search.dk_word.size <= 2 * cn.n_transitions
    assert search.run()
    assert int(search.counters[0]) == n + 1 and int(search.counters[2]) == n
    m = search.decode(np.arange(n + 1))
    assert np.array_equal(m[:n], np.eye(n, dtype=np.int64)) and not m[n].any()
