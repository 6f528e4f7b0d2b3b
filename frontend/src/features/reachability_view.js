// The reachability graph drawn in the analysis panel: one circle per
// marking (data-marking = its marked places), m0, dead markings, home
// markings and terminal strongly connected components marked, edges
// labelled with transition names. A click on a node reports it to the panel,
// which paints the marking on the canvas and offers the shortest firing
// sequence from m0 for replay.

import { graphRows, markingKey } from '../core/graph_layout.js';
import { textWidth } from './chart_view.js';

const NS = 'http://www.w3.org/2000/svg';
const R = 11;

function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  parent?.appendChild(e);
  return e;
}

/**
 * @param {object} graph the service's ReachabilityGraph
 * @param {string[]} placeOrder place ids in the net's order (for data-marking)
 * @param {(node: object, g: SVGGElement) => void} onNode called on a click
 */
export function reachabilitySvg(graph, placeOrder, onNode) {
  const { pos, columns, rows } = graphRows(graph);
  const measure = textWidth(9) ?? ((t) => t.length * 9 * 0.62);
  const longest = Math.max(0, ...Object.values(graph.transitions).map(measure));
  const dx = Math.max(48, Math.ceil(longest) + 12);
  const dy = 70;
  const at = (id) => {
    const p = pos.get(id);
    return { x: 30 + p.col * dx, y: 24 + p.row * dy };
  };
  const svg = el('svg', { class: 'rg', 'data-testid': 'reachability-graph', width: Math.max(200, columns * dx + 40), height: rows * dy + 20 });
  el('defs', {}, svg).innerHTML = '<marker id="rg-head" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" orient="auto-start-reverse"><path d="M0 0 L10 5 L0 10 z" class="rg-head"/></marker>';
  const edges = el('g', { class: 'rg-edges' }, svg);
  for (const e of graph.edges) {
    const a = at(e.source);
    const b = at(e.target);
    const g = el('g', { class: 'rg-edge', 'data-source': e.source, 'data-target': e.target, 'data-transition': e.transition }, edges);
    let d;
    let mid;
    if (e.source === e.target) {
      d = `M${a.x - 6} ${a.y - R + 2} C${a.x - 26} ${a.y - 44} ${a.x + 26} ${a.y - 44} ${a.x + 6} ${a.y - R + 2}`;
      mid = { x: a.x, y: a.y - 36 };
    } else {
      const len = Math.hypot(b.x - a.x, b.y - a.y) || 1;
      const ux = (b.x - a.x) / len;
      const uy = (b.y - a.y) / len;
      const s = { x: a.x + ux * R, y: a.y + uy * R };
      const t = { x: b.x - ux * R, y: b.y - uy * R };
      // Edges that do not go one row down (back, sideways, long) bend, so the two directions of a pair do not overlap.
      const bend = pos.get(e.target).row === pos.get(e.source).row + 1 ? 0 : 0.25 * len;
      const c = { x: (s.x + t.x) / 2 - uy * bend, y: (s.y + t.y) / 2 + ux * bend };
      d = `M${s.x.toFixed(1)} ${s.y.toFixed(1)} Q${c.x.toFixed(1)} ${c.y.toFixed(1)} ${t.x.toFixed(1)} ${t.y.toFixed(1)}`;
      mid = { x: (s.x + 2 * c.x + t.x) / 4, y: (s.y + 2 * c.y + t.y) / 4 };
    }
    el('path', { d, class: 'rg-line', 'marker-end': 'url(#rg-head)' }, g);
    el('title', {}, g).textContent = `transition id ${e.transition}`;
    const label = el('text', { x: mid.x.toFixed(1), y: (mid.y - 3).toFixed(1), class: 'rg-via', 'text-anchor': 'middle' }, g);
    label.textContent = e.name;
  }
  for (const n of graph.nodes) {
    const p = at(n.id);
    const cls = ['rg-node', n.initial ? 'initial' : null, n.dead ? 'dead' : null, n.home ? 'home' : null, n.terminal_scc !== null ? 'terminal' : null].filter(Boolean).join(' ');
    const g = el('g', {
      class: cls,
      'data-testid': `rg-node-${n.id}`,
      'data-node': n.id,
      'data-marking': markingKey(n.marking, placeOrder),
      'data-initial': String(n.initial),
      'data-dead': String(n.dead),
      'data-home': String(n.home),
      'data-terminal-scc': n.terminal_scc === null ? '' : String(n.terminal_scc),
      transform: `translate(${p.x} ${p.y})`,
    }, svg);
    el('circle', { r: R }, g);
    if (n.home) el('circle', { r: R - 3, class: 'inner' }, g);
    el('text', { y: 4, 'text-anchor': 'middle' }, g).textContent = String(n.id);
    const marks = [n.initial ? 'm0' : null, n.dead ? 'dead' : null, n.home ? 'home' : null, n.terminal_scc !== null ? `terminal SCC ${n.terminal_scc}` : null].filter(Boolean);
    el('title', {}, g).textContent = `M${n.id}${marks.length ? ` (${marks.join(', ')})` : ''}: ${Object.entries(n.marking).map(([k, v]) => `${graph.places[k] ?? k}:${v}`).join(' ') || 'empty'}`;
    g.addEventListener('click', () => onNode(n, g));
  }
  return svg;
}
