// The monitor's message reducer: websocket messages in, the run view state
// out. The server owns the firing rule; the browser shows what it says: the
// marking comes from the snapshot and the `state` messages, and in between
// from the records: `marking_after` of a firing when the server sends it,
// else the state equation m' = m - Pre(., t) + Post(., t) (Murata 1989,
// eq. 6) applied to the transition the server reports fired (no enabling
// decision is taken here), `delta` of an operator token change, `marking`
// of run_started / run_finished. Records carry a strictly increasing `seq`
// (backend/executor/records.py): a duplicate (seq already seen) is dropped,
// an early one (a gap before it) is held back until the gap is filled, so
// the log and the marking never double or skip a record. DOM-free and pure.

export const LOG_LIMIT = 5000;

/**
 * What this reducer reads of each service message (backend/api/messages.py,
 * published as docs/ws-messages.schema.json): frontend/tests/ws.test.mjs
 * checks every field named here exists there, and every message type there
 * is handled here, so a change of the protocol fails a test.
 */
export const WS_FIELDS = Object.freeze({
  snapshot: ['type', 'state', 'marking', 'enabled', 'running', 'last_seq', 'stepping', 'step_pending'],
  state: ['type', 'state', 'marking', 'enabled', 'running', 'last_seq', 'stepping', 'step_pending'],
  record: ['type', 'record'],
  records: ['type', 'records'],
  heartbeat: ['type', 't'],
  error: ['type', 'code', 'message'],
});
export const RUNNING_ACTION_FIELDS = Object.freeze(['place', 'action', 'server', 'request_id', 'started_at']);
export const RECORD_FIELDS = Object.freeze(['seq', 'type']);

/** A reported firing applied by the state equation; `inc` is the transition's entry of core/incidence.js incidenceOf. */
function fireReported(marking, inc) {
  const m = { ...marking };
  for (const [p, w] of Object.entries(inc.pre)) m[p] = (m[p] ?? 0) - w;
  for (const [p, w] of Object.entries(inc.post)) m[p] = (m[p] ?? 0) + w;
  return m;
}

export function initialRunState(incidence = null) {
  return {
    incidence,
    runState: null,
    marking: {},
    enabled: [],
    running: [],
    lastSeq: -1,
    log: [],
    pending: {},
    gap: false,
    fired: [],
    breakpoints: [],
    // Step mode on a net without a step place (docs/execution.md): the run is
    // held and `stepPending` firings granted by the operator are still to come.
    stepping: false,
    stepPending: 0,
    learned: {},
    snapshotSeq: null,
    error: null,
  };
}

const RUN_STATE_OF = {
  run_started: 'running',
  paused: 'paused',
  resumed: 'running',
  step_granted: 'paused',
  breakpoint_hit: 'paused',
  stopped: 'stopped',
  run_finished: 'finished',
};

function appendLog(log, record) {
  const next = log.length >= LOG_LIMIT ? log.slice(log.length - LOG_LIMIT + 1) : log.slice();
  next.push(record);
  return next;
}

/** Apply one in-order record to the view (marking, running actions, state). */
function applyRecord(state, record) {
  let { marking, running, enabled, runState, learned, stepping, stepPending } = state;
  const fired = [];
  switch (record.type) {
    case 'step_granted':
      stepping = true;
      stepPending = record.pending;
      break;
    case 'resumed':
    case 'stopped':
      stepping = false;
      stepPending = 0;
      break;
    case 'run_started':
    case 'run_finished':
      if (record.marking) marking = { ...record.marking };
      stepping = false;
      stepPending = 0;
      break;
    case 'fired':
      if (Number.isInteger(record.step_pending)) stepPending = record.step_pending;
      if (record.marking_after) marking = { ...record.marking_after };
      else if (state.incidence?.[record.transition]) marking = fireReported(marking, state.incidence[record.transition]);
      fired.push(record.transition);
      if (record.consumed?.length) running = running.filter((r) => !record.consumed.includes(r.request_id));
      break;
    case 'token_changed':
      marking = { ...marking, [record.place]: (marking[record.place] ?? 0) + record.delta };
      break;
    case 'dispatched':
      running = [
        ...running.filter((r) => r.request_id !== record.request_id),
        {
          place: record.place,
          action: record.action,
          server: record.server ?? null,
          request_id: record.request_id,
          started_at: record.t ?? null,
          status: 'running',
        },
      ];
      break;
    case 'action_finished':
      running = running.map((r) => (r.request_id === record.request_id ? { ...r, status: record.status } : r));
      break;
    case 'action_cancelled':
      running = running.filter((r) => r.request_id !== record.request_id);
      break;
    default:
      break;
  }
  if (record.marking && record.type !== 'run_started' && record.type !== 'run_finished') marking = { ...record.marking };
  if (Array.isArray(record.enabled)) enabled = [...record.enabled];
  if (record.probabilities && record.place) learned = { ...learned, [record.place]: { ...record.probabilities } };
  if (record.type in RUN_STATE_OF) runState = RUN_STATE_OF[record.type];
  return { ...state, marking, running, enabled, runState, learned, stepping, stepPending, fired: [...state.fired, ...fired] };
}

function drain(state) {
  let s = state;
  for (;;) {
    const next = s.pending[s.lastSeq + 1];
    if (next === undefined) break;
    const { [s.lastSeq + 1]: _, ...rest } = s.pending;
    s = { ...applyRecord({ ...s, pending: rest }, next), lastSeq: next.seq, log: appendLog(s.log, next) };
  }
  return { ...s, gap: Object.keys(s.pending).length > 0 };
}

/** Breakpoints come as {transitions: [...], places: [...]} from the service; the view keeps one list of ids. */
export function flatBreakpoints(b) {
  if (!b) return null;
  if (Array.isArray(b)) return [...b];
  return [...(b.transitions ?? []), ...(b.places ?? [])];
}

/**
 * A coalescable `state` message (backend/api/messages.py StateMsg): the run's
 * state, marking, enabled transitions and running actions as of its
 * last_seq. It is applied whole only when it describes exactly the records
 * already applied; an older one is stale, a newer one waits for its records.
 */
function applyState(state, msg) {
  const seq = msg.last_seq ?? -1;
  if (seq < state.lastSeq) return state;
  if (seq > state.lastSeq) return msg.state ? { ...state, runState: msg.state } : state;
  return {
    ...state,
    runState: msg.state ?? state.runState,
    marking: msg.marking ? { ...msg.marking } : state.marking,
    enabled: Array.isArray(msg.enabled) ? [...msg.enabled] : state.enabled,
    running: Array.isArray(msg.running) ? msg.running.map((r) => ({ status: 'running', ...r })) : state.running,
    ...steppingOf(msg, state),
  };
}

/** Step mode as a snapshot or state message reports it (absent: unchanged). */
function steppingOf(msg, state) {
  if (typeof msg.stepping !== 'boolean') return { stepping: state.stepping, stepPending: state.stepPending };
  return { stepping: msg.stepping, stepPending: msg.stepping ? (msg.step_pending ?? 0) : 0 };
}

function applySnapshot(state, msg) {
  const seq = msg.last_seq ?? -1;
  // An older snapshot than what we already show (a stale reconnect) changes nothing.
  if (seq < state.lastSeq) return state;
  const pending = {};
  for (const [k, r] of Object.entries(state.pending)) if (Number(k) > seq) pending[k] = r;
  const next = {
    ...state,
    marking: { ...(msg.marking ?? {}) },
    enabled: [...(msg.enabled ?? [])],
    running: (msg.running ?? []).map((r) => ({ status: 'running', ...r })),
    runState: msg.state ?? state.runState,
    breakpoints: flatBreakpoints(msg.breakpoints) ?? state.breakpoints,
    learned: msg.learned ? { ...msg.learned } : state.learned,
    ...steppingOf(msg, state),
    lastSeq: seq,
    snapshotSeq: seq,
    pending,
  };
  return drain(next);
}

/** Records at or below the snapshot's seq only fill the log (their effect is already in the snapshot). */
function backfill(state, record) {
  if (state.log.some((r) => r.seq === record.seq)) return state;
  const log = [...state.log, record].sort((a, b) => a.seq - b.seq);
  return { ...state, log: log.length > LOG_LIMIT ? log.slice(log.length - LOG_LIMIT) : log };
}

/**
 * The reducer. Messages of the service (docs/ws-messages.schema.json):
 * snapshot, record, state, heartbeat, error; and of the view itself:
 * {type: 'records', records} (a REST catch-up page), {type: 'status', ...}
 * (a change made through REST, e.g. a breakpoint),
 * {type: 'consumed_fired'} (the view has animated the firings).
 */
export function reduceRun(state, msg) {
  switch (msg.type) {
    case 'snapshot':
      return applySnapshot(state, msg);
    case 'record':
      return reduceRecord(state, msg.record);
    case 'records':
      return msg.records.reduce(reduceRecord, state);
    case 'state':
      return applyState(state, msg);
    case 'status': {
      // A view-local change (e.g. a breakpoint just set through REST).
      const s = { ...state };
      if (msg.state) s.runState = msg.state;
      if (msg.breakpoints) s.breakpoints = flatBreakpoints(msg.breakpoints);
      return s;
    }
    case 'consumed_fired':
      return state.fired.length ? { ...state, fired: [] } : state;
    case 'error':
      return { ...state, error: { code: msg.code, message: msg.message } };
    default:
      return state;
  }
}

function reduceRecord(state, record) {
  if (!record || !Number.isInteger(record.seq)) return state;
  if (record.seq <= state.lastSeq) {
    if (state.snapshotSeq !== null && record.seq <= state.snapshotSeq) return backfill(state, record);
    return state; // a duplicate
  }
  if (record.seq === state.lastSeq + 1) {
    const s = { ...applyRecord(state, record), lastSeq: record.seq, log: appendLog(state.log, record) };
    return drain(s);
  }
  if (state.pending[record.seq]) return state; // a duplicate of a held-back record
  return { ...state, pending: { ...state.pending, [record.seq]: record }, gap: true };
}

/** A one-line text for the record log panel. */
export function describeRecord(r) {
  switch (r.type) {
    case 'run_started':
      return `run started (seed ${r.seed})`;
    case 'fired':
      return `fired ${r.transition}${r.events?.length ? ` on ${r.events.join(', ')}` : ''}${Number.isInteger(r.step_pending) ? ` (step, ${r.step_pending} pending)` : ''}`;
    case 'dispatched':
      // the selection says how the action was chosen (policy; exploration draw or from p)
      return `dispatched ${r.action} for ${r.place}${r.server ? ` on ${r.server}` : ''}${r.selection?.reason ? ` — ${r.selection.reason}` : ''}`;
    case 'action_started':
      return `started ${r.request_id} (${r.place})`;
    case 'event':
      return `event ${r.event}${r.place ? ` from ${r.place}` : ''}${r.ignored ? ' (ignored)' : ''}`;
    case 'action_finished':
      return `${r.action ?? r.request_id} finished: ${r.status}${r.duration_s != null ? ` in ${r.duration_s.toFixed(2)} s` : ''}`;
    case 'action_cancelled':
      return `cancelled ${r.request_id}: ${r.reason}`;
    case 'token_changed':
      return `${r.who ?? 'operator'} ${r.delta > 0 ? 'inserted' : 'removed'} a token ${r.delta > 0 ? 'into' : 'from'} ${r.place}${r.why ? `: ${r.why}` : ''}`;
    case 'paused':
      return `paused by ${r.who}${r.why ? `: ${r.why}` : ''}`;
    case 'resumed':
      return `resumed by ${r.who}${r.why ? `: ${r.why}` : ''}${r.cleared_steps ? ` (${r.cleared_steps} unspent step${r.cleared_steps === 1 ? '' : 's'} dropped)` : ''}`;
    case 'step_granted':
      return `${r.who} granted a step (${r.pending} pending)${r.why && r.why !== 'step' ? `: ${r.why}` : ''}`;
    case 'breakpoint_hit':
      return `breakpoint at ${r.transition ?? r.place}`;
    case 'stopped':
      return `stopped by ${r.who}${r.why ? `: ${r.why}` : ''}`;
    case 'run_finished':
      return `run finished (${r.reason}) after ${r.firings} firings`;
    default:
      return r.type;
  }
}
