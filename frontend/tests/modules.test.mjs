// The seams between the editor's modules: the event bus and the action
// registry (module sets switch listeners and actions on and off).
import assert from 'node:assert/strict';
import test from 'node:test';

import { ActionRegistry } from '../src/core/actions.js';
import { EventBus } from '../src/core/bus.js';
import { incidenceOf } from '../src/core/incidence.js';
import { emptyDocument, newArc, newPlace, newTransition } from '../src/core/model.js';

test('bus: listeners hear events in subscription order; an inactive module hears nothing', () => {
  const bus = new EventBus();
  const heard = [];
  const modeler = { active: true };
  bus.on('doc.changed', (e) => heard.push(['core', e.n]));
  bus.on('doc.changed', (e) => heard.push(['modeler', e.n]), modeler);
  bus.emit('doc.changed', { n: 1 });
  modeler.active = false;
  bus.emit('doc.changed', { n: 2 });
  assert.deepEqual(heard, [['core', 1], ['modeler', 1], ['core', 2]]);
});

test('bus: collect gathers the answers of active listeners, absent answers left out; off stops listening', () => {
  const bus = new EventBus();
  const viewer = { active: false };
  bus.on('properties.place', (p) => `panel of ${p}`);
  bus.on('properties.place', () => null);
  bus.on('properties.place', () => 'run controls', viewer);
  assert.deepEqual(bus.collect('properties.place', 'p1'), ['panel of p1']);
  viewer.active = true;
  assert.deepEqual(bus.collect('properties.place', 'p1'), ['panel of p1', 'run controls']);
  const off = bus.on('x', () => 1);
  off();
  assert.deepEqual(bus.collect('x'), []);
});

test('actions: run only while the owning module is active and the action enabled', () => {
  const reg = new ActionRegistry();
  const editing = { active: true };
  let undone = 0;
  let canUndo = true;
  reg.register('undo', () => (undone += 1), { owner: editing, enabled: () => canUndo });
  reg.register('fit', () => 'fitted');
  assert.equal(reg.run('fit'), 'fitted');
  reg.run('undo');
  canUndo = false;
  reg.run('undo');
  canUndo = true;
  editing.active = false;
  assert.equal(reg.isEnabled('undo'), false);
  assert.equal(reg.run('undo'), undefined);
  assert.equal(undone, 1);
  assert.equal(reg.isEnabled('no such action'), false);
  assert.throws(() => reg.register('fit', () => {}), /registered twice/);
});

test('incidence: Pre and Post from normal arcs with weights; inhibitor arcs move no tokens', () => {
  const doc = emptyDocument();
  doc.net.places.push(newPlace('p'), newPlace('q'), newPlace('r'));
  doc.net.transitions.push(newTransition('t'));
  doc.net.arcs.push(newArc('p', 't', { weight: 2 }), newArc('t', 'q'), newArc('t', 'q', { id: 'second', weight: 3 }), newArc('r', 't', { kind: 'inhibitor' }));
  assert.deepEqual(incidenceOf(doc), { t: { pre: { p: 2 }, post: { q: 4 } } });
});
