// Positions for drawing a reachability graph: one row per BFS depth (the
// service numbers markings breadth first, so a node's depth is its distance
// from m0), nodes of a row in the order of their parents' columns, so the
// shortest-path tree reads top-down with few crossings (a barycentre pass
// as in Sugiyama et al. 1981, step 3). DOM-free.

/**
 * @param {{nodes: Array<{id: number, depth: number, parent: number|null}>}} graph
 * @returns {{pos: Map<number, {col: number, row: number}>, columns: number, rows: number}}
 */
export function graphRows(graph) {
  const rows = [];
  for (const n of graph.nodes) (rows[n.depth] ??= []).push(n);
  const col = new Map();
  let columns = 0;
  rows.forEach((row, depth) => {
    if (!row) return;
    if (depth > 0) row.sort((a, b) => (col.get(a.parent) ?? 0) - (col.get(b.parent) ?? 0) || a.id - b.id);
    row.forEach((n, i) => col.set(n.id, i));
    columns = Math.max(columns, row.length);
  });
  // Centre each row under the widest one.
  const pos = new Map();
  rows.forEach((row, depth) => {
    if (!row) return;
    const offset = (columns - row.length) / 2;
    row.forEach((n, i) => pos.set(n.id, { col: offset + i, row: depth }));
  });
  return { pos, columns, rows: rows.length };
}

/** The firing sequence from m0 to node `id` along the BFS parents (a shortest one). */
export function pathTo(graph, id) {
  const byId = new Map(graph.nodes.map((n) => [n.id, n]));
  const trace = [];
  let n = byId.get(id);
  while (n && n.parent !== null && n.parent !== undefined) {
    trace.push(n.via);
    n = byId.get(n.parent);
  }
  return trace.reverse();
}

/** A marking as `place:count` items in place order, unmarked places left out ("" for the empty marking). */
export function markingKey(marking, placeOrder) {
  return placeOrder.filter((p) => marking[p]).map((p) => `${p}:${marking[p]}`).join(' ');
}
