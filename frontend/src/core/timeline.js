// The run timeline (a Gantt chart of a run), DOM-free: one lane per task
// server (and one for operator actions), one bar per primitive action from
// its dispatch to its finish (or cancellation), coloured by outcome, and
// marks for pauses, resumes, steps, token changes and breakpoints. Records
// are added incrementally (live runs) in seq order; time is the records'
// `t` (seconds from the run's start, per incarnation, continued across
// incarnations so bars of a resumed run follow the earlier ones).

export const OPERATOR_LANE = 'operator';
const MARKS = new Set(['paused', 'resumed', 'step_granted', 'token_changed', 'breakpoint_hit', 'stopped']);

export class TimelineModel {
  constructor() {
    this.lanes = []; // lane names, in the order they first appear (operator last)
    this.bars = []; // {id, lane, place, action, start, end|null, outcome}
    this.marks = []; // {seq, t, kind, text}
    this.byRequest = new Map(); // request id -> bar
    this.running = new Set(); // bars not finished yet
    this.records = new Map(); // request id -> [seq...] (the records of a bar)
    this.end = 0; // the latest time seen
    this.lastSeq = -1;
    this.offset = 0; // added to t: the end of the previous incarnation
    this.changed = []; // bars changed since the last take()
    this.marksChanged = 0;
  }

  lane(name) {
    if (!this.lanes.includes(name)) {
      const i = this.lanes.indexOf(OPERATOR_LANE);
      if (i >= 0 && name !== OPERATOR_LANE) this.lanes.splice(i, 0, name);
      else this.lanes.push(name);
    }
    return name;
  }

  /** Add records (in seq order; ones already seen are dropped). */
  add(records) {
    for (const r of records) {
      if (typeof r.seq !== 'number' || r.seq <= this.lastSeq) continue;
      this.lastSeq = r.seq;
      if (r.type === 'run_started' && r.seq > 1) this.offset = this.end; // a new incarnation: its t restarts at 0
      const t = (typeof r.t === 'number' ? r.t : 0) + this.offset;
      if (t > this.end) this.end = t;
      const rid = r.request_id;
      if (rid) {
        const list = this.records.get(rid) ?? [];
        list.push(r.seq);
        this.records.set(rid, list);
      }
      if (r.type === 'dispatched') {
        const bar = { id: rid, lane: this.lane(r.server ?? 'local'), place: r.place, action: r.action, start: t, end: null, outcome: 'running', selection: r.selection ?? null, seq: r.seq };
        this.bars.push(bar);
        this.byRequest.set(rid, bar);
        this.running.add(bar);
        this.changed.push(bar);
      } else if ((r.type === 'action_finished' && !r.ignored) || r.type === 'action_cancelled') {
        const bar = this.byRequest.get(rid);
        if (bar && bar.end === null) {
          bar.end = t;
          bar.outcome = r.type === 'action_cancelled' ? 'cancelled' : r.status;
          this.running.delete(bar);
          this.changed.push(bar);
        }
      } else if (r.type === 'run_started' && r.seq > 1) {
        // Actions of the earlier incarnation that never finished were dropped with it.
        for (const bar of this.running) {
          bar.end = t;
          bar.outcome = 'interrupted';
          this.changed.push(bar);
        }
        this.running.clear();
      }
      if (MARKS.has(r.type)) {
        this.lane(OPERATOR_LANE);
        this.marks.push({ seq: r.seq, t, kind: r.type, text: markText(r) });
        this.marksChanged += 1;
      }
    }
  }

  /** Bars changed since the last call (for incremental drawing). */
  take() {
    const out = this.changed;
    this.changed = [];
    return out;
  }

  /** Bars still running (their right end follows the clock). */
  open() {
    return [...this.running];
  }
}

function markText(r) {
  switch (r.type) {
    case 'paused':
      return `paused by ${r.who}: ${r.why}`;
    case 'resumed':
      return `resumed by ${r.who}: ${r.why}`;
    case 'step_granted':
      return `step by ${r.who} (${r.pending} pending)`;
    case 'token_changed':
      return `${r.delta > 0 ? '+' : ''}${r.delta} token(s) ${r.place} by ${r.who}: ${r.why}`;
    case 'breakpoint_hit':
      return `breakpoint ${r.transition ?? r.place}`;
    case 'stopped':
      return `stopped by ${r.who}: ${r.why}`;
    default:
      return r.type;
  }
}

/**
 * The Wilson score interval of a success rate (Wilson 1927; Agresti and
 * Coull 1998): successes k of n trials at 95 % (z = 1.96). Unlike the normal
 * approximation it stays inside [0, 1] and is defined for k = 0 or k = n.
 * Returns null for n = 0 (no trial: the estimate is the optimistic prior).
 */
export function wilsonInterval(k, n, z = 1.959963984540054) {
  if (!(n > 0)) return null;
  const p = k / n;
  const z2 = z * z;
  const centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const half = (z * Math.sqrt((p * (1 - p)) / n + z2 / (4 * n * n))) / (1 + z2 / n);
  return [Math.max(0, centre - half), Math.min(1, centre + half)];
}
