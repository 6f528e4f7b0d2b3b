"""The compiled Karp-Miller construction (backend/analysis/_cover.c) against
the Python construction it replaces, node for node, and against trees whose
size is known in closed form (Cassandras and Lafortune 1999, sec. 4.4).

The library must be built here (``pip install -e .`` compiles it); a test
that found it missing would compare the Python construction with itself,
so that fails.
"""

from __future__ import annotations

from collections import deque
from math import comb
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis import cover_native, coverability
from backend.analysis.coverability import (
    CoverabilityTree,
    NodeClass,
    coverability_graph,
    coverability_tree,
    place_bounds_from_tree,
)
from backend.analysis.report import qualitative_report
from backend.petri.compiled import DENSE_LIMIT, CompiledNet, TooLargeForDense
from backend.petri.document import NetDocument
from backend.petri.io import load_net_file
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition
from backend.petri.semantics import enabled_transitions, fire
from tests.conftest import EXAMPLES, reference
from tests.petri.test_kernel_differential import nets

BIG = 2_900  # (2 * BIG + 1) * (BIG + 1) > DENSE_LIMIT
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True)
# Nodes per reference net: enough to finish most of them and to stop the
# rest mid-level (the max_nodes behaviour is compared too).
REFERENCE_NODES = 2_000
# PIPE's coloured nets: rtm's importer rejects coloured tokens.
COLOURED = {"Coloured_Reader_Writer.xml", "Dual_Processor_With_Colour.xml"}
# The importer fixtures that are valid nets (the others test its refusals).
VALID_FIXTURES = ["nested_pages_references.pnml", "pipe_features.xml"]


def test_the_library_is_built() -> None:
    assert cover_native.library() is not None


def compiled(net: PetriNet | CompiledNet, max_nodes: int = 200_000) -> CoverabilityTree:
    """The C construction's tree; built twice, testing every transition at
    every node and testing only the candidates (consumers of the marked
    places, transitions without inputs), which must agree."""
    cn = net if isinstance(net, CompiledNet) else CompiledNet.from_net(net)
    every = cover_native.SMALL_NET
    try:
        cover_native.SMALL_NET = 0
        candidates = coverability._compiled_tree(cn, max_nodes, None)
        cover_native.SMALL_NET = 1 << 62
        tree = coverability._compiled_tree(cn, max_nodes, None)
    finally:
        cover_native.SMALL_NET = every
    assert tree == candidates
    return tree


def python(net: PetriNet | CompiledNet, max_nodes: int = 200_000) -> CoverabilityTree:
    cn = net if isinstance(net, CompiledNet) else CompiledNet.from_net(net)
    return coverability.python_coverability_tree(cn, max_nodes)


def assert_same_tree(c: CoverabilityTree, p: CoverabilityTree) -> None:
    """Equal trees, with the first differing node named when they are not."""
    for a, b in zip(c.nodes, p.nodes, strict=False):
        assert a == b, f"node {b.id}: compiled {a} != python {b}"
    assert len(c.nodes) == len(p.nodes)
    assert c.children == p.children
    assert (c.omega_places, c.bounded, c.approximate, c.complete, c.notes, c.place_ids) == (
        p.omega_places,
        p.bounded,
        p.approximate,
        p.complete,
        p.notes,
        p.place_ids,
    )
    assert coverability_graph(c) == coverability_graph(p)


def _net_files() -> list[Path]:
    folder = reference()
    files = [f for f in sorted(folder.rglob("*")) if f.suffix in {".pnml", ".xml"}]
    files = [f for f in files if f.name not in COLOURED]
    fixtures = EXAMPLES.parent / "fixtures" / "pnml"
    return [*files, *sorted(EXAMPLES.rglob("*.json")), *(fixtures / f for f in VALID_FIXTURES)]


@pytest.mark.parametrize("path", _net_files(), ids=lambda p: p.name)
def test_reference_and_example_nets_give_the_python_tree(path: Path) -> None:
    cn = CompiledNet.from_net(load_net_file(path).net)
    assert_same_tree(compiled(cn, REFERENCE_NODES), python(cn, REFERENCE_NODES))


def test_the_coloured_nets_left_out_are_rejected_by_the_importer() -> None:
    for name in COLOURED:
        with pytest.raises(ValueError, match="coloured"):
            load_net_file(reference("pipe", name))


@SETTINGS
@given(net=nets(max_places=5, max_transitions=5), max_nodes=st.integers(1, 400))
def test_random_nets_give_the_python_tree(net: PetriNet, max_nodes: int) -> None:
    # Weights, inhibitor arcs, capacities and repeated arcs; without a
    # capacity most places can grow, so omega appears in many of them.
    assert_same_tree(compiled(net, max_nodes), python(net, max_nodes))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(net=nets(max_places=8, max_transitions=8))
def test_larger_random_nets_give_the_python_tree(net: PetriNet) -> None:
    assert_same_tree(compiled(net, 3_000), python(net, 3_000))


def growing_net(seed: int) -> PetriNet:
    """A random net (seeded) that mostly produces more than it consumes, so
    omega is common: 2-7 places and transitions, weights 1-3, a capacity
    on a quarter of the places, inhibitor arcs on one pair in 25."""
    rng = np.random.default_rng(seed)
    n_p, n_t = (int(v) for v in rng.integers(2, 8, size=2))
    places = []
    for i in range(n_p):
        cap = int(rng.integers(1, 4)) if rng.random() < 0.25 else None
        m0 = min(int(rng.integers(0, 3)), cap or 2)
        places.append(Place(id=f"p{i}", initial_tokens=m0, capacity=cap))
    arcs: list[Arc] = []
    for j in range(n_t):
        for i in range(n_p):
            for src, dst, kind, prob in (
                (f"p{i}", f"t{j}", ArcKind.NORMAL, 0.25),
                (f"t{j}", f"p{i}", ArcKind.NORMAL, 0.45),
                (f"p{i}", f"t{j}", ArcKind.INHIBITOR, 0.04),
            ):
                if rng.random() < prob:
                    w = int(rng.integers(1, 4))
                    arcs.append(Arc(source=src, target=dst, weight=w, kind=kind))
    return PetriNet(
        places=places, transitions=[Transition(id=f"t{j}") for j in range(n_t)], arcs=arcs
    )


@pytest.mark.parametrize("seed", range(200))
def test_random_growing_nets_give_the_python_tree(seed: int) -> None:
    net = growing_net(seed)
    max_nodes = [50, 400, 3_000][seed % 3]
    assert_same_tree(compiled(net, max_nodes), python(net, max_nodes))


def _as_rows(markings: list[Marking], places: tuple[str, ...]) -> np.ndarray:
    big = np.iinfo(np.int64).max
    return np.array(
        [[big if m[p] is OMEGA else m[p] for p in places] for m in markings], dtype=np.int64
    ).reshape(len(markings), len(places))


@pytest.mark.parametrize("seed", range(0, 200, 2))
def test_random_trees_are_sound_by_the_reference_firing_rule(seed: int) -> None:
    # Independent of both constructions (backend.petri.semantics fires on
    # the arc list): a node without omega has only such ancestors, so its
    # path is a firing sequence that must reach exactly its marking; and a
    # complete tree covers every reachable marking (Karp and Miller 1969;
    # Finkel 1991), here the first 1,500 found breadth-first.
    net = growing_net(seed)
    tree = compiled(net, 3_000)
    real: dict[int, Marking] = {0: Marking(net.initial_marking())}
    for node in tree.nodes[1:]:
        if OMEGA in node.marking.values():
            continue
        assert node.parent is not None and node.via is not None
        real[node.id] = fire(net, real[node.parent], node.via)
        assert real[node.id] == node.marking, f"node {node.id}"
    assert real[0] == tree.nodes[0].marking
    if not tree.complete:
        return
    seen = {real[0]}
    queue = deque([real[0]])
    while queue and len(seen) < 1_500:
        m = queue.popleft()
        for t in enabled_transitions(net, m):
            m2 = fire(net, m, t)
            if m2 not in seen:
                seen.add(m2)
                queue.append(m2)
    places = net.place_ids
    reach = _as_rows(list(seen), places)
    nodes = _as_rows([n.marking for n in tree.nodes], places)
    covered = (nodes[None, :, :] >= reach[:, None, :]).all(axis=2).any(axis=1)
    assert covered.all(), f"reachable {list(seen)[int(np.argmin(covered))]} not covered"


def sources(k: int) -> PetriNet:
    """k source transitions t_i, each feeding its own place p_i."""
    return PetriNet(
        places=[Place(id=f"p{i}") for i in range(k)],
        transitions=[Transition(id=f"t{i}") for i in range(k)],
        arcs=[Arc(source=f"t{i}", target=f"p{i}") for i in range(k)],
    )


@pytest.mark.parametrize("k", [1, 3, 10])
def test_independent_sources_give_one_node_per_omega_set(k: int) -> None:
    # Firing t_j at a node whose omega places are S gives S again (j in S,
    # a duplicate) or S + {j} (the token at p_j strictly covers the node, so
    # p_j becomes omega). So the distinct markings are the 2**k subsets S,
    # each first reached at depth |S| and expanded once with k children:
    # 1 + k * 2**k nodes.
    tree = compiled(sources(k))
    assert len(tree.nodes) == 1 + k * 2**k
    assert tree.complete and not tree.bounded
    assert tree.omega_places == tuple(f"p{i}" for i in range(k))
    new = [n for n in tree.nodes if n.kind is NodeClass.NEW]
    assert len(new) == 2**k
    assert not any(n.kind is NodeClass.TERMINAL for n in tree.nodes)
    for n in new:
        assert all(v is OMEGA for v in n.marking.values())
        assert n.depth == len(n.marking)
    depths = np.bincount([n.depth for n in new])
    assert depths.tolist() == [comb(k, s) for s in range(k + 1)]
    graph = coverability_graph(tree)
    assert len(graph.markings) == 2**k and len(graph.edges) == k * 2**k
    # Stored: each of the 2**k markings once, as its |S| marked places.
    arrays = cover_native.coverability_arrays(CompiledNet.from_net(sources(k)), 1 << 20)
    assert arrays.values.size == sum(comb(k, s) * s for s in range(k + 1)) == k * 2 ** (k - 1)
    if k <= 3:
        assert_same_tree(tree, python(sources(k)))


def test_a_capacity_stops_the_omega_of_the_place_it_feeds_with() -> None:
    # t puts a token in p (capacity c) and one in q (none). Every successor
    # differs from its ancestors on the capped place p, so the omega rule
    # never applies: the tree is the chain (i, i), i = 0..c, ending in a
    # dead marking, and q's bound is c, not omega.
    c = 6
    net = PetriNet(
        places=[Place(id="p", capacity=c), Place(id="q")],
        transitions=[Transition(id="t")],
        arcs=[Arc(source="t", target="p"), Arc(source="t", target="q")],
    )
    tree = compiled(net)
    assert [(n.marking["p"], n.marking["q"]) for n in tree.nodes] == [(i, i) for i in range(c + 1)]
    assert [n.kind for n in tree.nodes] == [NodeClass.NEW] * c + [NodeClass.TERMINAL]
    assert tree.bounded and place_bounds_from_tree(tree) == {"p": c, "q": c}
    assert_same_tree(tree, python(net))


def test_an_inhibitor_arc_bounds_the_place_it_reads() -> None:
    # t feeds p while p < k (inhibitor of weight k): the chain 0..k, then
    # dead; p is read by an inhibitor arc, so it never receives omega.
    k = 5
    net = PetriNet(
        places=[Place(id="p")],
        transitions=[Transition(id="t")],
        arcs=[
            Arc(source="t", target="p"),
            Arc(source="p", target="t", weight=k, kind=ArcKind.INHIBITOR),
        ],
    )
    tree = compiled(net)
    assert [n.marking["p"] for n in tree.nodes] == list(range(k + 1))
    assert tree.nodes[-1].kind is NodeClass.TERMINAL
    assert tree.approximate and tree.bounded
    assert_same_tree(tree, python(net))


def big_net(n: int) -> PetriNet:
    """A ring of n places p_i and transitions t_i, each t_i also needing a
    token from its own empty place b_i (so never enabled), plus a source
    transition feeding p0: (2n + 1) x (n + 1) cells dense."""
    places = [Place(id=f"p{i}") for i in range(n)] + [Place(id=f"b{i}") for i in range(n)]
    trans = [Transition(id="src")] + [Transition(id=f"t{i}") for i in range(n)]
    arcs = [Arc(source="src", target="p0")]
    for i in range(n):
        arcs += [
            Arc(source=f"b{i}", target=f"t{i}"),
            Arc(source=f"p{i}", target=f"t{i}"),
            Arc(source=f"t{i}", target=f"p{(i + 1) % n}"),
        ]
    return PetriNet(places=places, transitions=trans, arcs=arcs)


def test_a_net_too_large_for_dense_vectors_runs_compiled_with_sparse_rows(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    net = big_net(BIG)
    cn = CompiledNet.from_net(net)
    assert not cn.small_enough_for_dense and cn.n_places * cn.n_transitions > DENSE_LIMIT
    # Only src is ever enabled: root, then p0 = omega, then its duplicate.
    tree = coverability_tree(cn)
    assert [(n.kind, n.marking.as_dict()) for n in tree.nodes] == [
        (NodeClass.NEW, {}),
        (NodeClass.NEW, {"p0": OMEGA}),
        (NodeClass.DUPLICATE, {"p0": OMEGA}),
    ]
    # Each distinct marking is stored once, as its marked places only.
    arrays = cover_native.coverability_arrays(cn, 100)
    assert arrays.row_ptr.tolist() == [0, 0, 1] and arrays.places.tolist() == [0]
    # Without the library the Python construction runs, which needs the
    # dense incidence matrix and refuses the net.
    monkeypatch.setattr(cover_native, "library", lambda: None)
    with pytest.raises(TooLargeForDense):
        coverability_tree(cn)


def test_the_report_decides_unboundedness_of_a_large_net_from_the_tree() -> None:
    report = qualitative_report(NetDocument(net=big_net(BIG)), max_states=50)
    assert report.figures["bounded"] is False
    assert report.figures["omega_places"] == ["p0"]
    assert report.figures["coverability_nodes"] == 3


def test_progress_is_reported_at_the_end_by_both_constructions() -> None:
    cn = CompiledNet.from_net(sources(4))
    last = []
    for build in (coverability._compiled_tree, coverability.python_coverability_tree):
        calls: list[tuple[int, int]] = []
        tree = build(cn, 30, lambda done, waiting, calls=calls: calls.append((done, waiting)))
        assert not tree.complete and len(tree.nodes) == 30
        last.append(calls[-1])
    # 30 nodes built; waiting: the new nodes not yet expanded.
    assert last[0] == last[1] and last[0][0] == 30 and last[0][1] > 0


def test_the_kernel_reports_progress_as_it_builds() -> None:
    # 1 + 14 * 2**14 = 229,377 nodes: reported every 65,536 nodes, then at the end.
    calls: list[tuple[int, int]] = []
    cn = CompiledNet.from_net(sources(14))
    arrays = cover_native.coverability_arrays(cn, 1 << 20, lambda n, w: calls.append((n, w)))
    assert arrays.parent.size == 229_377
    built = [n for n, _ in calls]
    assert len(calls) >= 4 and built == sorted(built) and calls[-1] == (229_377, 0)
    assert all(w > 0 for _, w in calls[:-1])
