// The editor/monitor application: one document, one command stack, one
// renderer; the canvas controller, the properties panel, the analysis and
// monitor features plug into it (the viewer and the modeler are the same
// core with different modes). Works as a static page with an in-memory net;
// opens and saves through the service when /api/health answers.

import { ApiClient, ApiError } from './api/client.js';
import { layeredLayout } from './core/autolayout.js';
import { CommandStack, copyElements, expandFolds } from './core/commands.js';
import { concurrentRegion, errorBranches, foldsOf, visibleGraph } from './core/fold.js';
import { fitView, identityView, zoomAt } from './core/geometry.js';
import { emptyDocument, findPlace, needsLayout, normalizeDocument } from './core/model.js';
import { RuleError } from './core/rules.js';
import { Renderer } from './draw/renderer.js';
import { CanvasController, graphBox } from './editor/canvas.js';
import { h, modal } from './editor/dom.js';
import { showHelp } from './editor/help.js';
import { documentToPnml, pnmlToDocument } from './editor/pnml.js';
import { PropertiesPanel } from './editor/properties.js';
import { AnalysisPanel } from './features/analysis.js';
import { Monitor } from './features/monitor.js';

const LOCAL_KEY = 'rtm-editor-local-net';
// The clipboard goes through localStorage so that a copy can be pasted into
// another net, in this tab or another one of the same origin.
const CLIPBOARD_KEY = 'rtm-editor-clipboard';
const PASTE_STEP = 40;
const LOD_ZOOM = 0.45;

/** A service time (epoch seconds or ISO text) for people. */
function when(t) {
  if (t === null || t === undefined) return '';
  const d = typeof t === 'number' ? new Date(t * 1000) : new Date(t);
  return Number.isNaN(d.getTime()) ? String(t) : d.toLocaleString();
}

export class App {
  constructor(root) {
    this.root = root;
    this.$ = (id) => root.querySelector(`[data-testid="${id}"]`) ?? document.getElementById(id);
    const params = new URLSearchParams(location.search);
    this.api = new ApiClient(params.get('api') ?? '');
    this.server = false;
    this.netId = null;
    this.revision = null;
    this.mode = 'edit';
    this.tool = 'select';
    this.snapOn = true;
    this.gridOn = true;
    this.hideErrors = false;
    this.selection = new Set();
    this.clipboard = null;
    this.view = identityView();
    this.svg = this.$('canvas');
    this.renderer = new Renderer(this.svg);
    this.stack = new CommandStack(emptyDocument('untitled'));
    this.graph = visibleGraph(this.doc);
    this.canvas = new CanvasController(this, this.svg);
    this.properties = new PropertiesPanel(this, this.$('properties'));
    this.analysis = new AnalysisPanel(this, this.$('analysis'));
    this.monitor = new Monitor(this, this.$('monitor'));
    this.stack.onChange((e) => this.onStackChange(e));
    this.wireToolbar();
    this.renderer.render(this.doc, this.graph);
    this.properties.render();
    this.updateButtons();
  }

  get doc() {
    return this.stack.doc;
  }

  /** The macro-places drawn, from the document's layout.folds ([{id, members, x, y}]). */
  get folds() {
    return this.graph.nodes.filter((n) => n.kind === 'macro');
  }

  // ---- start-up -------------------------------------------------------

  async start() {
    try {
      this.health = await this.api.health();
      this.server = true;
    } catch {
      this.server = false;
    }
    this.$('server-status').textContent = this.server ? 'service: online' : 'service: offline (local only)';
    this.$('server-status').dataset.state = this.server ? 'online' : 'offline';
    const hash = new URLSearchParams(location.hash.slice(1));
    try {
      if (this.server && hash.get('net')) await this.openNet(hash.get('net'));
      else if (!this.server) this.loadLocal();
      if (this.server && hash.get('run')) await this.monitor.attach(hash.get('run'));
    } catch (err) {
      this.notify(err);
    }
    this.updateButtons();
  }

  loadLocal() {
    const text = localStorage.getItem(LOCAL_KEY);
    if (text) this.setDocument(normalizeDocument(JSON.parse(text)), { netId: null, revision: null });
  }

  // ---- document, redraw ------------------------------------------------

  /** Replace the document (open, import, restore, conflict resolution). */
  setDocument(doc, { netId = this.netId, revision = this.revision, fit = true, dirty = false } = {}) {
    this.layoutNotStored = false;
    this.netId = netId;
    this.revision = revision;
    this.selection = new Set();
    this.stack.reset(doc);
    if (!dirty) this.stack.markSaved();
    else this.stack.savedMark = -1;
    this.analysis.clear();
    if (fit) this.fit();
    this.updateTitle();
  }

  onStackChange(e) {
    // A renamed element stays selected under its new id.
    if (e.renamed && Object.keys(e.renamed).length) {
      this.selection = new Set([...this.selection].map((id) => e.renamed[id] ?? id));
    }
    const live = new Set([...this.selection].filter((id) => this.exists(id)));
    this.selection = live;
    this.analysis.netChanged();
    this.refresh(e.changed);
    this.updateButtons();
    this.updateTitle();
  }

  exists(id) {
    return this.graph.nodes.some((n) => n.id === id) || this.doc.net.arcs.some((a) => a.id === id) || this.folds.some((f) => f.id === id) || Boolean(findPlace(this.doc, id)) || this.doc.net.transitions.some((t) => t.id === id);
  }

  refresh(changed = new Set(['*'])) {
    this.graph = visibleGraph(this.doc, { hideErrors: this.hideErrors, folds: foldsOf(this.doc) });
    this.renderer.update(this.doc, this.graph, changed instanceof Set ? changed : new Set(changed));
    this.renderer.markSet('selected', this.selection);
    this.showArcHandles();
    this.monitor.redecorate();
    this.analysis.redecorate();
    this.properties.render();
  }

  updateTitle() {
    const name = this.doc.name || 'untitled';
    const rev = this.revision !== null ? ` (revision ${this.revision})` : '';
    const dirty = this.stack.isDirty() ? ' *' : '';
    this.$('net-title').textContent = `${name}${rev}${dirty}`;
    document.title = `rtm — ${name}${dirty}`;
  }

  updateButtons() {
    this.$('btn-undo').disabled = !this.stack.canUndo() || this.mode !== 'edit';
    this.$('btn-redo').disabled = !this.stack.canRedo() || this.mode !== 'edit';
    for (const t of ['select', 'place', 'transition', 'arc', 'inhibitor']) {
      const b = this.$(`tool-${t}`);
      b.classList.toggle('active', this.tool === t);
      b.setAttribute('aria-pressed', String(this.tool === t));
      b.disabled = this.mode !== 'edit' && t !== 'select';
    }
    this.svg.dataset.tool = this.tool;
    this.svg.dataset.mode = this.mode;
    this.$('btn-hide-errors').classList.toggle('active', this.hideErrors);
    this.$('btn-snap').classList.toggle('active', this.snapOn);
    this.monitor.updateButtons();
  }

  // ---- selection, view ---------------------------------------------------

  select(ids) {
    this.selection = new Set(ids);
    this.renderer.markSet('selected', this.selection);
    this.showArcHandles();
    this.properties.render();
  }

  toggleSelect(id) {
    const s = new Set(this.selection);
    if (s.has(id)) s.delete(id);
    else s.add(id);
    this.select(s);
  }

  showArcHandles() {
    const sel = [...this.selection];
    const arc = sel.length === 1 && this.doc.net.arcs.some((a) => a.id === sel[0]) ? sel[0] : null;
    this.renderer.showHandles(this.mode === 'edit' ? arc : null);
  }

  setView(v) {
    this.view = v;
    // Level of detail: labels and the grid are unreadable when zoomed far out, and costly to paint.
    const far = v.k < LOD_ZOOM;
    if (this.svg.classList.contains('lod-far') !== far) this.svg.classList.toggle('lod-far', far);
    this.renderer.setView(v);
  }

  fit() {
    const r = this.svg.getBoundingClientRect();
    this.setView(fitView(graphBox(this.graph), r.width || 800, r.height || 600));
  }

  zoom(factor) {
    const r = this.svg.getBoundingClientRect();
    this.setView(zoomAt(this.view, factor, r.width / 2, r.height / 2)); // about the centre, the floor and ceiling of the wheel's
  }

  setTool(tool) {
    this.tool = tool;
    this.canvas.cancelArc();
    this.updateButtons();
  }

  toggleGrid() {
    this.gridOn = !this.gridOn;
    this.renderer.setGrid(this.gridOn);
  }

  toggleSnap() {
    this.snapOn = !this.snapOn;
    this.updateButtons();
  }

  toggleHideErrors() {
    this.hideErrors = !this.hideErrors;
    this.selection = new Set([...this.selection].filter((id) => !this.hideErrors || !this.doc.interpretation.hidden.includes(id)));
    this.refresh();
    this.updateButtons();
  }

  /** Mark the computed error-recovery branches hidden (one undo step). */
  markErrorBranches() {
    const ids = errorBranches(this.doc);
    if (!ids.length) return this.notify('no error or failure exits are declared on the primitive tasks', 'info');
    this.stack.execute('hidden.set', { ids, hidden: true });
    return this.notify(`${ids.length} elements of error-recovery branches marked hidden`, 'info');
  }

  /** Fold the selected nodes into one macro-place (one undo step; saved in layout.folds). */
  foldSelection() {
    const members = [...this.selection].filter((id) => this.graph.nodes.some((n) => n.id === id && n.kind !== 'macro'));
    if (members.length < 2 || this.mode !== 'edit') return;
    const res = this.stack.execute('fold.create', { members });
    this.select(res.created);
  }

  /**
   * Fold the concurrent branches between a fork and a join transition into
   * their macro-place (paper II.C, Fig. 1 b: t1 ... t4 around (p2 p4) || (p3 p5)).
   * Either order of the two selected transitions works.
   */
  foldBranches(a, b) {
    if (this.mode !== 'edit') return;
    let members = concurrentRegion(this.doc, a, b);
    if (members.length === 0) members = concurrentRegion(this.doc, b, a);
    if (members.length < 2) throw new RuleError(`fold ${a} ... ${b}`, `no concurrent branches lead from one of ${a}, ${b} to the other`);
    const res = this.stack.execute('fold.create', { members });
    this.select(res.created);
  }

  unfold(id) {
    if (this.mode !== 'edit') return;
    const members = this.doc.layout.folds[id] ?? [];
    this.stack.execute('fold.remove', { id });
    this.select(members.filter((m) => this.exists(m)));
  }

  showHelp() {
    return showHelp();
  }

  focusProperty(name) {
    const e = this.$('properties').querySelector(`[data-testid="prop-${name}"]`);
    if (e) {
      e.focus();
      e.select?.();
    }
  }

  // ---- edits -------------------------------------------------------------

  undo() {
    if (this.mode === 'edit') this.stack.undo();
  }

  redo() {
    if (this.mode === 'edit') this.stack.redo();
  }

  deleteSelection() {
    if (this.mode !== 'edit' || this.selection.size === 0) return;
    this.stack.execute('elements.delete', { ids: [...this.selection] });
    this.select([]);
  }

  copy() {
    const ids = expandFolds(this.doc, [...this.selection]);
    if (!ids.length) return;
    this.clipboard = { clip: copyElements(this.doc, ids), pastes: 0 };
    try {
      localStorage.setItem(CLIPBOARD_KEY, JSON.stringify(this.clipboard));
    } catch {
      // storage full or disabled: the copy stays in this tab
    }
  }

  /** The newest copy: this tab's, or another tab's from localStorage. */
  readClipboard() {
    try {
      const text = localStorage.getItem(CLIPBOARD_KEY);
      if (text) return JSON.parse(text);
    } catch {
      // unreadable storage: fall back to this tab's copy
    }
    return this.clipboard;
  }

  cut() {
    this.copy();
    this.deleteSelection();
  }

  paste() {
    const board = this.readClipboard();
    if (this.mode !== 'edit' || !board?.clip) return;
    // Each paste lands one step further on, not on top of the previous one.
    const d = PASTE_STEP * (board.pastes + 1);
    const res = this.stack.execute('elements.paste', { clip: board.clip, dx: d, dy: d });
    board.pastes += 1;
    this.clipboard = board;
    try {
      localStorage.setItem(CLIPBOARD_KEY, JSON.stringify(board));
    } catch {
      // as in copy
    }
    this.select(res.created.filter((id) => !this.doc.net.arcs.some((a) => a.id === id)));
  }

  nudge(dx, dy) {
    const ids = [...this.selection].filter((id) => this.doc.layout.nodes[id] || this.doc.layout.folds[id]);
    if (ids.length && this.mode === 'edit') this.stack.execute('elements.move', { ids, dx, dy });
  }

  bumpTokens(delta) {
    if (this.mode !== 'edit') return;
    this.stack.transaction('tokens', () => {
      for (const id of this.selection) {
        const p = findPlace(this.doc, id);
        if (p) this.stack.execute('tokens.set', { id, tokens: Math.max(0, p.initial_tokens + delta) });
      }
    });
  }

  autoLayout() {
    const positions = layeredLayout(this.doc);
    this.stack.execute('nodes.position', { positions, clearWaypoints: true });
    this.fit();
  }

  // ---- messages ------------------------------------------------------------

  /** Show an error (RuleError, ApiError, ConditionSyntaxError, string) in the message bar. */
  notify(err, level = 'error') {
    const bar = this.$('messages');
    let text = typeof err === 'string' ? err : err.message;
    if (err instanceof ApiError && err.element && !text.includes(err.element)) text = `${err.element}: ${text}`;
    const line = h('div', { class: `msg ${level}`, testid: `msg-${level}` }, text, h('button', { type: 'button', class: 'close', onclick: (e) => e.target.parentElement.remove() }, '×'));
    bar.prepend(line);
    while (bar.children.length > 5) bar.lastChild.remove();
    if (level !== 'error') setTimeout(() => line.remove(), 6000);
    if (err instanceof ApiError || err instanceof RuleError) {
      const id = (err.element ?? '').replace(/^(arc|primitive task|transition|place|layout of|timing of|condition of) /, '');
      if (id && this.exists(id)) this.select([id]);
    }
    if (level === 'error' && !(err instanceof RuleError) && !(err instanceof ApiError) && typeof err !== 'string') console.warn(err);
  }

  // ---- server: open, save, conflicts, history, import/export --------------

  requireServer() {
    if (!this.server) throw new ApiError(0, { error: { message: 'the service is offline: this needs the rtm service' } });
  }

  async openNet(id) {
    this.requireServer();
    const rec = await this.api.getNet(id);
    let doc = normalizeDocument(rec.document);
    // A net without positions (PNML from other tools) is laid out as it is
    // opened, not by an undoable edit: the user made no edit to discard, and
    // the layered layout is deterministic, so the next opening looks the same.
    const lay = needsLayout(doc);
    if (lay) {
      const laid = new CommandStack(doc);
      laid.execute('nodes.position', { positions: layeredLayout(doc), clearWaypoints: true });
      doc = laid.doc;
    }
    this.setDocument(doc, { netId: rec.id, revision: rec.revision });
    this.layoutNotStored = lay; // an export is written here then, with the positions
    location.hash = `net=${encodeURIComponent(rec.id)}`;
  }

  async openDialog() {
    try {
      this.requireServer();
      const nets = await this.api.listNets();
      const list = h(
        'ul',
        { class: 'net-list', testid: 'net-list' },
        nets.map((n) =>
          h('li', {}, h('button', { type: 'submit', value: `open:${n.id}`, testid: `open-net-${n.id}`, 'data-name': n.name }, `${n.name || n.id}`), h('small', {}, ` rev ${n.revision} · ${when(n.updated_at)}`)),
        ),
      );
      const res = await modal('Open a net', nets.length ? list : h('p', {}, 'no nets on the server yet'), [{ label: 'Cancel', value: 'cancel' }], 'open-dialog');
      if (res?.value?.startsWith('open:')) {
        if (this.stack.isDirty() && !(await this.confirmDiscard())) return;
        await this.openNet(res.value.slice(5));
      }
    } catch (err) {
      this.notify(err);
    }
  }

  async confirmDiscard() {
    const res = await modal('Unsaved edits', h('p', {}, 'The current net has unsaved edits. Discard them?'), [
      { label: 'Keep editing', value: 'cancel' },
      { label: 'Discard', value: 'discard', testid: 'btn-discard' },
    ]);
    return res?.value === 'discard';
  }

  newNet() {
    const go = () => {
      this.setDocument(emptyDocument('untitled'), { netId: null, revision: null });
      history.replaceState(null, '', location.pathname + location.search);
    };
    if (this.stack.isDirty()) this.confirmDiscard().then((ok) => ok && go());
    else go();
  }

  /** Save: create on first save, then PUT with the base revision; a 409 opens the conflict dialog. */
  async save() {
    if (this.mode !== 'edit') return false;
    if (!this.server) {
      localStorage.setItem(LOCAL_KEY, JSON.stringify(this.doc));
      this.stack.markSaved();
      this.updateTitle();
      this.notify('saved in this browser (the service is offline)', 'info');
      return true;
    }
    try {
      if (this.netId === null) {
        const rec = await this.api.createNet(this.doc);
        this.netId = rec.id;
        this.revision = rec.revision;
        location.hash = `net=${encodeURIComponent(rec.id)}`;
      } else {
        const rec = await this.api.saveNet(this.netId, this.revision, this.doc);
        this.revision = rec.revision;
      }
      this.stack.markSaved();
      this.layoutNotStored = false;
      this.updateTitle();
      this.notify(`saved revision ${this.revision}`, 'info');
      return true;
    } catch (err) {
      if (err instanceof ApiError && err.status === 409) return this.resolveConflict(err.body);
      this.notify(err);
      return false;
    }
  }

  /** A stale save: show both sides and let the user choose; nothing is dropped without a choice. */
  async resolveConflict(body) {
    const theirs = body.current ?? {};
    const rev = body.current_revision ?? theirs.revision;
    const count = (d) => (d ? `${d.net?.places?.length ?? 0} places, ${d.net?.transitions?.length ?? 0} transitions, ${d.net?.arcs?.length ?? 0} arcs` : '?');
    const info = h(
      'div',
      { testid: 'conflict-info' },
      h('p', {}, `Someone saved revision ${rev} of this net after you opened revision ${this.revision}.`),
      h('p', {}, `Theirs: “${theirs.document?.name ?? theirs.name ?? ''}”, ${count(theirs.document)}.`),
      h('p', {}, `Yours: “${this.doc.name}”, ${count(this.doc)}.`),
    );
    const res = await modal('Save conflict', info, [
      { label: 'Keep editing', value: 'cancel' },
      { label: 'Load theirs (discard mine)', value: 'theirs', testid: 'btn-conflict-theirs' },
      { label: 'Save mine as a copy', value: 'copy', testid: 'btn-conflict-copy' },
      { label: `Overwrite with mine (revision ${rev + 1})`, value: 'mine', testid: 'btn-conflict-mine', primary: true },
    ], 'conflict-dialog');
    if (!res) {
      this.notify(`not saved: revision ${rev} on the server is newer; your edits are kept here`, 'warning');
      return false;
    }
    if (res.value === 'theirs') {
      this.setDocument(normalizeDocument(theirs.document), { revision: rev });
      return true;
    }
    if (res.value === 'copy') {
      this.netId = null;
      this.revision = null;
      return this.save();
    }
    this.revision = rev;
    return this.save();
  }

  async historyDialog() {
    try {
      this.requireServer();
      if (this.netId === null) throw new RuleError(null, 'save the net first: it has no history yet');
      const revs = await this.api.history(this.netId);
      const list = h(
        'ul',
        { class: 'history', testid: 'history-list' },
        revs.map((r) =>
          h('li', {}, `revision ${r.revision} · ${when(r.saved_at)} · ${r.name ?? ''} `, r.revision === this.revision ? h('em', {}, '(open)') : h('button', { type: 'submit', value: `restore:${r.revision}`, testid: `restore-${r.revision}` }, 'restore')),
        ),
      );
      const res = await modal('History', list, [{ label: 'Close', value: 'cancel' }], 'history-dialog');
      if (res?.value?.startsWith('restore:')) {
        if (this.stack.isDirty() && !(await this.confirmDiscard())) return;
        await this.api.restore(this.netId, Number(res.value.slice(8)));
        await this.openNet(this.netId);
        this.notify(`restored as revision ${this.revision}`, 'info');
      }
    } catch (err) {
      this.notify(err);
    }
  }

  async importFile(file) {
    try {
      const text = await file.text();
      const isJson = /\.json$/i.test(file.name) || text.trimStart().startsWith('{');
      if (this.stack.isDirty() && !(await this.confirmDiscard())) return;
      if (this.server) {
        const rec = await this.api.importNet(text, isJson ? 'json' : 'pnml');
        await this.openNet(rec.id);
      } else {
        const doc = isJson ? normalizeDocument(JSON.parse(text)) : pnmlToDocument(text, file.name);
        const lay = needsLayout(doc);
        this.setDocument(doc, { netId: null, revision: null, fit: !lay, dirty: true });
        if (lay) this.autoLayout();
      }
      this.notify(`imported ${file.name}`, 'info');
    } catch (err) {
      // Name the file refused: the service's message names only a part of it (body, document, an arc).
      const text = err?.element && !String(err.message).includes(err.element) ? `${err.element}: ${err.message}` : (err?.message ?? String(err));
      this.notify(`${file.name}: ${text}`);
    }
  }

  async exportAs(format) {
    try {
      let text;
      if (format === 'json') text = JSON.stringify(this.doc, null, 2);
      else if (this.server && this.netId !== null && !this.stack.isDirty() && !this.layoutNotStored) text = await this.api.exportNet(this.netId, 'pnml');
      else text = documentToPnml(this.doc);
      const blob = new Blob([text], { type: format === 'json' ? 'application/json' : 'application/xml' });
      const a = h('a', { href: URL.createObjectURL(blob), download: `${this.doc.name || 'net'}.${format === 'json' ? 'json' : 'pnml'}` });
      document.body.appendChild(a);
      a.click();
      a.remove();
    } catch (err) {
      this.notify(err);
    }
  }

  /** Save first when needed (analyses and runs work on the stored net). */
  async ensureSaved() {
    this.requireServer();
    if (this.netId === null || this.stack.isDirty()) return this.save();
    return true;
  }

  async validateConditionOnServer(text, events, target) {
    if (!this.server) return;
    try {
      const v = await this.api.validateCondition(text, events);
      if (!v.valid && v.error) target.textContent = `${v.error.message} (server)`;
    } catch {
      // the local message stays
    }
  }

  monitorClick(hit) {
    this.monitor.click(hit);
  }

  // ---- toolbar -----------------------------------------------------------

  wireToolbar() {
    const on = (id, fn) => this.$(id).addEventListener('click', (e) => {
      e.preventDefault();
      Promise.resolve(fn()).catch((err) => this.notify(err));
    });
    for (const t of ['select', 'place', 'transition', 'arc', 'inhibitor']) on(`tool-${t}`, () => this.setTool(t));
    on('btn-undo', () => this.undo());
    on('btn-redo', () => this.redo());
    on('btn-save', () => this.save());
    on('btn-new', () => this.newNet());
    on('btn-open', () => this.openDialog());
    on('btn-history', () => this.historyDialog());
    on('btn-export-json', () => this.exportAs('json'));
    on('btn-export-pnml', () => this.exportAs('pnml'));
    on('btn-fit', () => this.fit());
    on('btn-zoom-in', () => this.zoom(1.25));
    on('btn-zoom-out', () => this.zoom(0.8));
    on('btn-snap', () => this.toggleSnap());
    on('btn-layout', () => this.autoLayout());
    on('btn-hide-errors', () => this.toggleHideErrors());
    on('btn-mark-errors', () => this.markErrorBranches());
    on('btn-help', () => this.showHelp());
    on('btn-import', () => this.$('import-file').click());
    this.$('import-file').addEventListener('change', (e) => {
      const f = e.target.files[0];
      e.target.value = '';
      if (f) this.importFile(f);
    });
    window.addEventListener('beforeunload', (e) => {
      if (this.stack.isDirty() && this.mode === 'edit') e.preventDefault();
    });
    window.addEventListener('resize', () => this.renderer.setView(this.view));
  }
}

export { ApiError };
