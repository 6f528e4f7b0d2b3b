"""Differential tests of the successor kernel (CompiledNet) against the firing
rule written out here from the arc list alone (Murata 1989, sec. II, with
inhibitor arcs and the strict capacity rule), on random nets with weights,
inhibitor arcs, capacities and repeated arcs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition
from backend.petri.semantics import fire, why_not_enabled

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True)


@st.composite
def nets(draw, max_places: int = 5, max_transitions: int = 5) -> PetriNet:
    n_p = draw(st.integers(1, max_places))
    n_t = draw(st.integers(0, max_transitions))
    caps = [draw(st.one_of(st.none(), st.integers(1, 4))) for _ in range(n_p)]
    m0 = [draw(st.integers(0, 3 if c is None else c)) for c in caps]
    arcs: list[Arc] = []
    for j in range(n_t):
        for i in range(n_p):
            for kind, src, dst in (
                (ArcKind.NORMAL, f"p{i}", f"t{j}"),
                (ArcKind.NORMAL, f"t{j}", f"p{i}"),
                (ArcKind.INHIBITOR, f"p{i}", f"t{j}"),
            ):
                if draw(st.integers(0, 3 if kind is ArcKind.NORMAL else 7)) == 0:
                    arcs.append(
                        Arc(source=src, target=dst, weight=draw(st.integers(1, 3)), kind=kind)
                    )
    return PetriNet(
        places=[
            Place(id=f"p{i}", initial_tokens=m, capacity=c)
            for i, (m, c) in enumerate(zip(m0, caps, strict=True))
        ],
        transitions=[Transition(id=f"t{j}") for j in range(n_t)],
        arcs=arcs,
    )


def reference_rule(net: PetriNet, m: list[int], t: str) -> list[int] | None:
    """The successor of m by t, or None when t is not enabled (from ``net.arcs``)."""
    index = {p.id: i for i, p in enumerate(net.places)}
    pre, post, inh = [0] * len(m), [0] * len(m), [0] * len(m)
    for a in net.arcs:
        if a.target == t and a.kind is ArcKind.INHIBITOR:
            inh[index[a.source]] += a.weight
        elif a.target == t:
            pre[index[a.source]] += a.weight
        elif a.source == t:
            post[index[a.target]] += a.weight
    for i, place in enumerate(net.places):
        if m[i] < pre[i] or (inh[i] and m[i] >= inh[i]):
            return None
        change = post[i] - pre[i]
        if place.capacity is not None and change > 0 and m[i] + change > place.capacity:
            return None
    return [m[i] - pre[i] + post[i] for i in range(len(m))]


def markings(net: PetriNet, draw) -> list[list[int]]:
    return [
        [draw(st.integers(0, 4 if p.capacity is None else p.capacity)) for p in net.places]
        for _ in range(draw(st.integers(1, 6)))
    ]


@SETTINGS
@given(st.data())
def test_enabledness_and_firing_match_the_reference_rule(data) -> None:
    net = data.draw(nets())
    cn = CompiledNet.from_net(net)
    batch = markings(net, data.draw)
    mask = cn.enabled_mask(np.array(batch, dtype=np.int64))
    assert mask.shape == (len(batch), cn.n_transitions)
    for k, m in enumerate(batch):
        single = cn.enabled_mask(np.array(m))
        named = Marking({p: n for p, n in zip(cn.place_ids, m, strict=True) if n})
        for j, t in enumerate(cn.transition_ids):
            want = reference_rule(net, m, t)
            assert cn.enabled(m, j) is (want is not None)
            assert bool(mask[k, j]) is (want is not None)
            assert bool(single[j]) is (want is not None)
            assert (why_not_enabled(net, named, t) is None) is (want is not None)
            if want is not None:
                assert cn.fire(np.array(m), j).tolist() == want
                after = fire(net, named, t)
                assert [after[p] for p in cn.place_ids] == want


@SETTINGS
@given(nets())
def test_sparse_relations_equal_the_dense_matrices(net: PetriNet) -> None:
    cn = CompiledNet.from_net(net)
    pre = np.zeros((cn.n_places, cn.n_transitions), dtype=np.int64)
    post, inh = pre.copy(), pre.copy()
    for a in net.arcs:
        if a.kind is ArcKind.INHIBITOR:
            inh[cn.place_index[a.source], cn.transition_index[a.target]] += a.weight
        elif a.source in cn.place_index:
            pre[cn.place_index[a.source], cn.transition_index[a.target]] += a.weight
        else:
            post[cn.place_index[a.target], cn.transition_index[a.source]] += a.weight
    assert (cn.pre == pre).all() and (cn.post == post).all() and (cn.inhibit == inh).all()
    assert (cn.incidence == post - pre).all()
    for i in range(cn.n_places):
        ts, ws = cn.consumers.row(i)
        assert ts.tolist() == np.flatnonzero(pre[i]).tolist()
        assert ws.tolist() == pre[i][pre[i] > 0].tolist()


def test_compiled_once_per_net() -> None:
    net = PetriNet(places=[Place(id="a", initial_tokens=1)], transitions=[], arcs=[])
    assert CompiledNet.from_net(net) is CompiledNet.from_net(net)


def reference_graph(net: PetriNet) -> tuple[set[tuple[int, ...]], set[tuple]]:
    """Reachable markings and labelled edges by a plain BFS on ``reference_rule``."""
    m0 = tuple(p.initial_tokens for p in net.places)
    seen, edges, queue = {m0}, set(), [m0]
    while queue:
        m = queue.pop()
        for t in net.transition_ids:
            m2 = reference_rule(net, list(m), t)
            if m2 is not None:
                edges.add((m, t, tuple(m2)))
                if tuple(m2) not in seen:
                    seen.add(tuple(m2))
                    queue.append(tuple(m2))
    return seen, edges


@st.composite
def bounded_nets(draw) -> PetriNet:
    """Random nets whose places all have a capacity (so the graph is finite)."""
    net = draw(nets(max_places=4, max_transitions=4))
    caps = [draw(st.integers(max(1, p.initial_tokens), 4)) for p in net.places]
    return net.model_copy(
        update={
            "places": [
                p.model_copy(update={"capacity": c}) for p, c in zip(net.places, caps, strict=True)
            ]
        }
    )


@SETTINGS
@given(bounded_nets(), st.booleans())
def test_compiled_search_matches_the_reference_graph(net: PetriNet, python_first: bool) -> None:
    """Every search (C; without the C library plain Python for small spaces,
    then numba) gives the reference graph, edge for edge, with fields widened
    on the way."""
    from backend.analysis import native, reachability

    with pytest.MonkeyPatch.context() as mp:
        if python_first:  # plain Python first, then numba: the C library is absent
            mp.setattr(native, "library", lambda: None)
        else:  # the C search even on tiny spaces
            mp.setattr(reachability, "_SMALL_WORK_C", 0)
        ss = reachability.explore(CompiledNet.from_net(net))
    _assert_reference_graph(net, ss)


def _assert_reference_graph(net: PetriNet, ss) -> list[tuple[int, ...]]:
    """``ss`` is the complete reference graph of ``net``, edge for edge, with
    its place bounds and largest total; returns its markings."""
    states, edges = reference_graph(net)
    rows = [tuple(int(x) for x in r) for r in ss.markings]
    assert ss.complete and set(rows) == states and len(rows) == len(states)
    got = {
        (rows[a], ss.net.transition_ids[t], rows[b])
        for a, t, b in zip(ss.src.tolist(), ss.transition.tolist(), ss.dst.tolist(), strict=True)
    }
    assert got == edges and ss.n_edges == len(edges)
    assert (ss.place_maxima == np.array(rows).max(axis=0)).all()
    assert ss.max_total == max(sum(r) for r in rows)
    # The sparse form lists exactly the non-zero counts of those markings.
    dense = np.array(rows, dtype=np.int64).reshape(len(rows), -1)
    at, place = np.nonzero(dense)
    got = ss.marked_places(np.arange(len(rows)))
    assert [a.tolist() for a in got] == [at.tolist(), place.tolist(), dense[at, place].tolist()]
    return rows


@st.composite
def component_nets(draw) -> tuple[PetriNet, list[list[str]], list[str]]:
    """Random nets made of 1-3 state machines with one token each, or two
    (their places first, so the greedy search meets their own places
    first), moves between their places with weights (a weight above 1 makes
    the move dead), transitions that synchronise two of them, read arcs,
    inhibitor arcs and capacities on their places, and a few counted places
    with capacities. Returns the net, its one-token machines and the places
    of its two-token machines."""
    k = draw(st.integers(1, 3))
    places: list[Place] = []
    machines: list[list[str]] = []
    one_token: list[list[str]] = []
    two_tokens: list[str] = []
    for c in range(k):
        size = draw(st.integers(2, 4))
        starts = [draw(st.integers(0, size - 1)) for _ in range(draw(st.sampled_from([1, 1, 2])))]
        names = [f"s{c}_{i}" for i in range(size)]
        machines.append(names)
        if len(starts) == 1:
            one_token.append(names)
        else:
            two_tokens += names
        for i, name in enumerate(names):
            tokens = starts.count(i)
            cap = draw(st.one_of(st.none(), st.integers(max(1, tokens), 2)))
            places.append(Place(id=name, initial_tokens=tokens, capacity=cap))
    counted = [f"x{j}" for j in range(draw(st.integers(0, 2)))]
    for name in counted:
        cap = draw(st.integers(1, 3))
        places.append(Place(id=name, initial_tokens=draw(st.integers(0, cap)), capacity=cap))
    arcs: list[Arc] = []
    transitions: list[Transition] = []

    def move(t: str, names: list[str], a: int, b: int) -> None:
        w = draw(st.sampled_from([1, 1, 1, 2]))
        arcs.extend(
            [Arc(source=names[a], target=t, weight=w), Arc(source=t, target=names[b], weight=w)]
        )

    def side_arcs(t: str) -> None:
        for name in counted:
            for src, dst in ((name, t), (t, name)):
                if draw(st.integers(0, 3)) == 0:
                    arcs.append(Arc(source=src, target=dst, weight=draw(st.integers(1, 2))))
        for p in places:
            if draw(st.integers(0, 7)) == 0:
                arcs.append(
                    Arc(
                        source=p.id,
                        target=t,
                        weight=draw(st.integers(1, 2)),
                        kind=ArcKind.INHIBITOR,
                    )
                )

    for c, names in enumerate(machines):  # a cycle through every place of each machine
        for i in range(len(names)):
            t = f"c{c}_{i}"
            transitions.append(Transition(id=t))
            move(t, names, i, (i + 1) % len(names))
            side_arcs(t)
    for j in range(draw(st.integers(0, 4))):  # extra moves, reads and synchronisations
        t = f"e{j}"
        transitions.append(Transition(id=t))
        for names in machines:
            if draw(st.integers(0, 2)) == 0:
                n = len(names)
                move(t, names, draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1)))
        side_arcs(t)
    return PetriNet(places=places, transitions=transitions, arcs=arcs), one_token, two_tokens


@SETTINGS
@given(component_nets(), st.booleans())
def test_search_with_state_machine_components_matches_the_reference_graph(
    drawn: tuple[PetriNet, list[list[str]], list[str]], use_c: bool
) -> None:
    """The compiled search (C, or numba) with one key field per one-token
    state machine, and two-bit fields from the start for the places of a
    two-token one, gives the reference graph edge for edge; the key really
    has that layout."""
    from backend.analysis import native, reachability
    from backend.analysis.statespace_keys import KeyCodec

    net, one_token, two_tokens = drawn
    cn = CompiledNet.from_net(net)
    codec = KeyCodec.for_net(cn)
    assert [[cn.place_ids[p] for p in c] for c in codec.components] == one_token
    width = dict(zip(codec.places.tolist(), codec.widths.tolist(), strict=True))
    assert [width[cn.place_index[p]] for p in two_tokens] == [2] * len(two_tokens)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reachability, "_SMALL_WORK_C", 0)
        mp.setattr(reachability, "_SMALL_WORK", 0)
        if not use_c:
            mp.setattr(native, "library", lambda: None)
        ss = reachability.explore(cn)
    assert ss._packed is not None  # the compiled search, not the plain-Python one
    rows = _assert_reference_graph(net, ss)
    for i, r in enumerate(rows):
        assert reachability.find_state(ss, np.array(r)) == i
