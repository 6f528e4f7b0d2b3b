"""Conflict sets and the exclusivity of their conditions (paper II.A), checked
against brute-force enumeration of every event assignment."""

from __future__ import annotations

import itertools
from collections import deque

from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.conflicts import ConflictSet, conflict_sets
from backend.analysis.coverability import coverability_tree
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.marking import Marking
from backend.petri.semantics import enabled_transitions, fire


def conflict_doc(
    outputs: dict[str, list[str]],
    conditions: dict[str, str],
    events: tuple[str, ...] = ("e", "f", "g"),
    inhibitors: tuple[tuple[str, str], ...] = (),
) -> NetDocument:
    """Places -> their output transitions; every transition feeds a sink place."""
    transitions = sorted({t for ts in outputs.values() for t in ts})
    arcs = [{"source": p, "target": t} for p, ts in outputs.items() for t in ts]
    arcs += [{"source": t, "target": "sink"} for t in transitions]
    arcs += [{"source": p, "target": t, "kind": "inhibitor"} for p, t in inhibitors]
    return document_from_dict(
        {
            "net": {
                "places": [{"id": p, "initial_tokens": 1} for p in outputs] + [{"id": "sink"}],
                "transitions": [{"id": t} for t in transitions],
                "arcs": arcs,
            },
            "interpretation": {"events": list(events), "conditions": conditions},
        }
    )


def brute_exclusive(doc: NetDocument, transitions: tuple[str, ...]) -> bool:
    """No assignment of the declared events makes two conditions true."""
    conds = doc.conditions()
    events = doc.interpretation.events
    for values in itertools.product((False, True), repeat=len(events)):
        truth = dict(zip(events, values, strict=True))
        if sum(conds[t].evaluate(truth) for t in transitions) > 1:
            return False
    return True


def check_witness(doc: NetDocument, cs: ConflictSet) -> None:
    if cs.exclusive:
        assert cs.witness is None
        return
    ti, tj = cs.witness["transitions"]
    assert ti in cs.transitions and tj in cs.transitions and ti != tj
    conds = doc.conditions()
    truth = cs.witness["events"]
    assert all(isinstance(v, bool) for v in truth.values())
    assert conds[ti].evaluate(truth) and conds[tj].evaluate(truth)


def test_exclusive_pair_e_and_not_e():
    doc = conflict_doc({"p": ["t2", "t3"]}, {"t2": "e", "t3": "not e"})
    assert conflict_sets(doc) == [ConflictSet("p", ("t2", "t3"), True, None)]


def test_overlapping_pair_gives_a_witness():
    doc = conflict_doc({"p": ["t2", "t3"]}, {"t2": "e", "t3": "e or f"})
    (cs,) = conflict_sets(doc)
    assert not cs.exclusive
    assert cs.witness["transitions"] == ["t2", "t3"]
    assert cs.witness["events"]["e"] is True
    check_witness(doc, cs)
    assert cs.to_dict() == {
        "place": "p",
        "transitions": ["t2", "t3"],
        "exclusive": False,
        "witness": cs.witness,
    }


def test_unconditioned_transitions_are_never_exclusive():
    doc = conflict_doc({"p": ["a", "b"]}, {})
    (cs,) = conflict_sets(doc)
    assert not cs.exclusive
    assert cs.witness == {"transitions": ["a", "b"], "events": {}}
    # one unconditioned and one conditioned: both true when the event holds
    doc = conflict_doc({"p": ["a", "b"]}, {"b": "g"})
    (cs,) = conflict_sets(doc)
    assert cs.witness == {"transitions": ["a", "b"], "events": {"g": True}}


def test_false_condition_excludes_everything():
    doc = conflict_doc({"p": ["a", "b"]}, {"a": "false"})
    assert conflict_sets(doc)[0].exclusive


def test_three_way_conflicts():
    doc = conflict_doc({"p": ["a", "b", "c"]}, {"a": "e and f", "b": "e and not f", "c": "not e"})
    (cs,) = conflict_sets(doc)
    assert cs.exclusive and cs.transitions == ("a", "b", "c")
    # (a, b) exclusive, (a, c) overlaps when f holds: the first offending pair in net order
    doc = conflict_doc({"p": ["a", "b", "c"]}, {"a": "e", "b": "not e", "c": "f"})
    (cs,) = conflict_sets(doc)
    assert not cs.exclusive and cs.witness["transitions"] == ["a", "c"]
    check_witness(doc, cs)


def test_only_places_with_two_normal_outputs_are_conflicts():
    # q has one normal output and one inhibitor arc to another transition
    doc = conflict_doc(
        {"p": ["a", "b"], "q": ["c"], "r": ["a", "c"]},
        {"a": "e", "b": "not e", "c": "not e"},
        inhibitors=(("q", "a"),),
    )
    sets = conflict_sets(doc)
    assert [cs.place for cs in sets] == ["p", "r"]
    assert sets[0].exclusive and sets[1].exclusive
    assert conflict_sets(conflict_doc({"p": ["a"]}, {})) == []


def test_shared_transition_in_two_conflicts():
    doc = conflict_doc({"p": ["a", "b"], "q": ["b", "c"]}, {"a": "e", "b": "f", "c": "not f"})
    sets = conflict_sets(doc)
    assert [(cs.place, cs.exclusive) for cs in sets] == [("p", False), ("q", True)]
    check_witness(doc, sets[0])


EVENTS = ("e", "f", "g")


def conditions_strategy() -> st.SearchStrategy[str]:
    atom = st.sampled_from([*EVENTS, "true", "false"])
    return st.recursive(
        atom,
        lambda inner: st.one_of(
            inner.map(lambda a: f"not ({a})"),
            st.tuples(inner, inner).map(lambda ab: f"({ab[0]}) and ({ab[1]})"),
            st.tuples(inner, inner).map(lambda ab: f"({ab[0]}) or ({ab[1]})"),
        ),
        max_leaves=5,
    )


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.lists(st.one_of(st.none(), conditions_strategy()), min_size=2, max_size=4))
def test_exclusivity_matches_brute_force(conds):
    names = [f"t{i}" for i in range(len(conds))]
    conditions = {t: c for t, c in zip(names, conds, strict=True) if c is not None}
    doc = conflict_doc({"p": names}, conditions, events=EVENTS)
    (cs,) = conflict_sets(doc)
    assert cs.transitions == tuple(names)
    assert cs.exclusive == brute_exclusive(doc, cs.transitions)
    check_witness(doc, cs)


# --- effective conflicts: pairs enabled together in the coverability tree ----


def tree_for(doc: NetDocument, **kw):
    return coverability_tree(CompiledNet.from_net(doc.net), **kw)


def enabled_together_bfs(doc: NetDocument) -> set[frozenset[str]]:
    """Pairs of transitions enabled at a common reachable marking, by a plain
    BFS with the reference firing rule."""
    net = doc.net
    m0 = Marking(net.initial_marking())
    seen, queue, pairs = {m0}, deque([m0]), set()
    while queue:
        m = queue.popleft()
        enabled = enabled_transitions(net, m)
        pairs |= {frozenset(p) for p in itertools.combinations(enabled, 2)}
        for t in enabled:
            m2 = fire(net, m, t)
            if m2 not in seen:
                seen.add(m2)
                queue.append(m2)
    return pairs


FIG1A_LIKE = {
    "net": {
        "places": [{"id": "p1", "initial_tokens": 1}]
        + [{"id": f"p{i}"} for i in range(2, 9)],
        "transitions": [{"id": t} for t in ("t1", "t2", "t3", "t4", "t5", "t6")],
        "arcs": [
            {"source": s, "target": t}
            for s, t in [
                ("p1", "t1"), ("t1", "p2"), ("t1", "p3"), ("p2", "t2"), ("t2", "p4"),
                ("p3", "t3"), ("t3", "p5"), ("t3", "p6"), ("p3", "t5"), ("t5", "p7"),
                ("p4", "t4"), ("p5", "t4"), ("p6", "t4"), ("t4", "p8"),
                ("p4", "t6"), ("p7", "t6"), ("t6", "p8"),
            ]
        ],
    },
    "interpretation": {"events": ["e"], "conditions": {"t3": "e", "t5": "not e"}},
}  # fmt: skip


def test_join_of_alternative_branches_is_not_an_effective_conflict():
    # p4 feeds the joins t4 (after t3) and t6 (after t5): a structural
    # conflict without conditions, but t4 and t6 are never enabled together.
    doc = document_from_dict(FIG1A_LIKE)
    structural = {cs.place: cs for cs in conflict_sets(doc)}
    assert not structural["p4"].exclusive and structural["p3"].exclusive
    tree = tree_for(doc)
    effective = {cs.place: cs for cs in conflict_sets(doc, tree=tree)}
    assert effective["p4"] == ConflictSet("p4", ("t4", "t6"), True, None)
    assert effective["p3"].exclusive
    assert frozenset(("t4", "t6")) not in enabled_together_bfs(doc)


def test_effective_witness_names_a_node_where_both_are_enabled():
    doc = conflict_doc({"p": ["a", "b"]}, {"a": "e", "b": "f"})
    tree = tree_for(doc)
    (cs,) = conflict_sets(doc, tree=tree)
    assert not cs.exclusive and cs.witness["node"] == 0
    enabled_at = {t for t, _ in tree.children[cs.witness["node"]]}
    assert {"a", "b"} <= enabled_at
    # an incomplete tree is not used: the answer stays structural
    doc2 = document_from_dict(FIG1A_LIKE)
    cut = tree_for(doc2, max_nodes=2)
    assert not cut.complete
    assert conflict_sets(doc2, tree=cut) == conflict_sets(doc2)


@st.composite
def random_docs(draw) -> NetDocument:
    """A random bounded net (every place has capacity 2) with random conditions."""
    n_p, n_t = draw(st.integers(1, 4)), draw(st.integers(2, 4))
    places = [{"id": f"p{i}", "initial_tokens": draw(st.integers(0, 2)), "capacity": 2}
              for i in range(n_p)]  # fmt: skip
    arcs = []
    for j in range(n_t):
        for i in range(n_p):
            if draw(st.booleans()):
                arcs.append({"source": f"p{i}", "target": f"t{j}"})
            if draw(st.booleans()):
                arcs.append({"source": f"t{j}", "target": f"p{i}"})
    conds = {}
    for j in range(n_t):
        c = draw(st.one_of(st.none(), conditions_strategy()))
        if c is not None:
            conds[f"t{j}"] = c
    return document_from_dict(
        {
            "net": {
                "places": places,
                "transitions": [{"id": f"t{j}"} for j in range(n_t)],
                "arcs": arcs,
            },
            "interpretation": {"events": list(EVENTS), "conditions": conds},
        }
    )


@settings(max_examples=100, deadline=None, derandomize=True)
@given(random_docs())
def test_effective_exclusivity_matches_reachability_and_brute_force(doc):
    tree = tree_for(doc)
    assert tree.complete
    together = enabled_together_bfs(doc)
    conds = doc.conditions()
    for cs in conflict_sets(doc, tree=tree):
        pairs = [(a, b) for a, b in itertools.combinations(cs.transitions, 2) if {a, b} in together]
        expected = all(
            not (conds[a].evaluate(truth) and conds[b].evaluate(truth))
            for a, b in pairs
            for truth in (
                dict(zip(EVENTS, values, strict=True))
                for values in itertools.product((False, True), repeat=len(EVENTS))
            )
        )
        assert cs.exclusive == expected
        check_witness(doc, cs)
        if not cs.exclusive:
            assert set(cs.witness["transitions"]) in together


def reach_for(doc: NetDocument, **kw):
    from backend.analysis.reachability import explore

    return explore(CompiledNet.from_net(doc.net), **kw)


def test_state_space_gives_the_effective_conflicts_like_the_tree():
    doc = document_from_dict(FIG1A_LIKE)
    ss = reach_for(doc)
    assert ss.complete
    effective = {cs.place: cs for cs in conflict_sets(doc, state_space=ss)}
    assert effective["p4"] == ConflictSet("p4", ("t4", "t6"), True, None)
    # an effective non-exclusive pair names a reachable marking enabling both
    doc = conflict_doc({"p": ["a", "b"]}, {"a": "e", "b": "f"})
    (cs,) = conflict_sets(doc, state_space=reach_for(doc))
    assert not cs.exclusive and cs.witness["marking"] == {"p": 1}
    # a partial state space is not used
    doc2 = document_from_dict(FIG1A_LIKE)
    assert conflict_sets(doc2, state_space=reach_for(doc2, max_states=2)) == conflict_sets(doc2)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(random_docs())
def test_state_space_and_tree_agree_on_exclusivity(doc):
    tree = tree_for(doc)
    by_tree = [(c.place, c.exclusive) for c in conflict_sets(doc, tree=tree)]
    by_ss = [(c.place, c.exclusive) for c in conflict_sets(doc, state_space=reach_for(doc))]
    assert by_ss == by_tree
