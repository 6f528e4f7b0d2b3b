"""Property tests on random small nets: the state equation, coverability
covers reachability, and on bounded nets the coverability tree equals an
independent breadth-first reachability search done here with the reference
firing rule (backend.petri.semantics), node for edge."""

from __future__ import annotations

from collections import deque

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.coverability import NodeClass, coverability_graph, coverability_tree
from backend.analysis.invariants import p_semiflows, t_semiflows
from backend.petri.compiled import CompiledNet
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition
from backend.petri.semantics import enabled_transitions, fire

SETTINGS = settings(max_examples=120, deadline=None, derandomize=True)


@st.composite
def nets(draw, bounded: bool = False) -> PetriNet:
    """A random net with up to 4 places and 4 transitions, weights up to 2,
    and for half of them inhibitor arcs and capacities. ``bounded`` draws either a
    conservative net (every transition puts back as many tokens as it takes)
    or one whose places all have a capacity."""
    n_p = draw(st.integers(1, 4))
    n_t = draw(st.integers(1, 4))
    kinds = ["conservative", "capped"] if bounded else ["plain", "extended"]
    style = draw(st.sampled_from(kinds))
    places = [f"p{i}" for i in range(n_p)]
    if style == "capped":
        caps = [draw(st.integers(1, 3)) for _ in places]
    elif style == "plain":
        caps = [None] * n_p
    else:
        caps = [draw(st.one_of(st.none(), st.integers(1, 3))) for _ in places]
    m0 = [draw(st.integers(0, 2 if c is None else min(2, c))) for c in caps]
    arcs: list[Arc] = []
    for j in range(n_t):
        t = f"t{j}"
        pre = [draw(st.integers(0, 2)) for _ in places]
        if style == "conservative":
            post = [0] * n_p
            for _ in range(sum(pre)):
                post[draw(st.integers(0, n_p - 1))] += 1
        else:
            post = [draw(st.integers(0, 2)) for _ in places]
        for i, p in enumerate(places):
            if pre[i]:
                arcs.append(Arc(source=p, target=t, weight=pre[i]))
            if post[i]:
                arcs.append(Arc(source=t, target=p, weight=post[i]))
            if style != "plain" and draw(st.integers(0, 5)) == 0:
                arcs.append(
                    Arc(source=p, target=t, weight=draw(st.integers(1, 2)), kind=ArcKind.INHIBITOR)
                )
    return PetriNet(
        places=[
            Place(id=p, initial_tokens=m, capacity=c)
            for p, m, c in zip(places, m0, caps, strict=True)
        ],
        transitions=[Transition(id=f"t{j}") for j in range(n_t)],
        arcs=arcs,
    )


def walk(net: PetriNet, choices: list[int]) -> tuple[list[Marking], list[str]]:
    """A firing walk by the reference rule: at each step fire the enabled
    transition picked by the next choice; stop at a dead marking."""
    m = Marking(net.initial_marking())
    seen, fired = [m], []
    for c in choices:
        enabled = enabled_transitions(net, m)
        if not enabled:
            break
        t = enabled[c % len(enabled)]
        m = fire(net, m, t)
        seen.append(m)
        fired.append(t)
    return seen, fired


def reachability(net: PetriNet) -> tuple[set[Marking], set[tuple[Marking, str, Marking]]]:
    m0 = Marking(net.initial_marking())
    seen, edges, queue = {m0}, set(), deque([m0])
    while queue:
        m = queue.popleft()
        for t in enabled_transitions(net, m):
            m2 = fire(net, m, t)
            edges.add((m, t, m2))
            if m2 not in seen:
                seen.add(m2)
                queue.append(m2)
    return seen, edges


CHOICES = st.lists(st.integers(0, 7), max_size=30)


@SETTINGS
@given(nets(), CHOICES)
def test_state_equation_along_random_walks(net, choices):
    cn = CompiledNet.from_net(net)
    markings, fired = walk(net, choices)
    sigma = np.zeros(cn.n_transitions, dtype=np.int64)
    for k, t in enumerate(fired):
        sigma[cn.transition_index[t]] += 1
        expected = cn.m0 + cn.incidence @ sigma  # Murata 1989, eq. (6)
        assert np.array_equal(cn.marking_vector(markings[k + 1]), expected)


@SETTINGS
@given(nets(), CHOICES)
def test_coverability_tree_covers_every_walk(net, choices):
    tree = coverability_tree(CompiledNet.from_net(net), max_nodes=5000)
    markings, _ = walk(net, choices)
    if tree.complete:
        nodes = [n.marking for n in tree.nodes]
        for m in markings:
            assert any(node.covers(m) for node in nodes), m
    # root, ids and parents are consistent in any case
    assert tree.nodes[0].marking == Marking(net.initial_marking())
    for node in tree.nodes[1:]:
        assert (node.via, node.id) in tree.children[node.parent]
        assert node.depth == tree.nodes[node.parent].depth + 1


@SETTINGS
@given(nets(bounded=True))
def test_bounded_tree_equals_reachability_graph(net):
    tree = coverability_tree(CompiledNet.from_net(net))
    markings, edges = reachability(net)
    assert tree.complete and tree.bounded and tree.omega_places == ()
    assert {n.marking for n in tree.nodes} == markings
    # node count identity of the module docstring: 1 + |reachability edges|
    assert len(tree.nodes) == 1 + len(edges)
    assert sum(n.kind is not NodeClass.DUPLICATE for n in tree.nodes) == len(markings)
    terminal = {n.marking for n in tree.nodes if n.kind is NodeClass.TERMINAL}
    assert terminal == {m for m in markings if not enabled_transitions(net, m)}
    graph = coverability_graph(tree)
    assert set(graph.markings) == markings and len(graph.markings) == len(markings)
    assert {(graph.markings[a], t, graph.markings[b]) for a, t, b in graph.edges} == edges
    assert len(graph.edges) == len(edges)


@SETTINGS
@given(nets(), CHOICES)
def test_omega_appears_only_where_an_ancestor_is_strictly_covered(net, choices):
    tree = coverability_tree(CompiledNet.from_net(net), max_nodes=5000)
    cn = CompiledNet.from_net(net)
    for node in tree.nodes[1:]:
        parent = tree.nodes[node.parent]
        new_omega = [
            p for p, n in node.marking.items() if n is OMEGA and parent.marking[p] != OMEGA
        ]
        if not new_omega:
            continue
        # the successor before the omega rule
        t = cn.transition_index[node.via]
        raw = {}
        for i, p in enumerate(cn.place_ids):
            v = parent.marking[p]
            raw[p] = OMEGA if v is OMEGA else v + int(cn.incidence[i, t])
        ancestors = []
        a = parent
        while True:
            ancestors.append(a.marking)
            if a.parent is None:
                break
            a = tree.nodes[a.parent]
        raw_m = Marking(raw)
        # capped places and places read by inhibitor arcs must agree exactly
        exact = [
            q for i, q in enumerate(cn.place_ids) if cn.capacity[i] != -1 or cn.inhibit[i].any()
        ]
        for p in new_omega:
            assert p not in exact
            assert any(
                raw_m.covers(y)
                and all(raw[q] == y[q] for q in exact)
                and y[p] is not OMEGA
                and raw[p] > y[p]
                for y in ancestors
            )


@SETTINGS
@given(nets(), CHOICES)
def test_p_semiflows_are_conserved_along_walks(net, choices):
    cn = CompiledNet.from_net(net)
    flows = p_semiflows(cn)
    markings, _ = walk(net, choices)
    for y in flows.semiflows:
        values = {sum(c * m[p] for p, c in y.items()) for m in markings}
        assert len(values) == 1
    for x in t_semiflows(cn).semiflows:
        vec = np.array([x.get(t, 0) for t in cn.transition_ids], dtype=np.int64)
        assert not np.any(cn.incidence @ vec)
