// The selection: the ids of the selected places, transitions, arcs and
// macro-places. It follows renames, drops deleted elements, marks the
// selected elements on the canvas and announces every change
// ('selection.changed') to the properties panel and the arc handles.

import { findPlace } from '../core/model.js';

export class Selection {
  static id = 'selected';

  constructor(core) {
    this.core = core;
    this.ids = new Set();
    core.bus.on('doc.changed', (e) => this.follow(e));
    core.bus.on('canvas.redrawn', () => core.renderer.markSet('selected', this.ids));
    core.actions.register('select.all', () => this.select(core.graph.nodes.map((n) => n.id)));
    core.actions.register('select.none', () => this.select([]));
  }

  get size() {
    return this.ids.size;
  }

  has(id) {
    return this.ids.has(id);
  }

  select(ids) {
    this.ids = new Set(ids);
    this.core.renderer.markSet('selected', this.ids);
    this.core.bus.emit('selection.changed', { ids: this.ids });
  }

  toggle(id) {
    const s = new Set(this.ids);
    if (s.has(id)) s.delete(id);
    else s.add(id);
    this.select(s);
  }

  /** Forget the selection without announcing it (the document is being replaced). */
  clear() {
    this.ids = new Set();
  }

  /** Keep only the ids for which keep(id) holds, without announcing it (a redraw follows). */
  retain(keep) {
    this.ids = new Set([...this.ids].filter(keep));
  }

  /** Is id a node drawn, an arc, a macro-place or an element of the net? */
  exists(id) {
    const { doc, graph } = this.core;
    return graph.nodes.some((n) => n.id === id) || doc.net.arcs.some((a) => a.id === id) || Boolean(findPlace(doc, id)) || doc.net.transitions.some((t) => t.id === id);
  }

  /** After an edit: a renamed element stays selected under its new id; a deleted one leaves the selection. */
  follow(e) {
    let ids = this.ids;
    if (e.renamed && Object.keys(e.renamed).length) ids = new Set([...ids].map((id) => e.renamed[id] ?? id));
    this.ids = new Set([...ids].filter((id) => this.exists(id)));
  }
}
