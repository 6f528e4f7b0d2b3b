"""Nets with known reachability sets, shared by the reachability and property tests
(a copy of bench/netgen.py plus small extras; the duplication keeps tests
independent of bench/)."""

from __future__ import annotations

from collections import deque

from backend.petri.marking import Marking
from backend.petri.net import Arc, PetriNet, Place, Transition
from backend.petri.semantics import enabled_transitions, fire


def philosophers(n: int) -> PetriNet:
    """The MCC Philosophers net: 5 places and 5 transitions per philosopher, 3**n markings.

    Philosopher i sits between Fork_{i-1} (left) and Fork_i (right), indices mod n.
    """
    places = [
        f"{k}_{i}" for k in ("Think", "Fork", "Catch1", "Catch2", "Eat") for i in range(1, n + 1)
    ]
    m0 = {f"Think_{i}" for i in range(1, n + 1)} | {f"Fork_{i}" for i in range(1, n + 1)}
    arcs, trans = [], []
    for i in range(1, n + 1):
        left, right = f"Fork_{(i - 2) % n + 1}", f"Fork_{i}"
        for t, ins, outs in (
            (f"FF1a_{i}", [f"Think_{i}", left], [f"Catch1_{i}"]),
            (f"FF1b_{i}", [f"Think_{i}", right], [f"Catch2_{i}"]),
            (f"FF2a_{i}", [f"Catch1_{i}", right], [f"Eat_{i}"]),
            (f"FF2b_{i}", [f"Catch2_{i}", left], [f"Eat_{i}"]),
            (f"End_{i}", [f"Eat_{i}"], [f"Think_{i}", left, right]),
        ):
            trans.append(Transition(id=t))
            arcs += [Arc(source=p, target=t) for p in ins] + [Arc(source=t, target=p) for p in outs]
    return PetriNet(
        places=[Place(id=p, initial_tokens=int(p in m0)) for p in places],
        transitions=trans,
        arcs=arcs,
    )


def cycles(k: int) -> PetriNet:
    """k independent two-place cycles a_i <-> b_i with one token each: 2**k markings."""
    places, trans, arcs = [], [], []
    for i in range(k):
        places += [Place(id=f"a{i}", initial_tokens=1), Place(id=f"b{i}")]
        trans += [Transition(id=f"go{i}"), Transition(id=f"back{i}")]
        arcs += [
            Arc(source=f"a{i}", target=f"go{i}"),
            Arc(source=f"go{i}", target=f"b{i}"),
            Arc(source=f"b{i}", target=f"back{i}"),
            Arc(source=f"back{i}", target=f"a{i}"),
        ]
    return PetriNet(places=places, transitions=trans, arcs=arcs)


def ring(n: int) -> PetriNet:
    """One token travelling round n places: n markings, and C has rank n - 1."""
    places = [Place(id=f"r{i}", initial_tokens=int(i == 0)) for i in range(n)]
    trans = [Transition(id=f"s{i}") for i in range(n)]
    arcs = []
    for i in range(n):
        arcs += [Arc(source=f"r{i}", target=f"s{i}"), Arc(source=f"s{i}", target=f"r{(i + 1) % n}")]
    return PetriNet(places=places, transitions=trans, arcs=arcs)


def filling(capacity: int) -> PetriNet:
    """A source transition filling p (capacity ``capacity``) and a ring that
    moves p's tokens on through q (capacity 2): (capacity + 1) * 3 markings,
    counts past small integer fields."""
    return PetriNet(
        places=[Place(id="p", capacity=capacity), Place(id="q", capacity=2)],
        transitions=[Transition(id="make"), Transition(id="move"), Transition(id="drop")],
        arcs=[
            Arc(source="make", target="p"),
            Arc(source="p", target="move"),
            Arc(source="move", target="q"),
            Arc(source="q", target="drop"),
        ],
    )


def reference_graph(net: PetriNet, limit: int = 100_000):
    """Plain-Python BFS with the reference firing rule (backend.petri.semantics).

    Returns (states, edges): states maps each marking tuple (place order) to its
    BFS depth; edges is the list of (marking, transition id, marking) triples.
    """
    ids = net.place_ids

    def key(m: Marking) -> tuple[int, ...]:
        return tuple(int(m[p]) for p in ids)

    start = Marking(net.initial_marking())
    depth = {key(start): 0}
    edges = []
    queue = deque([start])
    while queue:
        m = queue.popleft()
        km = key(m)
        for t in enabled_transitions(net, m):
            m2 = fire(net, m, t)
            k2 = key(m2)
            edges.append((km, t, k2))
            if k2 not in depth:
                if len(depth) >= limit:
                    raise RuntimeError("reference BFS limit")
                depth[k2] = depth[km] + 1
                queue.append(m2)
    return depth, edges


from tests.conftest import REFERENCE, mcc_net  # noqa: E402, F401 (re-exported to its tests)


def reference_graph_plain(net: PetriNet):
    """Like reference_graph, but with its own firing rule on tuples (fast enough
    for a few thousand markings): enabled when every input place holds the arc
    weight, every inhibitor place holds less than its weight, and no capacity
    is exceeded after firing (the strict rule)."""
    ids = net.place_ids
    col = {p: i for i, p in enumerate(ids)}
    cap = [p.capacity for p in net.places]
    rules = []
    for t in net.transition_ids:
        pre = [(col[p], w) for p, w in net.preset(t).items()]
        inh = [(col[p], w) for p, w in net.inhibitors(t).items()]
        change = [0] * len(ids)
        for i, w in pre:
            change[i] -= w
        for p, w in net.postset(t).items():
            change[col[p]] += w
        rules.append((t, pre, inh, [(i, d) for i, d in enumerate(change) if d]))
    start = tuple(p.initial_tokens for p in net.places)
    depth = {start: 0}
    edges = []
    queue = deque([start])
    while queue:
        m = queue.popleft()
        for t, pre, inh, change in rules:
            if any(m[i] < w for i, w in pre) or any(m[i] >= w for i, w in inh):
                continue
            m2 = list(m)
            for i, d in change:
                m2[i] += d
            if any(cap[i] is not None and m2[i] > cap[i] for i, d in change if d > 0):
                continue
            k2 = tuple(m2)
            edges.append((m, t, k2))
            if k2 not in depth:
                depth[k2] = depth[m] + 1
                queue.append(k2)
    return depth, edges
