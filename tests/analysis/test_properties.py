"""Properties on the reachability graph against brute-force definitions evaluated
here on an independent plain-Python graph (reference firing rule, searches from
every state), plus known answers for the philosophers and cycle nets."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis import properties
from backend.analysis.properties import (
    IncompleteStateSpace,
    dead_states,
    home_states,
    liveness_levels,
    place_bounds,
    reversibility,
    shortest_path,
)
from backend.analysis.reachability import StateSpace, explore
from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition
from backend.petri.semantics import fire
from tests.analysis import reach_netgen as netgen
from tests.conftest import SMALL_BOUNDED_MCC, make_net

SETTINGS = settings(max_examples=120, deadline=None, derandomize=True)


class Brute:
    """The reachability graph as dicts, with properties straight from their definitions."""

    def __init__(self, net: PetriNet, plain: bool = False) -> None:
        self.net = net
        graph = netgen.reference_graph_plain if plain else netgen.reference_graph
        self.depth, edges = graph(net)
        self._reach: dict[tuple, set[tuple]] = {}
        self.m0 = next(iter(self.depth))
        self.succ: dict[tuple, list[tuple[str, tuple]]] = {m: [] for m in self.depth}
        for a, t, b in edges:
            self.succ[a].append((t, b))

    def reach(self, m: tuple) -> set[tuple]:
        if m in self._reach:
            return self._reach[m]
        seen, queue = {m}, deque([m])
        while queue:
            for _, b in self.succ[queue.popleft()]:
                if b not in seen:
                    seen.add(b)
                    queue.append(b)
        self._reach[m] = seen
        return seen

    def level(self, t: str) -> str:
        t_edges = [(a, b) for a in self.depth for u, b in self.succ[a] if u == t]
        if not t_edges:
            return "dead"
        # live (L4): from every reachable marking some t-edge can still be taken.
        if all(any(a in self.reach(m) for a, _ in t_edges) for m in self.depth):
            return "live"
        # L3: some t-edge lies on a cycle (its source is reachable from its target).
        if any(a in self.reach(b) for a, b in t_edges):
            return "L3"
        return "L1"

    def homes(self) -> set[tuple]:
        everywhere = set(self.depth)
        for m in self.depth:
            everywhere &= self.reach(m)
        return everywhere

    def cannot_return(self) -> set[tuple]:
        return {m for m in self.depth if self.m0 not in self.reach(m)}

    def in_bottom_scc(self) -> set[tuple]:
        """Markings that every marking reachable from them can reach back."""
        return {m for m in self.depth if all(m in self.reach(r) for r in self.reach(m))}


def replay(net: PetriNet, path: list[str]) -> tuple[int, ...]:
    """Fire ``path`` from m0 with the reference rule (backend.petri.semantics)."""
    m = Marking(net.initial_marking())
    for t in path:
        m = fire(net, m, t)
    return tuple(int(m[p]) for p in net.place_ids)


def check_against_brute(net: PetriNet, plain: bool = False) -> None:
    ss = explore(CompiledNet.from_net(net))
    ref = Brute(net, plain)
    rows = [tuple(r) for r in ss.markings.astype(np.int64).tolist()]

    assert place_bounds(ss) == {
        p: max(m[i] for m in ref.depth) for i, p in enumerate(net.place_ids)
    }
    dead = {rows[i] for i in dead_states(ss)}
    assert dead == {m for m in ref.depth if not ref.succ[m]}

    levels = liveness_levels(ss)
    assert levels == {t: ref.level(t) for t in net.transition_ids}

    homes = ref.homes()
    assert {rows[i] for i in home_states(ss)} == homes
    reversible, n_home, witness = reversibility(ss)
    assert reversible == (ref.m0 in homes)
    assert n_home == len(homes)
    stuck = ref.cannot_return()
    assert reversible == (not stuck)
    if witness is None:
        assert reversible
    else:
        end = replay(net, witness)
        assert end in stuck
        trapped = stuck & ref.in_bottom_scc()
        assert end in trapped
        assert len(witness) == min(ref.depth[m] for m in trapped)

    if dead:
        path = shortest_path(ss, dead_states(ss))
        assert replay(net, path) in dead
        assert len(path) == min(ref.depth[m] for m in dead)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_philosophers_against_brute_force(n: int) -> None:
    check_against_brute(netgen.philosophers(n))


@pytest.mark.parametrize("n", [2, 3, 5, 7])
def test_philosophers_deadlock_and_are_neither_live_nor_reversible(n: int) -> None:
    net = netgen.philosophers(n)
    ss = explore(CompiledNet.from_net(net))
    dead = dead_states(ss)
    # Exactly two deadlocks: everyone holds the left fork, or everyone the right.
    assert dead.size == 2
    holding = sorted(
        tuple(sorted(p.split("_")[0] for p, v in ss.marking(int(i)).items() if v)) for i in dead
    )
    assert holding == [("Catch1",) * n, ("Catch2",) * n]
    assert set(liveness_levels(ss).values()) == {"L3"}
    reversible, n_home, witness = reversibility(ss)
    assert not reversible and n_home == 0
    assert witness is not None and len(witness) == n  # n philosophers pick up one fork
    assert set(place_bounds(ss).values()) == {1}
    assert len(shortest_path(ss, dead)) == n


@pytest.mark.parametrize("k", [1, 3, 6])
def test_cycles_are_live_and_reversible(k: int) -> None:
    ss = explore(CompiledNet.from_net(netgen.cycles(k)))
    assert set(liveness_levels(ss).values()) == {"live"}
    assert reversibility(ss) == (True, 2**k, None)
    assert dead_states(ss).size == 0


def test_levels_dead_l1_l3_live_and_a_home_marking_other_than_m0() -> None:
    # start -> loop {a <-> b}; "never" needs a token that never comes.
    net = make_net(
        {"s": 1, "a": 0, "b": 0, "z": 0},
        {
            "start": ({"s": 1}, {"a": 1}),
            "ab": ({"a": 1}, {"b": 1}),
            "ba": ({"b": 1}, {"a": 1}),
            "never": ({"z": 1}, {}),
        },
    )
    ss = explore(CompiledNet.from_net(net))
    assert liveness_levels(ss) == {"start": "L1", "ab": "live", "ba": "live", "never": "dead"}
    reversible, n_home, witness = reversibility(ss)
    assert (reversible, n_home, witness) == (False, 2, ["start"])
    check_against_brute(net)


def test_l3_but_not_live_with_inhibitor() -> None:
    # t loops while q is empty; u moves the token to q for good (inhibits t).
    net = PetriNet(
        places=[Place(id="p", initial_tokens=1), Place(id="q")],
        transitions=[Transition(id="t"), Transition(id="u")],
        arcs=[
            Arc(source="p", target="t"),
            Arc(source="t", target="p"),
            Arc(source="q", target="t", kind=ArcKind.INHIBITOR),
            Arc(source="p", target="u"),
            Arc(source="u", target="q"),
        ],
    )
    ss = explore(CompiledNet.from_net(net))
    assert liveness_levels(ss) == {"t": "L3", "u": "L1"}
    check_against_brute(net)


def test_shortest_path_targets() -> None:
    ss = explore(CompiledNet.from_net(netgen.ring(6)))
    assert shortest_path(ss, [0]) == []
    assert shortest_path(ss, [5, 3]) == ["s0", "s1", "s2"]
    mask = np.zeros(ss.n_states, dtype=bool)
    mask[4] = True
    assert len(shortest_path(ss, mask)) == 4
    with pytest.raises(ValueError, match="no target"):
        shortest_path(ss, [])
    with pytest.raises(ValueError, match="out of range"):
        shortest_path(ss, [99])


def test_state_space_without_bfs_tree_falls_back_to_scipy_bfs() -> None:
    net = netgen.philosophers(3)
    full = explore(CompiledNet.from_net(net))
    # The same graph with states and edges shuffled, no parent_edge given.
    rng = np.random.default_rng(7)
    perm = np.concatenate([[0], 1 + rng.permutation(full.n_states - 1)])
    inv = np.argsort(perm)
    e = rng.permutation(full.n_edges)
    ss = StateSpace(
        net=full.net,
        markings=full.markings[perm],
        src=inv[full.src[e]].astype(np.int32),
        dst=inv[full.dst[e]].astype(np.int32),
        transition=full.transition[e],
        complete=True,
    )
    path = shortest_path(ss, dead_states(ss))
    assert len(path) == 3 and replay(net, path) in {tuple(r) for r in ss.markings[dead_states(ss)]}
    assert reversibility(ss)[0] is False
    assert len(reversibility(ss)[2]) == len(reversibility(full)[2])


def test_partial_state_space_is_refused_where_it_would_mislead() -> None:
    net = PetriNet(
        places=[Place(id="p", initial_tokens=1), Place(id="q")],
        transitions=[Transition(id="t")],
        arcs=[
            Arc(source="p", target="t"),
            Arc(source="t", target="p"),
            Arc(source="t", target="q"),
        ],
    )
    ss = explore(CompiledNet.from_net(net), max_states=50)
    with pytest.raises(IncompleteStateSpace, match="50 states"):
        liveness_levels(ss)
    with pytest.raises(IncompleteStateSpace):
        reversibility(ss)
    assert dead_states(ss).size == 0  # the unexpanded frontier is not a deadlock
    assert place_bounds(ss)["q"] == 49  # a lower bound
    assert len(shortest_path(ss, [49])) == 49


@pytest.mark.parametrize("limit", [0, 10**9])
def test_liveness_table_and_code_paths_agree(limit: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Philosophers have two bottom SCCs (the deadlocks), cycles one; the
    # boolean table and the distinct-code paths, and tiny edge slices, agree.
    monkeypatch.setattr(properties, "_TABLE_LIMIT", limit)
    for net in (netgen.philosophers(3), netgen.cycles(3)):
        check_against_brute(net)
    monkeypatch.setattr(properties, "_CHUNK", 5)
    check_against_brute(netgen.philosophers(3))


@st.composite
def small_nets(draw) -> PetriNet:
    """Bounded random nets (every place capped), weights up to 2, optional inhibitors."""
    n_p = draw(st.integers(1, 4))
    n_t = draw(st.integers(1, 4))
    names = [f"p{i}" for i in range(n_p)]
    caps = [draw(st.integers(1, 3)) for _ in names]
    places = [
        Place(id=p, capacity=c, initial_tokens=draw(st.integers(0, c)))
        for p, c in zip(names, caps, strict=True)
    ]
    transitions, arcs = [], []
    for j in range(n_t):
        t = f"t{j}"
        transitions.append(Transition(id=t))
        ins = draw(st.dictionaries(st.sampled_from(names), st.integers(1, 2), max_size=2))
        outs = draw(st.dictionaries(st.sampled_from(names), st.integers(1, 2), max_size=2))
        arcs += [Arc(source=p, target=t, weight=w) for p, w in ins.items()]
        arcs += [Arc(source=t, target=p, weight=w) for p, w in outs.items()]
        if draw(st.integers(0, 2)) == 0:
            arcs.append(Arc(source=draw(st.sampled_from(names)), target=t, kind=ArcKind.INHIBITOR))
    return PetriNet(places=places, transitions=transitions, arcs=arcs)


@SETTINGS
@given(small_nets())
def test_random_nets_against_brute_force(net: PetriNet) -> None:
    check_against_brute(net)


@pytest.mark.parametrize("name", SMALL_BOUNDED_MCC)
def test_mcc_reference_nets_against_brute_force(name: str) -> None:
    check_against_brute(netgen.mcc_net(name), plain=True)


def test_parallel_edges_from_transitions_with_equal_incidence() -> None:
    # t and u move the token alike (u also needs q, which is marked), so every
    # edge of t has a parallel edge of u; "stay" is a self-loop twice over.
    net = make_net(
        {"p": 1, "r": 0, "q": 1},
        {
            "t": ({"p": 1}, {"r": 1}),
            "u": ({"p": 1, "q": 1}, {"r": 1, "q": 1}),
            "back": ({"r": 1}, {"p": 1}),
            "stay": ({"r": 1}, {"r": 1}),
            "stay2": ({"r": 1}, {"r": 1}),
        },
    )
    ss = explore(CompiledNet.from_net(net))
    assert ss.n_edges == 5 and ss.n_states == 2
    assert set(liveness_levels(ss).values()) == {"live"}
    check_against_brute(net)
