// The run history of a net (run-history): every run of it from the service,
// newest first, a page at a time; a click opens the run (its timeline, and
// for a finished run the replay slider). Read from GET /api/runs?net_id=, so
// it survives a reload and a restart of the service.

import { h } from '../editor/dom.js';

export const HISTORY_PAGE_SIZE = 10;

const when = (t) => (t ? new Date(t * 1000).toLocaleString() : '');

export class RunHistory {
  /** @param {{onOpen: (runId: string) => void}} o */
  constructor({ onOpen }) {
    this.onOpen = onOpen;
    this.runs = [];
    this.page = 0;
    this.current = null;
    this.list = h('ol', { class: 'run-history-list' });
    this.prev = h('button', { type: 'button', testid: 'run-history-prev', onclick: () => this.go(this.page - 1) }, '‹ newer');
    this.next = h('button', { type: 'button', testid: 'run-history-next', onclick: () => this.go(this.page + 1) }, 'older ›');
    this.pageText = h('span', { testid: 'run-history-page' }, '');
    this.el = h('div', { class: 'run-history', testid: 'run-history', 'data-count': '0' }, this.list, h('div', { class: 'run-line' }, this.prev, ' ', this.pageText, ' ', this.next));
    this.show();
  }

  /** The net's runs (any order); the current page stays where it was when it still exists. */
  set(runs, current = this.current) {
    this.runs = [...runs].sort((a, b) => (b.created_at ?? 0) - (a.created_at ?? 0));
    this.current = current;
    this.page = Math.min(this.page, Math.max(0, this.pages() - 1));
    this.show();
  }

  pages() {
    return Math.ceil(this.runs.length / HISTORY_PAGE_SIZE);
  }

  go(page) {
    this.page = Math.max(0, Math.min(page, this.pages() - 1));
    this.show();
  }

  show() {
    const first = this.page * HISTORY_PAGE_SIZE;
    const shown = this.runs.slice(first, first + HISTORY_PAGE_SIZE);
    this.list.replaceChildren(
      ...shown.map((r, i) =>
        h(
          'li',
          { 'data-run': r.id, 'data-state': r.state, class: r.id === this.current ? 'current' : null, value: this.runs.length - first - i },
          h('button', { type: 'button', class: 'link', onclick: () => this.onOpen(r.id) }, r.id),
          ` ${r.state} · ${r.last_seq ?? 0} records · ${when(r.created_at)}`,
        ),
      ),
    );
    if (!this.runs.length) this.list.replaceChildren(h('li', { class: 'empty' }, 'no run of this net yet'));
    this.pageText.textContent = this.runs.length ? `page ${this.page + 1} of ${this.pages()} (${this.runs.length} runs)` : '';
    this.prev.disabled = this.page <= 0;
    this.next.disabled = this.page >= this.pages() - 1;
    this.el.dataset.count = String(this.runs.length);
  }
}
