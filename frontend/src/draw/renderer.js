// SVG renderer of the net. It only reads: the visible graph (core/fold.js),
// the document (names, roles, weights) and a marking to show. Elements are
// kept by id so that one command redraws only what it changed, a drag moves
// only the dragged nodes and their arcs, and a marking update touches only
// the places whose count changed (the 200 updates/s of the monitor).
//
// Contract for tests: every place and transition is an SVG <g> with data-id,
// data-kind ('place' | 'transition'), data-x and data-y (its position in net
// coordinates) and, for places, data-tokens.
//
// A node's parts are drawn at its position (cx/cy, x/y), not under a
// translate() of its <g>: in Chrome every transform is a paint property node
// of its own that cuts the layer's paint into one chunk per node, and each
// frame that repaints anything (a token dot, a panel line) layerizes every
// chunk of the page again; with 3,000 transformed groups that was most of a
// token-game click on the 1,000 + 1,000 net.

import { macroLabel } from '../core/fold.js';
import { arcPolyline, labelOffset, PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from '../core/geometry.js';
import { WEIGHT_OFFSET, weightAnchor } from '../core/label_place.js';

const NS = 'http://www.w3.org/2000/svg';

function el(name, attrs = {}, parent = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

// Dot positions for 1..4 tokens inside a place (more are written as a number).
const DOTS = [[], [[0, 0]], [[-5, 0], [5, 0]], [[-5, 4], [5, 4], [0, -5]], [[-5, -5], [5, -5], [-5, 5], [5, 5]]];

// The token game's mark over an enabled transition: its shape and a 3 px rim.
const GAME_MARK_W = TRANSITION_W + 6;
const GAME_MARK_H = TRANSITION_H + 6;

/**
 * Two transparent dots far outside any net, in a layer's transformed group:
 * its paint bounds then stay the same when a flash, a token-game mark or a
 * token dot comes or goes. In Chrome a paint chunk that grows or shrinks (or
 * appears) makes the frame layerize the whole page again, not only repaint
 * that layer (traced on the 1,000 + 1,000 net: 1.4 ms of a token-game click).
 */
function pinPaintBounds(viewport) {
  for (const v of [-1e6, 1e6]) el('rect', { class: 'paint-bounds', x: v, y: v, width: 1, height: 1 }, viewport);
}

/** Attributes that position each kind of part (all other parts take x, y). */
const AT = { circle: ['cx', 'cy'] };

/**
 * Draw a node's part at offset (dx, dy) from the node at (x, y); the offset
 * is kept so that a move or a label drag only rewrites coordinates.
 */
function part(rec, name, attrs, dx, dy) {
  const e = el(name, attrs, rec.g);
  const p = { e, at: AT[name] ?? ['x', 'y'], dx, dy };
  rec.parts.push(p);
  placePart(p, rec.x, rec.y);
  return e;
}

function placePart(p, x, y) {
  p.e.setAttribute(p.at[0], x + p.dx);
  p.e.setAttribute(p.at[1], y + p.dy);
}

export class Renderer {
  /**
   * @param {HTMLElement} container the canvas element; the renderer fills it
   *   with three stacked SVG layers: arcs (and the grid) at the bottom, nodes
   *   and overlays above, and a small layer for what is being dragged. Each is
   *   its own compositing layer, so a marking update repaints the nodes only
   *   and a drag repaints the dragged elements only, not thousands of arcs.
   */
  constructor(container) {
    this.svg = container;
    container.textContent = '';
    const layer = (cls) => el('svg', { class: `layer ${cls}` }, container);
    this.arcSvg = layer('layer-arcs');
    const defs = el('defs', {}, this.arcSvg);
    const grid = el('pattern', { id: 'm-grid', width: '20', height: '20', patternUnits: 'userSpaceOnUse' }, defs);
    el('circle', { cx: '0.5', cy: '0.5', r: '0.7', class: 'grid-dot' }, grid);
    this.arcViewport = el('g', { class: 'viewport' }, this.arcSvg);
    this.gridRect = el('rect', { class: 'grid', x: '-50000', y: '-50000', width: '100000', height: '100000', fill: 'url(#m-grid)' }, this.arcViewport);
    this.arcLayer = el('g', { class: 'arcs' }, this.arcViewport);
    this.nodeSvg = layer('layer-nodes');
    this.viewport = el('g', { class: 'viewport' }, this.nodeSvg);
    this.nodeLayer = el('g', { class: 'nodes' }, this.viewport);
    // Tokens have a layer of their own: a marking update (the monitor's 200/s)
    // then repaints a few dots, not the shapes of every node.
    this.tokenSvg = layer('layer-tokens');
    this.tokenSvg.setAttribute('aria-hidden', 'true');
    this.tokenViewport = el('g', { class: 'viewport' }, this.tokenSvg);
    pinPaintBounds(this.tokenViewport);
    this.tokenLayer = el('g', { class: 'token-layer' }, this.tokenViewport);
    // The token game's enabled transitions, marked in a layer of their own
    // for the same reason: a firing repaints a few marks, not every node.
    this.gameSvg = layer('layer-game');
    this.gameSvg.setAttribute('aria-hidden', 'true');
    this.gameViewport = el('g', { class: 'viewport' }, this.gameSvg);
    pinPaintBounds(this.gameViewport);
    this.gameLayer = el('g', { class: 'game-layer' }, this.gameViewport);
    this.gameMarks = new Map(); // transition id -> its mark in gameLayer
    this.dragSvg = layer('layer-drag');
    this.dragSvg.setAttribute('aria-hidden', 'true');
    this.dragViewport = el('g', { class: 'viewport' }, this.dragSvg);
    pinPaintBounds(this.dragViewport);
    this.dragArcs = el('g', { class: 'drag-arcs' }, this.dragViewport);
    this.dragNodes = el('g', { class: 'drag-nodes' }, this.dragViewport);
    this.flashLayer = el('g', { class: 'flash-layer' }, this.dragViewport);
    this.dragging = null;
    this.overlay = el('g', { class: 'overlay' }, this.viewport);
    this.handleLayer = el('g', { class: 'handles' }, this.viewport);
    this.ghost = el('path', { class: 'ghost' }, this.viewport);
    this.band = el('rect', { class: 'band', width: 0, height: 0 }, this.viewport);
    this.band.style.display = 'none';
    this.nodes = new Map(); // id -> {g, kind, x, y, tokensG, label}
    this.arcs = new Map(); // id -> {g, line, hit, label, arc}
    this.arcsByNode = new Map();
    this.tokens = new Map();
    this.doc = null;
    this.graph = null;
    this.marking = null;
  }

  setView(view) {
    const m = `matrix(${view.k} 0 0 ${view.k} ${view.x} ${view.y})`;
    this.arcViewport.setAttribute('transform', m);
    this.viewport.setAttribute('transform', m);
    this.tokenViewport.setAttribute('transform', m);
    this.gameViewport.setAttribute('transform', m);
    this.dragViewport.setAttribute('transform', m);
  }

  setGrid(on) {
    this.gridRect.style.display = on ? '' : 'none';
  }

  /** Draw everything anew (open, import, undo of a big edit, fold). */
  render(doc, graph, marking = null) {
    this.doc = doc;
    this.index(doc);
    this.graph = graph;
    this.marking = marking;
    this.arcLayer.textContent = '';
    this.nodeLayer.textContent = '';
    this.dragArcs.textContent = '';
    this.dragNodes.textContent = '';
    this.tokenLayer.textContent = '';
    this.gameLayer.textContent = '';
    this.gameMarks.clear();
    this.dragging = null;
    this.nodes.clear();
    this.arcs.clear();
    this.arcsByNode.clear();
    this.tokens.clear();
    const nodeFrag = document.createDocumentFragment();
    this.tokenFrag = document.createDocumentFragment();
    for (const n of graph.nodes) nodeFrag.appendChild(this.makeNode(n));
    this.nodeLayer.appendChild(nodeFrag);
    this.tokenLayer.appendChild(this.tokenFrag);
    this.tokenFrag = null;
    const arcFrag = document.createDocumentFragment();
    for (const a of graph.arcs) arcFrag.appendChild(this.makeArc(a));
    this.arcLayer.appendChild(arcFrag);
  }

  /** Id look-ups for one pass over the document (linear finds would make a redraw quadratic). */
  index(doc) {
    this.placeById = new Map(doc.net.places.map((p) => [p.id, p]));
    this.transitionById = new Map(doc.net.transitions.map((t) => [t.id, t]));
  }

  tokensOf(id) {
    // Server markings are sparse: a place it does not name holds no token.
    if (this.marking) return this.marking[id] ?? 0;
    return this.placeById.get(id)?.initial_tokens ?? 0;
  }

  /** A macro-place holds the tokens of the places folded into it (omega if one of them is unbounded). */
  macroTokens(members, count = (m) => this.tokensOf(m)) {
    let sum = 0;
    for (const m of members) {
      if (!this.placeById.has(m)) continue;
      const n = count(m);
      if (n === 'omega') return 'omega';
      sum += n;
    }
    return sum;
  }

  makeNode(n) {
    const g = document.createElementNS(NS, 'g');
    g.setAttribute('data-id', n.id);
    g.setAttribute('data-x', n.x);
    g.setAttribute('data-y', n.y);
    const rec = { g, kind: n.kind, x: n.x, y: n.y, parts: [], tokensG: null, label: null, members: n.members ?? null };
    let label = n.id;
    if (n.kind === 'place') {
      const p = this.placeById.get(n.id);
      g.setAttribute('class', `node place role-${p.role}`);
      g.setAttribute('data-kind', 'place');
      part(rec, 'circle', { r: PLACE_RADIUS, class: 'shape' }, 0, 0);
      if (p.role === 'control') part(rec, 'circle', { r: PLACE_RADIUS - 4, class: 'control-ring' }, 0, 0);
      if (p.capacity !== null) part(rec, 'text', { class: 'capacity' }, PLACE_RADIUS - 2, -PLACE_RADIUS + 2).textContent = `≤${p.capacity}`;
      label = p.name || p.id;
    } else if (n.kind === 'transition') {
      const t = this.transitionById.get(n.id);
      const timing = this.doc.timing.transitions[n.id];
      const immediate = timing?.kind === 'immediate';
      g.setAttribute('class', `node transition${immediate ? ' immediate' : ''}`);
      g.setAttribute('data-kind', 'transition');
      const w = immediate ? 4 : TRANSITION_W;
      part(rec, 'rect', { width: w, height: TRANSITION_H, class: 'shape' }, -w / 2, -TRANSITION_H / 2);
      part(rec, 'rect', { width: 20, height: TRANSITION_H + 4, class: 'hit' }, -10, -TRANSITION_H / 2 - 2);
      if (this.doc.interpretation.conditions[n.id])
        part(rec, 'text', { class: 'condition' }, 0, -TRANSITION_H / 2 - 6).textContent = this.doc.interpretation.conditions[n.id];
      label = t.name || t.id;
    } else {
      g.setAttribute('class', 'node macro');
      g.setAttribute('data-kind', 'macro');
      part(rec, 'circle', { r: PLACE_RADIUS + 4, class: 'shape outer' }, 0, 0);
      part(rec, 'circle', { r: PLACE_RADIUS, class: 'shape' }, 0, 0);
      label = macroLabel(this.doc, n);
    }
    // layout.labels holds a label's offset from its node; by default it sits below.
    const off = this.doc.layout.labels[n.id] ?? labelOffset(n.kind);
    rec.label = part(rec, 'text', { class: 'label' }, off.x, off.y);
    rec.label.textContent = label;
    rec.labelPart = rec.parts[rec.parts.length - 1];
    this.nodes.set(n.id, rec);
    if (n.kind === 'place' || n.kind === 'macro') {
      rec.tokensG = el('g', { class: 'tokens', 'data-place': n.id }, this.tokenFrag ?? this.tokenLayer);
      this.tokens.delete(n.id); // a fresh element has no tokens drawn yet
      this.drawTokens(n.id, n.kind === 'macro' ? this.macroTokens(n.members) : this.tokensOf(n.id));
    }
    return g;
  }

  drawTokens(id, n) {
    const rec = this.nodes.get(id);
    if (!rec || !rec.tokensG) return;
    if (this.tokens.get(id) === n) return;
    this.tokens.set(id, n);
    rec.g.setAttribute('data-tokens', String(n));
    const tg = rec.tokensG;
    tg.textContent = '';
    if (n === 'omega') {
      el('text', { class: 'token-count omega', x: rec.x, y: rec.y + 5 }, tg).textContent = 'ω';
    } else if (n >= 1 && n <= 4) {
      for (const [dx, dy] of DOTS[n]) el('circle', { cx: rec.x + dx, cy: rec.y + dy, r: 3.2, class: 'token' }, tg);
    } else if (n > 4) {
      el('text', { class: 'token-count', x: rec.x, y: rec.y + 5 }, tg).textContent = String(n);
    }
  }

  makeArc(a) {
    const g = document.createElementNS(NS, 'g');
    g.setAttribute('data-id', a.id);
    g.setAttribute('data-kind', 'arc');
    g.setAttribute('class', `arc ${a.kind}${a.folded ? ' folded' : ''}`);
    const hit = el('path', { class: 'hit' }, g);
    const line = el('path', { class: 'line' }, g);
    const rec = { g, hit, line, label: null, arc: a };
    this.arcs.set(a.id, rec);
    for (const end of [a.source, a.target]) {
      if (!this.arcsByNode.has(end)) this.arcsByNode.set(end, new Set());
      this.arcsByNode.get(end).add(a.id);
    }
    this.layoutArc(rec);
    return g;
  }

  waypointsOf(arcId) {
    return this.doc.layout.arcs[arcId] ?? [];
  }

  /**
   * The arc's path, head included: an open chevron for a normal arc, a small
   * circle for an inhibitor arc, drawn in the same <path> (SVG markers cost
   * a separate render per instance, too much for thousands of arcs).
   */
  layoutArc(rec, override = null) {
    const a = rec.arc;
    const s = this.nodes.get(a.source);
    const t = this.nodes.get(a.target);
    if (!s || !t) return;
    const kindOf = (r) => (r.kind === 'transition' ? 'transition' : 'place');
    const wps = override ?? (a.folded ? [] : this.waypointsOf(a.id));
    const pts = arcPolyline(kindOf(s), s, kindOf(t), t, wps);
    const tip = pts[pts.length - 1];
    const prev = pts[pts.length - 2];
    const len = Math.hypot(tip.x - prev.x, tip.y - prev.y) || 1;
    const ux = (tip.x - prev.x) / len;
    const uy = (tip.y - prev.y) / len;
    const f = (v) => v.toFixed(1);
    let body = pts.map((p, i) => `${i ? 'L' : 'M'}${f(p.x)} ${f(p.y)}`).join(' ');
    let head;
    if (a.kind === 'inhibitor') {
      const r = 4;
      const cx = tip.x - ux * r;
      const cy = tip.y - uy * r;
      const end = pts.length - 1;
      body = pts.slice(0, end).map((p, i) => `${i ? 'L' : 'M'}${f(p.x)} ${f(p.y)}`).join(' ') + ` L${f(cx - ux * r)} ${f(cy - uy * r)}`;
      head = ` M${f(cx - r)} ${f(cy)} a${r} ${r} 0 1 0 ${2 * r} 0 a${r} ${r} 0 1 0 ${-2 * r} 0`;
    } else {
      const back = 9;
      const side = 4.5;
      const bx = tip.x - ux * back;
      const by = tip.y - uy * back;
      head = ` M${f(bx - uy * side)} ${f(by + ux * side)} L${f(tip.x)} ${f(tip.y)} L${f(bx + uy * side)} ${f(by - ux * side)}`;
    }
    rec.line.setAttribute('d', body + head);
    rec.hit.setAttribute('d', body);
    rec.points = pts;
    if (a.weight > 1) {
      if (!rec.label) rec.label = el('text', { class: 'weight' }, rec.g);
      // layout.labels[arc id]: where the layout found room for the weight, from the middle of the arc.
      const at = weightAnchor(pts);
      const off = this.doc.layout.labels[a.id] ?? WEIGHT_OFFSET;
      rec.label.setAttribute('x', f(at.x + off.x));
      rec.label.setAttribute('y', f(at.y + off.y));
      rec.label.textContent = String(a.weight);
    } else if (rec.label) {
      rec.label.remove();
      rec.label = null;
    }
  }

  /** Redraw the given elements after a command (ids of nodes and arcs; '*' = all). */
  update(doc, graph, changed) {
    this.doc = doc;
    this.index(doc);
    if (changed.has('*') || graph.nodes.length !== this.graph?.nodes.length || graph.arcs.length !== this.graph?.arcs.length) {
      this.render(doc, graph, this.marking);
      return;
    }
    const nodeIds = new Set(graph.nodes.map((n) => n.id));
    const arcIds = new Set(graph.arcs.map((a) => a.id));
    for (const id of this.nodes.keys()) if (!nodeIds.has(id)) return this.render(doc, graph, this.marking);
    for (const id of this.arcs.keys()) if (!arcIds.has(id)) return this.render(doc, graph, this.marking);
    this.graph = graph;
    const byId = new Map(graph.nodes.map((n) => [n.id, n]));
    const arcById = new Map(graph.arcs.map((a) => [a.id, a]));
    const touchedArcs = new Set();
    for (const id of changed) {
      const n = byId.get(id);
      if (n) {
        const old = this.nodes.get(id);
        const cls = old.g.getAttribute('class');
        const fresh = this.makeNode(n);
        for (const c of ['selected', 'enabled', 'highlight', 'running', 'breakpoint', 'conflict'])
          if (cls.split(' ').includes(c)) fresh.classList.add(c);
        old.g.replaceWith(fresh);
        old.tokensG?.remove();
        const mark = this.gameMarks.get(id);
        if (mark) this.placeGameMark(mark, this.nodes.get(id));
        for (const a of this.arcsByNode.get(id) ?? []) touchedArcs.add(a);
      }
      if (arcById.has(id)) touchedArcs.add(id);
    }
    for (const id of touchedArcs) {
      const rec = this.arcs.get(id);
      if (!rec) continue;
      const a = arcById.get(id);
      rec.arc = a;
      rec.g.setAttribute('class', `arc ${a.kind}${a.folded ? ' folded' : ''}${rec.g.classList.contains('selected') ? ' selected' : ''}`);
      this.layoutArc(rec);
    }
  }

  /** Drag preview: move nodes by (dx, dy) without touching the document. */
  previewMove(ids, origins, dx, dy) {
    if (!this.dragging) this.beginDrag(ids);
    const arcs = new Set();
    for (const id of ids) {
      const rec = this.nodes.get(id);
      if (!rec) continue;
      const o = origins.get(id);
      this.placeNode(id, rec, o.x + dx, o.y + dy);
      for (const a of this.arcsByNode.get(id) ?? []) arcs.add(a);
    }
    const moved = new Set(ids);
    for (const id of arcs) {
      const rec = this.arcs.get(id);
      const wps = this.waypointsOf(id);
      const both = moved.has(rec.arc.source) && moved.has(rec.arc.target);
      this.layoutArc(rec, both ? wps.map((p) => ({ x: p.x + dx, y: p.y + dy })) : null);
    }
  }

  /** Move one drawn node (its parts, token dots and token-game mark) to (x, y). */
  placeNode(id, rec, x, y) {
    rec.x = x;
    rec.y = y;
    rec.g.setAttribute('data-x', x);
    rec.g.setAttribute('data-y', y);
    for (const p of rec.parts) placePart(p, x, y);
    if (rec.tokensG) {
      const n = this.tokens.get(id);
      this.tokens.delete(id);
      this.drawTokens(id, n);
    }
    const mark = this.gameMarks.get(id);
    if (mark) this.placeGameMark(mark, rec);
  }

  beginDrag(ids) {
    const arcs = new Set();
    for (const id of ids) for (const a of this.arcsByNode.get(id) ?? []) arcs.add(a);
    for (const id of ids) {
      const rec = this.nodes.get(id);
      if (rec) this.dragNodes.appendChild(rec.g);
    }
    for (const id of ids) {
      const rec = this.nodes.get(id);
      if (rec?.tokensG) this.dragNodes.appendChild(rec.tokensG);
    }
    for (const a of arcs) this.dragArcs.appendChild(this.arcs.get(a).g);
    this.dragging = { ids: [...ids], arcs: [...arcs] };
  }

  /** Put dragged elements back into their layers (after the move command, or a cancelled drag). */
  endDrag() {
    if (!this.dragging) return;
    const nodes = document.createDocumentFragment();
    const tokens = document.createDocumentFragment();
    for (const id of this.dragging.ids) {
      const rec = this.nodes.get(id);
      if (rec) nodes.appendChild(rec.g);
      if (rec?.tokensG) tokens.appendChild(rec.tokensG);
    }
    this.tokenLayer.appendChild(tokens);
    const arcs = document.createDocumentFragment();
    for (const id of this.dragging.arcs) {
      const rec = this.arcs.get(id);
      if (rec) arcs.appendChild(rec.g);
    }
    this.nodeLayer.appendChild(nodes);
    this.arcLayer.appendChild(arcs);
    this.dragging = null;
  }

  /** Label drag preview: the label at offset {x, y} from its node, the document untouched. */
  previewLabel(id, offset) {
    const rec = this.nodes.get(id);
    if (!rec) return;
    rec.labelPart.dx = offset.x;
    rec.labelPart.dy = offset.y;
    placePart(rec.labelPart, rec.x, rec.y);
  }

  previewWaypoints(arcId, points) {
    const rec = this.arcs.get(arcId);
    if (rec) this.layoutArc(rec, points);
  }

  /** Show a marking (monitor, witness replay); null = the document's initial marking. */
  setMarking(marking) {
    this.marking = marking;
    for (const [id, rec] of this.nodes) {
      if (rec.kind === 'place') this.drawTokens(id, this.tokensOf(id));
      else if (rec.kind === 'macro') this.drawTokens(id, this.macroTokens(rec.members));
    }
  }

  /** Apply only the places whose count differs (fast path for live updates). */
  patchMarking(marking) {
    this.marking = marking;
    for (const [id, rec] of this.nodes) {
      if (rec.kind === 'transition') continue;
      const n = rec.kind === 'macro' ? this.macroTokens(rec.members, (m) => marking[m] ?? 0) : (marking[id] ?? 0);
      if (this.tokens.get(id) !== n) this.drawTokens(id, n);
    }
  }

  /**
   * The token game's verdict on transitions: data-enabled="true|false" on
   * each transition and a mark over the enabled ones in the game layer,
   * written only where it changed. `flags` maps transition ids to booleans;
   * null removes the attribute from every transition (the game left).
   */
  setEnabledFlags(flags) {
    if (flags === null) {
      for (const rec of this.nodes.values()) if (rec.kind === 'transition' && rec.g.hasAttribute('data-enabled')) rec.g.removeAttribute('data-enabled');
      this.gameLayer.textContent = '';
      this.gameMarks.clear();
      return;
    }
    for (const [id, on] of flags) {
      const rec = this.nodes.get(id);
      if (!rec) continue;
      const v = on ? 'true' : 'false';
      if (rec.g.getAttribute('data-enabled') !== v) rec.g.setAttribute('data-enabled', v); // no style reads it: no restyle
      const mark = this.gameMarks.get(id);
      if (on && !mark) {
        const m = el('rect', { class: 'game-enabled', 'data-transition': id, width: GAME_MARK_W, height: GAME_MARK_H, rx: 2 }, this.gameLayer);
        this.placeGameMark(m, rec);
        this.gameMarks.set(id, m);
      } else if (!on && mark) {
        mark.remove();
        this.gameMarks.delete(id);
      }
    }
  }

  placeGameMark(mark, rec) {
    mark.setAttribute('x', rec.x - GAME_MARK_W / 2);
    mark.setAttribute('y', rec.y - GAME_MARK_H / 2);
  }

  /** Set class `cls` on exactly the elements in ids (nodes and arcs). */
  markSet(cls, ids) {
    const want = ids instanceof Set ? ids : new Set(ids);
    for (const e of this.svg.querySelectorAll(`.${cls}`)) if (!want.has(e.getAttribute('data-id'))) e.classList.remove(cls);
    for (const id of want) {
      const rec = this.nodes.get(id) ?? this.arcs.get(id);
      if (rec) rec.g.classList.add(cls);
    }
  }

  /**
   * Show a firing: copies of the transition and its arcs, highlighted, in the
   * small top layer for `ms`. The originals are left alone, so the big layers
   * are not repainted for an animation (at most 20 flashes at a time).
   */
  flash(ids, cls = 'firing', ms = 350) {
    for (const id of ids) {
      if (this.flashLayer.childElementCount >= 20) break;
      const rec = this.nodes.get(id);
      if (!rec) continue;
      const g = el('g', { class: `flash ${cls}`, 'data-flash': id }, this.flashLayer);
      for (const a of this.arcsByNode.get(id) ?? []) {
        const ar = this.arcs.get(a);
        if (ar) g.appendChild(el('path', { class: 'line', d: ar.line.getAttribute('d') }));
      }
      const copy = el('g', { class: `node ${rec.kind}` }, g);
      const shape = rec.g.querySelector('.shape');
      if (shape) copy.appendChild(shape.cloneNode(false));
      setTimeout(() => g.remove(), ms);
    }
  }

  /** Small text badges next to nodes ({id: text}), e.g. the running action and its task server. */
  setBadges(badges) {
    const key = JSON.stringify(badges);
    if (key === this.badgeKey) return; // an unchanged overlay is not rewritten (no repaint)
    this.badgeKey = key;
    this.overlay.textContent = '';
    for (const [id, text] of Object.entries(badges)) {
      const rec = this.nodes.get(id);
      if (!rec) continue;
      const t = el('text', { class: 'badge', x: rec.x + PLACE_RADIUS + 4, y: rec.y - PLACE_RADIUS }, this.overlay);
      t.textContent = text;
    }
  }

  /** Arc waypoint handles of one selected arc (or none). */
  showHandles(arcId) {
    this.handleLayer.textContent = '';
    if (!arcId) return;
    const rec = this.arcs.get(arcId);
    if (!rec) return;
    this.waypointsOf(arcId).forEach((p, i) => {
      el('circle', { class: 'handle', cx: p.x, cy: p.y, r: 5, 'data-arc': arcId, 'data-index': i }, this.handleLayer);
    });
  }

  /** The line drawn while an arc is being created (null hides it). */
  setGhost(points) {
    if (!points) this.ghost.setAttribute('d', '');
    else this.ghost.setAttribute('d', points.map((p, i) => `${i ? 'L' : 'M'}${p.x} ${p.y}`).join(' '));
  }

  /** The rubber band rectangle (null hides it). */
  setBand(r) {
    if (!r) {
      this.band.style.display = 'none';
      return;
    }
    this.band.style.display = '';
    this.band.setAttribute('x', r.minX);
    this.band.setAttribute('y', r.minY);
    this.band.setAttribute('width', r.maxX - r.minX);
    this.band.setAttribute('height', r.maxY - r.minY);
  }

  nodeAt(id) {
    return this.nodes.get(id) ?? null;
  }
}
