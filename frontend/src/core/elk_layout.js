// Automatic layout by the Eclipse Layout Kernel (ELK, layered algorithm:
// Sugiyama-style layers with crossing minimisation, network-simplex node
// placement and orthogonal edge routing around the nodes; Schulze, Spönemann
// and von Hanxleden 2014), vendored as elkjs 0.13.0 in frontend/vendor/elkjs.
// The net becomes an ELK graph (places and transitions with their sizes and
// their labels, arcs as edges); ELK's result becomes node positions, arc
// waypoints (the bend points) and label offsets, applied as one command
// (nodes.position), i.e. one undo step. Long nets are wrapped into several
// rows of layers so the drawing keeps near the viewport's aspect ratio.
// DOM-free: the ELK constructor is passed in (the browser loads the bundle
// with a script tag, node with require).

import { PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from './geometry.js';

export const ELK_VERSION = '0.13.0';
const LABEL_H = 14;
const LABEL_GAP = 3;
/** Nets above this many nodes are laid out with the quicker settings. */
export const FAST_NODES = 80;

/** A text width estimate (px) for 11 px labels when the page cannot measure. */
export function estimateWidth(text) {
  return Math.ceil(String(text).length * 6.6) + 4;
}

/** The label the canvas shows for a node: its name, else its id. */
function labelOf(node) {
  return node.name || node.id;
}

/**
 * The ELK graph of doc's net.
 *
 * @param {object} doc the net document
 * @param {{aspect?: number, measure?: (text: string) => number, direction?: string, fast?: boolean}} opts
 *   the viewport's width/height, a label width measure, the layers' direction
 *   (RIGHT or DOWN), and whether to trade crossing minimisation for speed
 *   (by default above FAST_NODES nodes)
 */
export function elkGraph(doc, { aspect = 16 / 9, measure = estimateWidth, direction = 'RIGHT', fast = null } = {}) {
  const node = (n, kind) => {
    const w = kind === 'place' ? 2 * PLACE_RADIUS : Math.max(TRANSITION_W, 12);
    const hgt = kind === 'place' ? 2 * PLACE_RADIUS : TRANSITION_H;
    const text = labelOf(n);
    return {
      id: n.id,
      width: w,
      height: hgt,
      labels: [{ text, width: measure(text), height: LABEL_H }],
      layoutOptions: { 'elk.nodeLabels.placement': 'OUTSIDE V_BOTTOM H_CENTER', 'elk.portConstraints': 'FREE' },
    };
  };
  const ids = new Set([...doc.net.places, ...doc.net.transitions].map((n) => n.id));
  const quick = fast ?? ids.size > FAST_NODES;
  return {
    id: 'net',
    layoutOptions: {
      'elk.algorithm': 'layered',
      'elk.direction': direction,
      'elk.edgeRouting': 'ORTHOGONAL',
      // Network simplex places nodes best (straight chains) but is the slowest step on big nets.
      'elk.layered.nodePlacement.strategy': quick ? 'BRANDES_KOEPF' : 'NETWORK_SIMPLEX',
      'elk.layered.thoroughness': quick ? '1' : '7',
      'elk.layered.crossingMinimization.strategy': 'LAYER_SWEEP',
      'elk.layered.cycleBreaking.strategy': 'GREEDY',
      'elk.spacing.nodeNode': '30',
      'elk.layered.spacing.nodeNodeBetweenLayers': '40',
      'elk.spacing.edgeNode': '14',
      'elk.spacing.edgeEdge': '8',
      'elk.spacing.labelNode': String(LABEL_GAP),
      'elk.nodeSize.constraints': 'NODE_LABELS',
      'elk.nodeLabels.placement': 'OUTSIDE V_BOTTOM H_CENTER',
      // A long chain of layers is cut into rows that stack, towards the viewport's shape.
      'elk.layered.wrapping.strategy': 'MULTI_EDGE',
      'elk.aspectRatio': String(aspect),
      'elk.separateConnectedComponents': 'true',
      'elk.spacing.componentComponent': '40',
      'elk.randomSeed': '1',
    },
    children: [...doc.net.places.map((p) => node(p, 'place')), ...doc.net.transitions.map((t) => node(t, 'transition'))],
    edges: doc.net.arcs.filter((a) => ids.has(a.source) && ids.has(a.target)).map((a) => ({ id: a.id, sources: [a.source], targets: [a.target] })),
  };
}

/**
 * Positions (centres), waypoints and label offsets from ELK's laid-out graph.
 *
 * @returns {{positions: object, waypoints: object, labels: object, box: {width: number, height: number}}}
 */
export function fromElk(result, origin = { x: 60, y: 60 }) {
  const positions = {};
  const labels = {};
  const waypoints = {};
  const ox = origin.x;
  const oy = origin.y;
  for (const c of result.children ?? []) {
    const cx = c.x + c.width / 2;
    const cy = c.y + c.height / 2;
    positions[c.id] = { x: Math.round(ox + cx), y: Math.round(oy + cy) };
    const l = c.labels?.[0];
    // The canvas draws a label centred on x with its baseline at y (11 px text).
    if (l && Number.isFinite(l.x)) labels[c.id] = { x: Math.round(l.x + l.width / 2 - c.width / 2), y: Math.round(l.y + l.height - 3 - c.height / 2) };
  }
  for (const e of result.edges ?? []) {
    const pts = [];
    for (const s of e.sections ?? []) for (const b of s.bendPoints ?? []) pts.push({ x: Math.round(ox + b.x), y: Math.round(oy + b.y) });
    if (pts.length) waypoints[e.id] = pts;
  }
  return { positions, waypoints, labels, box: { width: result.width ?? 0, height: result.height ?? 0 } };
}

/** Lay out doc with an ELK instance (new ELK() of elk.bundled.js); resolves to fromElk's answer. */
export async function elkLayout(elk, doc, opts = {}) {
  const result = await elk.layout(elkGraph(doc, opts));
  return fromElk(result, opts.origin);
}
