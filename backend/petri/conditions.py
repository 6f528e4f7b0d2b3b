"""Logical conditions over the event set E (paper II.A-B), parsed safely.

Grammar (precedence low to high; ``&``/``|``/``!`` are accepted aliases)::

    expr := term ("or" term)*
    term := factor ("and" factor)*
    factor := "not" factor | "(" expr ")" | "true" | "false" | EVENT
    EVENT := [A-Za-z_][A-Za-z0-9_.]*   (not a keyword)

The parser is a hand-written recursive descent; nothing is ever passed to
``eval``. Syntax errors carry the 0-based position of the offending token.

>>> c = parse_condition("located and not (timeout or collision)")
>>> sorted(c.events())
['collision', 'located', 'timeout']
>>> c.evaluate({"located"})
True
>>> c.evaluate({"located", "timeout"})
False
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from backend.petri.errors import NetError
from backend.petri.limits import MAX_CONDITION_CHARS, MAX_CONDITION_DEPTH, MAX_CONDITION_EVENTS

KEYWORDS = frozenset({"and", "or", "not", "true", "false"})
_TOKEN = re.compile(
    r"\s*(?:(?P<ident>[A-Za-z_][A-Za-z0-9_.]*)|(?P<op>&&|\|\||[()&|!~])|(?P<bad>\S))"
)
_ALIASES = {"&&": "and", "&": "and", "||": "or", "|": "or", "!": "not", "~": "not"}


class ConditionSyntaxError(NetError):
    """A condition that does not parse; ``position`` is a 0-based column."""

    def __init__(self, text: str, position: int, problem: str, element: str | None = None) -> None:
        self.text = text
        self.position = position
        where = f"{element}: " if element else ""
        super().__init__(element, f"{problem} at position {position} in condition {text!r}")
        self.problem = problem
        self.args = (f"{where}{problem} at position {position} in condition {text!r}",)

    def to_dict(self) -> dict[str, object]:
        return {**super().to_dict(), "position": self.position, "condition": self.text}


class Expr:
    """A node of a condition's syntax tree."""

    def evaluate(self, occurred: Iterable[str] | Mapping[str, bool]) -> bool:
        truth = occurred if isinstance(occurred, Mapping) else dict.fromkeys(occurred, True)
        return self._eval(truth)

    def _eval(self, truth: Mapping[str, bool]) -> bool:
        raise NotImplementedError

    def events(self) -> frozenset[str]:
        raise NotImplementedError


@dataclass(frozen=True)
class Const(Expr):
    value: bool

    def _eval(self, truth: Mapping[str, bool]) -> bool:
        return self.value

    def events(self) -> frozenset[str]:
        return frozenset()

    def __str__(self) -> str:
        return "true" if self.value else "false"


@dataclass(frozen=True)
class Event(Expr):
    name: str

    def _eval(self, truth: Mapping[str, bool]) -> bool:
        return bool(truth.get(self.name, False))

    def events(self) -> frozenset[str]:
        return frozenset({self.name})

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Not(Expr):
    operand: Expr

    def _eval(self, truth: Mapping[str, bool]) -> bool:
        return not self.operand._eval(truth)

    def events(self) -> frozenset[str]:
        return self.operand.events()

    def __str__(self) -> str:
        inner = str(self.operand)
        return f"not {inner}" if isinstance(self.operand, Event | Const | Not) else f"not ({inner})"


@dataclass(frozen=True)
class _Connective(Expr):
    """A connective of two or more operands (``and``, ``or``)."""

    operands: tuple[Expr, ...]

    def events(self) -> frozenset[str]:
        return frozenset().union(*(o.events() for o in self.operands))


@dataclass(frozen=True)
class And(_Connective):
    def _eval(self, truth: Mapping[str, bool]) -> bool:
        return all(o._eval(truth) for o in self.operands)

    def __str__(self) -> str:
        return " and ".join(f"({o})" if isinstance(o, Or) else str(o) for o in self.operands)


@dataclass(frozen=True)
class Or(_Connective):
    def _eval(self, truth: Mapping[str, bool]) -> bool:
        return any(o._eval(truth) for o in self.operands)

    def __str__(self) -> str:
        return " or ".join(str(o) for o in self.operands)


TRUE = Const(True)


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:  # only trailing whitespace is left
            break
        if m.group("bad") is not None:
            raise ConditionSyntaxError(
                text, m.start("bad"), f"unexpected character {m.group('bad')!r}"
            )
        if m.group("ident") is not None:
            word = m.group("ident")
            kind = word if word in KEYWORDS else "event"
            tokens.append((kind, word, m.start("ident")))
        else:
            op = m.group("op")
            tokens.append((_ALIASES.get(op, op), op, m.start("op")))
        pos = m.end()
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        # Bounded before the descent: it recurses once per "(" and "not".
        if len(text) > MAX_CONDITION_CHARS:
            raise ConditionSyntaxError(
                text[:40] + "...",
                MAX_CONDITION_CHARS,
                f"a condition of {len(text)} characters; at most {MAX_CONDITION_CHARS} "
                "are accepted",
            )
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.depth = 0
        self.events: set[str] = set()

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.i]

    def take(self) -> tuple[str, str, int]:
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def fail(self, tok: tuple[str, str, int], expected: str) -> ConditionSyntaxError:
        found = "end of condition" if tok[0] == "end" else repr(tok[1])
        return ConditionSyntaxError(self.text, tok[2], f"expected {expected}, found {found}")

    def parse(self) -> Expr:
        if self.peek()[0] == "end":
            raise ConditionSyntaxError(self.text, 0, "empty condition")
        expr = self.expr()
        tok = self.peek()
        if tok[0] != "end":
            raise self.fail(tok, "'and', 'or' or the end")
        return expr

    def expr(self) -> Expr:
        return self._joined("or", self.term, Or)

    def term(self) -> Expr:
        return self._joined("and", self.factor, And)

    def _joined(
        self, word: str, operand: Callable[[], Expr], connective: type[_Connective]
    ) -> Expr:
        # operand (word operand)*: one operand alone, else their connective
        items = [operand()]
        while self.peek()[0] == word:
            self.take()
            items.append(operand())
        return items[0] if len(items) == 1 else connective(tuple(items))

    def factor(self) -> Expr:
        tok = self.take()
        kind = tok[0]
        if kind in ("not", "("):
            self.depth += 1
            if self.depth > MAX_CONDITION_DEPTH:
                raise ConditionSyntaxError(
                    self.text, tok[2], f"nested more than {MAX_CONDITION_DEPTH} levels deep"
                )
            try:
                return self._nested(tok)
            finally:
                self.depth -= 1
        if kind in ("true", "false"):
            return Const(kind == "true")
        if kind == "event":
            self.events.add(tok[1])
            # the conflict check expands over the events one by one
            if len(self.events) > MAX_CONDITION_EVENTS:
                raise ConditionSyntaxError(
                    self.text, tok[2], f"more than {MAX_CONDITION_EVENTS} distinct events"
                )
            return Event(tok[1])
        raise self.fail(tok, "an event name, 'not', 'true', 'false' or '('")

    def _nested(self, tok: tuple[str, str, int]) -> Expr:
        if tok[0] == "not":
            return Not(self.factor())
        inner = self.expr()
        close = self.take()
        if close[0] != ")":
            raise self.fail(close, "')' to close the '(' at position " + str(tok[2]))
        return inner


def parse_condition(text: str, element: str | None = None) -> Expr:
    """Parse a condition; raise :class:`ConditionSyntaxError` with the position.

    >>> parse_condition("a and (b")
    Traceback (most recent call last):
    ...
    backend.petri.conditions.ConditionSyntaxError: expected ')' to close the '(' at position 6, found end of condition at position 8 in condition 'a and (b'
    """
    try:
        return _Parser(text).parse()
    except ConditionSyntaxError as err:
        if element is None:
            raise
        raise ConditionSyntaxError(text, err.position, err.problem, element) from None


def _simplify(expr: Expr, name: str, value: bool) -> Expr:
    """Substitute event ``name`` := ``value`` and fold constants."""
    if isinstance(expr, Event):
        return Const(value) if expr.name == name else expr
    if isinstance(expr, Const):
        return expr
    if isinstance(expr, Not):
        inner = _simplify(expr.operand, name, value)
        return Const(not inner.value) if isinstance(inner, Const) else Not(inner)
    assert isinstance(expr, And | Or)
    absorbing = isinstance(expr, Or)  # True absorbs an Or, False absorbs an And
    kept: list[Expr] = []
    for o in expr.operands:
        s = _simplify(o, name, value)
        if isinstance(s, Const):
            if s.value == absorbing:
                return Const(absorbing)
            continue
        kept.append(s)
    if not kept:
        return Const(not absorbing)
    if len(kept) == 1:
        return kept[0]
    return type(expr)(tuple(kept))


def satisfying_assignment(expr: Expr) -> dict[str, bool] | None:
    """An assignment of truth values to the events of ``expr`` that makes it
    true, or None when it is unsatisfiable (Shannon expansion with constant
    folding; exact, exponential only in the worst case).

    >>> satisfying_assignment(parse_condition("a and not a")) is None
    True
    >>> satisfying_assignment(parse_condition("a and not b"))
    {'a': True, 'b': False}
    """
    names = sorted(expr.events())

    def solve(e: Expr, i: int, acc: dict[str, bool]) -> dict[str, bool] | None:
        if isinstance(e, Const) or i == len(names):
            if not e._eval(acc):
                return None
            return {**acc, **{n: False for n in names[i:] if n not in acc}}
        name = names[i]
        for value in (True, False):
            found = solve(_simplify(e, name, value), i + 1, {**acc, name: value})
            if found is not None:
                return found
        return None

    return solve(expr, 0, {})
