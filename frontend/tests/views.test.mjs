// Folding, error branches, witness replay, geometry and chart axes.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { niceTicks, linearScale, chartFrame } from '../src/core/chart.js';
import { concurrentRegion, errorBranches, foldOwning, foldsOf, macroLabel, makeFold, visibleGraph } from '../src/core/fold.js';
import { boundaryPoint, fitView, snap, toScreen, toWorld, zoomAt, waypointInsertIndex, PLACE_RADIUS } from '../src/core/geometry.js';
import { emptyDocument, newArc, newPlace, newTransition, normalizeDocument } from '../src/core/model.js';
import { replayTrace } from '../src/core/replay.js';

const example = (name) =>
  normalizeDocument(JSON.parse(readFileSync(fileURLToPath(new URL(`../../nets/examples/${name}`, import.meta.url)), 'utf8')));

/** Chain p0 -> t0 -> p1 -> t1 -> ... of n transitions, with a back arc closing a cycle. */
function chain(n, cycle = true) {
  const doc = emptyDocument();
  for (let i = 0; i <= n; i += 1) doc.net.places.push(newPlace(`p${i}`, { initial_tokens: i === 0 ? 1 : 0 }));
  for (let i = 0; i < n; i += 1) {
    doc.net.transitions.push(newTransition(`t${i}`));
    doc.net.arcs.push(newArc(`p${i}`, `t${i}`), newArc(`t${i}`, `p${i + 1}`));
  }
  if (cycle) {
    doc.net.transitions.push(newTransition('back'));
    doc.net.arcs.push(newArc(`p${n}`, 'back'), newArc('back', 'p0'));
  }
  return doc;
}

test('error branches of the Puma example: the recovery place and its exits, nothing of the normal flow', () => {
  const doc = example('puma_pick_and_place.json');
  const branch = new Set(errorBranches(doc));
  const exits = doc.interpretation.primitive_tasks.flatMap((t) => [...t.error_transitions, ...t.failure_transitions]);
  assert.ok(exits.length > 0);
  for (const e of exits) assert.ok(branch.has(e), e);
  assert.ok(branch.has('recover'));
  for (const task of doc.interpretation.primitive_tasks) {
    if (task.place === 'recover') continue;
    assert.ok(!branch.has(task.place), task.place);
    for (const s of task.success_transitions) assert.ok(!branch.has(s), s);
  }
  // The document's own hidden list (written by the net's author) agrees with the computed branches.
  if (doc.interpretation.hidden.length) assert.deepEqual([...doc.interpretation.hidden].sort(), [...branch].sort());
});

test('concurrent region between a fork and a join, folded into one macro node', () => {
  // Fig. 1-like: t1 forks into p2 -> ta -> p4 and p3 -> tb -> p5, joined by t4.
  const doc = emptyDocument();
  for (const p of ['p1', 'p2', 'p3', 'p4', 'p5', 'p6']) doc.net.places.push(newPlace(p));
  for (const t of ['t1', 'ta', 'tb', 't4']) doc.net.transitions.push(newTransition(t));
  for (const [s, t] of [['p1', 't1'], ['t1', 'p2'], ['t1', 'p3'], ['p2', 'ta'], ['ta', 'p4'], ['p3', 'tb'], ['tb', 'p5'], ['p4', 't4'], ['p5', 't4'], ['t4', 'p6']])
    doc.net.arcs.push(newArc(s, t));
  for (const [i, id] of ['p1', 't1', 'p2', 'p3', 'ta', 'tb', 'p4', 'p5', 't4', 'p6'].entries()) doc.layout.nodes[id] = { x: i * 10, y: 0 };
  const region = concurrentRegion(doc, 't1', 't4');
  assert.deepEqual(region.sort(), ['p2', 'p3', 'p4', 'p5', 'ta', 'tb']);
  const fold = makeFold(doc, region, 'm');
  const g = visibleGraph(doc, { folds: [fold] });
  assert.deepEqual(g.nodes.map((n) => n.id).sort(), ['m', 'p1', 'p6', 't1', 't4']);
  assert.deepEqual(g.arcs.map((a) => `${a.source}>${a.target}`).sort(), ['m>t4', 'p1>t1', 't1>m', 't4>p6']);
  assert.equal(fold.x, (20 + 30 + 40 + 50 + 60 + 70) / 6);
});

test('hiding: hidden nodes and their arcs leave the visible graph', () => {
  const doc = example('puma_pick_and_place.json');
  doc.interpretation.hidden = errorBranches(doc);
  const g = visibleGraph(doc, { hideErrors: true });
  const ids = new Set(g.nodes.map((n) => n.id));
  for (const h of doc.interpretation.hidden) assert.ok(!ids.has(h));
  for (const a of g.arcs) assert.ok(ids.has(a.source) && ids.has(a.target), a.id);
  assert.equal(visibleGraph(doc, { hideErrors: false }).nodes.length, doc.net.places.length + doc.net.transitions.length);
});

test('replaying a trace applies the state equation; a trace foreign to the net is reported', () => {
  const doc = chain(3, false);
  doc.net.arcs[1].weight = 2; // t0 puts 2 tokens into p1
  const { markings, error } = replayTrace(doc, ['t0', 't1', 't1']);
  assert.equal(error, null);
  assert.deepEqual(markings.at(-1), { p0: 0, p1: 0, p2: 2, p3: 0 });
  // Token count check against the incidence: sum over the trace of (post - pre).
  assert.equal(Object.values(markings.at(-1)).reduce((a, b) => a + b, 0), 1 - 1 + 2 - 1 + 1 - 1 + 1);
  const bad = replayTrace(doc, ['t0', 't2']);
  assert.match(bad.error, /step 2: t2 needs 1 token\(s\) in p2/);
  assert.equal(bad.markings.length, 2);
});

test('geometry: snapping, zoom about a fixed point, fit, outlines', () => {
  assert.equal(snap(29), 20);
  assert.equal(snap(31), 40);
  const v = zoomAt({ k: 1, x: 10, y: 20 }, 2, 100, 100);
  const before = toWorld({ k: 1, x: 10, y: 20 }, 100, 100);
  assert.deepEqual(toScreen(v, before.x, before.y), { x: 100, y: 100 });
  const f = fitView({ minX: 0, minY: 0, maxX: 1000, maxY: 500 }, 540, 340, 20);
  assert.deepEqual(toScreen(f, 500, 250), { x: 270, y: 170 });
  assert.equal(f.k, 0.5);
  const b = boundaryPoint('place', { x: 0, y: 0 }, { x: 30, y: 40 });
  assert.ok(Math.abs(Math.hypot(b.x, b.y) - PLACE_RADIUS) < 1e-9);
  assert.deepEqual(boundaryPoint('transition', { x: 0, y: 0 }, { x: 100, y: 0 }), { x: 5, y: 0 });
  assert.equal(waypointInsertIndex([{ x: 0, y: 0 }, { x: 10, y: 0 }, { x: 10, y: 10 }], { x: 11, y: 6 }), 1);
});

test('chart axes: nice ticks of 1, 2, 5 x 10^k covering the data', () => {
  assert.deepEqual(niceTicks(0, 1).ticks, [0, 0.2, 0.4, 0.6, 0.8, 1]);
  assert.deepEqual(niceTicks(0, 97).ticks, [0, 20, 40, 60, 80, 100]);
  const t = niceTicks(0.013, 0.0871);
  assert.ok(t.min <= 0.013 && t.max >= 0.0871);
  for (const v of t.ticks) assert.ok(Math.abs(v / t.step - Math.round(v / t.step)) < 1e-9);
  const s = linearScale(0, 10, 100, 0);
  assert.equal(s(2.5), 75);
  const frame = chartFrame([{ points: [{ x: 0, y: 0 }, { x: 5, y: 1 }] }], { width: 200, height: 100, margin: { l: 0, r: 0, t: 0, b: 0 } });
  assert.equal(frame.sx(5), 200);
  assert.equal(frame.sy(1), 0);
});

test('needsLayout: missing or degenerate positions ask for a layout, a drawn net does not', async () => {
  const { needsLayout } = await import('../src/core/model.js');
  const doc = chain(3, false);
  assert.equal(needsLayout(doc), true);
  [...doc.net.places, ...doc.net.transitions].forEach((n, i) => (doc.layout.nodes[n.id] = { x: 60 + 80 * i, y: 60 }));
  assert.equal(needsLayout(doc), false);
  for (const id of Object.keys(doc.layout.nodes)) doc.layout.nodes[id] = { x: 100, y: 100 };
  assert.equal(needsLayout(doc), true);
  assert.equal(needsLayout(emptyDocument()), false);
});

test('Fig. 1 a: the branches between t1 and t4 fold into one macro-place written (p2 p4) || (p3 p5 p6)', () => {
  const doc = example('fig1a.json');
  const region = concurrentRegion(doc, 't1', 't4');
  // By the figure: branch p2 -> t2 -> p4 and branch p3 -> t3 -> {p5, p6}; t5, p7 and t6 lead past t4.
  assert.deepEqual([...region].sort(), ['p2', 'p3', 'p4', 'p5', 'p6', 't2', 't3']);
  doc.layout.folds = { m: region };
  const [fold] = foldsOf(doc);
  assert.equal(macroLabel(doc, fold), '(p2 p4) || (p3 p5 p6)');
  const pts = region.map((id) => doc.layout.nodes[id]);
  assert.equal(fold.x, pts.reduce((s, p) => s + p.x, 0) / pts.length);
  // The default visible graph is the folded one: the document's folds are drawn.
  const g = visibleGraph(doc);
  assert.ok(g.nodes.some((n) => n.id === 'm' && n.kind === 'macro'));
  assert.ok(!g.nodes.some((n) => region.includes(n.id)));
  assert.equal(foldOwning(doc, 'p5'), 'm');
  assert.equal(foldOwning(doc, 'p1'), null);
});

test('folds the canvas cannot draw are left out: a missing member, an id taken by a node', () => {
  const doc = example('fig1a.json');
  doc.layout.folds = { gone: ['p2', 'zz'], p1: ['p3', 'p5'], ok: ['p7', 't6'] };
  assert.deepEqual(foldsOf(doc).map((f) => f.id), ['ok']);
  assert.equal(visibleGraph(doc).nodes.filter((n) => n.kind === 'macro').length, 1);
});

test('chart legend: entries flow into rows inside the chart and never overlap', async () => {
  const { legendLayout } = await import('../src/core/chart.js');
  const names = ['grip_soft', 'grip_firm_with_the_long_fingers', 'g3', 'grip_vacuum', 'grip_magnet', 'a'.repeat(80)];
  const o = { left: 52, right: 408, charWidth: 6, swatch: 14, gap: 12 };
  const { items, rows } = legendLayout(names, o);
  assert.equal(items.length, names.length);
  const box = (it) => ({ x0: it.x, x1: it.x + o.swatch + it.text.length * o.charWidth, row: it.row });
  for (const it of items.map(box)) assert.ok(it.x0 >= o.left && it.x1 <= o.right, JSON.stringify(it));
  const all = items.map(box);
  for (let i = 0; i < all.length; i += 1)
    for (let j = i + 1; j < all.length; j += 1) if (all[i].row === all[j].row) assert.ok(all[i].x1 <= all[j].x0 || all[j].x1 <= all[i].x0, `${names[i]} / ${names[j]}`);
  // In order: a row is filled left to right before the next one starts.
  for (let i = 1; i < items.length; i += 1) assert.ok(items[i].row > items[i - 1].row || items[i].x > items[i - 1].x);
  assert.equal(rows, Math.max(...items.map((it) => it.row)) + 1);
  assert.ok(rows >= 2);
  // The 80-character name is cut to fit a row, with an ellipsis; short names are kept whole.
  assert.ok(items[5].text.endsWith('…') && items[5].text.length < 80);
  assert.equal(items[2].text, 'g3');
  assert.deepEqual(legendLayout([], o), { items: [], rows: 0 });
  // With a measure of the real text (here: W is 3 times as wide as i), rows follow the widths, not the counts.
  const measure = (t) => [...t].reduce((w, c) => w + (c === 'W' ? 15 : 5), 0);
  const wide = legendLayout(['WWWWWWWWWW', 'iiiiiiiiii', 'WWWWWWWWWW'], { left: 0, right: 200, swatch: 14, gap: 12, measure });
  assert.deepEqual(wide.items.map((it) => it.row), [0, 1, 2]); // 164 + 12 + 64 > 200; 64 + 12 + 164 > 200
  assert.deepEqual(legendLayout(['iiiiiiiiii', 'iiiiiiiiii'], { left: 0, right: 200, swatch: 14, gap: 12, measure }).rows, 1);
});

test('fit shows the whole net however large; zooming out from there never zooms in', () => {
  // NeoElection-PT-2 laid out is some 60,000 px tall: a floor of the zoom at 0.05 left most of it outside.
  const box = { minX: -500, minY: -30000, maxX: 20000, maxY: 32000 };
  const v = fitView(box, 1000, 800);
  for (const [x, y] of [[box.minX, box.minY], [box.maxX, box.maxY], [box.minX, box.maxY], [box.maxX, box.minY]]) {
    const s = toScreen(v, x, y);
    assert.ok(s.x >= 0 && s.x <= 1000 && s.y >= 0 && s.y <= 800, JSON.stringify(s));
  }
  const out = zoomAt(v, 0.8, 500, 400);
  assert.ok(out.k <= v.k, `${out.k} > ${v.k}`);
  assert.ok(zoomAt(v, 1.25, 500, 400).k > v.k);
  // The usual floor still holds when zooming out from a normal view.
  assert.equal(zoomAt({ k: 0.06, x: 0, y: 0 }, 0.5, 0, 0).k, 0.05);
});
