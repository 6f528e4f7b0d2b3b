// The conformance heat map's levels against counts worked out by hand.
import assert from 'node:assert/strict';
import test from 'node:test';

import { LEVELS, heatLevels } from '../src/core/heat.js';

test('heat: the hottest element is the top level, others by their share, rounded up', () => {
  const levels = heatLevels({
    missing_by_place: { grasp: 4, home: 1 },
    remaining_by_place: { grasp: 4, locate: 2 },
    failing_transitions: { t_grasped: 3 },
  });
  // grasp 8 of 8 -> 4; t_grasped 3/8 -> ceil(1.5) = 2; locate 2/8 -> 1; home 1/8 -> 1
  assert.deepEqual(Object.fromEntries(levels), { grasp: LEVELS, home: 1, locate: 1, t_grasped: 2 });
});

test('heat: a fitting log leaves the net cold', () => {
  assert.equal(heatLevels({ missing_by_place: {}, remaining_by_place: {}, failing_transitions: {} }).size, 0);
  assert.equal(heatLevels({}).size, 0);
});
