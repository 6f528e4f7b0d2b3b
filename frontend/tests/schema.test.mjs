// The browser's model must name exactly the fields of docs/net.schema.json
// (generated from the pydantic models by `rtm schema`): drift fails here.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { SCHEMA_ENUMS, SCHEMA_FIELDS, emptyDocument, normalizeDocument } from '../src/core/model.js';

const schemaPath = fileURLToPath(new URL('../../docs/net.schema.json', import.meta.url));
const schema = JSON.parse(readFileSync(schemaPath, 'utf8'));

test('every object of the schema has the same fields as the model', () => {
  const objects = Object.entries(schema.$defs).filter(([, d]) => d.properties);
  assert.deepEqual(
    Object.keys(SCHEMA_FIELDS).sort(),
    ['NetDocument', ...objects.map(([k]) => k)].sort(),
  );
  assert.deepEqual([...SCHEMA_FIELDS.NetDocument].sort(), Object.keys(schema.properties).sort());
  for (const [name, def] of objects) assert.deepEqual([...SCHEMA_FIELDS[name]].sort(), Object.keys(def.properties).sort(), name);
});

test('enumerations match the schema', () => {
  for (const [name, values] of Object.entries(SCHEMA_ENUMS)) assert.deepEqual(values, schema.$defs[name].enum, name);
  assert.deepEqual(
    Object.keys(schema.$defs).filter((k) => schema.$defs[k].enum).sort(),
    Object.keys(SCHEMA_ENUMS).sort(),
  );
});

test('an empty document carries every top-level and nested field', () => {
  const doc = emptyDocument();
  assert.deepEqual(Object.keys(doc).sort(), [...SCHEMA_FIELDS.NetDocument].sort());
  assert.deepEqual(Object.keys(doc.net).sort(), [...SCHEMA_FIELDS.PetriNet].sort());
  assert.deepEqual(Object.keys(doc.interpretation).sort(), [...SCHEMA_FIELDS.Interpretation].sort());
  assert.deepEqual(Object.keys(doc.timing).sort(), [...SCHEMA_FIELDS.Timing].sort());
  assert.deepEqual(Object.keys(doc.layout).sort(), [...SCHEMA_FIELDS.Layout].sort());
});

test('normalizing an example net fills every schema field of its objects and keeps the values', () => {
  const path = fileURLToPath(new URL('../../nets/examples/puma_pick_and_place.json', import.meta.url));
  const raw = JSON.parse(readFileSync(path, 'utf8'));
  const doc = normalizeDocument(raw);
  for (const p of doc.net.places) assert.deepEqual(Object.keys(p).sort(), [...SCHEMA_FIELDS.Place].sort());
  for (const a of doc.net.arcs) assert.deepEqual(Object.keys(a).sort(), [...SCHEMA_FIELDS.Arc].sort());
  for (const t of doc.interpretation.primitive_tasks) {
    assert.deepEqual(Object.keys(t).sort(), [...SCHEMA_FIELDS.PrimitiveTask].sort());
    for (const a of t.actions) assert.deepEqual(Object.keys(a).sort(), [...SCHEMA_FIELDS.PrimitiveAction].sort());
  }
  for (const tm of Object.values(doc.timing.transitions))
    assert.deepEqual(Object.keys(tm).sort(), [...SCHEMA_FIELDS.TransitionTiming].sort());
  // Values survive: the raw file is a fixed point of normalization on the fields it has.
  assert.equal(doc.net.places.length, raw.net.places.length);
  assert.deepEqual(doc.net.arcs.map((a) => a.id), raw.net.arcs.map((a) => a.id));
  assert.deepEqual(normalizeDocument(doc), doc);
});
