// The automatic layout (core/elk_layout.js with the vendored elkjs) on the
// example nets, on a long chain and on a net of wide layers: every node
// placed, and the drawing checked from its geometry alone (layout_checks.mjs:
// no two nodes overlapping, no label over a node, no arc through a node or
// through another node's label, weights clear of every arc and label), its
// aspect ratio within 3x of the one asked for, and the same drawing twice
// (the seed is fixed). The reference nets: tests/e2e/test_editor_layout.py.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { test } from 'node:test';
import { fileURLToPath } from 'node:url';

import { estimateWidth, layerProfile, layoutNet } from '../src/core/elk_layout.js';
import { arcPolyline, labelOffset } from '../src/core/geometry.js';
import { placeWeights, WEIGHT_OFFSET, weightAnchor } from '../src/core/label_place.js';
import { emptyDocument, newArc, newPlace, newTransition, normalizeDocument } from '../src/core/model.js';
import { drawing, problems, textBox } from './layout_checks.mjs';

const ELK = createRequire(import.meta.url)('../vendor/elkjs/elk.bundled.js');
const elk = new ELK();
const ASPECT = 1.6;
const text = (t) => estimateWidth(t) - 4;

const example = (name) => normalizeDocument(JSON.parse(readFileSync(fileURLToPath(new URL(`../../nets/examples/${name}`, import.meta.url)), 'utf8')));

function chain(n, weight = 1) {
  const doc = emptyDocument('chain');
  for (let i = 0; i <= n; i += 1) doc.net.places.push(newPlace(`p${i}`, { initial_tokens: i === 0 ? 1 : 0 }));
  for (let i = 0; i < n; i += 1) {
    doc.net.transitions.push(newTransition(`t${i}`));
    doc.net.arcs.push(newArc(`p${i}`, `t${i}`, { weight }), newArc(`t${i}`, `p${i + 1}`, { weight }));
  }
  doc.net.transitions.push(newTransition('back'));
  doc.net.arcs.push(newArc(`p${n}`, 'back'), newArc('back', 'p0'));
  return doc;
}

/** n independent producers feeding one buffer: a layer n nodes wide, two layers deep. */
function fan(n) {
  const doc = emptyDocument('fan');
  doc.net.places.push(newPlace('buffer'));
  for (let i = 0; i < n; i += 1) {
    doc.net.places.push(newPlace(`ready${i}`, { initial_tokens: 1 }));
    doc.net.transitions.push(newTransition(`make${i}`));
    doc.net.arcs.push(newArc(`ready${i}`, `make${i}`, { weight: 2 }), newArc(`make${i}`, 'buffer'));
  }
  return doc;
}

const kindOf = (doc) => new Map([...doc.net.places.map((p) => [p.id, 'place']), ...doc.net.transitions.map((t) => [t.id, 'transition'])]);

/** Where the canvas writes a weight: from the middle of the drawn arc by its offset, text starting there. */
function weightAt(doc, laid) {
  const kind = kindOf(doc);
  return (a, pts) => {
    const at = weightAnchor(arcPolyline(kind.get(a.source), pts[0], kind.get(a.target), pts[pts.length - 1], pts.slice(1, -1)));
    const o = laid.labels[a.id] ?? WEIGHT_OFFSET;
    return { x: at.x + o.x + text(String(a.weight)) / 2, y: at.y + o.y };
  };
}

function check(name, doc, laid, aspect = ASPECT) {
  const ids = [...doc.net.places, ...doc.net.transitions].map((n) => n.id);
  assert.deepEqual(Object.keys(laid.positions).sort(), [...ids].sort(), `${name}: every node placed`);
  for (const id of ids) assert.ok(laid.labels[id], `${name}: ${id} has a label position`);
  const pr = problems(drawing(doc, laid, text, { labelOffsetOf: labelOffset, weightAnchor: weightAt(doc, laid) }));
  for (const k of ['overlaps', 'labelOverNode', 'arcThroughNode', 'arcThroughLabel', 'labelOverLabel']) assert.deepEqual(pr[k], [], `${name}: ${k}`);
  assert.ok(pr.aspect <= 3 * aspect && pr.aspect >= aspect / 3, `${name}: aspect ${pr.aspect.toFixed(2)} vs ${aspect}`);
  for (const a of doc.net.arcs) if (a.weight > 1) assert.ok(laid.labels[a.id], `${name}: the weight of ${a.id} was placed`);
}

test('the checks see what they look for', () => {
  const doc = emptyDocument('x');
  doc.net.places.push(newPlace('a'), newPlace('b'), newPlace('c'));
  doc.net.transitions.push(newTransition('t'));
  doc.net.arcs.push(newArc('a', 't'), newArc('t', 'c', { weight: 3 }));
  // b sits on the arc a -> t and overlaps a; t's label is under c.
  const laid = { positions: { a: { x: 0, y: 0 }, b: { x: 30, y: 0 }, t: { x: 100, y: 0 }, c: { x: 100, y: 70 } }, waypoints: {}, labels: { a: { x: 0, y: 32 }, b: { x: 0, y: 32 }, t: { x: 0, y: 70 }, c: { x: 0, y: 32 } }, box: { width: 1, height: 1 } };
  const pr = problems(drawing(doc, laid, text, { labelOffsetOf: labelOffset, weightAnchor: weightAt(doc, laid) }));
  assert.deepEqual(pr.overlaps, ['a overlaps b']);
  assert.ok(pr.arcThroughNode.includes('arc a->t runs over b'));
  assert.ok(pr.labelOverNode.includes('label of t over c'));
  // The default weight place (+6, -6 from the middle of t -> c, a vertical arc) is crossed by no arc: it stands right of it.
  assert.deepEqual(textBox(0, 0, 10), { x0: -5, x1: 5, y0: -10, y1: 2 });
});

test('a weight goes to a free spot beside its own arc: off the arc, off the nodes, off the other weights', () => {
  // p -> t horizontal, 200 px long, weight 12; a second arc q -> t crosses over the spot above the middle.
  const doc = emptyDocument('w');
  doc.net.places.push(newPlace('p'), newPlace('q'));
  doc.net.transitions.push(newTransition('t'));
  doc.net.arcs.push(newArc('p', 't', { weight: 12 }), newArc('q', 't', { weight: 3 }));
  const laid = { positions: { p: { x: 0, y: 0 }, q: { x: 100, y: -100 }, t: { x: 200, y: 0 } }, waypoints: {}, labels: {} };
  const off = placeWeights(doc, laid, estimateWidth, labelOffset);
  assert.deepEqual(Object.keys(off).sort(), ['p->t', 'q->t']);
  const full = { ...laid, labels: { ...off }, box: { width: 1, height: 1 } };
  const pr = problems(drawing(doc, full, text, { labelOffsetOf: labelOffset, weightAnchor: weightAt(doc, full) }));
  assert.deepEqual([pr.arcThroughLabel, pr.labelOverLabel, pr.labelOverNode], [[], [], []]);
  // "12" stands close by its arc (within 20 px of the line y = 0), between the two nodes.
  const at = weightAnchor(arcPolyline('place', laid.positions.p, 'transition', laid.positions.t));
  const x = at.x + off['p->t'].x;
  const y = at.y + off['p->t'].y;
  assert.ok(x > 18 && x + text('12') < 195, `x ${x}`);
  assert.ok(Math.abs(y) < 20 && (y <= -3 || y - 10 >= 3), `y ${y}`);
});

test('ELK layout of the example nets, of a long weighted chain and of a wide fan: readable, near the aspect asked', async () => {
  for (const name of ['puma_pick_and_place.json', 'producer_consumer.json', 'mutex.json', 'fig1a.json']) {
    const doc = example(name);
    check(name, doc, await layoutNet(elk, doc, { aspect: ASPECT }));
  }
  // One long row before (a layered layout draws a chain as a single line): now wrapped.
  const c = chain(40, 2);
  check('chain of 40', c, await layoutNet(elk, c, { aspect: ASPECT }));
  // One layer of 120 nodes: unzipped into sublayers.
  const f = fan(60);
  assert.deepEqual(layerProfile(f), { layers: 3, widest: 60 });
  check('fan of 60', f, await layoutNet(elk, f, { aspect: ASPECT }));
});

test('ELK layout is deterministic and fits the nodes command', async () => {
  const doc = chain(6, 3);
  const a = await layoutNet(elk, doc, { aspect: ASPECT });
  const b = await layoutNet(elk, doc, { aspect: ASPECT });
  assert.deepEqual(a, b);
  const { CommandStack } = await import('../src/core/commands.js');
  const stack = new CommandStack(doc);
  stack.execute('nodes.position', { positions: a.positions, waypoints: a.waypoints, labels: a.labels, clearWaypoints: true });
  assert.equal(stack.undoStack.length, 1, 'one undo step');
  assert.deepEqual(doc.layout.nodes, a.positions);
  assert.deepEqual(doc.layout.labels['p0->t0'], a.labels['p0->t0'], "a weight's place is kept under its arc's id");
  stack.undo();
  assert.notDeepEqual(doc.layout.nodes, a.positions);
  assert.equal(doc.layout.labels['p0->t0'], undefined);
});
