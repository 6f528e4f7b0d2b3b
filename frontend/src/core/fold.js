// What the canvas shows of a net: error-recovery branches hidden ("to avoid
// a cumbersome task representation, the error recovery branches may be
// hidden in the graphical display", paper II.B) and concurrent branches
// folded into macro-places (paper II.C and Fig. 1 b: the branches between a
// fork t1 and a join t4 become one macro-place between them). Both are views
// of an unchanged net: hiding uses the document's interpretation.hidden
// list, folding its layout.folds (saved with the net, so a reopened net is
// still folded). DOM-free.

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
 * The folds of the document's layout as drawn: [{id, members, x, y}] at the
 * members' centroid (moving the members moves the macro-place). A fold the
 * editor cannot draw (a member that is no node of the net, or an id taken by
 * a node) is left out rather than drawn wrong.
 */
export function foldsOf(doc) {
  const nodes = new Set([...doc.net.places, ...doc.net.transitions].map((n) => n.id));
  const out = [];
  for (const [id, members] of Object.entries(doc.layout.folds ?? {})) {
    if (nodes.has(id) || members.length === 0 || !members.every((m) => nodes.has(m))) continue;
    out.push(makeFold(doc, members, id));
  }
  return out;
}

/** The fold that draws node id, or null. */
export function foldOwning(doc, id) {
  for (const [f, members] of Object.entries(doc.layout.folds ?? {})) if (members.includes(id)) return f;
  return null;
}

/**
 * The graph the canvas draws: {nodes: [{id, kind, x, y, macro?}], arcs:
 * [{id, source, target, kind, weight, folded?}], hidden: Set}. Hidden nodes
 * and the members of folds are left out; arcs into or out of a fold are
 * redirected to its macro node (one per direction and neighbour).
 */
export function visibleGraph(doc, { hideErrors = false, folds = foldsOf(doc) } = {}) {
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

/**
 * Text of a macro-place in the paper's notation (Fig. 1 b): one parenthesised
 * group per concurrent branch (a weakly connected part of the members),
 * joined by ||, e.g. "(p2 p4) || (p3 p5)". A group lists its primitive-task
 * places, or all its places when it has none, or its nodes.
 */
export function macroLabel(doc, fold) {
  const members = new Set(fold.members);
  const parent = new Map(fold.members.map((m) => [m, m]));
  const find = (x) => {
    while (parent.get(x) !== x) {
      parent.set(x, parent.get(parent.get(x)));
      x = parent.get(x);
    }
    return x;
  };
  for (const a of doc.net.arcs) if (members.has(a.source) && members.has(a.target)) parent.set(find(a.source), find(a.target));
  const order = [...doc.net.places, ...doc.net.transitions].map((n) => n.id).filter((id) => members.has(id));
  const groups = new Map();
  for (const id of order) {
    const r = find(id);
    if (!groups.has(r)) groups.set(r, []);
    groups.get(r).push(id);
  }
  const places = new Map(doc.net.places.map((p) => [p.id, p]));
  const text = [...groups.values()].map((ids) => {
    const tasks = ids.filter((id) => places.get(id)?.role === 'primitive_task' || findTask(doc, id));
    const pl = ids.filter((id) => places.has(id));
    return (tasks.length ? tasks : pl.length ? pl : ids).join(' ');
  });
  return text.length > 1 ? text.map((t) => `(${t})`).join(' || ') : text[0] ?? '';
}
