"""The safe condition parser: grammar, precedence, positions of errors, SAT."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.petri.conditions import (
    ConditionSyntaxError,
    parse_condition,
    satisfying_assignment,
)

EVENTS = ["a", "b", "c"]


Oracle = Callable[[dict[str, bool]], bool]


@st.composite
def formulas(draw, depth: int = 3) -> tuple[str, Oracle]:
    """A random condition in our syntax and, built alongside it, a Python
    function computing the same formula (the test's own oracle)."""
    if depth == 0 or draw(st.booleans()):
        atom = draw(st.sampled_from([*EVENTS, "true", "false"]))
        if atom in ("true", "false"):
            value = atom == "true"
            return atom, lambda env: value
        return atom, lambda env: env[atom]
    op = draw(st.sampled_from(["and", "or", "not"]))
    if op == "not":
        s, f = draw(formulas(depth - 1))
        return f"not ({s})", lambda env: not f(env)
    (s1, f1), (s2, f2) = draw(formulas(depth - 1)), draw(formulas(depth - 1))
    if op == "and":
        return f"({s1}) and ({s2})", lambda env: f1(env) and f2(env)
    return f"({s1}) or ({s2})", lambda env: f1(env) or f2(env)


@given(formulas())
def test_parser_agrees_with_python_semantics(pair: tuple[str, Oracle]) -> None:
    text, oracle = pair
    expr = parse_condition(text)
    for values in itertools.product([False, True], repeat=3):
        env = dict(zip(EVENTS, values, strict=True))
        assert expr.evaluate(env) == oracle(env)


@given(formulas())
def test_printing_round_trips(pair: tuple[str, Oracle]) -> None:
    expr = parse_condition(pair[0])
    again = parse_condition(str(expr))
    for values in itertools.product([False, True], repeat=3):
        env = dict(zip(EVENTS, values, strict=True))
        assert again.evaluate(env) == expr.evaluate(env)


@given(formulas())
def test_satisfying_assignment_is_sound_and_complete(pair: tuple[str, Oracle]) -> None:
    expr = parse_condition(pair[0])
    found = satisfying_assignment(expr)
    brute = [
        dict(zip(EVENTS, v, strict=True))
        for v in itertools.product([False, True], repeat=3)
        if expr.evaluate(dict(zip(EVENTS, v, strict=True)))
    ]
    if found is None:
        assert brute == []
    else:
        assert expr.evaluate(found)


def test_precedence_not_binds_tighter_than_and_than_or() -> None:
    e = parse_condition("a or b and not c")
    assert e.evaluate({"a"})
    assert e.evaluate({"b"})
    assert not e.evaluate({"b", "c"})
    assert parse_condition("not a and b").evaluate({"b"})
    assert not parse_condition("not (a or b)").evaluate({"b"})


def test_aliases_are_accepted() -> None:
    assert parse_condition("a && !b").evaluate({"a"})
    assert parse_condition("a | b").evaluate({"b"})
    assert parse_condition("a & ~b").evaluate({"a"})


def test_only_events_of_the_condition_are_listed() -> None:
    assert parse_condition("located and not (timeout or true)").events() == {"located", "timeout"}


@pytest.mark.parametrize(
    ("text", "position", "fragment"),
    [
        ("", 0, "empty condition"),
        ("a and", 5, "expected an event name"),
        ("(a or b", 7, "expected ')'"),
        ("a b", 2, "found 'b'"),
        ("a $ b", 2, "unexpected character '$'"),
        ("and a", 0, "found 'and'"),
        ("a or )", 5, "found ')'"),
        ("__import__('os')", 11, "unexpected character"),
    ],
)
def test_syntax_errors_carry_their_position(text: str, position: int, fragment: str) -> None:
    with pytest.raises(ConditionSyntaxError) as info:
        parse_condition(text, element="transition t7")
    err = info.value
    assert err.position == position
    assert fragment in str(err)
    assert str(err).startswith("transition t7: ")
    assert err.to_dict()["position"] == position
