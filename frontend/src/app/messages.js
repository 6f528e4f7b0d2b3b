// The message bar: errors (RuleError, ApiError, ConditionSyntaxError, text),
// warnings and notes, newest first, at most five; an error naming an element
// of the net selects it.

import { ApiError } from '../api/client.js';
import { RuleError } from '../core/rules.js';
import { h } from '../editor/dom.js';

const KEEP = 5;
const NOTE_MS = 6000;
const ERROR_MS = 20000; // errors stay longer than notes, but not for ever (× closes sooner)
const ELEMENT_PREFIX = /^(arc|primitive task|transition|place|layout of|timing of|condition of) /;

export class Messages {
  static id = 'messages';

  constructor(core) {
    this.core = core;
    this.bar = core.$('messages');
    core.bus.on('notify', ({ err, level }) => this.notify(err, level));
  }

  /** Show an error (or a note: level 'info', 'warning') in the message bar. */
  notify(err, level = 'error') {
    let text = typeof err === 'string' ? err : err.message;
    if (err instanceof ApiError && err.element && !text.includes(err.element)) text = `${err.element}: ${text}`;
    const line = h('div', { class: `msg ${level}`, testid: `msg-${level}` }, text, h('button', { type: 'button', class: 'close', onclick: (e) => e.target.parentElement.remove() }, '×'));
    this.bar.prepend(line);
    while (this.bar.children.length > KEEP) this.bar.lastChild.remove();
    setTimeout(() => line.remove(), level === 'error' ? ERROR_MS : NOTE_MS);
    if (err instanceof ApiError || err instanceof RuleError) {
      const id = (err.element ?? '').replace(ELEMENT_PREFIX, '');
      if (id && this.core.selected.exists(id)) this.core.selected.select([id]);
    }
    if (level === 'error' && !(err instanceof RuleError) && !(err instanceof ApiError) && typeof err !== 'string') console.warn(err);
  }
}
