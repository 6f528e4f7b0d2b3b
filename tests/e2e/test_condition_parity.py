"""The browser's condition parser (frontend/src/core/conditions.js) against
the server's (backend/petri/conditions.py) on generated inputs: the same
verdict, the same error position and message, the same events, and the same
truth value under random event assignments."""

from __future__ import annotations

import random

from backend.petri.conditions import ConditionSyntaxError, parse_condition
from tests.conftest import run_node_module

PIECES = [
    "a",
    "b",
    "c.d",
    "_e1",
    "and",
    "or",
    "not",
    "true",
    "false",
    "(",
    ")",
    "&",
    "&&",
    "|",
    "||",
    "!",
    "~",
    "$",
    " ",
    "  ",
    "andx",
    "1x",
]

NODE_SCRIPT = """
import { parseCondition, conditionEvents, evaluateCondition, ConditionSyntaxError } from './frontend/src/core/conditions.js';
const cases = JSON.parse(await new Promise((r) => { let s = ''; process.stdin.on('data', (d) => (s += d)); process.stdin.on('end', () => r(s)); }));
const out = cases.map(([text, assignments]) => {
  try {
    const tree = parseCondition(text);
    return { ok: true, events: [...conditionEvents(tree)].sort(), values: assignments.map((a) => evaluateCondition(tree, new Set(a))) };
  } catch (err) {
    if (!(err instanceof ConditionSyntaxError)) throw err;
    return { ok: false, position: err.position, problem: err.problem };
  }
});
process.stdout.write(JSON.stringify(out));
"""


def generated(n: int, seed: int) -> list[str]:
    rng = random.Random(seed)
    texts = []
    for _ in range(n):
        k = rng.randint(0, 9)
        texts.append("".join(rng.choice(PIECES) + rng.choice(["", " "]) for _ in range(k)))
    # A share of well-formed ones so the truth-value comparison has material.
    for _ in range(n // 4):
        texts.append(_formula(rng, 3))
    return texts


def _formula(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.3:
        return rng.choice(["a", "b", "c.d", "true", "false"])
    op = rng.choice(["and", "or", "&", "|", "not"])
    if op == "not":
        return f"not {_formula(rng, depth - 1)}"
    return f"({_formula(rng, depth - 1)} {op} {_formula(rng, depth - 1)})"


def test_js_parser_matches_python_parser():
    rng = random.Random(11)
    names = ["a", "b", "c.d", "_e1"]
    cases = []
    for text in generated(1200, seed=5):
        assignments = [[e for e in names if rng.random() < 0.5] for _ in range(4)]
        cases.append([text, assignments])
    js = run_node_module(NODE_SCRIPT, cases, timeout=60)
    valid = 0
    for (text, assignments), got in zip(cases, js, strict=True):
        try:
            expr = parse_condition(text)
        except ConditionSyntaxError as err:
            assert got == {"ok": False, "position": err.position, "problem": err.problem}, text
            continue
        valid += 1
        assert got["ok"], text
        assert got["events"] == sorted(expr.events()), text
        assert got["values"] == [expr.evaluate(set(a)) for a in assignments], text
    assert valid >= 300  # the comparison covered both sides
