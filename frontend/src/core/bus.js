// The event bus the editor's modules talk through (after diagram-js's
// EventBus): a module announces what happened ('doc.changed',
// 'selection.changed', 'canvas.redrawn', 'mode.changed', ...) and the modules
// that care listen, so no module calls back into the application object.
// A listener may belong to a module: while that module is inactive (the
// monitor's modules in the modeler, the modeler's in the monitor) it hears
// nothing. DOM-free.

export class EventBus {
  constructor() {
    this.listeners = new Map(); // type -> [{fn, owner}]
  }

  /**
   * Listen to `type`; returns a function that stops listening.
   *
   * @param {string} type the event name
   * @param {(payload: any) => any} fn called with the payload; its return value is collected by `collect`
   * @param {{active?: boolean}|null} owner the module it belongs to: skipped while `owner.active === false`
   */
  on(type, fn, owner = null) {
    const list = this.listeners.get(type) ?? [];
    const entry = { fn, owner };
    this.listeners.set(type, [...list, entry]);
    return () => this.listeners.set(type, (this.listeners.get(type) ?? []).filter((e) => e !== entry));
  }

  /** The listeners of `type` whose module is active, in the order they subscribed. */
  live(type) {
    return (this.listeners.get(type) ?? []).filter((e) => e.owner?.active !== false);
  }

  /** Tell every active listener of `type`. */
  emit(type, payload) {
    for (const e of this.live(type)) e.fn(payload);
  }

  /** Ask every active listener of `type`; their answers, absent ones (null, undefined) left out. */
  collect(type, payload) {
    const out = [];
    for (const e of this.live(type)) {
      const v = e.fn(payload);
      if (v !== null && v !== undefined) out.push(v);
    }
    return out;
  }
}
