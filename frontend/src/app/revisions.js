// The revisions of the open net on the service, and restoring one (a
// restore is saved as a new revision, so nothing is lost).

import { RuleError } from '../core/rules.js';
import { h, modal } from '../editor/dom.js';
import { when } from './documents.js';

export class Revisions {
  static id = 'revisions';

  constructor(core) {
    this.core = core;
    core.actions.register('history', () => this.dialog(), { owner: this });
  }

  async dialog() {
    const core = this.core;
    const docs = core.documents;
    try {
      docs.requireServer();
      if (docs.netId === null) throw new RuleError(null, 'save the net first: it has no history yet');
      const revs = await core.api.history(docs.netId);
      const list = h(
        'ul',
        { class: 'history', testid: 'history-list' },
        revs.map((r) =>
          h('li', {}, `revision ${r.revision} · ${when(r.saved_at)} · ${r.name ?? ''} `, r.revision === docs.revision ? h('em', {}, '(open)') : h('button', { type: 'submit', value: `restore:${r.revision}`, testid: `restore-${r.revision}` }, 'restore')),
        ),
      );
      const res = await modal('History', list, [{ label: 'Close', value: 'cancel' }], 'history-dialog');
      if (res?.value?.startsWith('restore:')) {
        if (core.stack.isDirty() && !(await docs.confirmDiscard())) return;
        await core.api.restore(docs.netId, Number(res.value.slice(8)));
        await docs.openNet(docs.netId);
        core.messages.notify(`restored as revision ${docs.revision}`, 'info');
      }
    } catch (err) {
      core.messages.notify(err);
    }
  }
}
