// What the canvas shows of a net: error-recovery branches hidden ("to avoid
// a cumbersome task representation, the error recovery branches may be
// hidden in the graphical display", paper II.B) and concurrent branches
// folded into macro-places (paper II.C and Fig. 1 b: the branches between a
// fork t1 and a join t4 become one macro-place between them). Both are views:
// the document is unchanged (hiding uses its interpretation.hidden list).
// DOM-free.

import { findTask } from './model.js';

function adjacency(doc) {
  const succ = new Map();
  const pred = new Map();
  const add = (m, a, b) => {
    if (!m.has(a)) m.set(a, []);
    m.get(a).push(b);
  };
  for (const a of doc.net.arcs) {
    add(succ, a.source, a.target);
    add(pred, a.target, a.source);
  }
  return { succ, pred };
}

function closure(starts, next, blocked) {
  const seen = new Set();
  const stack = [...starts];
  while (stack.length) {
    const v = stack.pop();
    if (seen.has(v) || blocked.has(v)) continue;
    seen.add(v);
    for (const w of next.get(v) ?? []) stack.push(w);
  }
  return seen;
}

/**
 * The error-recovery branches of a net: every node reached from an error or
 * failure exit of a primitive task (paper II.B) without passing through the
 * normal flow. The normal flow is what the initially marked places reach
 * when no error or failure exit fires.
 *
 * @returns {string[]} node ids, exits included, in net order.
 */
export function errorBranches(doc) {
  const exits = new Set();
  for (const task of doc.interpretation.primitive_tasks) {
    for (const t of task.error_transitions) exits.add(t);
    for (const t of task.failure_transitions) exits.add(t);
  }
  if (exits.size === 0) return [];
  const { succ } = adjacency(doc);
  const marked = doc.net.places.filter((p) => p.initial_tokens > 0).map((p) => p.id);
  const inputs = new Set(doc.net.arcs.map((a) => a.target));
  const sources = [...doc.net.places, ...doc.net.transitions].filter((n) => !inputs.has(n.id)).map((n) => n.id);
  const normal = closure([...marked, ...sources], succ, exits);
  const branch = closure([...exits], succ, normal);
  return [...doc.net.places, ...doc.net.transitions].map((n) => n.id).filter((id) => branch.has(id));
}

/**
 * The nodes strictly between a fork and a join transition: reached forward
 * from the fork without passing the join and backward from the join
 * without passing the fork. These are the concurrent branches that one
 * macro-place stands for.
 */
export function concurrentRegion(doc, fork, join) {
  const { succ, pred } = adjacency(doc);
  const fwd = closure(succ.get(fork) ?? [], succ, new Set([fork, join]));
  const bwd = closure(pred.get(join) ?? [], pred, new Set([fork, join]));
  return [...doc.net.places, ...doc.net.transitions].map((n) => n.id).filter((id) => fwd.has(id) && bwd.has(id));
}

/** A fold over the given members: its macro node id and where to draw it (the centroid). */
export function makeFold(doc, members, id = null) {
  const pts = members.map((m) => doc.layout.nodes[m]).filter(Boolean);
  const x = pts.length ? pts.reduce((s, p) => s + p.x, 0) / pts.length : 0;
  const y = pts.length ? pts.reduce((s, p) => s + p.y, 0) / pts.length : 0;
  return { id: id ?? `macro(${members.join(',')})`, members: [...members], x, y };
}

/**
 * The graph the canvas draws: {nodes: [{id, kind, x, y, macro?}], arcs:
 * [{id, source, target, kind, weight, folded?}], hidden: Set}. Hidden nodes
 * and the members of folds are left out; arcs into or out of a fold are
 * redirected to its macro node (one per direction and neighbour).
 */
export function visibleGraph(doc, { hideErrors = false, folds = [] } = {}) {
  const hidden = new Set(hideErrors ? doc.interpretation.hidden : []);
  const owner = new Map();
  for (const f of folds) for (const m of f.members) owner.set(m, f.id);
  const nodes = [];
  for (const p of doc.net.places)
    if (!hidden.has(p.id) && !owner.has(p.id)) nodes.push({ id: p.id, kind: 'place', ...(doc.layout.nodes[p.id] ?? { x: 0, y: 0 }) });
  for (const t of doc.net.transitions)
    if (!hidden.has(t.id) && !owner.has(t.id))
      nodes.push({ id: t.id, kind: 'transition', ...(doc.layout.nodes[t.id] ?? { x: 0, y: 0 }) });
  for (const f of folds) nodes.push({ id: f.id, kind: 'macro', x: f.x, y: f.y, members: f.members });
  const arcs = [];
  const seen = new Set();
  for (const a of doc.net.arcs) {
    if (hidden.has(a.source) || hidden.has(a.target)) continue;
    const s = owner.get(a.source) ?? a.source;
    const t = owner.get(a.target) ?? a.target;
    if (s === a.source && t === a.target) {
      arcs.push({ ...a });
      continue;
    }
    if (s === t) continue; // inside the fold
    const key = `${s}\u0000${t}`;
    if (seen.has(key)) continue;
    seen.add(key);
    arcs.push({ id: `${s}=>${t}`, source: s, target: t, kind: a.kind, weight: 1, folded: true });
  }
  return { nodes, arcs, hidden };
}

/** Text of a macro-place in the paper's notation, e.g. "(p2 p4) || (p3 p5)" for two branches. */
export function macroLabel(doc, fold) {
  const members = new Set(fold.members);
  const tasks = doc.net.places.filter((p) => members.has(p.id) && (findTask(doc, p.id) || p.role === 'primitive_task'));
  return tasks.length ? tasks.map((p) => p.id).join(' ') : fold.members.join(' ');
}
