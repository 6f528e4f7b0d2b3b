// The automatic layout (core/elk_layout.js with the vendored elkjs) on the
// example nets and on a long chain: every node placed, no two nodes
// overlapping, no label over a node, arcs (through their waypoints) passing
// no other node, the drawing's aspect ratio within 3x of the one asked for,
// and the same drawing twice (the seed is fixed).
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { test } from 'node:test';
import { fileURLToPath } from 'node:url';

import { elkLayout, estimateWidth } from '../src/core/elk_layout.js';
import { PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from '../src/core/geometry.js';
import { emptyDocument, newArc, newPlace, newTransition, normalizeDocument } from '../src/core/model.js';

const ELK = createRequire(import.meta.url)('../vendor/elkjs/elk.bundled.js');
const elk = new ELK();
const ASPECT = 1.6;

const example = (name) => normalizeDocument(JSON.parse(readFileSync(fileURLToPath(new URL(`../../nets/examples/${name}`, import.meta.url)), 'utf8')));

function chain(n) {
  const doc = emptyDocument('chain');
  for (let i = 0; i <= n; i += 1) doc.net.places.push(newPlace(`p${i}`, { initial_tokens: i === 0 ? 1 : 0 }));
  for (let i = 0; i < n; i += 1) {
    doc.net.transitions.push(newTransition(`t${i}`));
    doc.net.arcs.push(newArc(`p${i}`, `t${i}`), newArc(`t${i}`, `p${i + 1}`));
  }
  doc.net.transitions.push(newTransition('back'));
  doc.net.arcs.push(newArc(`p${n}`, 'back'), newArc('back', 'p0'));
  return doc;
}

/** Node boxes as the canvas draws them (centre +- half size). */
function boxes(doc, pos) {
  const out = new Map();
  for (const p of doc.net.places) out.set(p.id, { x0: pos[p.id].x - PLACE_RADIUS, x1: pos[p.id].x + PLACE_RADIUS, y0: pos[p.id].y - PLACE_RADIUS, y1: pos[p.id].y + PLACE_RADIUS });
  for (const t of doc.net.transitions) out.set(t.id, { x0: pos[t.id].x - TRANSITION_W / 2, x1: pos[t.id].x + TRANSITION_W / 2, y0: pos[t.id].y - TRANSITION_H / 2, y1: pos[t.id].y + TRANSITION_H / 2 });
  return out;
}

const overlap = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;

/** Does the segment p-q pass through box b (shrunk by 1 px, so touching is not crossing)? Liang-Barsky clipping. */
function crosses(p, q, b) {
  const s = { x0: b.x0 + 1, x1: b.x1 - 1, y0: b.y0 + 1, y1: b.y1 - 1 };
  let t0 = 0;
  let t1 = 1;
  const dx = q.x - p.x;
  const dy = q.y - p.y;
  for (const [pk, qk] of [[-dx, p.x - s.x0], [dx, s.x1 - p.x], [-dy, p.y - s.y0], [dy, s.y1 - p.y]]) {
    if (pk === 0) {
      if (qk < 0) return false;
    } else {
      const r = qk / pk;
      if (pk < 0) t0 = Math.max(t0, r);
      else t1 = Math.min(t1, r);
      if (t0 > t1) return false;
    }
  }
  return true;
}

function check(name, doc, laid) {
  const pos = laid.positions;
  const ids = [...doc.net.places, ...doc.net.transitions].map((n) => n.id);
  assert.deepEqual(Object.keys(pos).sort(), [...ids].sort(), `${name}: every node placed`);
  const box = boxes(doc, pos);
  for (let i = 0; i < ids.length; i += 1) for (let j = i + 1; j < ids.length; j += 1) assert.ok(!overlap(box.get(ids[i]), box.get(ids[j])), `${name}: ${ids[i]} overlaps ${ids[j]}`);
  // Labels: centred on x + offset, baseline at y + offset, 11 px text.
  const labelBoxes = new Map();
  for (const n of [...doc.net.places, ...doc.net.transitions]) {
    const off = laid.labels[n.id];
    assert.ok(off, `${name}: ${n.id} has a label position`);
    const w = estimateWidth(n.name || n.id) - 4;
    const lx = pos[n.id].x + off.x;
    const ly = pos[n.id].y + off.y;
    const label = { x0: lx - w / 2, x1: lx + w / 2, y0: ly - 10, y1: ly + 2 };
    for (const id of ids) assert.ok(!overlap(label, box.get(id)), `${name}: label of ${n.id} over ${id}`);
    labelBoxes.set(n.id, label);
  }
  // Labels off the arcs: no arc of another node runs through a label.
  for (const a of doc.net.arcs) {
    const pts = [pos[a.source], ...(laid.waypoints[a.id] ?? []), pos[a.target]];
    for (const [id, label] of labelBoxes) {
      if (id === a.source || id === a.target) continue;
      for (let k = 0; k + 1 < pts.length; k += 1) assert.ok(!crosses(pts[k], pts[k + 1], label), `${name}: arc ${a.id} runs over the label of ${id}`);
    }
  }
  // Arcs: centre -> waypoints -> centre passes no node but its own two.
  for (const a of doc.net.arcs) {
    const pts = [pos[a.source], ...(laid.waypoints[a.id] ?? []), pos[a.target]];
    for (let k = 0; k + 1 < pts.length; k += 1) {
      for (const id of ids) {
        if (id === a.source || id === a.target) continue;
        assert.ok(!crosses(pts[k], pts[k + 1], box.get(id)), `${name}: arc ${a.id} runs over ${id}`);
      }
    }
  }
  const ratio = laid.box.width / laid.box.height;
  assert.ok(ratio <= 3 * ASPECT && ratio >= ASPECT / 3, `${name}: aspect ${ratio.toFixed(2)} vs ${ASPECT}`);
}

test('ELK layout of the example nets and of a long chain: no overlaps, labels off the nodes, arcs around them, near the aspect asked', async () => {
  for (const name of ['puma_pick_and_place.json', 'producer_consumer.json', 'mutex.json', 'fig1a.json']) {
    const doc = example(name);
    check(name, doc, await elkLayout(elk, doc, { aspect: ASPECT }));
  }
  // One long row before (the layered layout drew a chain as a single line): now wrapped.
  check('chain of 40', chain(40), await elkLayout(elk, chain(40), { aspect: ASPECT }));
});

test('ELK layout is deterministic and fits the nodes command', async () => {
  const doc = example('producer_consumer.json');
  const a = await elkLayout(elk, doc, { aspect: ASPECT });
  const b = await elkLayout(elk, doc, { aspect: ASPECT });
  assert.deepEqual(a, b);
  const { CommandStack } = await import('../src/core/commands.js');
  const stack = new CommandStack(doc);
  stack.execute('nodes.position', { positions: a.positions, waypoints: a.waypoints, labels: a.labels, clearWaypoints: true });
  assert.equal(stack.undoStack.length, 1, 'one undo step');
  assert.deepEqual(doc.layout.nodes, a.positions);
  stack.undo();
  assert.notDeepEqual(doc.layout.nodes, a.positions);
});
