"""Token-based replay against counts worked out by hand (van der Aalst,
Process Mining, 2016, sec. 8.2: p, c, m, r and eq. 8.1)."""

from __future__ import annotations

import pytest

from backend.analysis.conformance import Step, final_marking_of, fitness_of, token_replay
from backend.petri.compiled import CompiledNet
from backend.petri.document import document_from_dict
from backend.petri.errors import NetError
from tests.conftest import net_doc

# a -> t1 -> b -> t2 -> c, and t3: b -> d (a choice at b)
SEQ = net_doc(
    "a>t1>b>t2>c b>t3>d",
    name="seq",
    marking={"a": 1},
    names={"t3": "give up"},
    interpretation={"goal_marking": {"c": 1}},
)


@pytest.fixture
def net() -> CompiledNet:
    return CompiledNet.from_net(document_from_dict(SEQ).net)


def test_a_fitting_trace_has_fitness_one(net: CompiledNet) -> None:
    r = token_replay(net, [("ok", [Step("t1"), Step("t2")])], {"c": 1})
    t = r.traces[0]
    # p = 1 (m0) + 1 + 1, c = 1 + 1 + 1 (final), m = r = 0
    assert (t.produced, t.consumed, t.missing, t.remaining) == (3, 3, 0, 0)
    assert t.fitness == 1.0 and r.fitness == 1.0 and r.failing_places == []


def test_a_skipped_firing_misses_a_token_and_leaves_one(net: CompiledNet) -> None:
    r = token_replay(net, [("skip", [Step("t2")])], {"c": 1})
    t = r.traces[0]
    # t2 needs b: 1 missing; a's token is left: 1 remaining.
    # p = 1 + 1, c = 1 + 1 (final) -> 1/2(1 - 1/2) + 1/2(1 - 1/2) = 0.5
    assert (t.produced, t.consumed, t.missing, t.remaining) == (2, 2, 1, 1)
    assert t.fitness == pytest.approx(0.5)
    assert t.failing_transitions == {"t2": 1}
    assert t.missing_by_place == {"b": 1} and t.remaining_by_place == {"a": 1}
    assert r.failing_places == ["a", "b"]


def test_the_log_fitness_sums_the_counters(net: CompiledNet) -> None:
    r = token_replay(net, [("ok", [Step("t1"), Step("t2")]), ("skip", [Step("t2")])], {"c": 1})
    # sums: p = 5, c = 5, m = 1, r = 1 -> 1/2(4/5) + 1/2(4/5)
    assert r.fitness == pytest.approx(0.8) == fitness_of(5, 5, 1, 1)
    assert [t.fitness for t in r.traces] == [1.0, pytest.approx(0.5)]


def test_operator_insertions_are_produced_by_the_environment(net: CompiledNet) -> None:
    steps = [Step("t1"), Step("t2"), Step(None, "a", 1), Step("t1"), Step("t3")]
    t = token_replay(net, [("op", steps)], {"c": 1, "d": 1}).traces[0]
    assert t.missing == 0 and t.remaining == 0 and t.fitness == 1.0


def test_unknown_activities_are_skipped_and_named(net: CompiledNet) -> None:
    t = token_replay(net, [("x", [Step("t1"), Step("dance"), Step("t2")])], {"c": 1}).traces[0]
    assert t.fitness == 1.0 and t.unknown_activities == {"dance": 1}


def test_the_final_marking_comes_from_the_goal_or_the_dead_marking() -> None:
    assert final_marking_of(document_from_dict(SEQ)) == {"c": 1}
    no_goal = {**SEQ, "interpretation": {}}
    with pytest.raises(NetError, match="2 reachable markings are dead"):
        final_marking_of(document_from_dict(no_goal))


def test_the_final_marking_of_a_long_chain_from_the_packed_search() -> None:
    """A token walking a chain of 3,000 places (a compiled search, its
    markings kept packed): the one dead marking is the token at the end, the
    goal marking picks the one state with the token on p7."""
    n = 3000
    chain = " ".join(f"p{i}>t{i}>p{i + 1}" for i in range(n - 1))
    doc = net_doc(chain, marking={"p0": 1})
    assert final_marking_of(document_from_dict(doc)) == {f"p{n - 1}": 1}
    goal = {**doc, "interpretation": {"goal_marking": {"p7": 1}}}
    assert final_marking_of(document_from_dict(goal)) == {"p7": 1}


def test_a_bad_final_marking_is_named(net: CompiledNet) -> None:
    with pytest.raises(NetError, match=r"final_marking\.zz"):
        token_replay(net, [], {"zz": 1})
