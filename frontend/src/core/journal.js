// A journal of primitive mutations of a JSON document, so that any command
// built from them can be reverted and re-applied exactly (the diagram-js
// idea of execute/revert, obtained here by construction: a command cannot
// forget to undo a field it touched). DOM-free.

export class Journal {
  constructor() {
    /** @type {Array<object>} */
    this.ops = [];
  }

  /** obj[key] = value, remembering whether the key existed and its old value. */
  set(obj, key, value) {
    const had = Object.prototype.hasOwnProperty.call(obj, key);
    const old = obj[key];
    if (had && old === value) return;
    this.ops.push({ op: 'set', obj, key, had, old, value });
    obj[key] = value;
  }

  /** delete obj[key] (no-op when absent). */
  del(obj, key) {
    if (!Object.prototype.hasOwnProperty.call(obj, key)) return;
    this.ops.push({ op: 'del', obj, key, old: obj[key] });
    delete obj[key];
  }

  insert(arr, index, value) {
    this.ops.push({ op: 'insert', arr, index, value });
    arr.splice(index, 0, value);
  }

  push(arr, value) {
    this.insert(arr, arr.length, value);
  }

  remove(arr, index) {
    const value = arr[index];
    this.ops.push({ op: 'remove', arr, index, value });
    arr.splice(index, 1);
    return value;
  }

  /** Remove every element for which pred holds (from the end, so indices stay valid on revert). */
  removeWhere(arr, pred) {
    for (let i = arr.length - 1; i >= 0; i -= 1) if (pred(arr[i])) this.remove(arr, i);
  }
}

/** Undo the ops, last first. */
export function revertOps(ops) {
  for (let i = ops.length - 1; i >= 0; i -= 1) {
    const o = ops[i];
    if (o.op === 'set') {
      if (o.had) o.obj[o.key] = o.old;
      else delete o.obj[o.key];
    } else if (o.op === 'del') o.obj[o.key] = o.old;
    else if (o.op === 'insert') o.arr.splice(o.index, 1);
    else if (o.op === 'remove') o.arr.splice(o.index, 0, o.value);
  }
}

/** Re-apply the ops, first first. */
export function applyOps(ops) {
  for (const o of ops) {
    if (o.op === 'set') o.obj[o.key] = o.value;
    else if (o.op === 'del') delete o.obj[o.key];
    else if (o.op === 'insert') o.arr.splice(o.index, 0, o.value);
    else if (o.op === 'remove') o.arr.splice(o.index, 1);
  }
}
