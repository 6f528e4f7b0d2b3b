// The net document as the browser holds it: a plain JSON object that mirrors
// docs/net.schema.json (backend/petri/document.py). DOM-free.
//
// The editor mutates one document in place, only through commands
// (commands.js), so every edit is journalled and reversible.

/** Field names of every object of the net document, by JSON Schema $defs name.
 * frontend/tests/schema.test.mjs compares them with docs/net.schema.json so a
 * change on the Python side that the browser does not know about fails a test. */
export const SCHEMA_FIELDS = Object.freeze({
  NetDocument: ['format', 'version', 'name', 'description', 'net', 'interpretation', 'timing', 'layout'],
  PetriNet: ['places', 'transitions', 'arcs'],
  Place: ['id', 'name', 'initial_tokens', 'capacity', 'role'],
  Transition: ['id', 'name'],
  Arc: ['id', 'source', 'target', 'weight', 'kind'],
  Interpretation: ['events', 'primitive_tasks', 'conditions', 'hidden', 'goal_marking', 'step_place'],
  PrimitiveTask: [
    'place',
    'actions',
    'success_transitions',
    'failure_transitions',
    'error_transitions',
    'required_reliability',
  ],
  PrimitiveAction: ['name', 'cost', 'reliability', 'mean_duration_s', 'location', 'parameters', 'trials'],
  ProblemElementTrial: ['element', 'reliability', 'cost'],
  Timing: ['transitions', 'places'],
  TransitionTiming: ['kind', 'rate_per_s', 'server', 'weight', 'priority'],
  PlaceTiming: ['rate_per_s'],
  Layout: ['nodes', 'arcs', 'labels', 'folds'],
  Point: ['x', 'y'],
});

/** Enumerations of the schema (same names as the $defs). */
export const SCHEMA_ENUMS = Object.freeze({
  PlaceRole: ['resource', 'primitive_task', 'control'],
  ArcKind: ['normal', 'inhibitor'],
  TransitionKind: ['timed', 'immediate'],
  ServerSemantics: ['single', 'infinite'],
});

export const PLACE_ROLES = SCHEMA_ENUMS.PlaceRole;

/** Same rule as backend/petri/net.py ID_PATTERN: non-empty, no surrounding whitespace. */
export const ID_PATTERN = /^\S(.*\S)?$/s;

export function isValidId(id) {
  return typeof id === 'string' && id.length >= 1 && id.length <= 400 && ID_PATTERN.test(id);
}

/** A new, empty net document with every field present. */
export function emptyDocument(name = '') {
  return {
    format: 'rtm-net',
    version: 1,
    name,
    description: '',
    net: { places: [], transitions: [], arcs: [] },
    interpretation: {
      events: [],
      primitive_tasks: [],
      conditions: {},
      hidden: [],
      goal_marking: null,
      step_place: null,
    },
    timing: { transitions: {}, places: {} },
    layout: { nodes: {}, arcs: {}, labels: {}, folds: {} },
  };
}

export function newPlace(id, fields = {}) {
  return { id, name: '', initial_tokens: 0, capacity: null, role: 'resource', ...fields };
}

export function newTransition(id, fields = {}) {
  return { id, name: '', ...fields };
}

/** The default arc id of backend/petri/net.py Arc._default_id. */
export function defaultArcId(source, target, kind = 'normal') {
  return `${source}->${target}${kind === 'inhibitor' ? '-o' : ''}`;
}

export function newArc(source, target, fields = {}) {
  const kind = fields.kind ?? 'normal';
  return { id: fields.id ?? defaultArcId(source, target, kind), source, target, weight: 1, kind, ...fields };
}

export function newAction(name, fields = {}) {
  return {
    name,
    cost: 0,
    reliability: 1,
    mean_duration_s: null,
    location: null,
    parameters: {},
    trials: [],
    ...fields,
  };
}

export function newTask(place, fields = {}) {
  return {
    place,
    actions: [newAction('action1')],
    success_transitions: [],
    failure_transitions: [],
    error_transitions: [],
    required_reliability: null,
    ...fields,
  };
}

export function newTransitionTiming(fields = {}) {
  return { kind: 'timed', rate_per_s: null, server: 'single', weight: null, priority: 1, ...fields };
}

function withDefaults(defaults, value) {
  return { ...defaults, ...(value ?? {}) };
}

/**
 * A deep copy of a document (as read from the server or a file) with every
 * optional field filled with its schema default, so the editor never has to
 * test for absent keys. Unknown keys are kept (the server rejects them, with
 * a message naming them).
 */
export function normalizeDocument(input) {
  const src = structuredClone(input ?? {});
  const base = emptyDocument();
  const doc = { ...base, ...src };
  doc.net = withDefaults(base.net, src.net);
  doc.net.places = (doc.net.places ?? []).map((p) => newPlace(p.id, p));
  doc.net.transitions = (doc.net.transitions ?? []).map((t) => newTransition(t.id, t));
  doc.net.arcs = (doc.net.arcs ?? []).map((a) => newArc(a.source, a.target, a));
  doc.interpretation = withDefaults(base.interpretation, src.interpretation);
  const it = doc.interpretation;
  it.events = it.events ?? [];
  it.conditions = it.conditions ?? {};
  it.hidden = it.hidden ?? [];
  it.primitive_tasks = (it.primitive_tasks ?? []).map((t) =>
    newTask(t.place, { ...t, actions: (t.actions ?? []).map((a) => newAction(a.name, a)) }),
  );
  doc.timing = withDefaults(base.timing, src.timing);
  const tt = {};
  for (const [k, v] of Object.entries(doc.timing.transitions ?? {})) tt[k] = newTransitionTiming(v);
  doc.timing.transitions = tt;
  doc.timing.places = doc.timing.places ?? {};
  doc.layout = withDefaults(base.layout, src.layout);
  doc.layout.nodes = doc.layout.nodes ?? {};
  doc.layout.arcs = doc.layout.arcs ?? {};
  doc.layout.labels = doc.layout.labels ?? {};
  doc.layout.folds = doc.layout.folds ?? {};
  return doc;
}

/** Look-ups over a document; cheap enough to rebuild after each command. */
export function findPlace(doc, id) {
  return doc.net.places.find((p) => p.id === id) ?? null;
}

export function findTransition(doc, id) {
  return doc.net.transitions.find((t) => t.id === id) ?? null;
}

export function findArc(doc, id) {
  return doc.net.arcs.find((a) => a.id === id) ?? null;
}

export function findTask(doc, placeId) {
  return doc.interpretation.primitive_tasks.find((t) => t.place === placeId) ?? null;
}

/** 'place', 'transition', 'arc', 'fold' (a macro-place of layout.folds) or null. */
export function kindOf(doc, id) {
  if (findPlace(doc, id)) return 'place';
  if (findTransition(doc, id)) return 'transition';
  if (findArc(doc, id)) return 'arc';
  if (isFold(doc, id)) return 'fold';
  return null;
}

/** Is id a macro-place of the layout's folds? */
export function isFold(doc, id) {
  return Object.prototype.hasOwnProperty.call(doc.layout.folds ?? {}, id);
}

export function arcsOf(doc, nodeId) {
  return doc.net.arcs.filter((a) => a.source === nodeId || a.target === nodeId);
}

/** Output transitions of a place through normal arcs (net.py output_transitions). */
export function outputTransitions(doc, placeId) {
  return doc.net.arcs.filter((a) => a.source === placeId && a.kind === 'normal').map((a) => a.target);
}

/** A fresh id `${prefix}${n}` not used by any node or arc. */
export function freshId(doc, prefix, taken = null) {
  const used = taken ?? allIds(doc);
  let n = 1;
  while (used.has(`${prefix}${n}`)) n += 1;
  return `${prefix}${n}`;
}

export function allIds(doc) {
  const ids = new Set();
  for (const p of doc.net.places) ids.add(p.id);
  for (const t of doc.net.transitions) ids.add(t.id);
  for (const a of doc.net.arcs) ids.add(a.id);
  // Macro-places are drawn with data-id too: a node may not take a fold's id.
  for (const f of Object.keys(doc.layout.folds ?? {})) ids.add(f);
  return ids;
}

/** The initial marking {place: tokens}. */
export function initialMarking(doc) {
  const m = {};
  for (const p of doc.net.places) m[p.id] = p.initial_tokens;
  return m;
}

/** True when the net has no usable positions: some node has none, or the
 * positions are degenerate (many nodes on one point, as in Model Checking
 * Contest files that put every node at (100, 100)). */
export function needsLayout(doc) {
  const nodes = doc.layout.nodes;
  const all = [...doc.net.places, ...doc.net.transitions];
  if (all.length === 0) return false;
  if (all.some((n) => !nodes[n.id])) return true;
  const distinct = new Set(all.map((n) => `${nodes[n.id].x},${nodes[n.id].y}`));
  return all.length > 1 && distinct.size < all.length / 2;
}
