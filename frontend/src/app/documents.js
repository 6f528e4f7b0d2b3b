// The open document and where it lives: the service (or this browser's
// storage when the service is offline), the net's id and revision, opening
// (by id, from the Open dialog, or from the page's #net= hash), export, and
// the title. Shared by the modeler and the viewer; saving is the modeler's
// (app/files.js).

import { ApiError } from '../api/client.js';
import { CommandStack } from '../core/commands.js';
import { needsLayout, normalizeDocument } from '../core/model.js';
import { h, modal } from '../editor/dom.js';
import { documentToPnml } from '../editor/pnml.js';

export const LOCAL_KEY = 'rtm-editor-local-net';

/** A service time (epoch seconds or ISO text) for people. */
export function when(t) {
  if (t === null || t === undefined) return '';
  const d = typeof t === 'number' ? new Date(t * 1000) : new Date(t);
  return Number.isNaN(d.getTime()) ? String(t) : d.toLocaleString();
}

export class Documents {
  static id = 'documents';

  server = false;
  health = null;
  netId = null;
  revision = null;
  layoutNotStored = false;

  constructor(core) {
    this.core = core;
    const act = core.actions.owned(this);
    act('open', () => this.openDialog());
    act('export.json', () => this.exportAs('json'));
    act('export.pnml', () => this.exportAs('pnml'));
    core.bus.on('state.changed', () => this.updateTitle());
    window.addEventListener('hashchange', () => this.followHash());
  }

  async start() {
    const core = this.core;
    try {
      this.health = await core.api.health();
      this.server = true;
    } catch {
      this.server = false;
    }
    const status = core.$('server-status');
    status.textContent = this.server ? 'service: online' : 'service: offline (local only)';
    status.dataset.state = this.server ? 'online' : 'offline';
    core.bus.emit('service.status', { online: this.server, health: this.health });
    const hash = new URLSearchParams(location.hash.slice(1));
    try {
      if (this.server && hash.get('net')) await this.openNet(hash.get('net'));
      else if (!this.server) this.loadLocal();
      if (this.server && hash.get('run')) await Promise.all(core.bus.collect('run.attach', { runId: hash.get('run') }));
    } catch (err) {
      core.messages.notify(err);
    }
  }

  loadLocal() {
    const text = localStorage.getItem(LOCAL_KEY);
    if (text) this.setDocument(normalizeDocument(JSON.parse(text)), { netId: null, revision: null });
  }

  requireServer() {
    if (!this.server) throw new ApiError(0, { error: { message: 'the service is offline: this needs the rtm service' } });
  }

  /** Replace the document (open, import, restore, conflict resolution). */
  setDocument(doc, { netId = this.netId, revision = this.revision, fit = true, dirty = false } = {}) {
    const core = this.core;
    this.layoutNotStored = false;
    this.netId = netId;
    this.revision = revision;
    core.selected.clear();
    core.stack.reset(doc);
    if (!dirty) core.stack.markSaved();
    else core.stack.savedMark = -1;
    core.bus.emit('doc.replaced', { netId, revision });
    if (fit) core.viewport.fit();
    this.updateTitle();
  }

  async openNet(id) {
    this.requireServer();
    const rec = await this.core.api.getNet(id);
    let doc = normalizeDocument(rec.document);
    // A net without positions (PNML from other tools) is laid out as it is
    // opened, not by an undoable edit: the user made no edit to discard, and
    // the layout is deterministic (ELK with a fixed seed), so the next opening looks the same.
    const lay = needsLayout(doc);
    if (lay) {
      const laid = await this.core.layout.compute(doc);
      const stack = new CommandStack(doc);
      stack.execute('nodes.position', { positions: laid.positions, waypoints: laid.waypoints, labels: laid.labels, clearWaypoints: true });
      doc = stack.doc;
    }
    this.setDocument(doc, { netId: rec.id, revision: rec.revision });
    this.layoutNotStored = lay; // an export is written here then, with the positions
    location.hash = `net=${encodeURIComponent(rec.id)}`;
  }

  /** The nets of the service, told apart by id, revision, last change and size; a search box filters them. */
  async openDialog() {
    try {
      this.requireServer();
      const nets = await this.core.api.listNets();
      nets.sort((a, b) => (b.updated_at ?? 0) - (a.updated_at ?? 0));
      const size = (n) => (n.size ? `${n.size.places} places, ${n.size.transitions} transitions, ${n.size.arcs} arcs` : '');
      const items = nets.map((n) =>
        h(
          'li',
          { 'data-net': n.id, 'data-search': `${n.name ?? ''} ${n.id}`.toLowerCase() },
          h('button', { type: 'submit', value: `open:${n.id}`, testid: `open-net-${n.id}`, 'data-name': n.name }, `${n.name || n.id}`),
          h('small', { class: 'net-meta', testid: `open-meta-${n.id}` }, ` ${n.id} · rev ${n.revision} · ${when(n.updated_at)} · ${size(n)}`),
        ),
      );
      const list = h('ul', { class: 'net-list', testid: 'net-list' }, items);
      const search = h('input', {
        type: 'search',
        testid: 'open-search',
        placeholder: 'search by name or id',
        // Enter would submit the dialog's form, i.e. open the first net.
        onkeydown: (e) => e.key === 'Enter' && e.preventDefault(),
        oninput: (e) => {
          const q = e.target.value.trim().toLowerCase();
          for (const li of items) li.hidden = Boolean(q) && !li.dataset.search.includes(q);
        },
      });
      const body = nets.length ? h('div', {}, search, list) : h('p', {}, 'no nets on the server yet');
      const res = await modal('Open a net', body, [{ label: 'Cancel', value: 'cancel' }], 'open-dialog');
      if (res?.value?.startsWith('open:')) {
        if (this.core.stack.isDirty() && !(await this.confirmDiscard())) return;
        await this.openNet(res.value.slice(5));
      }
    } catch (err) {
      this.core.messages.notify(err);
    }
  }

  /**
   * #net= changed in an open tab (typed, a link, back/forward): open that
   * net, asking first about unsaved edits; declined, the hash goes back.
   */
  async followHash() {
    const hash = new URLSearchParams(location.hash.slice(1));
    const id = hash.get('net');
    if (!this.server || !id || id === this.netId || hash.get('run')) return;
    if (this.core.stack.isDirty() && !(await this.confirmDiscard())) {
      history.replaceState(null, '', this.netId ? `#net=${encodeURIComponent(this.netId)}` : location.pathname + location.search);
      return;
    }
    try {
      await this.openNet(id);
    } catch (err) {
      this.core.messages.notify(err);
    }
  }

  async confirmDiscard() {
    const res = await modal('Unsaved edits', h('p', {}, 'The current net has unsaved edits. Discard them?'), [
      { label: 'Keep editing', value: 'cancel' },
      { label: 'Discard', value: 'discard', testid: 'btn-discard' },
    ]);
    return res?.value === 'discard';
  }

  async exportAs(format) {
    const core = this.core;
    try {
      let text;
      if (format === 'json') text = JSON.stringify(core.doc, null, 2);
      else if (this.server && this.netId !== null && !core.stack.isDirty() && !this.layoutNotStored) text = await core.api.exportNet(this.netId, 'pnml');
      else text = documentToPnml(core.doc);
      const blob = new Blob([text], { type: format === 'json' ? 'application/json' : 'application/xml' });
      const a = h('a', { href: URL.createObjectURL(blob), download: `${core.doc.name || 'net'}.${format === 'json' ? 'json' : 'pnml'}` });
      document.body.appendChild(a);
      a.click();
      a.remove();
    } catch (err) {
      core.messages.notify(err);
    }
  }

  /** Save first when needed (runs work on the stored net). */
  async ensureSaved() {
    this.requireServer();
    if (this.netId === null || this.core.stack.isDirty()) return Boolean(await this.core.actions.run('save'));
    return true;
  }

  updateTitle() {
    const core = this.core;
    const name = core.doc.name || 'untitled';
    const rev = this.revision !== null ? ` (revision ${this.revision})` : '';
    const dirty = core.stack.isDirty() ? ' *' : '';
    const text = `${name}${rev}${dirty}`;
    const title = core.$('net-title');
    if (title.textContent !== text) title.textContent = text;
    document.title = `rtm — ${name}${dirty}`;
  }
}
