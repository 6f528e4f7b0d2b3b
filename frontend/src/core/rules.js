// Editing rules: what the editor allows before it builds a command. They
// mirror the checks of backend/petri/net.py and document.py so the user is
// told at once, but the server remains the judge. DOM-free.

import { evaluateCondition, parseCondition } from './conditions.js';
import { incidenceOf } from './incidence.js';
import { findArc, findPlace, findTransition, isValidId, kindOf } from './model.js';

/** Raised by a command whose rule fails; names the element and the problem
 * like backend NetError. */
export class RuleError extends Error {
  constructor(element, problem) {
    super(element ? `${element}: ${problem}` : problem);
    this.name = 'RuleError';
    this.element = element;
    this.problem = problem;
  }
}

function ok() {
  return { ok: true, reason: null };
}

function no(reason) {
  return { ok: false, reason };
}

/** May an arc of this kind join source to target? (net.py check_structure) */
export function canConnect(doc, source, target, kind = 'normal') {
  const sk = kindOf(doc, source);
  const tk = kindOf(doc, target);
  if (sk !== 'place' && sk !== 'transition') return no(`source ${source} does not exist`);
  if (tk !== 'place' && tk !== 'transition') return no(`target ${target} does not exist`);
  if (sk === tk) return no(`joins two ${sk}s; arcs must join a place and a transition`);
  if (kind === 'inhibitor' && sk !== 'place') return no('an inhibitor arc must go from a place to a transition');
  if (kind !== 'normal' && kind !== 'inhibitor') return no(`unknown arc kind ${kind}`);
  const parallel = doc.net.arcs.some((a) => a.source === source && a.target === target && a.kind === kind);
  if (parallel) return no('parallel arc: the same source, target and kind appear twice');
  return ok();
}

export function checkWeight(weight) {
  if (!Number.isInteger(weight) || weight < 1) return no('weight must be an integer >= 1');
  return ok();
}

/** Tokens within [0, capacity] (net.py Place._tokens_within_capacity). */
export function checkTokens(place, tokens) {
  if (!Number.isInteger(tokens) || tokens < 0) return no('tokens must be an integer >= 0');
  if (place.capacity !== null && place.capacity !== undefined && tokens > place.capacity)
    return no(`initial_tokens ${tokens} exceeds capacity ${place.capacity}`);
  return ok();
}

export function checkCapacity(place, capacity) {
  if (capacity === null) return ok();
  if (!Number.isInteger(capacity) || capacity < 1) return no('capacity must be an integer >= 1 or empty');
  if (place.initial_tokens > capacity)
    return no(`initial_tokens ${place.initial_tokens} exceeds capacity ${capacity}`);
  return ok();
}

/** A new id for an existing element: valid and unused. */
export function checkRename(doc, id, newId) {
  if (!kindOf(doc, id)) return no('no such element');
  if (!isValidId(newId)) return no('an id must be non-empty, without surrounding spaces');
  if (newId !== id && kindOf(doc, newId)) return no(`id ${newId} is already used`);
  return ok();
}

export function checkNewNodeId(doc, id) {
  if (!isValidId(id)) return no('an id must be non-empty, without surrounding spaces');
  if (kindOf(doc, id)) return no('duplicate id');
  return ok();
}

/** Probability in [0, 1]; costs and durations as in interpretation.py. */
export function checkAction(action) {
  if (!isValidId(action.name)) return no('an action needs a name');
  if (!(Number.isFinite(action.cost) && action.cost >= 0)) return no('cost must be >= 0');
  if (!(Number.isFinite(action.reliability) && action.reliability >= 0 && action.reliability <= 1))
    return no('reliability must be between 0 and 1');
  if (action.mean_duration_s !== null && !(Number.isFinite(action.mean_duration_s) && action.mean_duration_s > 0))
    return no('mean duration must be > 0 or empty');
  const params = action.parameters ?? {};
  if (typeof params !== 'object' || params === null || Array.isArray(params)) return no('parameters must be a JSON object');
  const trials = action.trials ?? [];
  if (!Array.isArray(trials)) return no('trials must be a list');
  for (const [i, t] of trials.entries()) {
    // interpretation.py ProblemElementTrial: one row of the trial table of eqs. (1)-(4).
    if (typeof t !== 'object' || t === null || typeof t.element !== 'string' || t.element === '') return no(`trial ${i + 1} needs an element name`);
    if (!(Number.isFinite(t.reliability) && t.reliability >= 0 && t.reliability <= 1)) return no(`trial ${t.element}: reliability must be between 0 and 1`);
    if (!(Number.isFinite(t.cost) && t.cost >= 0)) return no(`trial ${t.element}: cost must be >= 0`);
    const extra = Object.keys(t).filter((k) => !['element', 'reliability', 'cost'].includes(k));
    if (extra.length) return no(`trial ${t.element}: unknown field ${extra[0]}`);
  }
  return ok();
}

/** timing.py TransitionTiming._consistent. */
export function checkTiming(timing) {
  if (!['timed', 'immediate'].includes(timing.kind)) return no(`unknown kind ${timing.kind}`);
  if (timing.kind === 'timed' && timing.weight !== null) return no('a timed transition takes a rate, not a weight');
  if (timing.kind === 'immediate' && timing.rate_per_s !== null)
    return no('an immediate transition takes a weight, not a rate');
  if (timing.rate_per_s !== null && !(timing.rate_per_s > 0)) return no('rate must be > 0');
  if (timing.weight !== null && !(timing.weight > 0)) return no('weight must be > 0');
  if (!Number.isInteger(timing.priority) || timing.priority < 1) return no('priority must be an integer >= 1');
  if (!['single', 'infinite'].includes(timing.server)) return no(`unknown server ${timing.server}`);
  return ok();
}

/** Is this place an operator control place (paper IV: the operator may insert or remove its tokens)? */
export function isControlPlace(doc, id) {
  const p = findPlace(doc, id);
  return Boolean(p && p.role === 'control');
}

export function requireRule(element, verdict) {
  if (!verdict.ok) throw new RuleError(element, verdict.reason);
}

export function requirePlace(doc, id) {
  const p = findPlace(doc, id);
  if (!p) throw new RuleError(id, 'no such place');
  return p;
}

export function requireTransition(doc, id) {
  const t = findTransition(doc, id);
  if (!t) throw new RuleError(id, 'no such transition');
  return t;
}

export function requireArc(doc, id) {
  const a = findArc(doc, id);
  if (!a) throw new RuleError(`arc ${id}`, 'no such arc');
  return a;
}

// ---- the firing rule (token game) ------------------------------------------

/**
 * The firing rule of backend/petri/semantics.py, compiled once per document
 * for the token game: t is enabled at m when every input place holds at
 * least w(p, t) tokens, every inhibitor place fewer than its inhibitor
 * weight, firing exceeds no capacity (the strict capacity rule), and, in an
 * interpreted net, the transition's condition holds for the events set
 * (paper II.A). Firing gives m'(p) = m(p) - w(p, t) + w(t, p) (Murata 1989,
 * eq. 6). House rule: the server owns the firing rule; this copy is held
 * equal to it by tests/e2e/test_rule_parity.py on every example and
 * reference net.
 */
export class FiringRule {
  constructor(doc) {
    this.transitions = doc.net.transitions.map((t) => t.id);
    const incidence = incidenceOf(doc);
    this.incidence = incidence;
    this.capacity = new Map(doc.net.places.filter((p) => p.capacity !== null && p.capacity !== undefined).map((p) => [p.id, p.capacity]));
    this.inhibitors = Object.fromEntries(this.transitions.map((t) => [t, {}]));
    for (const a of doc.net.arcs) if (a.kind === 'inhibitor' && this.inhibitors[a.target]) this.inhibitors[a.target][a.source] = a.weight;
    this.conditions = {};
    for (const [t, text] of Object.entries(doc.interpretation?.conditions ?? {})) {
      if (!this.inhibitors[t] || !text || !text.trim()) continue;
      try {
        this.conditions[t] = { text, tree: parseCondition(text) };
      } catch {
        this.conditions[t] = { text, tree: null }; // a condition that does not parse never holds
      }
    }
    // The tests run over a transition's places in the net's place order, as
    // the server's compiled net does, so both name the same place at fault.
    const order = new Map(doc.net.places.map((p, i) => [p.id, i]));
    const sorted = (m) => Object.entries(m).sort((x, y) => (order.get(x[0]) ?? 0) - (order.get(y[0]) ?? 0));
    this.tests = Object.fromEntries(this.transitions.map((t) => [t, { pre: sorted(incidence[t].pre), inhibit: sorted(this.inhibitors[t]), post: sorted(incidence[t].post) }]));
    // The transitions whose enabling a place can change: after a firing only those are tested again.
    this.byPlace = new Map();
    const touch = (p, t) => (this.byPlace.get(p) ?? this.byPlace.set(p, new Set()).get(p)).add(t);
    for (const t of this.transitions) {
      for (const p of Object.keys(incidence[t].pre)) touch(p, t);
      for (const p of Object.keys(incidence[t].post)) touch(p, t);
      for (const p of Object.keys(this.inhibitors[t])) touch(p, t);
    }
  }

  /**
   * Why t cannot fire at m, or null when it can: the first failing test, in
   * semantics.py's order (input places, inhibitors, capacities; each over the
   * places in net order), then the condition.
   *
   * @returns {null|{kind: 'short'|'inhibitor'|'capacity'|'condition', place?: string, message: string}}
   */
  whyNot(m, t, events = null) {
    const { pre } = this.incidence[t];
    const tests = this.tests[t];
    for (const [p, w] of tests.pre) {
      const n = m[p] ?? 0;
      if (n < w) return { kind: 'short', place: p, message: `place ${p} holds ${n} token(s), needs ${w}` };
    }
    for (const [p, w] of tests.inhibit) {
      const n = m[p] ?? 0;
      if (n >= w) return { kind: 'inhibitor', place: p, message: `inhibitor place ${p} holds ${n} token(s), must hold fewer than ${w}` };
    }
    for (const [p, w] of tests.post) {
      const cap = this.capacity.get(p);
      if (cap !== undefined && (m[p] ?? 0) - (pre[p] ?? 0) + w > cap) return { kind: 'capacity', place: p, message: `place ${p} would exceed its capacity ${cap}` };
    }
    const c = this.conditions[t];
    if (c && events !== null && !(c.tree && evaluateCondition(c.tree, events))) return { kind: 'condition', message: `condition ${c.text} is false for the events set` };
    return null;
  }

  enabled(m, events = null) {
    return this.transitions.filter((t) => this.whyNot(m, t, events) === null);
  }

  /** The marking after firing t at m (throws RuleError naming why when t is not enabled). */
  fire(m, t, events = null) {
    const why = this.whyNot(m, t, events);
    if (why) throw new RuleError(`transition ${t}`, why.message);
    const next = { ...m };
    const { pre, post } = this.incidence[t];
    for (const [p, w] of Object.entries(pre)) next[p] = (next[p] ?? 0) - w;
    for (const [p, w] of Object.entries(post)) next[p] = (next[p] ?? 0) + w;
    return next;
  }

  /** Transitions whose enabling may differ after t fired (they share a place with it). */
  affectedBy(t) {
    const out = new Set();
    const { pre, post } = this.incidence[t];
    for (const p of [...Object.keys(pre), ...Object.keys(post)]) for (const u of this.byPlace.get(p) ?? []) out.add(u);
    return out;
  }
}
