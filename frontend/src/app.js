// The editor/monitor application: one document, one command stack, one
// renderer, one event bus and one action registry; everything else is a
// module plugged into that core (after diagram-js, whose viewer and modeler
// are the same core with different module lists). The modeler (editor) and
// the viewer (monitor) are module sets: switching between them deactivates
// the modules of the one and activates those of the other, so a module never
// asks which mode it is in. A module gets the core and talks to the others
// through the bus (events) and the registry (named actions), not through
// this object. Works as a static page with an in-memory net; opens and saves
// through the service when /api/health answers.

import { ApiClient, ApiError } from './api/client.js';
import { ActionRegistry } from './core/actions.js';
import { EventBus } from './core/bus.js';
import { CommandStack } from './core/commands.js';
import { foldsOf, visibleGraph } from './core/fold.js';
import { emptyDocument } from './core/model.js';
import { Renderer } from './draw/renderer.js';
import { Clipboard } from './app/clipboard.js';
import { Documents } from './app/documents.js';
import { Editing } from './app/editing.js';
import { Files } from './app/files.js';
import { Layout } from './app/layout.js';
import { Messages } from './app/messages.js';
import { Revisions } from './app/revisions.js';
import { Selection } from './app/selection.js';
import { Toolbar } from './app/toolbar.js';
import { Viewport } from './app/viewport.js';
import { CanvasController } from './editor/canvas.js';
import { EditGestures } from './editor/gestures.js';
import { PropertiesPanel } from './editor/properties.js';
import { AnalysisPanel } from './features/analysis.js';
import { ConformanceView } from './features/conformance.js';
import { Monitor, RunGestures } from './features/monitor.js';
import { TokenGame, TokenGameEntry } from './features/token_game.js';

/** Modules of every set, in the order they are built (a module may use those before it). */
export const CORE_MODULES = [Messages, Selection, Viewport, Layout, Documents, CanvasController, PropertiesPanel, Monitor, Toolbar];

/**
 * The module sets. `edit` is the modeler; `tokens` its token game (no
 * edits, no saving: the game never enters the document); `monitor` the
 * viewer of a run. A module listed in no set is always active (CORE_MODULES).
 */
export const MODULE_SETS = {
  edit: [Editing, EditGestures, Clipboard, Files, Revisions, AnalysisPanel, ConformanceView, TokenGameEntry],
  tokens: [TokenGame],
  monitor: [RunGestures],
};

export class App {
  constructor(root, { sets = MODULE_SETS, core = CORE_MODULES } = {}) {
    this.root = root;
    this.$ = (id) => root.querySelector(`[data-testid="${id}"]`) ?? document.getElementById(id);
    const params = new URLSearchParams(location.search);
    this.api = new ApiClient(params.get('api') ?? '');
    this.bus = new EventBus();
    this.actions = new ActionRegistry();
    this.svg = this.$('canvas');
    this.renderer = new Renderer(this.svg);
    this.stack = new CommandStack(emptyDocument('untitled'));
    this.graph = visibleGraph(this.doc);
    this.sets = sets;
    this.mode = null;
    this.modules = [];
    const built = new Set();
    for (const M of [...core, ...Object.values(sets).flat()]) {
      if (built.has(M)) continue;
      built.add(M);
      const m = new M(this);
      m.active = core.includes(M);
      this.modules.push(m);
      this[M.id] = m;
    }
    this.stack.onChange((e) => {
      this.bus.emit('doc.changed', e);
      this.refresh(e.changed);
      this.bus.emit('state.changed');
    });
    this.setMode('edit');
    this.renderer.render(this.doc, this.graph);
    this.bus.emit('canvas.redrawn', { changed: new Set(['*']) });
  }

  get doc() {
    return this.stack.doc;
  }

  /** The macro-places drawn, from the document's layout.folds ([{id, members, x, y}]). */
  get folds() {
    return this.graph.nodes.filter((n) => n.kind === 'macro');
  }

  // For tests and the console: the state the modules hold.
  get selection() {
    return this.selected.ids;
  }

  get netId() {
    return this.documents.netId;
  }

  get revision() {
    return this.documents.revision;
  }

  get view() {
    return this.viewport.view;
  }

  /** Activate the module set `mode` ('edit', 'tokens', 'monitor'), deactivating the other sets' modules. */
  setMode(mode) {
    if (!this.sets[mode]) throw new Error(`unknown module set ${mode}`);
    if (mode === this.mode) return;
    const want = new Set(this.sets[mode]);
    for (const m of this.modules) {
      const core = !Object.values(this.sets).some((list) => list.includes(m.constructor));
      const active = core || want.has(m.constructor);
      if (active === m.active) continue;
      m.active = active;
      if (active) m.activate?.();
      else m.deactivate?.();
    }
    this.mode = mode;
    // Only on change: these attributes are in selectors, so a write restyles the whole canvas.
    if (document.body.dataset.mode !== mode) document.body.dataset.mode = mode;
    this.svg.dataset.mode = mode;
    this.bus.emit('mode.changed', { mode });
    this.bus.emit('state.changed');
  }

  /** Rebuild the visible graph and redraw what changed; the modules put their decoration back. */
  refresh(changed = new Set(['*'])) {
    this.graph = visibleGraph(this.doc, { hideErrors: this.viewport.hideErrors, folds: foldsOf(this.doc) });
    const set = changed instanceof Set ? changed : new Set(changed);
    this.renderer.update(this.doc, this.graph, set);
    this.bus.emit('canvas.redrawn', { changed: set });
  }

  async start() {
    await this.documents.start();
    this.bus.emit('state.changed');
  }

  // Kept for the console and benchmarks: the same as the toolbar's buttons.
  setDocument(doc, opts) {
    return this.documents.setDocument(doc, opts);
  }

  autoLayout() {
    return this.actions.run('layout');
  }

  setTool(tool) {
    return this.actions.run(`tool.${tool}`);
  }

  setView(v) {
    return this.viewport.setView(v);
  }

  fit() {
    return this.viewport.fit();
  }

  notify(err, level) {
    return this.messages.notify(err, level);
  }
}

export { ApiError };
