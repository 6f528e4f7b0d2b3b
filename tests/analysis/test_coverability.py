"""Coverability trees computed by hand (Cassandras and Lafortune 1999, sec. 4.4)
and checked node by node, plus the graph, the bounds and the limits."""

from __future__ import annotations

from collections import deque

import pytest

from backend.analysis.coverability import (
    CoverabilityTree,
    NodeClass,
    coverability_graph,
    coverability_tree,
    place_bounds_from_tree,
)
from backend.analysis.invariants import p_semiflows
from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError
from backend.petri.io.pnml import document_from_pnml
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import ArcKind, PetriNet
from backend.petri.semantics import enabled_transitions, fire
from tests.conftest import SMALL_BOUNDED_MCC, make_net, reachability_bfs, reference

W = OMEGA
NEW, DUP, TERM = NodeClass.NEW, NodeClass.DUPLICATE, NodeClass.TERMINAL


def tree_of(net: PetriNet, **kw) -> CoverabilityTree:
    return coverability_tree(CompiledNet.from_net(net), **kw)


def summary(tree: CoverabilityTree) -> list[tuple]:
    """(marking, kind, parent, via, duplicate_of) per node."""
    return [(n.marking, n.kind, n.parent, n.via, n.duplicate_of) for n in tree.nodes]


def M(**tokens) -> Marking:
    return Marking(tokens)


def test_self_loop_producer_gets_one_omega_place():
    # p1 -> t1 -> p1 + p2 from (1, 0): root (1,0); t1 gives (1,1) > root, so
    # p2 := omega; firing t1 again gives (1, omega), a duplicate. 3 nodes.
    net = make_net({"p1": 1, "p2": 0}, {"t1": ({"p1": 1}, {"p1": 1, "p2": 1})})
    tree = tree_of(net)
    assert summary(tree) == [
        (M(p1=1), NEW, None, None, None),
        (M(p1=1, p2=W), NEW, 0, "t1", None),
        (M(p1=1, p2=W), DUP, 1, "t1", 1),
    ]
    assert tree.children == ((("t1", 1),), (("t1", 2),), ())
    assert [n.depth for n in tree.nodes] == [0, 1, 2]
    assert tree.omega_places == ("p2",)
    assert not tree.bounded and tree.complete and not tree.approximate
    assert place_bounds_from_tree(tree) == {"p1": 1, "p2": OMEGA}
    graph = coverability_graph(tree)
    assert graph.markings == (M(p1=1), M(p1=1, p2=W))
    assert graph.edges == ((0, "t1", 1), (1, "t1", 1))


def test_two_omega_places_by_hand():
    # t1: p1 -> p1 + p2, t2: p1 -> p1 + p3, from (1,0,0). Breadth first:
    # 0 (1,0,0) -> t1: 1 (1,w,0) [covers 0], t2: 2 (1,0,w) [covers 0]
    # 1 -> t1: 3 (1,w,0) dup of 1, t2: 4 (1,w,w) [(1,w,1) covers 0 and 1 in p3]
    # 2 -> t1: 5 (1,w,w) dup of 4, t2: 6 (1,0,w) dup of 2
    # 4 -> t1: 7 dup of 4, t2: 8 dup of 4
    net = make_net(
        {"p1": 1, "p2": 0, "p3": 0},
        {"t1": ({"p1": 1}, {"p1": 1, "p2": 1}), "t2": ({"p1": 1}, {"p1": 1, "p3": 1})},
    )
    tree = tree_of(net)
    assert summary(tree) == [
        (M(p1=1), NEW, None, None, None),
        (M(p1=1, p2=W), NEW, 0, "t1", None),
        (M(p1=1, p3=W), NEW, 0, "t2", None),
        (M(p1=1, p2=W), DUP, 1, "t1", 1),
        (M(p1=1, p2=W, p3=W), NEW, 1, "t2", None),
        (M(p1=1, p2=W, p3=W), DUP, 2, "t1", 4),
        (M(p1=1, p3=W), DUP, 2, "t2", 2),
        (M(p1=1, p2=W, p3=W), DUP, 4, "t1", 4),
        (M(p1=1, p2=W, p3=W), DUP, 4, "t2", 4),
    ]
    assert tree.omega_places == ("p2", "p3")
    assert len(coverability_graph(tree).markings) == 4
    assert len(coverability_graph(tree).edges) == 8


def test_bounded_cycle_with_dead_end_by_hand():
    # t1: p1 -> p2, t2: p2 -> p1, t3: p2 -> p3 (p3 is a dead end), from p1.
    # 0 (p1) -> t1: 1 (p2); 1 -> t2: 2 (p1) dup of 0, t3: 3 (p3) terminal.
    net = make_net(
        {"p1": 1, "p2": 0, "p3": 0},
        {"t1": ({"p1": 1}, {"p2": 1}), "t2": ({"p2": 1}, {"p1": 1}), "t3": ({"p2": 1}, {"p3": 1})},
    )
    tree = tree_of(net)
    assert summary(tree) == [
        (M(p1=1), NEW, None, None, None),
        (M(p2=1), NEW, 0, "t1", None),
        (M(p1=1), DUP, 1, "t2", 0),
        (M(p3=1), TERM, 1, "t3", None),
    ]
    assert tree.bounded and tree.omega_places == ()
    assert place_bounds_from_tree(tree) == {"p1": 1, "p2": 1, "p3": 1}
    markings, edges = reachability_bfs(net)
    assert len(tree.nodes) == 1 + edges == 4
    graph = coverability_graph(tree)
    assert set(graph.markings) == markings
    assert graph.edges == ((0, "t1", 1), (1, "t2", 0), (1, "t3", 2))


def test_omega_only_from_ancestors_not_from_other_branches():
    # p0 -> t1 -> q and p0 -> t2 -> q + r. The marking (q, r) covers (q) of the
    # other branch strictly, but (q) is not its ancestor: no omega may appear.
    net = make_net(
        {"p0": 1, "q": 0, "r": 0},
        {"t1": ({"p0": 1}, {"q": 1}), "t2": ({"p0": 1}, {"q": 1, "r": 1})},
    )
    tree = tree_of(net)
    assert summary(tree) == [
        (M(p0=1), NEW, None, None, None),
        (M(q=1), TERM, 0, "t1", None),
        (M(q=1, r=1), TERM, 0, "t2", None),
    ]
    assert tree.bounded


def test_omega_only_in_strictly_greater_places():
    # From (a=1, b=0, c=1), t1: a + c -> a + 2b gives (1, 2, 0), which does not
    # cover the root (c dropped), so no omega; t2: b -> c then gives (1, 1, 1),
    # which strictly covers the root in b only (not its parent (1, 2, 0)).
    net = make_net(
        {"a": 1, "b": 0, "c": 1},
        {"t1": ({"a": 1, "c": 1}, {"a": 1, "b": 2}), "t2": ({"b": 1}, {"c": 1})},
    )
    tree = tree_of(net)
    first = summary(tree)[:4]
    assert first == [
        (M(a=1, c=1), NEW, None, None, None),
        (M(a=1, b=2), NEW, 0, "t1", None),
        (M(a=1, b=W, c=1), NEW, 1, "t2", None),  # (1,1,1) > root in b only
        (M(a=1, b=W), NEW, 2, "t1", None),
    ]
    # b is unbounded, and t2 moves b to c, so c follows: (1, w, 2) > (1, w, 1).
    assert summary(tree)[4] == (M(a=1, b=W, c=W), NEW, 2, "t2", None)
    assert tree.omega_places == ("b", "c")
    assert tree.complete


def test_weighted_arcs_and_omega_arithmetic():
    # t1: 2p -> 3p; from p=2: (3) covers (2) -> omega; then omega - 2 + 3 = omega.
    net = make_net({"p": 2}, {"t1": ({"p": 2}, {"p": 3})})
    tree = tree_of(net)
    assert summary(tree) == [
        (M(p=2), NEW, None, None, None),
        (M(p=W), NEW, 0, "t1", None),
        (M(p=W), DUP, 1, "t1", 1),
    ]


def test_dead_initial_marking_is_a_terminal_root():
    net = make_net({"p": 0}, {"t": ({"p": 1}, {})})
    tree = tree_of(net)
    assert summary(tree) == [(M(), TERM, None, None, None)]
    assert tree.children == ((),)


def test_capacity_places_never_get_omega_and_are_compared_exactly():
    # t1 adds a token to c (capacity 1) and to p; with the plain rule (1,1)
    # would cover the root and p would become omega, but t1 cannot fire again.
    net = make_net({"c": 0, "p": 0}, {"t1": ({}, {"c": 1, "p": 1})}, capacity={"c": 1})
    tree = tree_of(net)
    assert summary(tree) == [
        (M(), NEW, None, None, None),
        (M(c=1, p=1), TERM, 0, "t1", None),
    ]
    assert tree.bounded and not tree.approximate
    assert any("capacity" in note for note in tree.notes)


def test_capacity_with_a_pumpable_loop_still_gets_omega_elsewhere():
    # t1: c -> p (c capacity 1), t2: -> c. Cycle t2 t1 returns c to 0 with one
    # more token in p, so p is unbounded; c stays exact.
    net = make_net(
        {"c": 0, "p": 0},
        {"t1": ({"c": 1}, {"p": 1}), "t2": ({}, {"c": 1})},
        capacity={"c": 1},
    )
    tree = tree_of(net)
    assert summary(tree) == [
        (M(), NEW, None, None, None),
        (M(c=1), NEW, 0, "t2", None),
        (M(p=W), NEW, 1, "t1", None),  # (0,1) covers the root strictly in p
        (M(c=1, p=W), NEW, 2, "t2", None),
        (M(p=W), DUP, 3, "t1", 2),
    ]
    assert tree.omega_places == ("p",)


def test_inhibitor_guard_keeps_a_bounded_counter_exact():
    # t: -> p, inhibited while p >= 3. Reachable: p = 0..3. Putting omega in p
    # at (1) > (0) would wrongly call the net unbounded.
    net = make_net({"p": 0}, {"t": ({}, {"p": 1})}, inhibitors={"t": {"p": 3}})
    tree = tree_of(net)
    assert [n.marking["p"] for n in tree.nodes] == [0, 1, 2, 3]
    assert [n.kind for n in tree.nodes] == [NEW, NEW, NEW, TERM]
    assert tree.bounded and tree.complete and tree.approximate
    assert any("inhibitor" in note for note in tree.notes)
    _, edges = reachability_bfs(net)
    assert len(tree.nodes) == 1 + edges


def test_inhibitor_place_unbounded_stops_at_max_nodes():
    # t: -> p with an inhibitor from q (never marked): p grows, p is not read by
    # the inhibitor so it gets omega; q stays exact.
    net = make_net({"p": 0, "q": 0}, {"t": ({}, {"p": 1})}, inhibitors={"t": {"q": 1}})
    tree = tree_of(net)
    assert tree.omega_places == ("p",) and tree.complete
    # u: -> r, where r is read by an inhibitor of v: r is tracked exactly and
    # grows without bound, so max_nodes stops the construction.
    net2 = make_net({"r": 0}, {"u": ({}, {"r": 1}), "v": ({}, {})}, inhibitors={"v": {"r": 1}})
    tree2 = tree_of(net2, max_nodes=50)
    assert not tree2.complete and len(tree2.nodes) == 50
    assert tree2.bounded  # of the nodes built: no omega was ever justified
    assert any("max_nodes" in note for note in tree2.notes)
    # 0 -> u: 1 (r=1), v: 2 (r=0, duplicate); then a chain r = 2, 3, ..., 48.
    distinct = [n.marking["r"] for n in tree2.nodes if n.kind is not DUP]
    assert distinct == list(range(49))
    assert tree2.nodes[2].kind is DUP and tree2.nodes[2].duplicate_of == 0


def test_max_nodes_marks_incomplete_and_keeps_true_classes():
    # A bounded chain of 5 markings, cut at 3 nodes.
    net = make_net(
        {"a": 4, "b": 0},
        {"t": ({"a": 1}, {"b": 1})},
    )
    full = tree_of(net)
    assert [n.kind for n in full.nodes] == [NEW, NEW, NEW, NEW, TERM]
    cut = tree_of(net, max_nodes=3)
    assert not cut.complete and len(cut.nodes) == 3
    assert [n.marking for n in cut.nodes] == [n.marking for n in full.nodes[:3]]
    assert place_bounds_from_tree(cut) == {"a": 4, "b": 2}
    with pytest.raises(NetError, match="max_nodes: must be at least 1"):
        tree_of(net, max_nodes=0)


def test_progress_is_reported():
    net = make_net({"a": 3, "b": 0}, {"t": ({"a": 1}, {"b": 1}), "u": ({"b": 1}, {"a": 1})})
    calls: list[tuple[int, int]] = []
    tree = tree_of(net, progress=lambda built, waiting: calls.append((built, waiting)))
    assert calls[-1] == (len(tree.nodes), 0)


def test_node_count_identity_on_a_mutual_exclusion_net():
    # Two processes sharing a mutex: idle_i -> t_enter_i (needs mutex) -> cs_i
    # -> t_leave_i -> idle_i + mutex. Reachable: 3 markings, 4 edges.
    net = make_net(
        {"idle1": 1, "cs1": 0, "idle2": 1, "cs2": 0, "mutex": 1},
        {
            "enter1": ({"idle1": 1, "mutex": 1}, {"cs1": 1}),
            "leave1": ({"cs1": 1}, {"idle1": 1, "mutex": 1}),
            "enter2": ({"idle2": 1, "mutex": 1}, {"cs2": 1}),
            "leave2": ({"cs2": 1}, {"idle2": 1, "mutex": 1}),
        },
    )
    tree = tree_of(net)
    markings, edges = reachability_bfs(net)
    assert (len(markings), edges) == (3, 4)
    assert len(tree.nodes) == 1 + edges
    assert {n.marking for n in tree.nodes} == markings
    assert sum(n.kind is not DUP for n in tree.nodes) == len(markings)


# --- nets written by others ---------------------------------------------------


def load_reference(folder: str, name: str) -> PetriNet:
    return document_from_pnml(reference(folder, name).read_bytes()).net


def plain_bfs(net: PetriNet, limit: int = 100_000) -> tuple[set[tuple[int, ...]], int]:
    """Reachable markings (tuples in net place order) and the number of
    (marking, enabled transition) edges, by a firing rule written here from
    the arcs (no capacities or inhibitors in these nets)."""
    assert all(p.capacity is None for p in net.places)
    assert all(a.kind is ArcKind.NORMAL for a in net.arcs)
    index = {p: i for i, p in enumerate(net.place_ids)}
    pre = {t: [] for t in net.transition_ids}
    delta = {t: [0] * len(index) for t in net.transition_ids}
    for a in net.arcs:
        if a.source in index:
            pre[a.target].append((index[a.source], a.weight))
            delta[a.target][index[a.source]] -= a.weight
        else:
            delta[a.source][index[a.target]] += a.weight
    m0 = tuple(p.initial_tokens for p in net.places)
    seen, queue, edges = {m0}, deque([m0]), 0
    while queue:
        m = queue.popleft()
        for t in net.transition_ids:
            if all(m[i] >= w for i, w in pre[t]):
                edges += 1
                m2 = tuple(x + d for x, d in zip(m, delta[t], strict=True))
                if m2 not in seen:
                    seen.add(m2)
                    assert len(seen) <= limit
                    queue.append(m2)
    return seen, edges


@pytest.mark.parametrize("name", SMALL_BOUNDED_MCC)
def test_bounded_mcc_nets_tree_equals_reachability(name):
    net = load_reference("mcc", f"{name}.pnml")
    cn = CompiledNet.from_net(net)
    tree = coverability_tree(cn)
    assert tree.complete and tree.bounded and not tree.approximate
    markings, edges = plain_bfs(net)
    as_tuples = {tuple(n.marking[p] for p in net.place_ids) for n in tree.nodes}
    assert as_tuples == markings
    assert len(tree.nodes) == 1 + edges
    # consistency with the structural analysis: P-semiflow sums are constant
    for y in p_semiflows(cn).semiflows:
        assert len({sum(c * n.marking[p] for p, c in y.items()) for n in tree.nodes}) == 1
    bounds = place_bounds_from_tree(tree)
    assert bounds == {p: max(m[i] for m in markings) for i, p in enumerate(net.place_ids)}


@pytest.mark.parametrize(
    "name", ["Mailbox.pnml", "MailboxUnbounded.pnml", "MinimalCoverabilitySet.pnml"]
)
def test_unbounded_woped_nets_have_sound_omega_places(name):
    net = load_reference("woped", name)
    tree = coverability_tree(CompiledNet.from_net(net))
    assert tree.complete and not tree.bounded and tree.omega_places
    # Soundness of every omega place, by a search written here: a marking with
    # at least 8 tokens in that place is reachable.
    index = {p: i for i, p in enumerate(net.place_ids)}
    m0 = Marking(net.initial_marking())
    for place in tree.omega_places:
        seen, queue, found = {m0}, deque([m0]), False
        while queue and not found:
            m = queue.popleft()
            for t in enabled_transitions(net, m):
                m2 = fire(net, m, t)
                if m2[place] >= 8:
                    found = True
                    break
                if m2 not in seen:
                    seen.add(m2)
                    queue.append(m2)
        assert found, place
    # and every other place is bounded by its tree bound along the search
    bounds = place_bounds_from_tree(tree)
    for m in seen:
        for p, b in bounds.items():
            if b is not OMEGA:
                assert m[p] <= b
    assert set(index) == set(bounds)


def test_bounded_woped_net_tree_equals_reachability():
    net = load_reference("woped", "MailboxBounded.pnml")
    tree = coverability_tree(CompiledNet.from_net(net))
    markings, edges = reachability_bfs(net)
    assert tree.complete and tree.bounded
    assert {n.marking for n in tree.nodes} == markings
    assert len(tree.nodes) == 1 + edges
