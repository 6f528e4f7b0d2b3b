// Copy, cut and paste. The clipboard goes through localStorage so that a
// copy can be pasted into another net, in this tab or another one of the
// same origin; each paste lands one step further on.

import { copyElements, expandFolds } from '../core/commands.js';

const CLIPBOARD_KEY = 'rtm-editor-clipboard';
const PASTE_STEP = 40;

export class Clipboard {
  static id = 'clipboard';

  constructor(core) {
    this.core = core;
    this.board = null;
    const act = core.actions.owned(this);
    act('copy', () => this.copy());
    act('cut', () => this.cut());
    act('paste', () => this.paste());
  }

  copy() {
    const core = this.core;
    const ids = expandFolds(core.doc, [...core.selected.ids]);
    if (!ids.length) return;
    this.board = { clip: copyElements(core.doc, ids), pastes: 0 };
    this.keep();
  }

  keep() {
    try {
      localStorage.setItem(CLIPBOARD_KEY, JSON.stringify(this.board));
    } catch {
      // storage full or disabled: the copy stays in this tab
    }
  }

  /** The newest copy: this tab's, or another tab's from localStorage. */
  read() {
    try {
      const text = localStorage.getItem(CLIPBOARD_KEY);
      if (text) return JSON.parse(text);
    } catch {
      // unreadable storage: fall back to this tab's copy
    }
    return this.board;
  }

  cut() {
    this.copy();
    this.core.actions.run('delete');
  }

  paste() {
    const core = this.core;
    const board = this.read();
    if (!board?.clip) return;
    const d = PASTE_STEP * (board.pastes + 1);
    const res = core.stack.execute('elements.paste', { clip: board.clip, dx: d, dy: d });
    board.pastes += 1;
    this.board = board;
    this.keep();
    core.selected.select(res.created.filter((id) => !core.doc.net.arcs.some((a) => a.id === id)));
  }
}
