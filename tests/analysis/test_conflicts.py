"""Conflict sets and the exclusivity of their conditions (paper II.A), checked
against brute-force enumeration of every event assignment."""

from __future__ import annotations

import itertools

from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.conflicts import ConflictSet, conflict_sets
from backend.petri.document import NetDocument, document_from_dict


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
