// The named actions of the editor (save, undo, copy, fit, ...): the
// toolbar's buttons and the keyboard shortcuts run them by name. An action
// belongs to the module that registered it and is available only while that
// module is active and its own `enabled` test holds, so the modeler's and the
// viewer's module sets decide what a button does, not mode checks. DOM-free.

export class ActionRegistry {
  constructor() {
    this.actions = new Map(); // name -> {fn, owner, enabled}
  }

  /**
   * @param {string} name e.g. 'undo', 'tool.place', 'export.json'
   * @param {(...args: any[]) => any} fn what it does
   * @param {{owner?: {active?: boolean}|null, enabled?: () => boolean}} [opts]
   */
  register(name, fn, { owner = null, enabled = () => true } = {}) {
    if (this.actions.has(name)) throw new Error(`action ${name} is registered twice`);
    this.actions.set(name, { fn, owner, enabled });
  }

  /** A register function for one module: act(name, fn, enabled?) registers with {owner, enabled}. */
  owned(owner) {
    return (name, fn, enabled = () => true) => this.register(name, fn, { owner, enabled });
  }

  has(name) {
    return this.actions.has(name);
  }

  /** Is the action there, its module active and its own test true? */
  isEnabled(name) {
    const a = this.actions.get(name);
    return Boolean(a) && a.owner?.active !== false && Boolean(a.enabled());
  }

  /** Run it when enabled; returns what it returned, or undefined when it is not available now. */
  run(name, ...args) {
    if (!this.isEnabled(name)) return undefined;
    return this.actions.get(name).fn(...args);
  }

  names() {
    return [...this.actions.keys()];
  }
}
