// Every command: execute changes the document as stated, undo restores it
// exactly (deep equality with a snapshot taken before), redo gives exactly
// the state after execute. Rules that fail leave the document untouched.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { CommandStack, copyElements } from '../src/core/commands.js';
import { emptyDocument, findArc, findPlace, findTask } from '../src/core/model.js';
import { RuleError } from '../src/core/rules.js';

/** p1 -> t1 -> p2 with p1 marked, a primitive task on p2 with a success exit t2 and error exit t3. */
function sample() {
  const s = new CommandStack(emptyDocument('sample'));
  s.execute('place.create', { id: 'p1', x: 0, y: 0, fields: { initial_tokens: 1 } });
  s.execute('transition.create', { id: 't1', x: 100, y: 0 });
  s.execute('place.create', { id: 'p2', x: 200, y: 0 });
  s.execute('transition.create', { id: 't2', x: 300, y: 0 });
  s.execute('transition.create', { id: 't3', x: 300, y: 100 });
  s.execute('arc.create', { source: 'p1', target: 't1' });
  s.execute('arc.create', { source: 't1', target: 'p2', weight: 2 });
  s.execute('arc.create', { source: 'p2', target: 't2' });
  s.execute('arc.create', { source: 'p2', target: 't3' });
  s.execute('place.update', { id: 'p2', changes: { role: 'primitive_task' } });
  s.execute('task.set', {
    place: 'p2',
    task: { actions: [{ name: 'a', cost: 1, reliability: 0.9 }], success_transitions: ['t2'], error_transitions: ['t3'] },
  });
  s.execute('events.set', { events: ['ok', 'fault'] });
  s.execute('condition.set', { id: 't2', text: 'ok and not fault' });
  s.execute('timing.transition', { id: 't2', timing: { kind: 'timed', rate_per_s: 2 } });
  s.execute('timing.place', { id: 'p2', rate_per_s: 0.5 });
  s.execute('arc.waypoints', { id: 'p2->t3', points: [{ x: 250, y: 100 }] });
  s.undoStack = [];
  s.redoStack = [];
  return s;
}

const clone = (x) => structuredClone(x);

/** Execute, check, undo -> before, redo -> after, undo again -> before. */
function roundTrip(name, params, check, stack = sample()) {
  const before = clone(stack.doc);
  stack.execute(name, params);
  const after = clone(stack.doc);
  assert.notDeepEqual(after, before, `${name} changed nothing`);
  check(stack.doc, before);
  assert.ok(stack.undo());
  assert.deepEqual(stack.doc, before, `${name}: undo`);
  assert.ok(stack.redo());
  assert.deepEqual(stack.doc, after, `${name}: redo`);
  check(stack.doc, before);
  stack.undo();
  assert.deepEqual(stack.doc, before, `${name}: second undo`);
}

test('place.create and transition.create add the node and its position', () => {
  roundTrip('place.create', { x: 40, y: 60 }, (doc) => {
    const p = findPlace(doc, 'p3');
    assert.equal(p.initial_tokens, 0);
    assert.deepEqual(doc.layout.nodes.p3, { x: 40, y: 60 });
  });
  roundTrip('transition.create', { id: 'tx', x: 1, y: 2 }, (doc) => {
    assert.ok(doc.net.transitions.some((t) => t.id === 'tx'));
    assert.deepEqual(doc.layout.nodes.tx, { x: 1, y: 2 });
  });
});

test('arc.create: normal, weighted and inhibitor; default ids as in net.py', () => {
  roundTrip('arc.create', { source: 'p1', target: 't2', kind: 'inhibitor', weight: 3 }, (doc) => {
    const a = findArc(doc, 'p1->t2-o');
    assert.equal(a.kind, 'inhibitor');
    assert.equal(a.weight, 3);
  });
  roundTrip('arc.create', { source: 't3', target: 'p1', waypoints: [{ x: 5, y: 5 }] }, (doc) => {
    assert.ok(findArc(doc, 't3->p1'));
    assert.deepEqual(doc.layout.arcs['t3->p1'], [{ x: 5, y: 5 }]);
  });
});

test('arc rules: place-place, transition-transition, inhibitor from a transition, parallel arcs are refused', () => {
  const s = sample();
  const before = clone(s.doc);
  for (const params of [
    { source: 'p1', target: 'p2' },
    { source: 't1', target: 't2' },
    { source: 't1', target: 'p1', kind: 'inhibitor' },
    { source: 'p1', target: 't1' },
    { source: 'p1', target: 'nowhere' },
    { source: 'p1', target: 't2', weight: 0 },
  ]) {
    assert.throws(() => s.execute('arc.create', params), RuleError, JSON.stringify(params));
    assert.deepEqual(s.doc, before);
  }
  assert.equal(s.canUndo(), false);
});

test('elements.delete removes a node, its arcs and every reference to it', () => {
  roundTrip('elements.delete', { ids: ['t3'] }, (doc) => {
    assert.equal(doc.net.transitions.some((t) => t.id === 't3'), false);
    assert.equal(findArc(doc, 'p2->t3'), null);
    assert.equal('p2->t3' in doc.layout.arcs, false);
    assert.deepEqual(findTask(doc, 'p2').error_transitions, []);
    assert.equal('t3' in doc.layout.nodes, false);
  });
  roundTrip('elements.delete', { ids: ['p2', 't2'] }, (doc) => {
    assert.equal(findTask(doc, 'p2'), null);
    assert.equal('t2' in doc.interpretation.conditions, false);
    assert.equal('t2' in doc.timing.transitions, false);
    assert.equal('p2' in doc.timing.places, false);
    assert.deepEqual(doc.net.arcs.map((a) => a.id), ['p1->t1']);
  });
  roundTrip('elements.delete', { ids: ['p2->t2'] }, (doc) => {
    assert.deepEqual(findTask(doc, 'p2').success_transitions, [], 'an exit needs its arc');
  });
});

test('elements.move shifts nodes and the waypoints of arcs between moved nodes', () => {
  roundTrip('elements.move', { ids: ['p2', 't3'], dx: 10, dy: -5 }, (doc, before) => {
    assert.deepEqual(doc.layout.nodes.p2, { x: before.layout.nodes.p2.x + 10, y: -5 });
    assert.deepEqual(doc.layout.arcs['p2->t3'], [{ x: 260, y: 95 }]);
    assert.deepEqual(doc.layout.nodes.p1, before.layout.nodes.p1);
  });
  roundTrip('nodes.position', { positions: { p1: { x: 7, y: 8 } } }, (doc) => assert.deepEqual(doc.layout.nodes.p1, { x: 7, y: 8 }));
});

test('place.update, tokens.set and capacity rules', () => {
  roundTrip('place.update', { id: 'p1', changes: { name: 'Start', capacity: 2, role: 'control' } }, (doc) => {
    assert.deepEqual(findPlace(doc, 'p1'), { id: 'p1', name: 'Start', initial_tokens: 1, capacity: 2, role: 'control' });
  });
  roundTrip('tokens.set', { id: 'p1', tokens: 4 }, (doc) => assert.equal(findPlace(doc, 'p1').initial_tokens, 4));
  const s = sample();
  s.execute('place.update', { id: 'p1', changes: { capacity: 1 } });
  assert.throws(() => s.execute('tokens.set', { id: 'p1', tokens: 2 }), /exceeds capacity 1/);
  assert.throws(() => s.execute('tokens.set', { id: 'p1', tokens: -1 }), RuleError);
  s.execute('tokens.set', { id: 'p1', tokens: 0 });
  s.execute('tokens.set', { id: 'p1', tokens: 1 });
  assert.throws(() => s.execute('place.update', { id: 'p1', changes: { capacity: 0 } }), RuleError);
});

test('changing a role away from primitive_task drops its task; to primitive_task adds one', () => {
  roundTrip('place.update', { id: 'p2', changes: { role: 'resource' } }, (doc) => assert.equal(findTask(doc, 'p2'), null));
  roundTrip('place.update', { id: 'p1', changes: { role: 'primitive_task' } }, (doc) => {
    assert.equal(findTask(doc, 'p1').actions.length, 1);
  });
});

test('transition.update, condition.set, events.set', () => {
  roundTrip('transition.update', { id: 't1', changes: { name: 'go' } }, (doc) => assert.equal(doc.net.transitions[0].name, 'go'));
  roundTrip('condition.set', { id: 't3', text: ' fault ' }, (doc) => assert.equal(doc.interpretation.conditions.t3, 'fault'));
  roundTrip('condition.set', { id: 't2', text: '' }, (doc) => assert.equal('t2' in doc.interpretation.conditions, false));
  roundTrip('events.set', { events: ['ok', 'fault', 'timeout'] }, (doc) =>
    assert.deepEqual(doc.interpretation.events, ['ok', 'fault', 'timeout']),
  );
  assert.throws(() => sample().execute('events.set', { events: ['a', 'a'] }), /declared twice/);
});

test('arc.update changes weight and kind, renaming a default id', () => {
  roundTrip('arc.update', { id: 't1->p2', changes: { weight: 5 } }, (doc) => assert.equal(findArc(doc, 't1->p2').weight, 5));
  roundTrip('arc.update', { id: 'p2->t3', changes: { kind: 'inhibitor' } }, (doc) => {
    const a = findArc(doc, 'p2->t3-o');
    assert.equal(a.kind, 'inhibitor');
    assert.deepEqual(doc.layout.arcs['p2->t3-o'], [{ x: 250, y: 100 }]);
    assert.deepEqual(findTask(doc, 'p2').error_transitions, [], 'an inhibitor arc is no exit');
  });
  assert.throws(() => sample().execute('arc.update', { id: 't1->p2', changes: { kind: 'inhibitor' } }), /inhibitor/);
});

test('arc.waypoints sets and clears waypoints', () => {
  roundTrip('arc.waypoints', { id: 'p1->t1', points: [{ x: 50, y: 30 }] }, (doc) =>
    assert.deepEqual(doc.layout.arcs['p1->t1'], [{ x: 50, y: 30 }]),
  );
  roundTrip('arc.waypoints', { id: 'p2->t3', points: [] }, (doc) => assert.equal('p2->t3' in doc.layout.arcs, false));
});

test('element.rename follows every reference', () => {
  roundTrip('element.rename', { id: 'p2', newId: 'grasp' }, (doc) => {
    assert.ok(findPlace(doc, 'grasp'));
    assert.ok(findArc(doc, 't1->grasp'));
    assert.ok(findArc(doc, 'grasp->t3'));
    assert.deepEqual(doc.layout.arcs['grasp->t3'], [{ x: 250, y: 100 }]);
    assert.equal(findTask(doc, 'grasp').place, 'grasp');
    assert.deepEqual(doc.timing.places.grasp, { rate_per_s: 0.5 });
    assert.ok(doc.layout.nodes.grasp);
  });
  roundTrip('element.rename', { id: 't2', newId: 'done' }, (doc) => {
    assert.equal(doc.interpretation.conditions.done, 'ok and not fault');
    assert.deepEqual(findTask(doc, 'p2').success_transitions, ['done']);
    assert.ok(doc.timing.transitions.done);
  });
  assert.throws(() => sample().execute('element.rename', { id: 'p1', newId: 't1' }), /already used/);
  assert.throws(() => sample().execute('element.rename', { id: 'p1', newId: ' x' }), RuleError);
});

test('task.set validates actions and exits', () => {
  roundTrip(
    'task.set',
    { place: 'p2', task: { actions: [{ name: 'fast', cost: 1, reliability: 0.7, location: 'puma' }, { name: 'slow', cost: 4, reliability: 0.99 }], success_transitions: ['t2'], error_transitions: ['t3'] } },
    (doc) => {
      const t = findTask(doc, 'p2');
      assert.deepEqual(t.actions.map((a) => a.name), ['fast', 'slow']);
      assert.equal(t.actions[0].location, 'puma');
    },
  );
  roundTrip('task.set', { place: 'p2', task: null }, (doc) => assert.equal(findTask(doc, 'p2'), null));
  const s = sample();
  assert.throws(() => s.execute('task.set', { place: 'p2', task: { actions: [{ name: 'a', reliability: 1.5 }] } }), /reliability/);
  assert.throws(() => s.execute('task.set', { place: 'p2', task: { actions: [{ name: 'a' }, { name: 'a' }] } }), /same name/);
  assert.throws(() => s.execute('task.set', { place: 'p2', task: { actions: [{ name: 'a' }], success_transitions: ['t1'] } }), /not an output transition/);
  assert.throws(() => s.execute('task.set', { place: 'p1', task: { actions: [{ name: 'a' }] } }), /not 'primitive_task'/);
});

test('timing commands follow timing.py consistency', () => {
  roundTrip('timing.transition', { id: 't1', timing: { kind: 'immediate', weight: 3, priority: 2 } }, (doc) =>
    assert.deepEqual(doc.timing.transitions.t1, { kind: 'immediate', rate_per_s: null, server: 'single', weight: 3, priority: 2 }),
  );
  roundTrip('timing.transition', { id: 't2', timing: null }, (doc) => assert.equal('t2' in doc.timing.transitions, false));
  roundTrip('timing.place', { id: 'p1', rate_per_s: 3 }, (doc) => assert.deepEqual(doc.timing.places.p1, { rate_per_s: 3 }));
  const s = sample();
  assert.throws(() => s.execute('timing.transition', { id: 't1', timing: { kind: 'timed', weight: 1 } }), /rate, not a weight/);
  assert.throws(() => s.execute('timing.transition', { id: 't1', timing: { kind: 'immediate', rate_per_s: 1 } }), /weight, not a rate/);
});

test('hidden.set and document.update', () => {
  roundTrip('hidden.set', { ids: ['t3'], hidden: true }, (doc) => assert.deepEqual(doc.interpretation.hidden, ['t3']));
  roundTrip('document.update', { changes: { name: 'n', description: 'd', goal_marking: { p2: 1 } } }, (doc) => {
    assert.equal(doc.name, 'n');
    assert.deepEqual(doc.interpretation.goal_marking, { p2: 1 });
  });
  const s = sample();
  assert.throws(() => s.execute('document.update', { changes: { step_place: 'p1' } }), /control place/);
  s.execute('place.update', { id: 'p1', changes: { role: 'control' } });
  roundTrip('document.update', { changes: { step_place: 'p1' } }, (doc) => assert.equal(doc.interpretation.step_place, 'p1'), s);
});

test('copy/paste duplicates nodes, inner arcs, conditions and tasks with fresh ids', () => {
  const s = sample();
  const clip = copyElements(s.doc, ['p2', 't2', 't3']);
  assert.deepEqual(clip.arcs.map((a) => a.id), ['p2->t2', 'p2->t3']);
  roundTrip('elements.paste', { clip, dx: 20, dy: 20 }, (doc) => {
    assert.equal(doc.net.places.length, 3);
    assert.equal(doc.net.transitions.length, 5);
    const p = doc.net.places[2];
    assert.equal(p.role, 'primitive_task');
    const task = findTask(doc, p.id);
    assert.equal(task.success_transitions.length, 1);
    assert.equal(doc.interpretation.conditions[task.success_transitions[0]], 'ok and not fault');
    assert.deepEqual(doc.layout.nodes[p.id], { x: 220, y: 20 });
    const ids = [...doc.net.places, ...doc.net.transitions, ...doc.net.arcs].map((x) => x.id);
    assert.equal(new Set(ids).size, ids.length);
  }, s);
});

test('a transaction (one gesture) is one undo step; a failing transaction leaves nothing', () => {
  const s = sample();
  const before = clone(s.doc);
  s.transaction('draw', () => {
    s.execute('place.create', { id: 'q', x: 0, y: 200 });
    s.execute('arc.create', { source: 'q', target: 't1' });
  });
  assert.equal(s.undoStack.length, 1);
  s.undo();
  assert.deepEqual(s.doc, before);
  assert.throws(() =>
    s.transaction('bad', () => {
      s.execute('place.create', { id: 'q', x: 0, y: 200 });
      s.execute('arc.create', { source: 'q', target: 'q' });
    }),
  );
  assert.deepEqual(s.doc, before);
  assert.equal(s.canUndo(), false);
  assert.equal(s.canRedo(), true, 'the undone step is still redoable');
});

test('dirty tracking follows undo/redo around the saved state; listeners see changed ids', () => {
  const s = sample();
  const seen = [];
  s.onChange((e) => seen.push([e.kind, [...e.changed].sort()]));
  s.markSaved();
  assert.equal(s.isDirty(), false);
  s.execute('tokens.set', { id: 'p1', tokens: 3 });
  assert.equal(s.isDirty(), true);
  s.undo();
  assert.equal(s.isDirty(), false);
  s.redo();
  assert.equal(s.isDirty(), true);
  s.undo();
  s.execute('tokens.set', { id: 'p1', tokens: 5 });
  s.undo();
  assert.equal(s.isDirty(), false);
  assert.deepEqual(seen[0], ['execute', ['p1']]);
  assert.deepEqual(seen[1], ['undo', ['p1']]);
  // A no-op edit is no undo step.
  const n = s.undoStack.length;
  s.execute('tokens.set', { id: 'p1', tokens: 1 });
  assert.equal(s.undoStack.length, n);
});

test('hidden.set given the hidden list itself unhides all of it', () => {
  const s = sample();
  s.execute('hidden.set', { ids: ['t2', 't3', 'p2'], hidden: true });
  s.execute('hidden.set', { ids: s.doc.interpretation.hidden, hidden: false });
  assert.deepEqual(s.doc.interpretation.hidden, []);
});

test('task.set checks action parameters and the trial table (eqs. 1-4 rows)', () => {
  const s = sample();
  const base = { success_transitions: ['t2'], error_transitions: ['t3'] };
  roundTrip('task.set', { place: 'p2', task: { ...base, actions: [{ name: 'a', parameters: { pictures: 4 }, trials: [{ element: 'f1', reliability: 0.8, cost: 2 }] }] } }, (doc) => {
    assert.deepEqual(findTask(doc, 'p2').actions[0].trials, [{ element: 'f1', reliability: 0.8, cost: 2 }]);
    assert.deepEqual(findTask(doc, 'p2').actions[0].parameters, { pictures: 4 });
  });
  for (const [action, re] of [
    [{ name: 'a', parameters: [1] }, /parameters must be a JSON object/],
    [{ name: 'a', trials: [{ element: '', reliability: 1, cost: 0 }] }, /needs an element/],
    [{ name: 'a', trials: [{ element: 'f', reliability: 2, cost: 0 }] }, /reliability/],
    [{ name: 'a', trials: [{ element: 'f', reliability: 1, cost: -1 }] }, /cost/],
    [{ name: 'a', trials: [{ element: 'f', reliability: 1, cost: 0, x: 1 }] }, /unknown field x/],
  ])
    assert.throws(() => s.execute('task.set', { place: 'p2', task: { ...base, actions: [action] } }), re);
});

test('label.move sets and resets a label offset; unknown elements and bad offsets are refused', () => {
  roundTrip('label.move', { id: 'p2', offset: { x: 30.004, y: -25 } }, (doc) => assert.deepEqual(doc.layout.labels.p2, { x: 30, y: -25 }));
  const s = sample();
  s.execute('label.move', { id: 't1', offset: { x: 5, y: 5 } });
  roundTrip('label.move', { id: 't1', offset: null }, (doc) => assert.equal('t1' in doc.layout.labels, false), s);
  const before = clone(s.doc);
  assert.throws(() => s.execute('label.move', { id: 'p1->t1', offset: { x: 0, y: 0 } }), /label of p1->t1: no such place, transition or macro-place/);
  assert.throws(() => s.execute('label.move', { id: 'nope', offset: { x: 0, y: 0 } }), /label of nope/);
  assert.throws(() => s.execute('label.move', { id: 'p1', offset: { x: NaN, y: 0 } }), /finite x and y/);
  assert.deepEqual(s.doc, before);
  // The offset follows a rename and leaves with a deleted node.
  s.execute('element.rename', { id: 't1', newId: 'go' });
  assert.deepEqual(s.doc.layout.labels.go, { x: 5, y: 5 });
  s.execute('elements.delete', { ids: ['go'] });
  assert.equal('go' in s.doc.layout.labels, false);
});

test('fold.create and fold.remove keep the folded nodes in layout.folds; the rules name the fold', () => {
  roundTrip('fold.create', { members: ['t1', 'p2'] }, (doc) => assert.deepEqual(doc.layout.folds, { macro1: ['t1', 'p2'] }));
  const s = sample();
  s.execute('fold.create', { id: 'm', members: ['p2', 't2', 't3'] });
  s.execute('label.move', { id: 'm', offset: { x: 0, y: 40 } });
  roundTrip('fold.remove', { id: 'm' }, (doc) => {
    assert.deepEqual(doc.layout.folds, {});
    assert.equal('m' in doc.layout.labels, false);
  }, s);
  const before = clone(s.doc);
  for (const [params, re] of [
    [{ id: 'x', members: ['p1'] }, /fold x: a macro-place stands for at least two nodes/],
    [{ id: 'x', members: ['p1', 'p1->t1'] }, /fold x: p1->t1 is no place or transition/],
    [{ id: 'x', members: ['p1', 't2'] }, /fold x: t2 is already folded into m/],
    [{ id: 'p1', members: ['p1', 't1'] }, /fold p1: duplicate id/],
    [{ id: 'm', members: ['p1', 't1'] }, /fold m: duplicate id/],
  ])
    assert.throws(() => s.execute('fold.create', params), re);
  assert.throws(() => s.execute('fold.remove', { id: 'p1' }), /fold p1: no such macro-place/);
  assert.deepEqual(s.doc, before);
  // A node may not take a fold's id, and a fresh id skips it.
  assert.throws(() => s.execute('place.create', { id: 'm', x: 0, y: 0 }), /duplicate id/);
  s.execute('fold.create', { members: ['p1', 't1'] });
  assert.deepEqual(Object.keys(s.doc.layout.folds).sort(), ['m', 'macro1']);
});

test('folds follow renames, deletions and moves of their nodes', () => {
  const s = sample();
  s.execute('fold.create', { id: 'm', members: ['p2', 't2', 't3'] });
  roundTrip('element.rename', { id: 't2', newId: 'ok' }, (doc) => assert.deepEqual(doc.layout.folds.m, ['p2', 'ok', 't3']), s);
  roundTrip('element.rename', { id: 'm', newId: 'branch' }, (doc) => assert.deepEqual(doc.layout.folds, { branch: ['p2', 't2', 't3'] }), s);
  // Deleting a member shrinks the fold; one left is no fold any more.
  roundTrip('elements.delete', { ids: ['t3'] }, (doc) => assert.deepEqual(doc.layout.folds.m, ['p2', 't2']), s);
  roundTrip('elements.delete', { ids: ['t2', 't3'] }, (doc) => assert.deepEqual(doc.layout.folds, {}), s);
  // Deleting the macro-place deletes what it stands for.
  roundTrip('elements.delete', { ids: ['m'] }, (doc) => {
    assert.deepEqual(doc.net.places.map((p) => p.id), ['p1']);
    assert.deepEqual(doc.net.transitions.map((t) => t.id), ['t1']);
    assert.deepEqual(doc.layout.folds, {});
  }, s);
  // Moving the macro-place moves its nodes and the waypoints of arcs among them (p2->t3 has one).
  roundTrip('elements.move', { ids: ['m'], dx: 20, dy: -40 }, (doc, before) => {
    for (const id of ['p2', 't2', 't3']) assert.deepEqual(doc.layout.nodes[id], { x: before.layout.nodes[id].x + 20, y: before.layout.nodes[id].y - 40 });
    assert.deepEqual(doc.layout.nodes.p1, before.layout.nodes.p1);
    assert.deepEqual(doc.layout.arcs['p2->t3'], [{ x: 270, y: 60 }]);
  }, s);
});

test('paste into another net declares the events its conditions use and keeps timing and labels', () => {
  const a = sample();
  a.execute('label.move', { id: 't2', offset: { x: 12, y: -30 } });
  // Through JSON, as the clipboard goes through localStorage.
  const clip = JSON.parse(JSON.stringify(copyElements(a.doc, ['p2', 't2'])));
  assert.deepEqual(clip.events, ['ok', 'fault']);
  const b = new CommandStack(emptyDocument('other'));
  b.execute('events.set', { events: ['fault', 'other'] });
  b.execute('place.create', { id: 'p2', x: 0, y: 0 });
  roundTrip('elements.paste', { clip, dx: 0, dy: 0 }, (doc) => {
    assert.deepEqual(doc.interpretation.events, ['fault', 'other', 'ok']);
    const [place] = doc.net.places.slice(1);
    assert.equal(place.id, 'p1', 'p2 is taken in the other net');
    assert.deepEqual(doc.timing.places.p1, { rate_per_s: 0.5 });
    assert.equal(doc.interpretation.conditions.t2, 'ok and not fault');
    assert.equal(doc.timing.transitions.t2.rate_per_s, 2);
    assert.deepEqual(doc.layout.labels.t2, { x: 12, y: -30 });
    assert.deepEqual(findTask(doc, 'p1').success_transitions, ['t2']);
  }, b);
});
