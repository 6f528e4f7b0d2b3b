// The token game's state (core/token_game.js) and firing rule
// (core/rules.js FiringRule): closed-form cases; the parity with the
// server's rule on every example and reference net is tests/e2e/test_rule_parity.py.
import assert from 'node:assert/strict';
import test from 'node:test';

import { emptyDocument, newArc, newPlace, newTransition } from '../src/core/model.js';
import { FiringRule, RuleError } from '../src/core/rules.js';
import { seededRandom, TokenGameState } from '../src/core/token_game.js';

/** p(2) -t1-> q (capacity 2), inhibitor r -o t1, q -t2-> r when `go`, r -t3-> p. */
function net() {
  const doc = emptyDocument('game');
  doc.net.places.push(newPlace('p', { initial_tokens: 2 }), newPlace('q', { capacity: 2 }), newPlace('r'));
  doc.net.transitions.push(newTransition('t1'), newTransition('t2', { name: 'Go' }), newTransition('t3'));
  doc.net.arcs.push(newArc('p', 't1'), newArc('t1', 'q'), newArc('r', 't1', { kind: 'inhibitor' }), newArc('q', 't2'), newArc('t2', 'r'), newArc('r', 't3'), newArc('t3', 'p', { weight: 2 }));
  doc.interpretation.events = ['go'];
  doc.interpretation.conditions = { t2: 'go' };
  return doc;
}

test('the rule: input places, inhibitors, capacities and conditions, each named', () => {
  const rule = new FiringRule(net());
  const ev = new Set();
  assert.equal(rule.whyNot({ p: 0, q: 0, r: 0 }, 't1', ev).message, 'place p holds 0 token(s), needs 1');
  assert.deepEqual(rule.whyNot({ p: 1, q: 0, r: 1 }, 't1', ev), { kind: 'inhibitor', place: 'r', message: 'inhibitor place r holds 1 token(s), must hold fewer than 1' });
  assert.equal(rule.whyNot({ p: 1, q: 2, r: 0 }, 't1', ev).kind, 'capacity');
  assert.equal(rule.whyNot({ p: 0, q: 1, r: 0 }, 't2', ev).kind, 'condition');
  assert.equal(rule.whyNot({ p: 0, q: 1, r: 0 }, 't2', new Set(['go'])), null);
  assert.equal(rule.whyNot({ p: 0, q: 1, r: 0 }, 't2', null), null, 'no gate: the P/T rule only');
  assert.deepEqual(rule.fire({ p: 0, q: 0, r: 1 }, 't3', ev), { p: 2, q: 0, r: 0 });
  assert.throws(() => rule.fire({ p: 0, q: 0, r: 0 }, 't3', ev), RuleError);
  assert.deepEqual([...rule.affectedBy('t2')].sort(), ['t1', 't2', 't3']);
});

test('the game: fire, back, forward, a firing after back drops the later history; m0 untouched', () => {
  const doc = net();
  const g = new TokenGameState(doc);
  assert.deepEqual(g.enabled(), ['t1']);
  g.fire('t1');
  g.fire('t1');
  assert.deepEqual(g.marking, { p: 0, q: 2, r: 0 });
  assert.deepEqual(g.enabled(), [], 't2 waits for go');
  g.setEvent('go', true);
  assert.deepEqual(g.enabled(), ['t2']);
  g.back();
  assert.deepEqual(g.marking, { p: 1, q: 1, r: 0 });
  g.forward();
  assert.equal(g.at, 2);
  g.goTo(1);
  g.fire('t2');
  assert.deepEqual(g.steps.map((s) => s.transition), ['t1', 't2']);
  assert.equal(g.canForward(), false);
  assert.deepEqual(g.m0, { p: 2, q: 0, r: 0 });
  assert.equal(doc.net.places[0].initial_tokens, 2);
});

test('random firings: the same seed, the same sequence; a dead marking stops them', () => {
  const a = new TokenGameState(net());
  a.setEvent('go', true);
  const b = new TokenGameState(net());
  b.setEvent('go', true);
  const fa = a.fireRandom(30, 7);
  assert.deepEqual(b.fireRandom(30, 7), fa);
  assert.equal(fa.length, 30, 'with go set the net never dies (t3 puts tokens back)');
  const c = new TokenGameState(net());
  assert.deepEqual(c.fireRandom(10, 7), ['t1', 't1'], 'without go: t1 twice, then dead');
  // Every draw is one of the enabled transitions (replay checks each step).
  const d = new TokenGameState(net());
  d.setEvent('go', true);
  for (const t of fa) {
    assert.ok(d.enabled().includes(t));
    d.fire(t);
  }
  const r = seededRandom(1);
  const xs = Array.from({ length: 1000 }, r);
  assert.ok(xs.every((x) => x >= 0 && x < 1));
  assert.ok(Math.abs(xs.reduce((s, x) => s + x, 0) / 1000 - 0.5) < 0.05);
});

test('graph layout: rows by BFS depth, the shortest sequence by parents, markings as keys', async () => {
  const { graphRows, markingKey, pathTo } = await import('../src/core/graph_layout.js');
  // m0 -a-> 1 -b-> 3, m0 -c-> 2 -d-> 3 (3 reached first through 1), 3 -e-> m0.
  const graph = {
    nodes: [
      { id: 0, depth: 0, parent: null, via: null },
      { id: 1, depth: 1, parent: 0, via: 'a' },
      { id: 2, depth: 1, parent: 0, via: 'c' },
      { id: 3, depth: 2, parent: 1, via: 'b' },
    ],
  };
  const { pos, columns, rows } = graphRows(graph);
  assert.equal(rows, 3);
  assert.equal(columns, 2);
  assert.deepEqual([0, 1, 2, 3].map((i) => pos.get(i).row), [0, 1, 1, 2]);
  assert.ok(pos.get(1).col < pos.get(2).col);
  assert.deepEqual(pathTo(graph, 3), ['a', 'b']);
  assert.deepEqual(pathTo(graph, 0), []);
  assert.equal(markingKey({ q: 2, p: 1, r: 0 }, ['p', 'q', 'r']), 'p:1 q:2');
  assert.equal(markingKey({}, ['p']), '');
});
