"""The search keys' state-machine components: the ring and the philosophers
against their closed forms, and the sets that must be refused (Pastor and
Cortadella 1998: a component is a P-semiflow of 0/1 weights whose support is
a state machine carrying one token)."""

from __future__ import annotations

import numpy as np
import pytest

from backend.analysis import reachability
from backend.analysis.reachability import explore, find_state
from backend.analysis.statespace_keys import (
    KeyCodec,
    is_state_machine_component,
    state_machine_components,
)
from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking
from backend.petri.net import Arc, PetriNet, Place, Transition
from tests.analysis import reach_netgen as netgen


def _ring(
    n: int,
    marked=(0,),
    extra: tuple[Arc, ...] = (),
    weight: int = 1,
    gives: int = 0,
    more: tuple[str, ...] = (),
) -> PetriNet:
    """Places r0..r(n-1), s_i moving r_i's token to r_(i+1) (arc weight
    ``weight``; s0 gives ``gives`` more)."""
    arcs = [Arc(source=f"r{i}", target=f"s{i}", weight=weight) for i in range(n)]
    arcs += [
        Arc(source=f"s{i}", target=f"r{(i + 1) % n}", weight=weight + gives * (i == 0))
        for i in range(n)
    ]
    return PetriNet(
        places=[Place(id=f"r{i}", initial_tokens=int(i in marked)) for i in range(n)],
        transitions=[Transition(id=t) for t in [*(f"s{i}" for i in range(n)), *more]],
        arcs=[*arcs, *extra],
    )


def test_ring_key_is_one_field_of_ceil_log2_n_bits() -> None:
    n = 20_000
    cn = CompiledNet.from_net(_ring(n))
    codec = KeyCodec.for_net(cn)
    assert [c.tolist() for c in codec.components] == [list(range(n))]
    assert codec.places.size == 0
    assert (codec.n_words, codec.key_bits) == (1, int(np.ceil(np.log2(n)))) == (1, 15)
    ss = explore(cn)
    # Closed form: the token is on r_i after i steps, one edge per state.
    assert ss.complete and (ss.n_states, ss.n_edges) == (n, n)
    assert ss._packed.search.keys.nbytes == 8 * n
    assert np.array_equal(ss.dst, (np.arange(n) + 1) % n)
    assert np.array_equal(ss.transition, np.arange(n))
    for i in (0, 1, 7_777, n - 1):
        assert ss.marking(i) == Marking({f"r{i}": 1})
        assert find_state(ss, Marking({f"r{i}": 1})) == i
    assert find_state(ss, Marking({"r0": 1, "r1": 1})) is None
    assert find_state(ss, Marking({})) is None
    assert (ss.place_maxima == 1).all() and ss.max_total == 1


def test_philosophers_get_one_field_per_philosopher() -> None:
    n = 6
    cn = CompiledNet.from_net(netgen.philosophers(n))
    comps = [[cn.place_ids[p] for p in c] for c in state_machine_components(cn)]
    assert comps == [
        [f"Think_{i}", f"Catch1_{i}", f"Catch2_{i}", f"Eat_{i}"] for i in range(1, n + 1)
    ]
    # The forks stay one-bit fields: each shares its places with two philosophers.
    codec = KeyCodec.for_net(cn)
    assert [cn.place_ids[p] for p in codec.places] == [f"Fork_{i}" for i in range(1, n + 1)]
    assert codec.key_bits == 2 * n + n
    assert explore(cn).n_states == 3**n


@pytest.mark.parametrize(
    ("net", "why"),
    [
        (_ring(6, marked=(0, 3)), "two tokens: y.m0 = 2"),
        (_ring(6, marked=()), "no token: y.m0 = 0"),
        (_ring(6, extra=(Arc(source="s0", target="r3"),)), "s0 gives to two places of S"),
        (_ring(6, extra=(Arc(source="r3", target="s0"),)), "s0 takes from two places of S"),
        (_ring(6, gives=1), "s0 takes 1, gives 2"),
        (
            PetriNet(
                places=[Place(id="r0", initial_tokens=1), Place(id="r1")],
                transitions=[Transition(id="s0"), Transition(id="s1")],
                arcs=[
                    Arc(source="r0", target="s0"),
                    Arc(source="s0", target="r1"),
                    Arc(source="r1", target="s1"),
                ],
            ),
            "s1 takes the token away",
        ),
    ],
)
def test_sets_that_are_not_state_machines_with_one_token_are_refused(
    net: PetriNet, why: str
) -> None:
    cn = CompiledNet.from_net(net)
    assert not is_state_machine_component(cn, np.arange(cn.n_places)), why
    assert state_machine_components(cn) == (), why


def test_a_part_of_a_ring_is_refused_and_the_whole_is_accepted() -> None:
    cn = CompiledNet.from_net(_ring(6))
    assert not is_state_machine_component(cn, np.array([0, 1, 2]))  # s2 gives outside
    assert is_state_machine_component(cn, np.arange(6))


@pytest.fixture
def compiled_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled search even on tiny spaces (not the plain-Python one)."""
    monkeypatch.setattr(reachability, "_SMALL_WORK_C", 0)
    monkeypatch.setattr(reachability, "_SMALL_WORK", 0)


@pytest.mark.usefixtures("compiled_search")
def test_weight_two_moves_keep_the_component_and_are_dead() -> None:
    """A move of weight 2 in and out is still a semiflow (its sums agree),
    but one token never enables it: the only state is m0."""
    cn = CompiledNet.from_net(_ring(5, weight=2))
    assert is_state_machine_component(cn, np.arange(5))
    ss = explore(cn)
    assert ss._packed is not None and (ss.n_states, ss.n_edges) == (1, 0)


@pytest.mark.usefixtures("compiled_search")
def test_inhibitor_on_a_component_place_tests_its_code() -> None:
    """s1 is inhibited by r4: it fires only while the token is not on r4,
    which it never is when s1's input r1 holds it, so the ring is unchanged;
    an extra transition inhibited by r2 that moves r0 -> r2 fires too."""
    extra = (
        Arc(source="r4", target="s1", kind="inhibitor"),
        Arc(source="r0", target="jump"),
        Arc(source="jump", target="r2"),
        Arc(source="r2", target="jump", kind="inhibitor"),
    )
    cn = CompiledNet.from_net(_ring(5, extra=extra, more=("jump",)))
    assert len(KeyCodec.for_net(cn).components) == 1
    ss = explore(cn)
    assert ss._packed is not None and (ss.n_states, ss.n_edges) == (5, 6)
    jump = cn.transition_index["jump"]
    moves = zip(ss.src.tolist(), ss.transition.tolist(), ss.dst.tolist(), strict=True)
    assert [(a, b) for a, t, b in moves if t == jump] == [(0, find_state(ss, Marking({"r2": 1})))]


@pytest.mark.usefixtures("compiled_search")
def test_a_ring_with_two_tokens_gets_its_proven_bound_from_the_start() -> None:
    """Two tokens on a ring: no component, but the ring's semiflow bounds
    every place by 2, so every field starts at two bits and none widens (a
    widening per place re-encoded every state found so far, n times)."""
    n = 200
    cn = CompiledNet.from_net(_ring(n, marked=(0, n // 2)))
    codec = KeyCodec.for_net(cn)
    assert codec.components == () and codec.widths.tolist() == [2] * n
    ss = explore(cn)
    # Closed form: the tokens move independently, so every multiset of two
    # places is reached: n (n + 1) / 2 markings.
    assert ss.complete and ss.n_states == n * (n + 1) // 2
    assert ss._packed.search.codec.widths.tolist() == [2] * n
    assert (ss.place_maxima == 2).all() and ss.max_total == 2


def test_the_component_search_stops_at_its_budget() -> None:
    """Growing the ring's component takes a step per arc it meets; with too
    few steps the search gives up and every place keeps a bit field."""
    cn = CompiledNet.from_net(_ring(50))
    assert state_machine_components(cn, max_steps=20) == ()
    assert [c.size for c in state_machine_components(cn)] == [50]


def test_a_wrong_choice_is_undone() -> None:
    """t moves a's token to b and also marks x, which comes first: the
    growth first tries x (u drains it, so S cannot hold it), then starts
    again without x and finds {a, b}."""
    net = PetriNet(
        places=[Place(id="a", initial_tokens=1), Place(id="x"), Place(id="b")],
        transitions=[Transition(id="t"), Transition(id="u")],
        arcs=[
            Arc(source="a", target="t"),
            Arc(source="t", target="x"),
            Arc(source="t", target="b"),
            Arc(source="x", target="u"),
        ],
    )
    cn = CompiledNet.from_net(net)
    assert not is_state_machine_component(cn, np.array([0, 1]))
    assert [c.tolist() for c in state_machine_components(cn)] == [[0, 2]]


def test_dense_markings_of_a_component_are_decoded_in_blocks() -> None:
    """3,000 places: the dense markings come in blocks of 1,398 states (about
    4 M counts each); state i has the token on r_i."""
    n = 3000
    ss = explore(CompiledNet.from_net(_ring(n)))
    assert ss._packed is not None
    assert np.array_equal(ss.markings, np.eye(n, dtype=np.uint8))


def test_graph_nodes_of_a_ring_list_only_their_marked_place() -> None:
    """The reachability graph document of a ring of 5,000 places: node i
    holds the token on r_i (read from the packed keys, not from a dense row
    of 5,000 counts per node)."""
    from backend.analysis.reachability_graph import reachability_graph
    from backend.petri.document import NetDocument

    n = 5000
    graph = reachability_graph(NetDocument(net=_ring(n)), max_states=n)
    assert [node.marking for node in graph.nodes] == [{f"r{i}": 1} for i in range(n)]
    assert [node.via for node in graph.nodes[1:4]] == ["s0", "s1", "s2"]
