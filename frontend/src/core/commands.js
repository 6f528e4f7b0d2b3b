// Named, reversible edits of the net document and the command stack that
// gives undo/redo (after diagram-js: every edit is a command; one gesture is
// one undo step via transactions). Each handler mutates the document only
// through a Journal, so revert is exact by construction. DOM-free.

import { validateCondition } from './conditions.js';
import { Journal, applyOps, revertOps } from './journal.js';
import {
  allIds,
  defaultArcId,
  findArc,
  findPlace,
  findTask,
  freshId,
  isFold,
  kindOf,
  newAction,
  newArc,
  newPlace,
  newTask,
  newTransition,
  newTransitionTiming,
  outputTransitions,
} from './model.js';
import {
  RuleError,
  canConnect,
  checkAction,
  checkCapacity,
  checkNewNodeId,
  checkRename,
  checkTiming,
  checkTokens,
  checkWeight,
  requireArc,
  requirePlace,
  requireRule,
  requireTransition,
} from './rules.js';

const round = (v) => Math.round(v * 100) / 100;

function setPosition(j, doc, id, x, y) {
  j.set(doc.layout.nodes, id, { x: round(x), y: round(y) });
}

function removeFromList(j, list, value) {
  j.removeWhere(list, (v) => v === value);
}

/** Drop every reference to a node (document.py check_references lists them). */
function forgetNode(j, doc, id) {
  const it = doc.interpretation;
  j.del(doc.layout.nodes, id);
  j.del(doc.layout.labels, id);
  j.del(it.conditions, id);
  j.del(doc.timing.transitions, id);
  j.del(doc.timing.places, id);
  j.removeWhere(it.primitive_tasks, (t) => t.place === id);
  for (const task of it.primitive_tasks) {
    removeFromList(j, task.success_transitions, id);
    removeFromList(j, task.failure_transitions, id);
    removeFromList(j, task.error_transitions, id);
  }
  removeFromList(j, it.hidden, id);
  forgetFoldMember(j, doc, id);
  if (it.goal_marking && Object.prototype.hasOwnProperty.call(it.goal_marking, id)) j.del(it.goal_marking, id);
  if (it.step_place === id) j.set(it, 'step_place', null);
}

/** Take a deleted node out of its fold; a fold left with fewer than two nodes is undone. */
function forgetFoldMember(j, doc, id) {
  const folds = doc.layout.folds;
  for (const [f, members] of Object.entries(folds)) {
    if (!members.includes(id)) continue;
    const rest = members.filter((m) => m !== id);
    if (rest.length < 2) {
      j.del(folds, f);
      j.del(doc.layout.labels, f);
    } else j.set(folds, f, rest);
  }
}

/** Node ids with every macro-place replaced by the nodes folded into it. */
export function expandFolds(doc, ids) {
  const out = [];
  for (const id of ids) out.push(...(doc.layout.folds[id] ?? [id]));
  return [...new Set(out)];
}

/** Remove one arc and the exits that only it justified. */
function deleteArc(j, doc, arc) {
  const i = doc.net.arcs.indexOf(arc);
  if (i < 0) return;
  j.remove(doc.net.arcs, i);
  j.del(doc.layout.arcs, arc.id);
  j.del(doc.layout.labels, arc.id);
  if (arc.kind === 'normal') {
    const task = findTask(doc, arc.source);
    if (task && !outputTransitions(doc, arc.source).includes(arc.target)) {
      removeFromList(j, task.success_transitions, arc.target);
      removeFromList(j, task.failure_transitions, arc.target);
      removeFromList(j, task.error_transitions, arc.target);
    }
  }
}

function createNode(doc, params, j, kind) {
  const prefix = kind === 'place' ? 'p' : 't';
  const id = params.id ?? freshId(doc, prefix);
  requireRule(id, checkNewNodeId(doc, id));
  if (!Number.isFinite(params.x) || !Number.isFinite(params.y)) throw new RuleError(id, 'a position needs x and y');
  if (kind === 'place') {
    const place = newPlace(id, params.fields ?? {});
    requireRule(id, checkTokens(place, place.initial_tokens));
    j.push(doc.net.places, place);
  } else {
    j.push(doc.net.transitions, newTransition(id, params.fields ?? {}));
  }
  setPosition(j, doc, id, params.x, params.y);
  return { changed: [id], created: [id] };
}

function renameArcIfDefault(j, doc, arc, oldDefault) {
  const fresh = defaultArcId(arc.source, arc.target, arc.kind);
  if (arc.id !== oldDefault || fresh === arc.id) return;
  if (allIds(doc).has(fresh)) return;
  renameKey(j, doc.layout.arcs, arc.id, fresh);
  renameKey(j, doc.layout.labels, arc.id, fresh);
  j.set(arc, 'id', fresh);
}

function renameKey(j, obj, from, to) {
  if (!obj || !Object.prototype.hasOwnProperty.call(obj, from)) return;
  const v = obj[from];
  j.del(obj, from);
  j.set(obj, to, v);
}

function renameInList(j, list, from, to) {
  list.forEach((v, i) => {
    if (v === from) j.set(list, i, to);
  });
}

/** The handlers, by command name. Each takes (doc, params, journal) and returns
 * {changed: ids, created?: ids}. */
export const HANDLERS = {
  'place.create': (doc, p, j) => createNode(doc, p, j, 'place'),
  'transition.create': (doc, p, j) => createNode(doc, p, j, 'transition'),

  'arc.create': (doc, p, j) => {
    const kind = p.kind ?? 'normal';
    const weight = p.weight ?? 1;
    const arc = newArc(p.source, p.target, { kind, weight, ...(p.id ? { id: p.id } : {}) });
    requireRule(`arc ${arc.id}`, canConnect(doc, p.source, p.target, kind));
    requireRule(`arc ${arc.id}`, checkWeight(weight));
    if (allIds(doc).has(arc.id)) throw new RuleError(`arc ${arc.id}`, 'duplicate arc id');
    j.push(doc.net.arcs, arc);
    if (p.waypoints?.length) j.set(doc.layout.arcs, arc.id, p.waypoints.map((q) => ({ x: round(q.x), y: round(q.y) })));
    return { changed: [arc.id, p.source, p.target], created: [arc.id] };
  },

  'elements.delete': (doc, p, j) => {
    const ids = new Set(expandFolds(doc, p.ids));
    const changed = new Set(ids);
    for (const arc of [...doc.net.arcs]) {
      if (ids.has(arc.id) || ids.has(arc.source) || ids.has(arc.target)) {
        changed.add(arc.id);
        changed.add(arc.source);
        changed.add(arc.target);
        deleteArc(j, doc, arc);
      }
    }
    j.removeWhere(doc.net.places, (x) => ids.has(x.id));
    j.removeWhere(doc.net.transitions, (x) => ids.has(x.id));
    for (const id of ids) forgetNode(j, doc, id);
    return { changed: [...changed] };
  },

  'elements.move': (doc, p, j) => {
    // Moving a macro-place moves what it stands for (it is drawn at their centroid).
    const ids = new Set(expandFolds(doc, p.ids));
    for (const id of ids) {
      const pos = doc.layout.nodes[id];
      if (pos) setPosition(j, doc, id, pos.x + p.dx, pos.y + p.dy);
    }
    const changed = new Set([...ids, ...p.ids]);
    // An arc between two moved nodes keeps its shape: its waypoints move too.
    for (const arc of doc.net.arcs) {
      if (ids.has(arc.source) || ids.has(arc.target)) changed.add(arc.id);
      const pts = doc.layout.arcs[arc.id];
      if (pts && ids.has(arc.source) && ids.has(arc.target))
        j.set(doc.layout.arcs, arc.id, pts.map((q) => ({ x: round(q.x + p.dx), y: round(q.y + p.dy) })));
    }
    return { changed: [...changed] };
  },

  // An automatic layout: node positions, and optionally the arcs' waypoints
  // (clearWaypoints first drops the old ones and the old places of the
  // weights) and the labels' offsets (of nodes, and of arcs: their weights), all in one step.
  'nodes.position': (doc, p, j) => {
    for (const [id, pos] of Object.entries(p.positions)) setPosition(j, doc, id, pos.x, pos.y);
    const ids = new Set(Object.keys(p.positions));
    const arcs = doc.net.arcs.filter((a) => ids.has(a.source) || ids.has(a.target)).map((a) => a.id);
    if (p.clearWaypoints) {
      for (const a of arcs) {
        j.del(doc.layout.arcs, a);
        j.del(doc.layout.labels, a);
      }
    }
    for (const [id, pts] of Object.entries(p.waypoints ?? {})) {
      if (!findArc(doc, id)) throw new RuleError(`arc ${id}`, 'no such arc');
      j.set(doc.layout.arcs, id, pts.map((q) => ({ x: round(q.x), y: round(q.y) })));
    }
    const arcIds = new Set(arcs);
    for (const [id, off] of Object.entries(p.labels ?? {})) {
      if (!ids.has(id) && !arcIds.has(id)) continue;
      j.set(doc.layout.labels, id, { x: round(off.x), y: round(off.y) });
    }
    return { changed: [...ids, ...arcs] };
  },

  'place.update': (doc, p, j) => {
    const place = requirePlace(doc, p.id);
    const c = p.changes;
    if ('capacity' in c) requireRule(p.id, checkCapacity({ ...place, ...c }, c.capacity));
    if ('initial_tokens' in c) requireRule(p.id, checkTokens({ ...place, ...c }, c.initial_tokens));
    if ('role' in c && !['resource', 'primitive_task', 'control'].includes(c.role))
      throw new RuleError(p.id, `unknown role ${c.role}`);
    for (const key of ['name', 'initial_tokens', 'capacity', 'role']) if (key in c) j.set(place, key, c[key]);
    if ('role' in c) {
      const it = doc.interpretation;
      if (c.role !== 'primitive_task') j.removeWhere(it.primitive_tasks, (t) => t.place === p.id);
      else if (!findTask(doc, p.id)) j.push(it.primitive_tasks, newTask(p.id));
      if (c.role !== 'control' && it.step_place === p.id) j.set(it, 'step_place', null);
    }
    return { changed: [p.id] };
  },

  'tokens.set': (doc, p, j) => {
    const place = requirePlace(doc, p.id);
    requireRule(p.id, checkTokens(place, p.tokens));
    j.set(place, 'initial_tokens', p.tokens);
    return { changed: [p.id] };
  },

  'transition.update': (doc, p, j) => {
    const t = requireTransition(doc, p.id);
    if ('name' in p.changes) j.set(t, 'name', p.changes.name);
    return { changed: [p.id] };
  },

  'arc.update': (doc, p, j) => {
    const arc = requireArc(doc, p.id);
    const c = p.changes;
    const oldDefault = defaultArcId(arc.source, arc.target, arc.kind);
    if ('weight' in c) requireRule(`arc ${arc.id}`, checkWeight(c.weight));
    if ('kind' in c && c.kind !== arc.kind) {
      const others = { ...doc, net: { ...doc.net, arcs: doc.net.arcs.filter((a) => a !== arc) } };
      requireRule(`arc ${arc.id}`, canConnect(others, arc.source, arc.target, c.kind));
    }
    const before = arc.id;
    if ('weight' in c) j.set(arc, 'weight', c.weight);
    if ('kind' in c && c.kind !== arc.kind) {
      const wasNormal = arc.kind === 'normal';
      j.set(arc, 'kind', c.kind);
      if (wasNormal) {
        const task = findTask(doc, arc.source);
        if (task && !outputTransitions(doc, arc.source).includes(arc.target)) {
          removeFromList(j, task.success_transitions, arc.target);
          removeFromList(j, task.failure_transitions, arc.target);
          removeFromList(j, task.error_transitions, arc.target);
        }
      }
      renameArcIfDefault(j, doc, arc, oldDefault);
    }
    return { changed: [before, arc.id, arc.source, arc.target], renamed: before !== arc.id ? { [before]: arc.id } : {} };
  },

  'arc.waypoints': (doc, p, j) => {
    requireArc(doc, p.id);
    if (!p.points || p.points.length === 0) j.del(doc.layout.arcs, p.id);
    else j.set(doc.layout.arcs, p.id, p.points.map((q) => ({ x: round(q.x), y: round(q.y) })));
    return { changed: [p.id] };
  },

  'element.rename': (doc, p, j) => {
    const { id, newId } = p;
    requireRule(id, checkRename(doc, id, newId));
    if (id === newId) return { changed: [] };
    const changed = new Set([id, newId]);
    if (isFold(doc, id)) {
      renameKey(j, doc.layout.folds, id, newId);
      renameKey(j, doc.layout.labels, id, newId);
      return { changed: ['*'], renamed: { [id]: newId } };
    }
    const arc = findArc(doc, id);
    if (arc) {
      j.set(arc, 'id', newId);
      renameKey(j, doc.layout.arcs, id, newId);
      renameKey(j, doc.layout.labels, id, newId);
      return { changed: [...changed], renamed: { [id]: newId } };
    }
    const node = doc.net.places.find((x) => x.id === id) ?? doc.net.transitions.find((x) => x.id === id);
    j.set(node, 'id', newId);
    const renamed = { [id]: newId };
    for (const a of doc.net.arcs) {
      if (a.source !== id && a.target !== id) continue;
      const oldDefault = defaultArcId(a.source, a.target, a.kind);
      if (a.source === id) j.set(a, 'source', newId);
      if (a.target === id) j.set(a, 'target', newId);
      const before = a.id;
      renameArcIfDefault(j, doc, a, oldDefault);
      if (before !== a.id) renamed[before] = a.id;
      changed.add(before).add(a.id);
    }
    const it = doc.interpretation;
    renameKey(j, doc.layout.nodes, id, newId);
    renameKey(j, doc.layout.labels, id, newId);
    renameKey(j, it.conditions, id, newId);
    renameKey(j, doc.timing.transitions, id, newId);
    renameKey(j, doc.timing.places, id, newId);
    renameKey(j, it.goal_marking, id, newId);
    for (const task of it.primitive_tasks) {
      if (task.place === id) j.set(task, 'place', newId);
      renameInList(j, task.success_transitions, id, newId);
      renameInList(j, task.failure_transitions, id, newId);
      renameInList(j, task.error_transitions, id, newId);
    }
    renameInList(j, it.hidden, id, newId);
    for (const members of Object.values(doc.layout.folds)) renameInList(j, members, id, newId);
    if (it.step_place === id) j.set(it, 'step_place', newId);
    return { changed: [...changed], renamed };
  },

  'condition.set': (doc, p, j) => {
    requireTransition(doc, p.id);
    const text = (p.text ?? '').trim();
    if (text === '') j.del(doc.interpretation.conditions, p.id);
    else j.set(doc.interpretation.conditions, p.id, text);
    return { changed: [p.id] };
  },

  'events.set': (doc, p, j) => {
    const events = [...p.events];
    if (new Set(events).size !== events.length) throw new RuleError('interpretation.events', 'an event is declared twice');
    const list = doc.interpretation.events;
    j.removeWhere(list, () => true);
    for (const e of events) j.push(list, e);
    return { changed: [] };
  },

  'task.set': (doc, p, j) => {
    const place = requirePlace(doc, p.place);
    const it = doc.interpretation;
    const index = it.primitive_tasks.findIndex((t) => t.place === p.place);
    if (p.task === null) {
      if (index >= 0) j.remove(it.primitive_tasks, index);
      return { changed: [p.place] };
    }
    if (place.role !== 'primitive_task')
      throw new RuleError(`primitive task ${p.place}`, `place role is '${place.role}', not 'primitive_task'`);
    const raw = structuredClone(p.task);
    const task = newTask(p.place, { ...raw, actions: (raw.actions ?? []).map((a) => newAction(a.name, a)) });
    if (task.actions.length === 0) throw new RuleError(`primitive task ${p.place}`, 'needs at least one primitive action');
    const names = task.actions.map((a) => a.name);
    if (new Set(names).size !== names.length)
      throw new RuleError(`primitive task ${p.place}`, 'two primitive actions have the same name');
    for (const a of task.actions) requireRule(`primitive task ${p.place} action ${a.name}`, checkAction(a));
    const outs = new Set(outputTransitions(doc, p.place));
    for (const group of ['success_transitions', 'failure_transitions', 'error_transitions'])
      for (const t of task[group])
        if (!outs.has(t))
          throw new RuleError(`primitive task ${p.place}`, `${group.split('_')[0]} transition '${t}' is not an output transition of the place`);
    if (index >= 0) j.set(it.primitive_tasks, index, task);
    else j.push(it.primitive_tasks, task);
    return { changed: [p.place] };
  },

  'timing.transition': (doc, p, j) => {
    requireTransition(doc, p.id);
    if (p.timing === null) j.del(doc.timing.transitions, p.id);
    else {
      const timing = newTransitionTiming(p.timing);
      requireRule(`timing of ${p.id}`, checkTiming(timing));
      j.set(doc.timing.transitions, p.id, timing);
    }
    return { changed: [p.id] };
  },

  'timing.place': (doc, p, j) => {
    requirePlace(doc, p.id);
    if (p.rate_per_s === null) j.del(doc.timing.places, p.id);
    else {
      if (!(p.rate_per_s > 0)) throw new RuleError(`timing of ${p.id}`, 'rate must be > 0');
      j.set(doc.timing.places, p.id, { rate_per_s: p.rate_per_s });
    }
    return { changed: [p.id] };
  },

  'hidden.set': (doc, p, j) => {
    const list = doc.interpretation.hidden;
    const ids = [...p.ids]; // p.ids may be the hidden list itself
    for (const id of ids) {
      if (!findPlace(doc, id) && !doc.net.transitions.some((t) => t.id === id))
        throw new RuleError(`hidden element ${id}`, 'no such place or transition');
      const has = list.includes(id);
      if (p.hidden && !has) j.push(list, id);
      if (!p.hidden && has) removeFromList(j, list, id);
    }
    return { changed: ids };
  },

  'document.update': (doc, p, j) => {
    const c = p.changes;
    if ('name' in c) j.set(doc, 'name', c.name);
    if ('description' in c) j.set(doc, 'description', c.description);
    const it = doc.interpretation;
    if ('step_place' in c) {
      if (c.step_place !== null) {
        const sp = requirePlace(doc, c.step_place);
        if (sp.role !== 'control') throw new RuleError(`step_place ${c.step_place}`, 'must be a control place');
      }
      j.set(it, 'step_place', c.step_place);
    }
    if ('goal_marking' in c) {
      if (c.goal_marking !== null)
        for (const [pl, n] of Object.entries(c.goal_marking)) {
          requirePlace(doc, pl);
          if (!Number.isInteger(n) || n < 0) throw new RuleError(`goal_marking place ${pl}`, 'negative token count');
        }
      j.set(it, 'goal_marking', c.goal_marking === null ? null : { ...c.goal_marking });
    }
    return { changed: [] };
  },

  'label.move': (doc, p, j) => {
    // layout.labels: the offset of a node's (or a macro-place's) label from its centre; null puts it back below.
    const kind = kindOf(doc, p.id);
    if (kind !== 'place' && kind !== 'transition' && kind !== 'fold') throw new RuleError(`label of ${p.id}`, 'no such place, transition or macro-place');
    if (p.offset === null) j.del(doc.layout.labels, p.id);
    else {
      if (!Number.isFinite(p.offset?.x) || !Number.isFinite(p.offset?.y)) throw new RuleError(`label of ${p.id}`, 'an offset needs finite x and y');
      j.set(doc.layout.labels, p.id, { x: round(p.offset.x), y: round(p.offset.y) });
    }
    return { changed: [p.id] };
  },

  'fold.create': (doc, p, j) => {
    const members = [...new Set(p.members)];
    const id = p.id ?? freshId(doc, 'macro');
    requireRule(`fold ${id}`, checkNewNodeId(doc, id));
    if (members.length < 2) throw new RuleError(`fold ${id}`, 'a macro-place stands for at least two nodes');
    for (const m of members) {
      const kind = kindOf(doc, m);
      if (kind !== 'place' && kind !== 'transition') throw new RuleError(`fold ${id}`, `${m} is no place or transition`);
      const owner = Object.entries(doc.layout.folds).find(([, ms]) => ms.includes(m));
      if (owner) throw new RuleError(`fold ${id}`, `${m} is already folded into ${owner[0]}`);
    }
    j.set(doc.layout.folds, id, members);
    return { changed: ['*'], created: [id] };
  },

  'fold.remove': (doc, p, j) => {
    if (!isFold(doc, p.id)) throw new RuleError(`fold ${p.id}`, 'no such macro-place');
    j.del(doc.layout.folds, p.id);
    j.del(doc.layout.labels, p.id);
    return { changed: ['*'] };
  },

  'elements.paste': (doc, p, j) => {
    const clip = p.clip;
    const taken = allIds(doc);
    const map = {};
    const fresh = (id, prefix) => {
      const n = taken.has(id) ? freshId(doc, prefix, taken) : id;
      taken.add(n);
      map[id] = n;
      return n;
    };
    const created = [];
    for (const pl of clip.places) {
      const id = fresh(pl.id, 'p');
      j.push(doc.net.places, { ...structuredClone(pl), id });
      created.push(id);
    }
    for (const t of clip.transitions) {
      const id = fresh(t.id, 't');
      j.push(doc.net.transitions, { ...structuredClone(t), id });
      created.push(id);
    }
    for (const [id, pos] of Object.entries(clip.positions)) setPosition(j, doc, map[id], pos.x + p.dx, pos.y + p.dy);
    for (const a of clip.arcs) {
      const arc = newArc(map[a.source], map[a.target], { kind: a.kind, weight: a.weight });
      if (taken.has(arc.id)) arc.id = freshId(doc, `${arc.id}#`, taken);
      taken.add(arc.id);
      j.push(doc.net.arcs, arc);
      created.push(arc.id);
      const pts = clip.waypoints[a.id];
      if (pts) j.set(doc.layout.arcs, arc.id, pts.map((q) => ({ x: round(q.x + p.dx), y: round(q.y + p.dy) })));
    }
    for (const [t, text] of Object.entries(clip.conditions)) j.set(doc.interpretation.conditions, map[t], text);
    // Pasted into another net, a condition still needs its events declared (document.py refuses undeclared ones).
    const events = doc.interpretation.events;
    for (const e of clip.events ?? []) if (!events.includes(e)) j.push(events, e);
    for (const [t, tm] of Object.entries(clip.timing)) j.set(doc.timing.transitions, map[t], structuredClone(tm));
    for (const [pl, tm] of Object.entries(clip.placeTiming ?? {})) j.set(doc.timing.places, map[pl], structuredClone(tm));
    for (const [id, off] of Object.entries(clip.labels ?? {})) j.set(doc.layout.labels, map[id], { ...off });
    for (const task of clip.tasks) {
      const mapped = structuredClone(task);
      mapped.place = map[task.place];
      for (const g of ['success_transitions', 'failure_transitions', 'error_transitions'])
        mapped[g] = task[g].filter((t) => t in map).map((t) => map[t]);
      j.push(doc.interpretation.primitive_tasks, mapped);
    }
    return { changed: created, created };
  },
};

/** What copy puts on the clipboard: the nodes, the arcs among them, and what hangs on them
 * (conditions with the events they use, timing, primitive tasks, waypoints, label offsets).
 * Plain JSON, so it can go through localStorage to another net or tab. */
export function copyElements(doc, ids) {
  const set = new Set(ids);
  const places = doc.net.places.filter((x) => set.has(x.id));
  const transitions = doc.net.transitions.filter((x) => set.has(x.id));
  const nodes = new Set([...places, ...transitions].map((x) => x.id));
  const arcs = doc.net.arcs.filter((a) => nodes.has(a.source) && nodes.has(a.target));
  const pick = (obj, keys) => Object.fromEntries(keys.filter((k) => k in obj).map((k) => [k, structuredClone(obj[k])]));
  const conditions = pick(doc.interpretation.conditions, [...nodes]);
  const used = new Set();
  for (const text of Object.values(conditions)) for (const e of validateCondition(text).events) used.add(e);
  return structuredClone({
    places,
    transitions,
    arcs,
    positions: pick(doc.layout.nodes, [...nodes]),
    waypoints: pick(doc.layout.arcs, arcs.map((a) => a.id)),
    conditions,
    events: doc.interpretation.events.filter((e) => used.has(e)),
    timing: pick(doc.timing.transitions, [...nodes]),
    placeTiming: pick(doc.timing.places, [...nodes]),
    labels: pick(doc.layout.labels, [...nodes]),
    tasks: doc.interpretation.primitive_tasks.filter((t) => nodes.has(t.place)),
  });
}

/**
 * The undo/redo stack over one document. `execute` runs a handler; inside
 * `transaction` several commands become one undo step (one gesture).
 * Listeners get {changed: Set<id>, renamed, kind: 'execute'|'undo'|'redo'}.
 */
export class CommandStack {
  constructor(doc, handlers = HANDLERS) {
    this.doc = doc;
    this.handlers = handlers;
    this.undoStack = [];
    this.redoStack = [];
    this.listeners = new Set();
    this.open = null;
    this.savedMark = 0;
    this.version = 0;
  }

  onChange(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  emit(entry, kind) {
    this.version += 1;
    for (const fn of this.listeners) fn({ changed: entry.changed, renamed: entry.renamed, label: entry.label, kind });
  }

  /** Run one named command; returns the handler's result. Throws RuleError and leaves the document untouched. */
  execute(name, params = {}) {
    const handler = this.handlers[name];
    if (!handler) throw new RuleError(name, 'unknown command');
    const j = new Journal();
    let result;
    try {
      result = handler(this.doc, params, j) ?? {};
    } catch (err) {
      revertOps(j.ops);
      throw err;
    }
    const step = { name, params, ops: j.ops, changed: new Set(result.changed ?? []), renamed: result.renamed ?? {} };
    if (this.open) {
      this.open.steps.push(step);
      for (const id of step.changed) this.open.changed.add(id);
      Object.assign(this.open.renamed, step.renamed);
      return result;
    }
    this.push({ label: name, steps: [step], changed: step.changed, renamed: step.renamed });
    return result;
  }

  push(entry) {
    if (entry.steps.every((s) => s.ops.length === 0)) return;
    this.undoStack.push(entry);
    if (this.savedMark > this.undoStack.length - 1) this.savedMark = -1;
    this.redoStack = [];
    this.emit(entry, 'execute');
  }

  /** Group the commands run by fn into one undo step; all or nothing. */
  transaction(label, fn) {
    if (this.open) return fn();
    this.open = { label, steps: [], changed: new Set(), renamed: {} };
    let value;
    try {
      value = fn();
    } catch (err) {
      for (let i = this.open.steps.length - 1; i >= 0; i -= 1) revertOps(this.open.steps[i].ops);
      this.open = null;
      throw err;
    }
    const entry = this.open;
    this.open = null;
    this.push(entry);
    return value;
  }

  canUndo() {
    return this.undoStack.length > 0;
  }

  canRedo() {
    return this.redoStack.length > 0;
  }

  undo() {
    const entry = this.undoStack.pop();
    if (!entry) return false;
    for (let i = entry.steps.length - 1; i >= 0; i -= 1) revertOps(entry.steps[i].ops);
    this.redoStack.push(entry);
    const inverse = Object.fromEntries(Object.entries(entry.renamed).map(([a, b]) => [b, a]));
    this.emit({ ...entry, renamed: inverse }, 'undo');
    return true;
  }

  redo() {
    const entry = this.redoStack.pop();
    if (!entry) return false;
    for (const s of entry.steps) applyOps(s.ops);
    this.undoStack.push(entry);
    this.emit(entry, 'redo');
    return true;
  }

  /** Mark the current state as saved (isDirty() is false until the next edit, undo or redo). */
  markSaved() {
    this.savedMark = this.undoStack.length;
  }

  isDirty() {
    return this.savedMark !== this.undoStack.length;
  }

  /** Replace the document (open, load, restore): history starts afresh. */
  reset(doc) {
    this.doc = doc;
    this.undoStack = [];
    this.redoStack = [];
    this.savedMark = 0;
    this.emit({ changed: new Set(['*']), renamed: {}, label: 'reset' }, 'reset');
  }
}
