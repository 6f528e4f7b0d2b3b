// The monitor reducer: records applied once each, in seq order, whatever the
// arrival order; duplicates dropped; a reconnect snapshot replaces the view
// without doubling records. The second method: an independent fold of the
// sorted, deduplicated record list.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { describeRecord, initialRunState, reduceRun } from '../src/core/reducer.js';

/** A deterministic run of a two-place loop p <-> q driven by t1 (p->q) and t2 (q->p), with operator tokens. */
function makeRecords(n, seed = 7) {
  let x = seed;
  const rand = () => ((x = (x * 1103515245 + 12345) % 2147483648) / 2147483648);
  const recs = [{ seq: 0, t: 0, type: 'run_started', run_id: 'r', net: 'n', seed, marking: { p: 2, q: 0 } }];
  let m = { p: 2, q: 0 };
  for (let seq = 1; seq < n; seq += 1) {
    const r = rand();
    if (r < 0.2) {
      recs.push({ seq, t: seq, type: 'token_changed', place: 'p', delta: 1, who: 'operator', why: 'test' });
      m = { ...m, p: m.p + 1 };
    } else if (m.p > 0 && r < 0.6) {
      m = { p: m.p - 1, q: m.q + 1 };
      recs.push({ seq, t: seq, type: 'fired', transition: 't1', marking_after: { ...m } });
    } else if (m.q > 0) {
      m = { p: m.p + 1, q: m.q - 1 };
      recs.push({ seq, t: seq, type: 'fired', transition: 't2', marking_after: { ...m } });
    } else {
      recs.push({ seq, t: seq, type: 'dispatched', place: 'p', action: 'a', server: 's', request_id: `r${seq}` });
    }
  }
  return { recs, final: m };
}

/** Independent expected marking: walk the records in seq order. */
function expectedMarking(recs) {
  let m = {};
  for (const r of [...recs].sort((a, b) => a.seq - b.seq)) {
    if (r.marking) m = { ...r.marking };
    if (r.marking_after) m = { ...r.marking_after };
    if (r.type === 'token_changed') m = { ...m, [r.place]: (m[r.place] ?? 0) + r.delta };
  }
  return m;
}

const feed = (state, recs) => recs.reduce((s, r) => reduceRun(s, { type: 'record', record: r }), state);

test('in-order records give the marking of the last record', () => {
  const { recs, final } = makeRecords(300);
  const s = feed(initialRunState(), recs);
  assert.deepEqual(s.marking, final);
  assert.deepEqual(s.marking, expectedMarking(recs));
  assert.equal(s.lastSeq, 299);
  assert.deepEqual(s.log.map((r) => r.seq), recs.map((r) => r.seq));
  assert.equal(s.runState, 'running');
});

test('shuffled and duplicated records give the same view and a log without gaps or doubles', () => {
  const { recs, final } = makeRecords(200);
  let x = 3;
  const rand = () => ((x = (x * 16807) % 2147483647) / 2147483647);
  const withDups = [...recs, ...recs.filter(() => rand() < 0.3)];
  // Keep seq 0 first (the run start is the first thing a socket sends), shuffle the rest.
  const rest = withDups.slice(1);
  for (let i = rest.length - 1; i > 0; i -= 1) {
    const j = Math.floor(rand() * (i + 1));
    [rest[i], rest[j]] = [rest[j], rest[i]];
  }
  const s = feed(initialRunState(), [recs[0], ...rest]);
  assert.deepEqual(s.marking, final);
  assert.deepEqual(s.log.map((r) => r.seq), recs.map((r) => r.seq));
  assert.equal(s.gap, false);
  assert.deepEqual(s.pending, {});
});

test('a gap holds later records back until it is filled', () => {
  const { recs } = makeRecords(10);
  let s = feed(initialRunState(), recs.slice(0, 4));
  s = feed(s, [recs[6], recs[5]]);
  assert.equal(s.lastSeq, 3);
  assert.equal(s.gap, true);
  assert.deepEqual(s.marking, expectedMarking(recs.slice(0, 4)));
  s = feed(s, [recs[4]]);
  assert.equal(s.lastSeq, 6);
  assert.equal(s.gap, false);
  assert.deepEqual(s.marking, expectedMarking(recs.slice(0, 7)));
});

test('reconnect: a snapshot then the missed records, some of them already seen, apply once', () => {
  const { recs, final } = makeRecords(50);
  // The client saw 0..19, dropped; the server has reached 34 when it reconnects (after=19).
  let s = feed(initialRunState(), recs.slice(0, 20));
  const at34 = expectedMarking(recs.slice(0, 35));
  s = reduceRun(s, { type: 'snapshot', marking: at34, enabled: ['t1'], running: [], last_seq: 34, state: 'running' });
  assert.deepEqual(s.marking, at34);
  // The server replays 20..34 (already in the snapshot) and then goes on with 35..49; 30 arrives twice.
  s = feed(s, [...recs.slice(20, 35), recs[30], ...recs.slice(35)]);
  assert.deepEqual(s.marking, final);
  assert.deepEqual(s.log.map((r) => r.seq), recs.map((r) => r.seq));
  assert.deepEqual(s.enabled, ['t1']);
});

test('late attach: a snapshot first, records after it; a stale snapshot is ignored', () => {
  const { recs, final } = makeRecords(30);
  let s = reduceRun(initialRunState(), {
    type: 'snapshot',
    marking: expectedMarking(recs.slice(0, 10)),
    enabled: [],
    running: [{ place: 'p', action: 'a', server: 's', request_id: 'x', started_at: 1 }],
    last_seq: 9,
    state: 'paused',
  });
  assert.equal(s.runState, 'paused');
  assert.equal(s.running[0].server, 's');
  s = feed(s, recs.slice(10));
  assert.deepEqual(s.marking, final);
  const stale = reduceRun(s, { type: 'snapshot', marking: {}, last_seq: 5 });
  assert.equal(stale, s);
});

test('dispatched / action_finished / fired track the running primitive actions', () => {
  let s = initialRunState();
  const rs = [
    { seq: 0, type: 'run_started', marking: { p: 1 }, seed: 1 },
    { seq: 1, type: 'dispatched', place: 'p', action: 'locate16', server: 'vision', request_id: 'q1', t: 0.5 },
    { seq: 2, type: 'action_finished', place: 'p', request_id: 'q1', action: 'locate16', status: 'success' },
    { seq: 3, type: 'fired', transition: 't', consumed: ['q1'], marking_after: { p: 0, q: 1 } },
    { seq: 4, type: 'paused', who: 'operator', why: 'look' },
  ];
  s = feed(s, rs.slice(0, 2));
  assert.deepEqual(s.running.map((r) => [r.action, r.server, r.started_at, r.status]), [['locate16', 'vision', 0.5, 'running']]);
  s = feed(s, rs.slice(2, 3));
  assert.equal(s.running[0].status, 'success');
  s = feed(s, rs.slice(3));
  assert.deepEqual(s.running, []);
  assert.deepEqual(s.fired, ['t']);
  assert.equal(s.runState, 'paused');
  assert.deepEqual(reduceRun(s, { type: 'consumed_fired' }).fired, []);
  assert.match(describeRecord(rs[1]), /locate16 for p on vision/);
});

test('a REST catch-up page goes through the same path', () => {
  const { recs, final } = makeRecords(40);
  const s = reduceRun(initialRunState(), { type: 'records', records: [...recs].reverse() });
  // Arriving newest first, only seq 0.. can start the sequence: the rest is held until it drains.
  assert.deepEqual(s.marking, final);
  assert.equal(s.lastSeq, 39);
});

test('state messages: applied when they describe the records seen, ignored when stale, held when ahead', () => {
  const { recs } = makeRecords(10);
  let s = reduceRun(initialRunState(), { type: 'snapshot', marking: { p: 2, q: 0 }, enabled: [], running: [], last_seq: 0, state: 'running' });
  s = feed(s, recs.slice(1, 5));
  const seen = { ...s.marking };
  const stale = reduceRun(s, { type: 'state', state: 'running', marking: { p: 99 }, enabled: ['x'], running: [], last_seq: 2 });
  assert.deepEqual(stale.marking, seen);
  const ahead = reduceRun(s, { type: 'state', state: 'paused', marking: { p: 99 }, enabled: ['x'], running: [], last_seq: 7 });
  assert.deepEqual(ahead.marking, seen);
  assert.equal(ahead.runState, 'paused');
  const now = reduceRun(s, { type: 'state', state: 'running', marking: seen, enabled: ['t1', 't2'], running: [{ place: 'p', action: 'a', request_id: 'r', started_at: 5 }], last_seq: 4 });
  assert.deepEqual(now.enabled, ['t1', 't2']);
  assert.equal(now.running[0].started_at, 5);
  const bp = reduceRun(now, { type: 'snapshot', marking: seen, enabled: [], running: [], last_seq: 4, breakpoints: { transitions: ['t1'], places: ['p'] } });
  assert.deepEqual(bp.breakpoints, ['t1', 'p']);
});

test('records numbered from 1 after a snapshot at 0 (the service numbers records from 1)', () => {
  const recs = [1, 2, 3].map((seq) => ({ seq, type: 'token_changed', place: 'c', delta: 1, who: 'op', why: 'x' }));
  let s = reduceRun(initialRunState(), { type: 'snapshot', marking: { c: 0 }, enabled: [], running: [], last_seq: 0, state: 'created' });
  s = feed(s, [recs[2], recs[0], recs[1], recs[1]]);
  assert.equal(s.marking.c, 3);
  assert.deepEqual(s.log.map((r) => r.seq), [1, 2, 3]);
});

test('firings reported without marking_after are applied with the net incidence (checked against replayTrace)', async () => {
  const { incidenceOf } = await import('../src/core/incidence.js');
  const { replayTrace } = await import('../src/core/replay.js');
  const { emptyDocument, newArc, newPlace, newTransition } = await import('../src/core/model.js');
  // p <-> q loop with weight 2 out of t1, and an operator control place c feeding t3.
  const doc = emptyDocument();
  doc.net.places.push(newPlace('p', { initial_tokens: 2 }), newPlace('q'), newPlace('c', { role: 'control' }));
  doc.net.transitions.push(newTransition('t1'), newTransition('t2'), newTransition('t3'));
  doc.net.arcs.push(newArc('p', 't1'), newArc('t1', 'q', { weight: 2 }), newArc('q', 't2', { weight: 2 }), newArc('t2', 'p'), newArc('c', 't3'), newArc('t3', 'p'));
  const trace = ['t1', 't2', 't1', 't1', 't2', 't2'];
  const recs = trace.map((t, i) => ({ seq: i + 1, type: 'fired', transition: t, marking_after: null }));
  let s = reduceRun(initialRunState(incidenceOf(doc)), { type: 'snapshot', marking: { p: 2 }, enabled: [], running: [], last_seq: 0, state: 'running' });
  s = feed(s, [recs[3], recs[0], recs[5], recs[1], recs[2], recs[4], recs[2]]);
  const expected = replayTrace(doc, trace).markings.at(-1);
  for (const p of ['p', 'q', 'c']) assert.equal(s.marking[p] ?? 0, expected[p], p);
  // An operator token into c, then t3: marking follows.
  s = feed(s, [{ seq: 8, type: 'fired', transition: 't3', marking_after: null }, { seq: 7, type: 'token_changed', place: 'c', delta: 1, who: 'api', why: 'go' }]);
  assert.equal(s.marking.c, 0);
  assert.equal(s.marking.p, expected.p + 1);
});

/** A stepped run as the executor records it (backend/executor/interpreter.py step()). */
function steppedRecords() {
  return [
    { seq: 1, type: 'run_started', run_id: 'r', net: 'n', seed: 0, marking: { p0: 1 } },
    { seq: 2, type: 'paused', who: 'api', why: 'step mode', suspend: false },
    { seq: 3, type: 'step_granted', who: 'api', why: 'step', pending: 1 },
    { seq: 4, type: 'step_granted', who: 'api', why: 'look', pending: 2 },
    { seq: 5, type: 'fired', transition: 't0', step_pending: 1, marking_after: { m1: 1 } },
    { seq: 6, type: 'dispatched', place: 'm1', action: 'a', server: 'puma', request_id: 'r:1' },
    { seq: 7, type: 'action_finished', place: 'm1', request_id: 'r:1', action: 'a', status: 'success' },
    { seq: 8, type: 'fired', transition: 't1', step_pending: 0, consumed: ['r:1'], marking_after: { m2: 1 } },
    { seq: 9, type: 'step_granted', who: 'api', why: 'step', pending: 1 },
    { seq: 10, type: 'resumed', who: 'api', why: 'go', cleared_steps: 1 },
    { seq: 11, type: 'fired', transition: 't2', marking_after: { p3: 1 } },
  ];
}

/** Second method: the step state after each record, folded by hand from the record meanings. */
function expectedStepping(recs) {
  let stepping = false;
  let pending = 0;
  for (const r of [...recs].sort((a, b) => a.seq - b.seq)) {
    if (r.type === 'step_granted') [stepping, pending] = [true, r.pending];
    else if (r.type === 'fired' && r.step_pending !== undefined) pending = r.step_pending;
    else if (['resumed', 'stopped', 'run_started', 'run_finished'].includes(r.type)) [stepping, pending] = [false, 0];
  }
  return { stepping, pending };
}

test('step mode: held while stepping, grants counted down by the stepped firings, resume leaves it', () => {
  const recs = steppedRecords();
  const snap = { type: 'snapshot', marking: {}, enabled: [], running: [], last_seq: 0, state: 'created' };
  for (let k = 1; k <= recs.length; k += 1) {
    const s = feed(reduceRun(initialRunState(), snap), recs.slice(0, k));
    const want = expectedStepping(recs.slice(0, k));
    assert.equal(s.stepping, want.stepping, `after seq ${k}`);
    assert.equal(s.stepPending, want.pending, `after seq ${k}`);
  }
  const at8 = feed(reduceRun(initialRunState(), snap), recs.slice(0, 8));
  assert.equal(at8.runState, 'paused');
  assert.deepEqual(at8.marking, { m2: 1 });
  assert.deepEqual([at8.stepping, at8.stepPending], [true, 0]);
  const end = feed(reduceRun(initialRunState(), snap), recs);
  assert.deepEqual([end.runState, end.stepping, end.stepPending], ['running', false, 0]);
  // arrival order does not matter: reversed records give the same view
  const reversed = feed(reduceRun(initialRunState(), snap), [...recs.slice(0, 9)].reverse());
  assert.deepEqual([reversed.stepping, reversed.stepPending, reversed.lastSeq], [true, 1, 9]);
});

test('step mode from a snapshot (late attach) and from state messages', () => {
  let s = reduceRun(initialRunState(), { type: 'snapshot', marking: { m1: 1 }, enabled: [], running: [], last_seq: 4, state: 'paused', stepping: true, step_pending: 2 });
  assert.deepEqual([s.runState, s.stepping, s.stepPending], ['paused', true, 2]);
  s = reduceRun(s, { type: 'record', record: { seq: 5, type: 'fired', transition: 't1', step_pending: 1 } });
  assert.equal(s.stepPending, 1);
  s = reduceRun(s, { type: 'state', state: 'running', marking: {}, enabled: [], running: [], last_seq: 5, stepping: false, step_pending: 0 });
  assert.deepEqual([s.runState, s.stepping, s.stepPending], ['running', false, 0]);
  // a message without the fields (an older service) leaves the step state alone
  const t = reduceRun({ ...s, stepping: true, stepPending: 3 }, { type: 'state', state: 'paused', marking: {}, enabled: [], running: [], last_seq: 5 });
  assert.deepEqual([t.stepping, t.stepPending], [true, 3]);
});

test('the log describes step grants, stepped firings and dropped grants', () => {
  const [, , g1, g2, f1, , , , , res] = steppedRecords();
  assert.equal(describeRecord(g1), 'api granted a step (1 pending)');
  assert.equal(describeRecord(g2), 'api granted a step (2 pending): look');
  assert.equal(describeRecord(f1), 'fired t0 (step, 1 pending)');
  assert.equal(describeRecord(res), 'resumed by api: go (1 unspent step dropped)');
  assert.equal(describeRecord({ type: 'fired', transition: 't' }), 'fired t');
});
