// The modeler's side of files: a new net, save (create on the first save,
// then PUT with the base revision), a save conflict shown and resolved, and
// import of PNML or JSON (through the service, or in the browser when it is
// offline).

import { ApiError } from '../api/client.js';
import { normalizeDocument, needsLayout, emptyDocument } from '../core/model.js';
import { h, modal } from '../editor/dom.js';
import { pnmlToDocument } from '../editor/pnml.js';
import { LOCAL_KEY } from './documents.js';

export class Files {
  static id = 'files';

  constructor(core) {
    this.core = core;
    const act = core.actions.owned(this);
    act('save', () => this.save());
    act('new', () => this.newNet());
    act('import', () => core.$('import-file').click());
    core.$('import-file').addEventListener('change', (e) => {
      const f = e.target.files[0];
      e.target.value = '';
      if (f) this.importFile(f);
    });
    window.addEventListener('beforeunload', (e) => {
      if (this.active && core.stack.isDirty()) e.preventDefault();
    });
  }

  get docs() {
    return this.core.documents;
  }

  newNet() {
    const go = () => {
      this.docs.setDocument(emptyDocument('untitled'), { netId: null, revision: null });
      history.replaceState(null, '', location.pathname + location.search);
    };
    if (this.core.stack.isDirty()) this.docs.confirmDiscard().then((ok) => ok && go());
    else go();
  }

  /** Save: create on first save, then PUT with the base revision; a 409 opens the conflict dialog. */
  async save() {
    const core = this.core;
    const docs = this.docs;
    if (!docs.server) {
      localStorage.setItem(LOCAL_KEY, JSON.stringify(core.doc));
      core.stack.markSaved();
      docs.updateTitle();
      core.messages.notify('saved in this browser (the service is offline)', 'info');
      return true;
    }
    try {
      if (docs.netId === null) {
        const rec = await core.api.createNet(core.doc);
        docs.netId = rec.id;
        docs.revision = rec.revision;
        location.hash = `net=${encodeURIComponent(rec.id)}`;
      } else {
        const rec = await core.api.saveNet(docs.netId, docs.revision, core.doc);
        docs.revision = rec.revision;
      }
      core.stack.markSaved();
      docs.layoutNotStored = false;
      docs.updateTitle();
      core.bus.emit('doc.saved', { netId: docs.netId, revision: docs.revision });
      core.messages.notify(`saved revision ${docs.revision}`, 'info');
      return true;
    } catch (err) {
      if (err instanceof ApiError && err.status === 409) return this.resolveConflict(err.body);
      core.messages.notify(err);
      return false;
    }
  }

  /** A stale save: show both sides and let the user choose; nothing is dropped without a choice. */
  async resolveConflict(body) {
    const core = this.core;
    const docs = this.docs;
    const theirs = body.current ?? {};
    const rev = body.current_revision ?? theirs.revision;
    const count = (d) => (d ? `${d.net?.places?.length ?? 0} places, ${d.net?.transitions?.length ?? 0} transitions, ${d.net?.arcs?.length ?? 0} arcs` : '?');
    const info = h(
      'div',
      { testid: 'conflict-info' },
      h('p', {}, `Someone saved revision ${rev} of this net after you opened revision ${docs.revision}.`),
      h('p', {}, `Theirs: “${theirs.document?.name ?? theirs.name ?? ''}”, ${count(theirs.document)}.`),
      h('p', {}, `Yours: “${core.doc.name}”, ${count(core.doc)}.`),
    );
    const res = await modal('Save conflict', info, [
      { label: 'Keep editing', value: 'cancel' },
      { label: 'Load theirs (discard mine)', value: 'theirs', testid: 'btn-conflict-theirs' },
      { label: 'Save mine as a copy', value: 'copy', testid: 'btn-conflict-copy' },
      { label: `Overwrite with mine (revision ${rev + 1})`, value: 'mine', testid: 'btn-conflict-mine', primary: true },
    ], 'conflict-dialog');
    if (!res) {
      core.messages.notify(`not saved: revision ${rev} on the server is newer; your edits are kept here`, 'warning');
      return false;
    }
    if (res.value === 'theirs') {
      docs.setDocument(normalizeDocument(theirs.document), { revision: rev });
      return true;
    }
    if (res.value === 'copy') {
      docs.netId = null;
      docs.revision = null;
      return this.save();
    }
    docs.revision = rev;
    return this.save();
  }

  async importFile(file) {
    const core = this.core;
    const docs = this.docs;
    try {
      const text = await file.text();
      const isJson = /\.json$/i.test(file.name) || text.trimStart().startsWith('{');
      if (core.stack.isDirty() && !(await docs.confirmDiscard())) return;
      if (docs.server) {
        const rec = await core.api.importNet(text, isJson ? 'json' : 'pnml');
        await docs.openNet(rec.id);
      } else {
        const doc = isJson ? normalizeDocument(JSON.parse(text)) : pnmlToDocument(text, file.name);
        const lay = needsLayout(doc);
        docs.setDocument(doc, { netId: null, revision: null, fit: !lay, dirty: true });
        if (lay) core.actions.run('layout');
      }
      core.messages.notify(`imported ${file.name}`, 'info');
    } catch (err) {
      // Name the file refused: the service's message names only a part of it (body, document, an arc).
      const text = err?.element && !String(err.message).includes(err.element) ? `${err.element}: ${err.message}` : (err?.message ?? String(err));
      core.messages.notify(`${file.name}: ${text}`);
    }
  }
}
