// The run timeline model: one bar per dispatched action from dispatch to
// finish, lanes per task server plus the operator's, marks for operator
// records, incarnations continued in time; and the Wilson interval of the
// learning view against scipy.stats.binomtest(k, n).proportion_ci('wilson').
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { OPERATOR_LANE, TimelineModel, wilsonInterval } from '../src/core/timeline.js';

const recs = [
  { seq: 1, t: 0, type: 'run_started', run_id: 'r', net: 'n', seed: 1, marking: {} },
  { seq: 2, t: 0.1, type: 'dispatched', place: 'locate', action: 'locate_avg4', server: 'vision', request_id: 'r-1:1' },
  { seq: 3, t: 0.2, type: 'dispatched', place: 'grasp', action: 'grasp', server: 'arm', request_id: 'r-1:2' },
  { seq: 4, t: 0.5, type: 'paused', who: 'operator', why: 'look' },
  { seq: 5, t: 0.9, type: 'action_finished', place: 'locate', request_id: 'r-1:1', action: 'locate_avg4', status: 'error' },
  { seq: 6, t: 1.0, type: 'resumed', who: 'operator', why: 'go' },
  { seq: 7, t: 1.5, type: 'action_finished', place: 'grasp', request_id: 'r-1:2', action: 'grasp', status: 'success' },
  { seq: 8, t: 1.6, type: 'dispatched', place: 'locate', action: 'locate_avg16', server: 'vision', request_id: 'r-1:3' },
];

test('bars from dispatch to finish, lanes per server, operator marks', () => {
  const m = new TimelineModel();
  m.add(recs);
  assert.deepEqual(m.lanes, ['vision', 'arm', OPERATOR_LANE]);
  assert.deepEqual(
    m.bars.map((b) => [b.lane, b.action, b.start, b.end, b.outcome]),
    [
      ['vision', 'locate_avg4', 0.1, 0.9, 'error'],
      ['arm', 'grasp', 0.2, 1.5, 'success'],
      ['vision', 'locate_avg16', 1.6, null, 'running'],
    ],
  );
  assert.deepEqual(m.marks.map((x) => [x.kind, x.t]), [['paused', 0.5], ['resumed', 1.0]]);
  assert.deepEqual(m.records.get('r-1:1'), [2, 5]);
  assert.equal(m.open().length, 1);
  m.add(recs); // again: nothing doubles
  assert.equal(m.bars.length, 3);
  assert.equal(m.take().length, 5); // 3 dispatches + 2 finishes since the start
  assert.equal(m.take().length, 0);
});

test('a resumed incarnation continues the time axis and closes the bars it dropped', () => {
  const m = new TimelineModel();
  m.add(recs);
  m.add([
    { seq: 9, t: 0, type: 'run_started', run_id: 'r', net: 'n', seed: 1, marking: { locate: 1 } },
    { seq: 10, t: 0.3, type: 'dispatched', place: 'locate', action: 'locate_avg16', server: 'vision', request_id: 'r-2:1' },
  ]);
  const [old, fresh] = m.bars.slice(2);
  assert.equal(old.outcome, 'interrupted');
  assert.equal(old.end, 1.6);
  assert.ok(Math.abs(fresh.start - 1.9) < 1e-12);
});

test('Wilson 95 % interval equals scipy binomtest proportion_ci(method="wilson")', () => {
  const cases = [
    [8, 10, 0.4901624715366418, 0.9433178485456248],
    [0, 5, 0.0, 0.43448246478317476],
    [5, 5, 0.5655175352168251, 1.0],
    [26, 26, 0.8712710781407847, 1.0],
    [9, 20, 0.25819785825562425, 0.6579146575496577],
  ];
  for (const [k, n, lo, hi] of cases) {
    const [a, b] = wilsonInterval(k, n);
    assert.ok(Math.abs(a - lo) < 1e-12 && Math.abs(b - hi) < 1e-12, `${k}/${n}: ${a} ${b}`);
  }
  assert.equal(wilsonInterval(0, 0), null);
});
