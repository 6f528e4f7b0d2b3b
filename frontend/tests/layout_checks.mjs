// Checks of a drawn net's geometry, computed from the drawing alone (node
// boxes as the canvas draws them, label boxes from the label's text width,
// arcs as the polylines centre -> waypoints -> centre): which nodes overlap,
// which label lies over a node, which arc runs through a node other than its
// ends, which label an arc (or another label) runs through, and the drawing's
// aspect ratio. A sweep along x keeps the pair tests near n log n, so nets
// of thousands of nodes are checked in about a second. Independent of the
// layout's own geometry (core/label_place.js clips segments by Liang-Barsky
// and indexes by a grid; this uses separating axes and a sweep).
// Shared by the node layout tests and the reference-net layout test.

import { PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from '../src/core/geometry.js';

/** Label text height above the baseline and below it (11 px text). */
const ASCENT = 10;
const DESCENT = 2;

export const overlaps = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;

/**
 * Does the segment p-q pass through box b shrunk by `inset` px (touching is
 * not crossing)? By separating axes: the two overlap unless the box's x or y
 * range misses the segment's, or all four corners lie strictly on one side of
 * the segment's line.
 */
export function crosses(p, q, b, inset = 1) {
  const x0 = b.x0 + inset;
  const x1 = b.x1 - inset;
  const y0 = b.y0 + inset;
  const y1 = b.y1 - inset;
  if (x0 >= x1 || y0 >= y1) return false;
  if (Math.max(p.x, q.x) <= x0 || Math.min(p.x, q.x) >= x1 || Math.max(p.y, q.y) <= y0 || Math.min(p.y, q.y) >= y1) return false;
  const side = (x, y) => Math.sign((q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x));
  const sides = new Set([side(x0, y0), side(x1, y0), side(x0, y1), side(x1, y1)]);
  return !(sides.size === 1 && !sides.has(0));
}

/**
 * Boxes sorted by their left edge, for the pairs whose x ranges meet (a sweep
 * along x; Preparata and Shamos 1985, section 8.3).
 */
function sweepIndex(items) {
  const sorted = [...items.keys()].sort((a, b) => items[a].box.x0 - items[b].box.x0);
  const widest = items.reduce((w, it) => Math.max(w, it.box.x1 - it.box.x0), 0);
  return (box) => {
    // The first box whose left edge may still reach box: x0 >= box.x0 - widest.
    let lo = 0;
    let hi = sorted.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (items[sorted[mid]].box.x0 < box.x0 - widest) lo = mid + 1;
      else hi = mid;
    }
    const out = [];
    for (let k = lo; k < sorted.length && items[sorted[k]].box.x0 < box.x1; k += 1) {
      const it = items[sorted[k]].box;
      if (it.x1 > box.x0 && it.y0 < box.y1 && it.y1 > box.y0) out.push(sorted[k]);
    }
    return out;
  };
}

const segBox = (p, q) => ({ x0: Math.min(p.x, q.x), x1: Math.max(p.x, q.x), y0: Math.min(p.y, q.y), y1: Math.max(p.y, q.y) });

/** The box of a node drawn at its centre (x, y). */
export function nodeBox(kind, x, y) {
  const hw = kind === 'transition' ? TRANSITION_W / 2 : PLACE_RADIUS;
  const hh = kind === 'transition' ? TRANSITION_H / 2 : PLACE_RADIUS;
  return { x0: x - hw, x1: x + hw, y0: y - hh, y1: y + hh };
}

/** The box of a text centred on x with its baseline at y. */
export function textBox(x, y, width) {
  return { x0: x - width / 2, x1: x + width / 2, y0: y - ASCENT, y1: y + DESCENT };
}

/**
 * The drawing of doc laid out as `laid` ({positions, waypoints, labels, box}), as geometry.
 *
 * @param {(text: string) => number} textWidth the width a label's text takes
 * @returns {{nodes: Array, labels: Array, arcs: Array, box: {width: number, height: number}}}
 *   labels: {owner, box, arc?} (arc: the weight label of that arc)
 */
export function drawing(doc, laid, textWidth, { labelOffsetOf, weightAnchor } = {}) {
  const pos = laid.positions;
  const nodes = [];
  const labels = [];
  for (const [kind, list] of [['place', doc.net.places], ['transition', doc.net.transitions]]) {
    for (const n of list) {
      const c = pos[n.id];
      nodes.push({ id: n.id, box: nodeBox(kind, c.x, c.y) });
      const off = laid.labels[n.id] ?? labelOffsetOf?.(kind);
      if (off) labels.push({ owner: n.id, box: textBox(c.x + off.x, c.y + off.y, textWidth(n.name || n.id)) });
    }
  }
  const arcs = doc.net.arcs.map((a) => ({ id: a.id, source: a.source, target: a.target, points: [pos[a.source], ...(laid.waypoints[a.id] ?? []), pos[a.target]] }));
  for (const a of doc.net.arcs) {
    if (a.weight <= 1 || !weightAnchor) continue;
    const at = weightAnchor(a, arcs.find((x) => x.id === a.id).points);
    if (!at) continue; // a weight the layout found no free spot for (counted by the caller)
    labels.push({ owner: a.id, arc: a.id, box: textBox(at.x, at.y, textWidth(String(a.weight))) });
  }
  return { nodes, labels, arcs, box: laid.box };
}

/**
 * What is wrong with a drawing: the four conditions of a readable layout.
 *
 * @returns {{overlaps: string[], labelOverNode: string[], arcThroughNode: string[], arcThroughLabel: string[], labelOverLabel: string[], aspect: number}}
 */
export function problems({ nodes, labels, arcs, box }) {
  const out = { overlaps: [], labelOverNode: [], arcThroughNode: [], arcThroughLabel: [], labelOverLabel: [], aspect: box.width / box.height };
  const nearNodes = sweepIndex(nodes);
  nodes.forEach((n, i) => {
    for (const j of nearNodes(n.box)) if (j > i && overlaps(n.box, nodes[j].box)) out.overlaps.push(`${n.id} overlaps ${nodes[j].id}`);
  });
  const nearLabels = sweepIndex(labels);
  labels.forEach((l, i) => {
    for (const j of nearNodes(l.box)) if (overlaps(l.box, nodes[j].box)) out.labelOverNode.push(`label of ${l.owner} over ${nodes[j].id}`);
    for (const j of nearLabels(l.box)) if (j > i && overlaps(l.box, labels[j].box)) out.labelOverLabel.push(`label of ${l.owner} over the label of ${labels[j].owner}`);
  });
  for (const a of arcs) {
    for (let k = 0; k + 1 < a.points.length; k += 1) {
      const p = a.points[k];
      const q = a.points[k + 1];
      const sb = segBox(p, q);
      for (const j of nearNodes(sb)) {
        const n = nodes[j];
        if (n.id !== a.source && n.id !== a.target && crosses(p, q, n.box)) out.arcThroughNode.push(`arc ${a.id} runs over ${n.id}`);
      }
      for (const j of nearLabels(sb)) {
        const l = labels[j];
        // A node's own arcs leave it next to its label; a weight must clear every arc, its own too.
        if (l.owner === a.source || l.owner === a.target) continue;
        if (crosses(p, q, l.box)) out.arcThroughLabel.push(`arc ${a.id} runs over the label of ${l.owner}`);
      }
    }
  }
  return out;
}
