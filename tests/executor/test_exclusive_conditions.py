"""The static exclusivity check against brute-force enumeration."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.executor.exclusive_conditions import find_conflicts
from backend.executor.tables import ExecTables
from backend.petri.conditions import parse_condition
from backend.petri.document import document_from_dict
from tests.conftest import net_doc

EVENTS = ["a", "b", "c"]


def conditions():
    leaf = st.sampled_from([*EVENTS, "true", "false"])
    return st.recursive(
        leaf,
        lambda inner: st.one_of(
            st.builds(lambda x: f"not ({x})", inner),
            st.builds(lambda x, y: f"({x}) and ({y})", inner, inner),
            st.builds(lambda x, y: f"({x}) or ({y})", inner, inner),
        ),
        max_leaves=6,
    )


def two_exit_net(c1: str, c2: str, *, task: bool = True, groups: dict | None = None):
    interpretation = {"events": EVENTS, "conditions": {"t1": c1, "t2": c2}}
    if task:
        interpretation["primitive_tasks"] = [
            {"place": "p", "actions": [{"name": "act"}], **(groups or {})}
        ]
    return document_from_dict(
        net_doc(
            "p>t1 p>t2 t1>x t2>y",
            name=None,
            marking={"p": 1},
            transitions="t1 t2",
            roles={"p": "primitive_task" if task else "resource"},
            interpretation=interpretation,
        )
    )


def both_can_hold(c1: str, c2: str) -> bool:
    e1, e2 = parse_condition(c1), parse_condition(c2)
    for values in itertools.product([False, True], repeat=len(EVENTS)):
        truth = dict(zip(EVENTS, values, strict=True))
        if e1.evaluate(truth) and e2.evaluate(truth):
            return True
    return False


@settings(max_examples=150, derandomize=True, deadline=None)
@given(c1=conditions(), c2=conditions())
def test_conflict_reported_iff_some_assignment_makes_both_true(c1, c2):
    conflicts = find_conflicts(ExecTables.from_document(two_exit_net(c1, c2)))
    assert bool(conflicts) == both_can_hold(c1, c2)
    if conflicts:
        witness = conflicts[0].witness
        truth = {e: witness.get(e, False) for e in EVENTS}
        assert parse_condition(c1).evaluate(truth) and parse_condition(c2).evaluate(truth)


def test_disjoint_status_routing_is_exclusive_whatever_the_conditions():
    doc = two_exit_net(
        "a", "a", groups={"success_transitions": ["t1"], "error_transitions": ["t2"]}
    )
    assert find_conflicts(ExecTables.from_document(doc)) == []
    same = two_exit_net("a", "a", groups={"success_transitions": ["t1", "t2"]})
    assert len(find_conflicts(ExecTables.from_document(same))) == 1


def test_resource_place_conflict_without_conditions():
    doc = two_exit_net("true", "true", task=False)
    (c,) = find_conflicts(ExecTables.from_document(doc))
    assert (c.first, c.second, c.place) == ("t1", "t2", "p")


def test_a_join_of_alternative_branches_is_no_choice_once_proven_so() -> None:
    """Paper Fig. 1 a): t4 and t6 share p4 but close two alternative branches,
    so no reachable marking enables both (checked here by brute force with the
    reference firing rule); exempted, the executor runs the net, while a real
    conflict (mutex) stays refused."""
    from pathlib import Path

    from backend.analysis.conflicts import never_enabled_together
    from backend.executor.interpreter import Interpreter
    from backend.petri.errors import NetError
    from backend.petri.io import load_net_file
    from backend.petri.marking import Marking
    from backend.petri.semantics import enabled_transitions, fire

    examples = Path(__file__).resolve().parents[2] / "nets" / "examples"
    fig1a = load_net_file(examples / "fig1a.json")
    seen, todo, together = set(), [Marking(fig1a.net.initial_marking())], set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        on = set(enabled_transitions(fig1a.net, m))
        together |= {frozenset((a, b)) for a in on for b in on if a != b}
        todo.extend(fire(fig1a.net, m, t) for t in on)
    exempt = never_enabled_together(fig1a)
    assert frozenset(("t4", "t6")) in exempt and not (exempt & together)
    with pytest.raises(NetError, match="t4, t6"):
        Interpreter(fig1a)
    Interpreter(fig1a, exempt_conflicts=exempt)  # accepted
    mutex = load_net_file(examples / "mutex.json")
    with pytest.raises(NetError, match="enter1, enter2"):
        Interpreter(mutex, exempt_conflicts=never_enabled_together(mutex))
    assert never_enabled_together(fig1a, max_states=2) == frozenset()  # nothing proven
