"""Karp-Miller coverability tree and coverability graph.

The construction is the one of Cassandras and Lafortune (1999, sec. 4.4),
after Karp and Miller (1969) and Finkel (1991):

1. The root is the initial marking x0.
2. A node x that is neither a duplicate nor terminal is expanded: for every
   transition t enabled at x (in transition-index order, the *firing order*
   of ``children``) the successor x' = x + C[:, t] is formed, with
   omega - k = omega + k = omega.
3. Omega rule: if some node y on the path from the root to x (x included)
   is strictly covered by x' (x' >= y everywhere, x' > y somewhere), then
   x'(p) := omega in every place p where x'(p) > y(p). Only ancestors count;
   a marking that covers a node of another branch gets no omega.
4. x' is a *duplicate* when a node with the same marking is already in the
   tree (it is then not expanded), *terminal* when no transition is enabled
   at it (a dead marking), and *new* otherwise.

Nodes are expanded in breadth-first order; node ids are creation indices,
so ``nodes[0]`` is the root and children of a node have consecutive ids.

Extensions beyond plain P/T nets, chosen so that omega stays sound:

* Places with a capacity (strict capacity rule) never receive omega, and
  the omega rule only uses an ancestor y when x' equals y on every capped
  place. The firing sequence from y to x' then meets exactly the same
  capacity tests when repeated from x', so the increase can be pumped. The
  capped places take finitely many values, so Dickson's lemma still
  guarantees termination.
* Places read by inhibitor arcs are treated the same way (equality with the
  ancestor, never omega), which keeps every omega sound and every reachable
  marking covered; an omega place, were there one, counts as >= any
  inhibitor weight. Coverability with inhibitor arcs is undecidable in
  general (such nets are Turing-complete), so the construction need not
  terminate: ``approximate`` is then True, a note says why, and
  ``max_nodes`` bounds the work (``complete`` is False when it stopped).

Node count identity (used by reports to count coverability nodes without
building the tree): when the net is bounded no omega is ever introduced
(a strict cover of an ancestor can be pumped, so it would make the net
unbounded), every reachable marking appears as exactly one non-duplicate
node (the first created with that marking), and each such node has one
child per enabled transition. Hence::

    len(tree.nodes) == 1 + number of edges of the reachability graph

where the reachability graph has one edge per (marking, enabled transition)
pair, self-loops included. The identity holds in any expansion order in
which a node is a duplicate exactly when an earlier-created node has its
marking, which is the rule used here.

Two constructions build the same tree node for node: the C kernel of
:mod:`backend.analysis.cover_native` (``_cover.c``: the sparse net, each
distinct marking stored once as its marked places, a hash set over them),
used when the library is built, and the Python loop below (dense int64
vectors, the dense incidence matrix, so small nets only), the reference
and the fallback. Both use a large int64 sentinel for omega; the markings
are turned into :class:`~backend.petri.marking.Marking` objects only at
the end.
"""

from __future__ import annotations

import functools
import gc
import itertools
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple, ParamSpec, TypeVar

import numpy as np

from backend.analysis import cover_native
from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError
from backend.petri.marking import OMEGA, Marking, TokenCount

# Omega as an int64: larger than any reachable count, and far enough from the
# int64 limits that omega - n and n - omega do not overflow.
_W = np.int64(cover_native.OMEGA_VALUE)

ProgressCallback = Callable[[int, int], None]
"""Called as ``progress(nodes_built, nodes_waiting)`` during construction."""

_PROGRESS_EVERY = 4096

_Args = ParamSpec("_Args")
_Out = TypeVar("_Out")


class NodeClass(StrEnum):
    """Class of a coverability tree node (Cassandras and Lafortune 1999, sec. 4.4)."""

    NEW = "new"
    DUPLICATE = "duplicate"
    TERMINAL = "terminal"


class CoverabilityNode(NamedTuple):
    """One node of the coverability tree.

    An immutable named tuple rather than a frozen dataclass: a tree has up
    to hundreds of thousands of nodes, and a named tuple is built in a fifth
    of the time (a frozen dataclass sets each field through
    ``object.__setattr__``).

    Attributes:
        id: index of the node in ``CoverabilityTree.nodes`` (0 is the root).
        marking: the node's marking; may contain OMEGA.
        parent: id of the parent node, None for the root.
        via: id of the transition fired from the parent, None for the root.
        kind: "new" (expanded interior node), "duplicate" (same marking as an
            earlier node, not expanded) or "terminal" (dead marking).
        duplicate_of: for duplicates, the id of the earlier node with the
            same marking; None otherwise.
        depth: distance from the root.
    """

    id: int
    marking: Marking
    parent: int | None
    via: str | None
    kind: NodeClass
    duplicate_of: int | None
    depth: int


@dataclass(frozen=True)
class CoverabilityTree:
    """The coverability tree of a net.

    Attributes:
        nodes: all nodes, ``nodes[i].id == i``, in creation (breadth-first) order.
        children: per node, ``(transition id, child id)`` pairs in firing order.
        omega_places: places holding omega in some node, in net order.
        bounded: True when no node holds omega (of the nodes built, when the
            tree is not complete).
        approximate: True when the net has inhibitor arcs (see the notes).
        complete: False when ``max_nodes`` stopped the construction; nodes of
            class "new" may then have no children.
        notes: human-readable remarks on how the tree is to be read.
        place_ids: the net's places, in net order.
    """

    nodes: tuple[CoverabilityNode, ...]
    children: tuple[tuple[tuple[str, int], ...], ...]
    omega_places: tuple[str, ...]
    bounded: bool
    approximate: bool
    complete: bool
    notes: tuple[str, ...]
    place_ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class CoverabilityGraph:
    """The coverability graph: the tree with equal markings merged.

    Attributes:
        markings: the distinct markings of the tree, in order of first
            appearance (``markings[0]`` is the root's).
        edges: ``(source index, transition id, target index)`` into ``markings``.
    """

    markings: tuple[Marking, ...]
    edges: tuple[tuple[int, str, int], ...]


class _Store:
    """A growable (n, P) int64 array of node markings."""

    def __init__(self, n_places: int) -> None:
        self.data = np.zeros((1024, n_places), dtype=np.int64)
        self.size = 0

    def append(self, row: np.ndarray) -> None:
        if self.size == self.data.shape[0]:
            grown = np.zeros((2 * self.size, self.data.shape[1]), dtype=np.int64)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size] = row
        self.size += 1


def _enabled(net: CompiledNet, m: np.ndarray) -> np.ndarray:
    """Indices of the transitions enabled at m (omega >= any weight, so an
    omega place satisfies any input arc and blocks any inhibitor arc)."""
    return np.flatnonzero(net.enabled_mask(m))


# Largest (successors x ancestors x places) block compared at once.
_BLOCK = 1 << 21


def _omega_places(
    succ: np.ndarray, data: np.ndarray, path: list[int], exact: np.ndarray | None
) -> np.ndarray | None:
    """The omega rule for the successors ``succ`` (k, P) of one node.

    Returns a (k, P) mask of the entries to set to omega, or None: entry
    (i, p) is set when some ancestor y in ``path`` has succ[i] >= y,
    succ[i] == y on the ``exact`` places, and succ[i, p] > y(p).
    """
    k, n_places = succ.shape
    step = max(1, _BLOCK // max(1, k * n_places))
    result: np.ndarray | None = None
    for start in range(0, len(path), step):
        diff = succ[:, None, :] - data[path[start : start + step]][None, :, :]  # (k, d, P)
        covers = (diff >= 0).all(axis=2)
        if exact is not None:
            covers &= (diff[:, :, exact] == 0).all(axis=2)
        greater = diff > 0
        strict = covers & greater.any(axis=2)
        if strict.any():
            mask = (greater & strict[:, :, None]).any(axis=1)
            result = mask if result is None else result | mask
    return result


def _paused_gc(build: Callable[_Args, _Out]) -> Callable[_Args, _Out]:
    """Run ``build`` with the cyclic garbage collector paused: it would rescan
    the growing node lists at every generation threshold (0.75 s instead of
    1.2-1.4 s CPU for a compiled tree of 380,000 nodes), and the nodes form
    no cycles."""

    @functools.wraps(build)
    def run(*args: _Args.args, **kwargs: _Args.kwargs) -> _Out:
        collecting = gc.isenabled()
        gc.disable()
        try:
            return build(*args, **kwargs)
        finally:
            if collecting:
                gc.enable()

    return run


def coverability_tree(
    net: CompiledNet,
    max_nodes: int = 200_000,
    progress: ProgressCallback | None = None,
) -> CoverabilityTree:
    """Build the Karp-Miller coverability tree of ``net`` breadth-first.

    Args:
        net: the compiled net; its ``m0`` is the root.
        max_nodes: stop after this many nodes (``complete`` is then False).
        progress: optional callback ``progress(nodes_built, nodes_waiting)``,
            called every few thousand nodes and once at the end.

    Returns:
        The tree (see the module docstring for the rules and the node
        count identity 1 + |edges of the reachability graph| on bounded nets).

    Raises:
        NetError: ``max_nodes`` is smaller than 1.

    >>> from backend.petri.net import PetriNet, Place, Transition, Arc
    >>> pn = PetriNet(places=[Place(id="p1", initial_tokens=1), Place(id="p2")],
    ...               transitions=[Transition(id="t1")],
    ...               arcs=[Arc(source="p1", target="t1"), Arc(source="t1", target="p1"),
    ...                     Arc(source="t1", target="p2")])
    >>> tree = coverability_tree(CompiledNet.from_net(pn))
    >>> [(n.kind.value, n.marking["p2"]) for n in tree.nodes]
    [('new', 0), ('new', OMEGA), ('duplicate', OMEGA)]
    """
    if max_nodes < 1:
        raise NetError("max_nodes", f"must be at least 1, got {max_nodes}")
    if cover_native.library() is not None:
        return _compiled_tree(net, max_nodes, progress)
    return python_coverability_tree(net, max_nodes, progress)


@_paused_gc
def python_coverability_tree(
    net: CompiledNet,
    max_nodes: int = 200_000,
    progress: ProgressCallback | None = None,
) -> CoverabilityTree:
    """The reference construction of :func:`coverability_tree`, in Python on
    dense vectors (the fallback without the C library; small nets only, as
    it reads the dense incidence matrix)."""
    if max_nodes < 1:
        raise NetError("max_nodes", f"must be at least 1, got {max_nodes}")
    n_places = net.n_places
    incidence = np.ascontiguousarray(net.incidence.T)  # (T, P): row t is C[:, t]
    exact = cover_native.exact_places(net)
    any_exact = bool(exact.any())

    store = _Store(n_places)
    parent: list[int] = [-1]
    via: list[int] = [-1]
    depth: list[int] = [0]
    dup_of: list[int] = [-1]
    kinds: list[NodeClass] = [NodeClass.NEW]
    first: dict[bytes, int] = {}

    root = np.asarray(net.m0, dtype=np.int64)
    store.append(root)
    first[root.tobytes()] = 0
    queue: deque[int] = deque([0])
    complete = True
    next_report = _PROGRESS_EVERY

    while queue:
        x = queue.popleft()
        m = store.data[x]
        en = _enabled(net, m)
        if en.size == 0:
            kinds[x] = NodeClass.TERMINAL
            continue
        succ = m[None, :] + incidence[en]
        succ[:, m == _W] = _W

        # The path from the root to x, x included.
        path = [x]
        while parent[path[-1]] >= 0:
            path.append(parent[path[-1]])
        raise_to_omega = _omega_places(succ, store.data, path, exact if any_exact else None)
        if raise_to_omega is not None:
            succ[raise_to_omega] = _W

        for i, t in enumerate(en.tolist()):
            if store.size >= max_nodes:
                complete = False
                break
            row = succ[i]
            key = row.tobytes()
            child = store.size
            store.append(row)
            parent.append(x)
            via.append(t)
            depth.append(depth[x] + 1)
            earlier = first.get(key)
            if earlier is None:
                first[key] = child
                dup_of.append(-1)
                kinds.append(NodeClass.NEW)
                queue.append(child)
            else:
                dup_of.append(earlier)
                kinds.append(NodeClass.DUPLICATE)
        if progress is not None and store.size >= next_report:
            progress(store.size, len(queue))
            next_report = store.size + _PROGRESS_EVERY
        if not complete:
            break

    # Nodes left unexpanded by max_nodes still get their true class.
    for x in queue:
        if _enabled(net, store.data[x]).size == 0:
            kinds[x] = NodeClass.TERMINAL
    if progress is not None:
        progress(store.size, 0 if complete else len(queue))

    places = net.place_ids
    data = store.data[: store.size]
    omega_places = tuple(places[i] for i in np.flatnonzero((data == _W).any(axis=0)))
    cache: dict[bytes, Marking] = {}

    def to_marking(row: np.ndarray) -> Marking:
        key = row.tobytes()
        found = cache.get(key)
        if found is None:
            tokens: dict[str, TokenCount] = {
                places[i]: (OMEGA if row[i] == _W else int(row[i])) for i in np.flatnonzero(row)
            }
            found = cache[key] = Marking(tokens)
        return found

    markings = [to_marking(row) for row in data]
    return _assemble(net, markings, omega_places, parent, via, depth, dup_of, kinds, complete)


_KINDS = (NodeClass.NEW, NodeClass.DUPLICATE, NodeClass.TERMINAL)  # _cover.c's codes


@_paused_gc
def _compiled_tree(
    net: CompiledNet, max_nodes: int, progress: ProgressCallback | None
) -> CoverabilityTree:
    """The tree from the C construction (``_cover.c``), in the same form."""
    a = cover_native.coverability_arrays(net, max_nodes, progress)
    places = net.place_ids
    w = int(_W)
    # Each distinct marking once, its places in net order.
    entry_row = np.repeat(np.arange(a.row_first.size), np.diff(a.row_ptr))
    order = np.lexsort((a.places, entry_row))
    omega = a.values == w
    names = list(map(places.__getitem__, a.places[order].tolist()))
    counts: list[TokenCount] = a.values[order].tolist()
    if omega.any():
        counts = [OMEGA if v == w else v for v in counts]
    bounds = a.row_ptr.tolist()
    rows = [
        Marking(dict(zip(names[lo:hi], counts[lo:hi], strict=True)))
        for lo, hi in itertools.pairwise(bounds)
    ]
    omega_places = tuple(places[i] for i in np.unique(a.places[omega]))
    kinds = list(map(_KINDS.__getitem__, a.kind.tolist()))
    duplicate = a.kind == _KINDS.index(NodeClass.DUPLICATE)
    dup_of = np.where(duplicate, a.row_first[a.mark], -1).tolist()
    markings = list(map(rows.__getitem__, a.mark.tolist()))
    return _assemble(
        net,
        markings,
        omega_places,
        a.parent.tolist(),
        a.via.tolist(),
        a.depth.tolist(),
        dup_of,
        kinds,
        a.complete,
    )


def _assemble(
    net: CompiledNet,
    markings: list[Marking],
    omega_places: tuple[str, ...],
    parent: list[int],
    via: list[int],
    depth: list[int],
    dup_of: list[int],
    kinds: list[NodeClass],
    complete: bool,
) -> CoverabilityTree:
    """The tree from per-node lists (either construction); only the root has
    parent and via -1, and ``dup_of`` is -1 for nodes that are no duplicates."""
    n = len(markings)
    transitions = net.transition_ids
    vias = [None, *map(transitions.__getitem__, via[1:])]
    parents = [None, *parent[1:]]
    dups = [None if d < 0 else d for d in dup_of]
    nodes = tuple(map(CoverabilityNode, range(n), markings, parents, vias, kinds, dups, depth))
    # Breadth-first creation: a node's children have consecutive ids, and the
    # parents of nodes 1..n-1 never decrease.
    per_parent = np.bincount(np.asarray(parent[1:], dtype=np.int64), minlength=n)
    ends = np.cumsum(per_parent) + 1
    pairs = tuple(zip(vias, range(n), strict=True))
    kids = tuple(
        pairs[lo:hi] for lo, hi in zip((ends - per_parent).tolist(), ends.tolist(), strict=True)
    )

    notes: list[str] = []
    approximate = net.has_inhibitors
    if approximate:
        notes.append(
            "the net has inhibitor arcs, for which coverability is undecidable in general: "
            "places read by inhibitor arcs are tracked exactly and never receive omega, so every "
            "omega is sound and every reachable marking is covered, but the construction need "
            "not terminate and then stops at max_nodes (complete=False)"
        )
    if net.has_capacities:
        notes.append(
            "places with a capacity never receive omega; an ancestor is used for the omega "
            "rule only when it agrees with the new marking on every capped place"
        )
    if not complete:
        notes.append(
            f"construction stopped at max_nodes={len(nodes)}: some nodes of class 'new' "
            "were not expanded, and bounded/omega_places refer to the nodes built"
        )
    return CoverabilityTree(
        nodes=nodes,
        children=kids,
        omega_places=omega_places,
        bounded=not omega_places,
        approximate=approximate,
        complete=complete,
        notes=tuple(notes),
        place_ids=net.place_ids,
    )


@_paused_gc
def coverability_graph(tree: CoverabilityTree) -> CoverabilityGraph:
    """Merge the tree's nodes that carry equal markings (Cassandras and
    Lafortune 1999, sec. 4.4.1: the coverability graph).

    Every duplicate node is identified with the earlier node it duplicates,
    so the edges of a bounded net's graph are exactly its reachability graph.
    """
    index = [0] * len(tree.nodes)
    markings: list[Marking] = []
    for node in tree.nodes:
        if node.kind is NodeClass.DUPLICATE:
            assert node.duplicate_of is not None
            index[node.id] = index[node.duplicate_of]
        else:
            index[node.id] = len(markings)
            markings.append(node.marking)
    # Duplicates are never expanded, so only the other nodes have children.
    edges = tuple(
        (index[x], t, index[child]) for x, kids in enumerate(tree.children) for t, child in kids
    )
    return CoverabilityGraph(markings=tuple(markings), edges=edges)


def place_bounds_from_tree(tree: CoverabilityTree) -> dict[str, TokenCount]:
    """Largest token count of every place over the tree's nodes (OMEGA when
    some node holds omega there): the place bounds of Murata (1989, sec. IV-A)
    read off the coverability tree.

    On an incomplete tree the integers are lower bounds only.
    """
    places = tree.place_ids or tuple(sorted({p for n in tree.nodes for p in n.marking}))
    bounds: dict[str, TokenCount] = dict.fromkeys(places, 0)
    # A duplicate's marking is that of an earlier node: reading the others suffices.
    for node in tree.nodes:
        if node.kind is NodeClass.DUPLICATE:
            continue
        for p, n in node.marking.items():
            current = bounds.get(p, 0)
            if current is OMEGA:
                continue
            if n is OMEGA or n > current:
                bounds[p] = n
    return bounds
