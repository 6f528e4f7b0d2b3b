// Automatic layout for nets that arrive without positions (PNML files from
// other tools, generated nets): a layered drawing after Sugiyama, Tagawa and
// Toda (1981), "Methods for visual understanding of hierarchical system
// structures": (1) break cycles by reversing DFS back edges, (2) assign
// layers by longest path from the sources, (3) order each layer by the
// barycentre of its neighbours in the previous layer (a few down/up sweeps),
// (4) place layers left to right. Deterministic: ties keep net order. DOM-free.

export const LAYER_GAP = 100;
export const ROW_GAP = 70;

/**
 * Positions {id: {x, y}} for every place and transition of doc.
 * Sources are nodes without input arcs, or, when every node is on a cycle,
 * the initially marked places (the natural start of a task).
 */
export function layeredLayout(doc, { origin = { x: 60, y: 60 }, sweeps = 4 } = {}) {
  const ids = [...doc.net.places.map((p) => p.id), ...doc.net.transitions.map((t) => t.id)];
  const index = new Map(ids.map((id, i) => [id, i]));
  const n = ids.length;
  const out = Array.from({ length: n }, () => []);
  const indeg = new Array(n).fill(0);
  for (const a of doc.net.arcs) {
    const s = index.get(a.source);
    const t = index.get(a.target);
    if (s === undefined || t === undefined) continue;
    out[s].push(t);
    indeg[t] += 1;
  }
  const marked = new Set(doc.net.places.filter((p) => p.initial_tokens > 0).map((p) => index.get(p.id)));
  // Roots: no inputs first, then marked places, then whatever is left (in net order).
  const roots = [];
  for (let i = 0; i < n; i += 1) if (indeg[i] === 0) roots.push(i);
  for (const i of marked) if (indeg[i] !== 0) roots.push(i);
  for (let i = 0; i < n; i += 1) roots.push(i);

  // (1) iterative DFS; an edge to a node on the stack is a back edge.
  const state = new Uint8Array(n); // 0 new, 1 on stack, 2 done
  const forward = Array.from({ length: n }, () => []);
  const order = []; // reverse post-order = a topological order of the forward edges
  for (const r of roots) {
    if (state[r]) continue;
    const stack = [[r, 0]];
    state[r] = 1;
    while (stack.length) {
      const top = stack[stack.length - 1];
      const [v, k] = top;
      if (k < out[v].length) {
        top[1] += 1;
        const w = out[v][k];
        if (state[w] === 0) {
          forward[v].push(w);
          state[w] = 1;
          stack.push([w, 0]);
        } else if (state[w] === 2) forward[v].push(w);
        // state 1: a back edge, dropped for layering
      } else {
        state[v] = 2;
        order.push(v);
        stack.pop();
      }
    }
  }
  order.reverse();

  // (2) longest-path layers along the forward edges.
  const layer = new Int32Array(n);
  for (const v of order) for (const w of forward[v]) if (layer[w] < layer[v] + 1) layer[w] = layer[v] + 1;
  const layers = [];
  for (let i = 0; i < n; i += 1) (layers[layer[i]] ??= []).push(i);

  // (3) barycentre ordering, alternating directions.
  const preds = Array.from({ length: n }, () => []);
  for (let v = 0; v < n; v += 1) for (const w of forward[v]) preds[w].push(v);
  const pos = new Float64Array(n);
  for (const L of layers) if (L) L.forEach((v, i) => (pos[v] = i));
  for (let s = 0; s < sweeps; s += 1) {
    const down = s % 2 === 0;
    const seq = down ? layers.keys() : [...layers.keys()].reverse();
    for (const li of seq) {
      const L = layers[li];
      if (!L) continue;
      const bary = new Map();
      for (const v of L) {
        const nb = down ? preds[v] : forward[v];
        bary.set(v, nb.length ? nb.reduce((acc, u) => acc + pos[u], 0) / nb.length : pos[v]);
      }
      L.sort((a, b) => bary.get(a) - bary.get(b) || pos[a] - pos[b]);
      L.forEach((v, i) => (pos[v] = i));
    }
  }

  // (4) coordinates: layers are columns, centred vertically on the tallest.
  const tallest = Math.max(1, ...layers.map((L) => (L ? L.length : 0)));
  const positions = {};
  layers.forEach((L, li) => {
    if (!L) return;
    const offset = ((tallest - L.length) * ROW_GAP) / 2;
    L.forEach((v, i) => {
      positions[ids[v]] = { x: origin.x + li * LAYER_GAP, y: origin.y + offset + i * ROW_GAP };
    });
  });
  return positions;
}
