// The browser's condition parser: the grammar of backend/petri/conditions.py,
// checked here on hand-derived cases (positions counted by hand) and against
// a truth-table oracle; tests/e2e/test_condition_parity.py compares it with
// the Python parser on generated inputs.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { ConditionSyntaxError, conditionEvents, evaluateCondition, parseCondition, validateCondition } from '../src/core/conditions.js';

test('precedence: not > and > or, with aliases', () => {
  const t = parseCondition('a or b and not c');
  assert.equal(t.type, 'or');
  assert.equal(t.operands[1].type, 'and');
  assert.deepEqual([...conditionEvents(parseCondition('x.y & !(z || w)'))].sort(), ['w', 'x.y', 'z']);
});

test('evaluation agrees with the truth table of the formula it stands for', () => {
  const text = 'located and not (timeout or collision) | manual';
  const tree = parseCondition(text);
  const names = ['located', 'timeout', 'collision', 'manual'];
  for (let bits = 0; bits < 16; bits += 1) {
    const v = names.map((_, i) => Boolean(bits & (1 << i)));
    const [l, t, c, m] = v;
    const occurred = new Set(names.filter((_, i) => v[i]));
    assert.equal(evaluateCondition(tree, occurred), (l && !(t || c)) || m, String(bits));
  }
});

test('syntax errors carry the 0-based position of the offending token', () => {
  const cases = [
    ['', 0, /empty condition/],
    ['   ', 0, /empty condition/],
    ['a and (b', 8, /expected '\)' to close the '\(' at position 6, found end of condition/],
    ['a b', 2, /expected 'and', 'or' or the end, found 'b'/],
    ['a and', 5, /expected an event name/],
    ['a $ b', 2, /unexpected character '\$'/],
    ['not', 3, /found end of condition/],
    [') a', 0, /found '\)'/],
    ['  a or or', 7, /found 'or'/],
  ];
  for (const [text, pos, re] of cases) {
    assert.throws(
      () => parseCondition(text),
      (err) => err instanceof ConditionSyntaxError && err.position === pos && re.test(err.message),
      JSON.stringify(text),
    );
  }
});

test('live validation names undeclared events at their position', () => {
  assert.deepEqual(validateCondition('ok and (bad', ['ok']).position, 11);
  const v = validateCondition('ok and not fault2', ['ok', 'fault']);
  assert.equal(v.valid, false);
  assert.equal(v.position, 11);
  assert.match(v.message, /undeclared event\(s\) fault2/);
  assert.equal(validateCondition('ok', ['ok']).valid, true);
  assert.equal(validateCondition('', []).valid, true);
});
