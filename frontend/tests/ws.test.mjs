// The monitor's reducer against the service's websocket protocol
// (docs/ws-messages.schema.json, generated from backend/api/messages.py).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { RECORD_FIELDS, RUNNING_ACTION_FIELDS, WS_FIELDS, initialRunState, reduceRun } from '../src/core/reducer.js';

const schema = JSON.parse(readFileSync(fileURLToPath(new URL('../../docs/ws-messages.schema.json', import.meta.url)), 'utf8'));
const defOf = (ref) => schema.$defs[ref.split('/').pop()];

test('every message type of the protocol is handled and every field read exists', () => {
  const mapping = schema.discriminator.mapping;
  assert.deepEqual(Object.keys(mapping).sort(), Object.keys(WS_FIELDS).sort());
  for (const [type, ref] of Object.entries(mapping)) {
    const props = Object.keys(defOf(ref).properties);
    for (const f of WS_FIELDS[type]) assert.ok(props.includes(f), `${type}.${f} is not in the schema`);
  }
  assert.deepEqual([...RUNNING_ACTION_FIELDS].sort(), Object.keys(schema.$defs.RunningAction.properties).sort());
  for (const f of RECORD_FIELDS) assert.ok(schema.$defs.RecordBody.required.includes(f), f);
});

/** A minimal valid instance of each message, built from the schema's required fields. */
function instance(def) {
  const out = {};
  for (const [k, p] of Object.entries(def.properties)) if (p.const !== undefined) out[k] = p.const;
  for (const k of def.required ?? []) {
    const p = def.properties[k];
    if (p.const !== undefined) out[k] = p.const;
    else if (p.type === 'integer') out[k] = p.minimum ?? 1;
    else if (p.type === 'number') out[k] = 1.5;
    else if (p.type === 'string') out[k] = 'x';
    else if (p.type === 'array') out[k] = [];
    else if (p.type === 'object') out[k] = {};
    else if (p.$ref) out[k] = instance(defOf(p.$ref));
  }
  return out;
}

test('a minimal instance of every message goes through the reducer without error', () => {
  let s = initialRunState();
  for (const ref of Object.values(schema.discriminator.mapping)) {
    const msg = instance(defOf(ref));
    s = reduceRun(s, msg);
  }
  assert.ok(s);
  assert.equal(s.error?.code, 'x');
});
