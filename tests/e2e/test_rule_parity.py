"""The token game's firing rule (frontend/src/core/rules.js FiringRule)
against the server's (backend/petri/semantics.py, conditions by
backend/petri/conditions.py) on every example net and every reference net
rtm imports: along a seeded random walk from m0, at every marking and for a
random assignment of the net's events, the same verdict for every transition
(enabled, or the same failing test at the same place), and the same marking
after each firing."""

from __future__ import annotations

import ast
import json
import random
import re
from pathlib import Path

import pytest

from backend.petri.document import document_from_dict, document_to_json
from backend.petri.errors import NetError
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from backend.petri.semantics import fire, why_not_enabled
from tests.conftest import run_node_module
from tests.e2e.conftest import REFERENCE, ROOT

STEPS = 40
BIG_STEPS = 8  # nets of hundreds of transitions: every step tests all of them
REASON = re.compile(r"^(inhibitor place|place) (.+?) (holds|would exceed)")

NODE_SCRIPT = """
import { FiringRule } from './frontend/src/core/rules.js';
import { normalizeDocument } from './frontend/src/core/model.js';
const cases = JSON.parse(await new Promise((r) => { let s = ''; process.stdin.on('data', (d) => (s += d)); process.stdin.on('end', () => r(s)); }));
const out = cases.map(({ doc, steps }) => {
  const rule = new FiringRule(normalizeDocument(doc));
  return steps.map(({ marking, events, fired }) => {
    const ev = new Set(events);
    const verdicts = {};
    for (const t of rule.transitions) {
      const w = rule.whyNot(marking, t, ev);
      verdicts[t] = w === null ? null : [w.kind, w.place ?? null];
    }
    return { verdicts, after: fired === null ? null : rule.fire(marking, fired, ev) };
  });
});
process.stdout.write(JSON.stringify(out));
"""


def _nets() -> list[Path]:
    examples = sorted((ROOT / "nets" / "examples").glob("*.json"))
    if not REFERENCE.is_dir():
        pytest.fail(f"reference nets missing: {REFERENCE.resolve()}")
    refs = sorted(
        p for p in REFERENCE.rglob("*") if p.suffix in (".pnml", ".xml", ".json") and p.is_file()
    )
    return examples + refs


# Inhibitor arcs and capacities, which no example net's walk happens to meet:
# t1 is held by a token in r and by q's capacity; events gate t2.
SMALL = {
    "name": "inhibitor and capacity",
    "net": {
        "places": [
            {"id": "p", "initial_tokens": 3},
            {"id": "q", "capacity": 2},
            {"id": "r"},
        ],
        "transitions": [{"id": "t1"}, {"id": "t2"}, {"id": "t3"}],
        "arcs": [
            {"source": "p", "target": "t1"},
            {"source": "t1", "target": "q"},
            {"source": "r", "target": "t1", "kind": "inhibitor", "weight": 2},
            {"source": "q", "target": "t2"},
            {"source": "t2", "target": "r"},
            {"source": "r", "target": "t3"},
            {"source": "t3", "target": "p"},
        ],
    },
    "interpretation": {"events": ["go", "stop"], "conditions": {"t2": "go and not stop"}},
}


def _verdict(reason: str | None, events_hold: bool) -> list[str | None] | None:
    if reason is None:
        return None if events_hold else ["condition", None]
    m = REASON.match(reason)
    assert m, reason
    kind = {"inhibitor place": "inhibitor", "place": "short"}[m.group(1)]
    if m.group(3) == "would exceed":
        kind = "capacity"
    return [kind, ast.literal_eval(m.group(2))]


def _walk(doc, rng: random.Random) -> list[dict]:
    net = doc.net
    conditions = doc.conditions()
    events = list(doc.interpretation.events)
    m = Marking(net.initial_marking())
    steps = []
    for _ in range(STEPS if len(net.transitions) < 300 else BIG_STEPS):
        occurred = {e for e in events if rng.random() < 0.5}
        verdicts = {
            t.id: _verdict(why_not_enabled(net, m, t.id), conditions[t.id].evaluate(occurred))
            for t in net.transitions
        }
        enabled = [t for t, v in verdicts.items() if v is None]
        fired = rng.choice(enabled) if enabled else None
        after = fire(net, m, fired) if fired else None
        steps.append(
            {
                "marking": {p.id: m[p.id] for p in net.places},
                "events": sorted(occurred),
                "verdicts": verdicts,
                "fired": fired,
                "after": None if after is None else {p.id: after[p.id] for p in net.places},
            }
        )
        # A dead marking: start again from m0.
        m = Marking(net.initial_marking()) if after is None else after
    return steps


def test_token_game_rule_matches_the_server_rule_on_every_example_and_reference_net():
    rng = random.Random(2024)
    small = document_from_dict(SMALL)
    cases = [{"doc": json.loads(document_to_json(small)), "steps": _walk(small, rng)}]
    names, refused = ["inhibitor and capacity"], []
    for path in _nets():
        try:
            doc = load_net_file(path)
        except (NetError, ValueError) as err:
            refused.append(f"{path.name}: {err}")
            continue
        names.append(path.name)
        cases.append({"doc": json.loads(document_to_json(doc)), "steps": _walk(doc, rng)})
    js = run_node_module(NODE_SCRIPT, cases, timeout=120)
    kinds: set[str] = set()
    fired = 0
    for name, case, got in zip(names, cases, js, strict=True):
        for i, (step, mine) in enumerate(zip(case["steps"], got, strict=True)):
            assert mine["verdicts"] == step["verdicts"], f"{name} step {i}"
            if step["fired"] is not None:
                fired += 1
                after = {p: mine["after"].get(p, 0) for p in step["after"]}
                assert after == step["after"], f"{name} step {i}: {step['fired']}"
            kinds |= {v[0] for v in step["verdicts"].values() if v is not None}
    # The comparison covered every test of the rule and many firings.
    assert len(names) >= 40, (names, refused)
    assert kinds == {"short", "inhibitor", "capacity", "condition"}, kinds
    assert fired > 1000
