// Where an arc's weight is written: the first free spot beside its own arc,
// searched outwards from the arc's middle, on either side, clear of every
// node, every node's label, every arc (its own included) and every weight
// placed before it (a greedy candidate search, the standard way to place
// labels on lines: Christensen, Marks and Shieber 1995, "An empirical study
// of algorithms for point-feature label placement", section 2). Where no
// spot is free the weight keeps its default place. DOM-free; a
// uniform bucket grid keeps the tests near each candidate.

import { arcPolyline, PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from './geometry.js';

/** Text height above the baseline and below it (11 px), and the clear gap around a weight. */
const ASCENT = 10;
const DESCENT = 2;
const GAP = 3;
const CELL = 64;
/** Spots are tried every STEP px along a segment, from its middle outwards, at most MAX_TRIES a segment. */
const STEP = 6;
const MAX_TRIES = 80;
/** Which side of the segment, and how much further off than GAP: close by first. */
const SIDES = [[1, 0], [-1, 0], [1, 6], [-1, 6], [1, 12], [-1, 12]];

/** Fractions along a segment of length len: its middle first, then outwards on both sides. */
function along(len) {
  const out = [0.5];
  for (let k = 1; k * STEP < len / 2 && out.length < MAX_TRIES; k += 1) out.push(0.5 - (k * STEP) / len, 0.5 + (k * STEP) / len);
  return out;
}

/** The point a weight's offset is taken from: the middle of the arc's middle segment, as drawn. */
export function weightAnchor(points) {
  const k = Math.floor((points.length - 1) / 2);
  return { x: (points[k].x + points[k + 1].x) / 2, y: (points[k].y + points[k + 1].y) / 2 };
}

/** Where the weight's text starts from weightAnchor when no place was computed. */
export const WEIGHT_OFFSET = Object.freeze({ x: 6, y: -6 });

class Buckets {
  constructor() {
    this.cells = new Map();
  }

  *keys(b) {
    for (let i = Math.floor(b.x0 / CELL); i <= Math.floor(b.x1 / CELL); i += 1) for (let j = Math.floor(b.y0 / CELL); j <= Math.floor(b.y1 / CELL); j += 1) yield `${i},${j}`;
  }

  add(item, b) {
    for (const k of this.keys(b)) {
      const c = this.cells.get(k);
      if (c) c.push(item);
      else this.cells.set(k, [item]);
    }
  }

  near(b) {
    const out = new Set();
    for (const k of this.keys(b)) for (const it of this.cells.get(k) ?? []) out.add(it);
    return out;
  }
}

const boxesMeet = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
const boxOfSegment = (p, q) => ({ x0: Math.min(p.x, q.x), x1: Math.max(p.x, q.x), y0: Math.min(p.y, q.y), y1: Math.max(p.y, q.y) });

/** Does segment p-q meet box b? Liang-Barsky clipping. */
function segmentMeets(p, q, b) {
  let t0 = 0;
  let t1 = 1;
  const dx = q.x - p.x;
  const dy = q.y - p.y;
  for (const [pk, qk] of [[-dx, p.x - b.x0], [dx, b.x1 - p.x], [-dy, p.y - b.y0], [dy, b.y1 - p.y]]) {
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

/**
 * Offsets (from weightAnchor, to the text's start and baseline) for the
 * weights of doc's arcs drawn with `positions` and `waypoints`.
 *
 * @param {object} doc the net document
 * @param {{positions: object, waypoints: object, labels: object}} laid node centres, arc bend points, node label offsets (centre-baseline)
 * @param {(text: string) => number} measure a text's width in px
 * @param {(kind: string) => {x: number, y: number}} defaultLabel a node label's offset when laid.labels has none
 * @returns {Object<string, {x: number, y: number}>} arc id -> offset, for the weights a free spot was found for
 */
export function placeWeights(doc, laid, measure, defaultLabel) {
  const kind = new Map();
  const nodes = new Map();
  for (const [k, list] of [['place', doc.net.places], ['transition', doc.net.transitions]]) {
    for (const n of list) {
      kind.set(n.id, k);
      nodes.set(n.id, n);
    }
  }
  const pos = laid.positions;
  const weighted = doc.net.arcs.filter((a) => a.weight > 1 && pos[a.source] && pos[a.target]);
  if (!weighted.length) return {};
  const boxes = new Buckets();
  for (const [id, k] of kind) {
    const c = pos[id];
    if (!c) continue;
    const hw = k === 'transition' ? TRANSITION_W / 2 : PLACE_RADIUS;
    const hh = k === 'transition' ? TRANSITION_H / 2 : PLACE_RADIUS;
    boxes.add({ x0: c.x - hw, x1: c.x + hw, y0: c.y - hh, y1: c.y + hh }, { x0: c.x - hw, x1: c.x + hw, y0: c.y - hh, y1: c.y + hh });
    const node = nodes.get(id);
    const off = laid.labels?.[id] ?? defaultLabel(k);
    const w = measure(node.name || node.id);
    const lb = { x0: c.x + off.x - w / 2, x1: c.x + off.x + w / 2, y0: c.y + off.y - ASCENT, y1: c.y + off.y + DESCENT };
    boxes.add(lb, lb);
  }
  const segments = new Buckets();
  const lines = new Map();
  for (const a of doc.net.arcs) {
    if (!pos[a.source] || !pos[a.target]) continue;
    const pts = arcPolyline(kind.get(a.source), pos[a.source], kind.get(a.target), pos[a.target], laid.waypoints?.[a.id] ?? []);
    lines.set(a.id, pts);
    for (let i = 0; i + 1 < pts.length; i += 1) segments.add([pts[i], pts[i + 1]], boxOfSegment(pts[i], pts[i + 1]));
  }
  const free = (b) => {
    for (const o of boxes.near(b)) if (boxesMeet(o, b)) return false;
    for (const [p, q] of segments.near(b)) if (segmentMeets(p, q, b)) return false;
    return true;
  };
  const out = {};
  for (const a of weighted) {
    const pts = lines.get(a.id);
    const w = measure(String(a.weight));
    const mid = Math.floor((pts.length - 1) / 2);
    // Segments from the middle one outwards.
    const order = [mid];
    for (let d = 1; order.length < pts.length - 1; d += 1) for (const i of [mid - d, mid + d]) if (i >= 0 && i < pts.length - 1) order.push(i);
    let spot = null;
    for (const i of order) {
      const p = pts[i];
      const q = pts[i + 1];
      const len = Math.hypot(q.x - p.x, q.y - p.y);
      if (len < 1) continue;
      const nx = -(q.y - p.y) / len;
      const ny = (q.x - p.x) / len;
      for (const f of along(len)) {
        const cx = p.x + (q.x - p.x) * f;
        const cy = p.y + (q.y - p.y) * f;
        for (const [side, further] of SIDES) {
          // The box's centre sits off the segment far enough that the box clears it by GAP (or by more).
          const reach = GAP + further + (Math.abs(nx) * (w + 2)) / 2 + (Math.abs(ny) * (ASCENT + DESCENT + 2)) / 2;
          const bx = cx + side * nx * reach;
          const by = cy + side * ny * reach;
          const b = { x0: bx - w / 2 - 1, x1: bx + w / 2 + 1, y0: by - (ASCENT + DESCENT) / 2 - 1, y1: by + (ASCENT + DESCENT) / 2 + 1 };
          if (free(b)) {
            spot = b;
            break;
          }
        }
        if (spot) break;
      }
      if (spot) break;
    }
    if (!spot) continue;
    boxes.add(spot, spot);
    const at = weightAnchor(pts);
    // The text starts 1 px inside the box, its baseline DESCENT + 1 px above the box's bottom.
    out[a.id] = { x: Math.round(spot.x0 + 1 - at.x), y: Math.round(spot.y1 - 1 - DESCENT - at.y) };
  }
  return out;
}
