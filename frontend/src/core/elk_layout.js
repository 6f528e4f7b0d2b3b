// Automatic layout by the Eclipse Layout Kernel (ELK, layered algorithm:
// Sugiyama-style layers with crossing minimisation, node placement and
// orthogonal edge routing around the nodes; Schulze, Spönemann and von
// Hanxleden 2014), vendored as elkjs 0.13.0 in frontend/vendor/elkjs.
// The net becomes an ELK graph (places and transitions with their sizes and
// their labels, arcs as edges); ELK's result becomes node positions, arc
// waypoints (the bend points) and label offsets, the arcs' weights are then
// written at free spots beside their arcs (core/label_place.js), and all is
// applied as one command (nodes.position), i.e. one undo step.
//
// Towards the viewport's aspect ratio with ELK's own means: the layers run
// top-down and a long chain of them is wrapped into several columns
// (elk.layered.wrapping with elk.aspectRatio); a net whose layers are wide
// (many nodes side by side, as in a ring of philosophers) has each layer
// unzipped into sublayers (elk.layered.layerUnzipping); a result still
// outside the tolerance is laid out the other way and the closer one kept.
// DOM-free: the ELK constructor is passed in (the browser loads the bundle
// with a script tag, node with require).

import { labelOffset, PLACE_RADIUS, TRANSITION_H, TRANSITION_W } from './geometry.js';
import { placeWeights } from './label_place.js';

export const ELK_VERSION = '0.13.0';
const LABEL_H = 14;
const LABEL_GAP = 3;
/** Nets above this many nodes and arcs together are laid out with the quicker settings. */
export const FAST_ELEMENTS = 200;
/** The target: a drawing within this factor of the viewport's aspect ratio (a first drawing further off is laid out again). */
export const ASPECT_TOLERANCE = 3;
/**
 * Above this estimated width/height per viewport aspect (top-down, before
 * unzipping) the first try unzips the layers; below it unzipping is left
 * for a retry (it costs about half a layout more, and on some nets, e.g.
 * TokenRing-PT-005, elkjs 0.13 then lets nodes overlap).
 */
const WIDE_ESTIMATE = 8;

/** A text width estimate (px) for 11 px labels when the page cannot measure. */
export function estimateWidth(text) {
  return Math.ceil(String(text).length * 6.6) + 4;
}

/** The label the canvas shows for a node: its name, else its id. */
function labelOf(node) {
  return node.name || node.id;
}

/**
 * The layer profile of the net as ELK's default first two phases would find
 * it, cheaply: cycles broken by the greedy heuristic of Eades, Lin and Smyth
 * (1993; sinks to the back, sources to the front, else the node of largest
 * out- minus in-degree), then longest-path layering of the acyclic rest.
 *
 * @returns {{layers: number, widest: number}}
 */
export function layerProfile(doc) {
  const ids = [...doc.net.places, ...doc.net.transitions].map((n) => n.id);
  const index = new Map(ids.map((id, i) => [id, i]));
  const n = ids.length;
  const out = ids.map(() => []);
  const inn = ids.map(() => []);
  for (const a of doc.net.arcs) {
    const s = index.get(a.source);
    const t = index.get(a.target);
    if (s === undefined || t === undefined || s === t) continue;
    out[s].push(t);
    inn[t].push(s);
  }
  const indeg = inn.map((x) => x.length);
  const outdeg = out.map((x) => x.length);
  const gone = new Uint8Array(n);
  const front = [];
  const back = [];
  const remove = (v) => {
    gone[v] = 1;
    for (const w of out[v]) indeg[w] -= 1;
    for (const w of inn[v]) outdeg[w] -= 1;
  };
  let left = n;
  while (left > 0) {
    let moved = true;
    while (moved) {
      moved = false;
      for (let v = 0; v < n; v += 1) {
        if (gone[v]) continue;
        if (outdeg[v] === 0) back.push(v);
        else if (indeg[v] === 0) front.push(v);
        else continue;
        remove(v);
        left -= 1;
        moved = true;
      }
    }
    if (left === 0) break;
    let best = -1;
    let bestD = -Infinity;
    for (let v = 0; v < n; v += 1) if (!gone[v] && outdeg[v] - indeg[v] > bestD) [best, bestD] = [v, outdeg[v] - indeg[v]];
    front.push(best);
    remove(best);
    left -= 1;
  }
  const seq = [...front, ...back.reverse()];
  const rank = new Int32Array(n);
  seq.forEach((v, i) => (rank[v] = i));
  const layer = new Int32Array(n);
  for (const v of seq) for (const w of out[v]) if (rank[w] > rank[v] && layer[w] < layer[v] + 1) layer[w] = layer[v] + 1;
  const counts = new Map();
  for (const l of layer) counts.set(l, (counts.get(l) ?? 0) + 1);
  return { layers: counts.size, widest: n ? Math.max(...counts.values()) : 0 };
}

/**
 * The ELK graph of doc's net.
 *
 * @param {object} doc the net document
 * @param {{aspect?: number, measure?: (text: string) => number, direction?: string, unzip?: number, fast?: boolean}} opts
 *   the viewport's width/height, a label width measure, the layers' direction
 *   (DOWN or RIGHT), into how many sublayers each layer is split (1: none),
 *   and whether to trade crossing minimisation for speed (by default above
 *   FAST_ELEMENTS nodes and arcs)
 */
export function elkGraph(doc, { aspect = 16 / 9, measure = estimateWidth, direction = 'DOWN', unzip = 1, fast = null } = {}) {
  const nodeOptions = { 'elk.nodeLabels.placement': 'OUTSIDE V_BOTTOM H_CENTER', 'elk.portConstraints': 'FREE' };
  if (unzip > 1) nodeOptions['elk.layered.layerUnzipping.layerSplit'] = String(unzip);
  const node = (n, kind) => {
    const text = labelOf(n);
    return {
      id: n.id,
      width: kind === 'place' ? 2 * PLACE_RADIUS : Math.max(TRANSITION_W, 12),
      height: kind === 'place' ? 2 * PLACE_RADIUS : TRANSITION_H,
      labels: [{ text, width: measure(text), height: LABEL_H }],
      layoutOptions: nodeOptions,
    };
  };
  const ids = new Set([...doc.net.places, ...doc.net.transitions].map((n) => n.id));
  const arcs = doc.net.arcs.filter((a) => ids.has(a.source) && ids.has(a.target));
  const quick = fast ?? ids.size + arcs.length > FAST_ELEMENTS;
  const options = {
    'elk.algorithm': 'layered',
    'elk.direction': direction,
    // Orthogonal: ELK's polyline routing (40 % quicker) lets arcs of NeoElection-PT-2 cross nodes.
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
    // A long chain of layers is cut into chunks that stand side by side, towards the viewport's shape.
    'elk.layered.wrapping.strategy': 'MULTI_EDGE',
    'elk.aspectRatio': String(aspect),
    'elk.separateConnectedComponents': 'true',
    'elk.spacing.componentComponent': '40',
    'elk.randomSeed': '1',
  };
  if (unzip > 1) {
    options['elk.layered.layerUnzipping.strategy'] = 'ALTERNATING';
    // Unzipped because too wide: wrapping (which only widens a top-down drawing) has nothing to do.
    options['elk.layered.wrapping.strategy'] = 'OFF';
  }
  return {
    id: 'net',
    layoutOptions: options,
    children: [...doc.net.places.map((p) => node(p, 'place')), ...doc.net.transitions.map((t) => node(t, 'transition'))],
    // Weights are not ELK edge labels: a label dummy in a wrapped graph breaks its edge's route (elkjs 0.13).
    edges: arcs.map((a) => ({ id: a.id, sources: [a.source], targets: [a.target] })),
  };
}

/**
 * Positions (centres), waypoints and label offsets from ELK's laid-out graph.
 * A label's offset is from its node's centre to the text's centre and baseline.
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
  const at = (p) => ({ x: Math.round(ox + p.x), y: Math.round(oy + p.y) });
  // Is b on the straight line from a through c (then the canvas draws it anyway)?
  const onLine = (a, b, c) => Math.abs((b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x)) <= 0.5 * Math.hypot(c.x - a.x, c.y - a.y);
  for (const e of result.edges ?? []) {
    const s = e.sections?.[0];
    if (!s) continue;
    const bends = (s.bendPoints ?? []).map(at);
    const from = positions[e.sources[0]];
    const to = positions[e.targets[0]];
    // ELK lets an arc leave and enter a node off its centre (several arcs at one side); the canvas
    // draws from centre to centre, so where that would bend the route, the end points become waypoints.
    const start = at(s.startPoint);
    const end = at(s.endPoint);
    const pts = [...bends];
    if (from && !onLine(from, start, pts[0] ?? end)) pts.unshift(start);
    if (to && !onLine(pts[pts.length - 1] ?? start, end, to)) pts.push(end);
    if (pts.length) waypoints[e.id] = pts;
  }
  return { positions, waypoints, labels, box: { width: result.width ?? 0, height: result.height ?? 0 } };
}

/**
 * Lay out doc once with an ELK instance (new ELK() of elk.bundled.js); resolves
 * to fromElk's answer with the weights' offsets (keyed by arc id) among the labels.
 */
export async function elkLayout(elk, doc, opts = {}) {
  const laid = fromElk(await elk.layout(elkGraph(doc, opts)), opts.origin);
  Object.assign(laid.labels, placeWeights(doc, laid, opts.measure ?? estimateWidth, labelOffset));
  return laid;
}

/** How far (as a factor) a laid-out drawing's aspect ratio is from `aspect`. */
export function aspectMiss(laid, aspect) {
  const r = (laid.box.width || 1) / (laid.box.height || 1) / aspect;
  return r >= 1 ? r : 1 / r;
}

/**
 * Lay out doc near the viewport's aspect ratio: top-down, the layers unzipped
 * when the layer profile says they are wide; when the result misses the
 * tolerance, the other remedy (unzipping on or off, or left-to-right for a
 * drawing that came out too tall) is tried too and the closer drawing kept.
 *
 * @param {{aspect: number, measure?: Function, origin?: object}} opts
 */
export async function layoutNet(elk, doc, opts) {
  const { aspect } = opts;
  const measure = opts.measure ?? estimateWidth;
  const all = [...doc.net.places, ...doc.net.transitions];
  const { layers, widest } = layerProfile(doc);
  const meanWidth = all.reduce((s, n) => s + Math.max(2 * PLACE_RADIUS, measure(labelOf(n))), 0) / Math.max(all.length, 1);
  // Top-down: a layer's nodes stand side by side, the layers one below the other.
  const estimate = (widest * (meanWidth + 30)) / Math.max(layers * (TRANSITION_H + LABEL_H + LABEL_GAP + 40), 1);
  const wide = estimate / aspect > WIDE_ESTIMATE;
  let best = await elkLayout(elk, doc, { ...opts, measure, direction: 'DOWN', unzip: wide ? 2 : 1 });
  if (aspectMiss(best, aspect) <= ASPECT_TOLERANCE) return best;
  const tooWide = best.box.width / best.box.height > aspect;
  // Too wide: (more) sublayers per layer; too tall: layers left to right, wrapped into rows.
  const other = tooWide ? { direction: 'DOWN', unzip: wide ? 3 : 2 } : { direction: 'RIGHT', unzip: 1 };
  const second = await elkLayout(elk, doc, { ...opts, measure, ...other });
  if (aspectMiss(second, aspect) < aspectMiss(best, aspect)) best = second;
  return best;
}
