// The token game (a mode of the modeler, as in PIPE, TINA or WoPeD): the
// enabled transitions light up (data-enabled on each transition), a click on
// one fires it, a click on a disabled one says why; the events of an
// interpreted net are set by checkboxes, the firings are listed with step
// back and forward, and N random firings can be drawn from a seed. The
// game lives beside the document: nothing of it enters the undo stack or
// the saved net, and leaving it shows the initial marking again. The rule
// is the browser's copy (core/rules.js), held equal to the server's by a
// parity test.

import { TokenGameState } from '../core/token_game.js';
import { h } from '../editor/dom.js';
import { NodeClicks } from '../editor/canvas.js';

const HISTORY_SHOWN = 500; // list entries kept in the DOM (the state keeps them all)
const LINE_PX = 16; // one history line (style.css .token-history li)
const PAGE_LINES = 9; // the lines its scroller shows at once

/** In the modeler: the way into the game. */
export class TokenGameEntry {
  static id = 'tokenGameEntry';

  constructor(core) {
    core.actions.register('token-game.enter', () => core.setMode('tokens'), { owner: this });
  }
}

export class TokenGame extends NodeClicks {
  static id = 'tokenGame';

  game = null;

  constructor(core) {
    super(core);
    this.root = core.$('token-game');
    const act = core.actions.owned(this);
    act('token-game.leave', () => core.setMode('edit'));
    act('token-game.back', () => this.move(-1), () => Boolean(this.game?.canBack()));
    act('token-game.forward', () => this.move(1), () => Boolean(this.game?.canForward()));
    act('token-game.random', () => this.fireRandom());
    act('token-game.reset-view', () => this.goTo(0));
    // Another net opened (hash, Open, import) ends the game: its marking belongs to the old one.
    core.bus.on('doc.replaced', () => core.setMode('edit'), this);
    this.showHint();
    core.bus.on('canvas.redrawn', () => this.paint(), this);
    core.bus.on('state.changed', () => this.showButtons());
  }

  get renderer() {
    return this.core.renderer;
  }

  name(t) {
    const tr = this.core.doc.net.transitions.find((x) => x.id === t);
    return tr?.name || t;
  }

  activate() {
    this.game = new TokenGameState(this.core.doc);
    this.core.selected.select([]);
    this.build();
    this.paint();
  }

  deactivate() {
    this.game = null;
    this.pressed = null;
    this.renderer.setEnabledFlags(null);
    this.renderer.setMarking(null);
    this.showHint();
    this.showButtons();
  }

  showHint() {
    this.root.replaceChildren(h('p', { class: 'hint' }, 'Press “Token game” to fire transitions from the initial marking (nothing of it is saved).'));
  }

  showButtons() {
    const b = this.core.$('btn-token-game');
    const on = Boolean(this.active);
    b.classList.toggle('active', on);
    b.setAttribute('aria-pressed', String(on));
    this.core.svg.dataset.tokenGame = String(on);
  }

  build() {
    const doc = this.core.doc;
    const events = doc.interpretation.events;
    this.why = h('p', { class: 'why', testid: 'token-game-why' });
    this.history = h('ol', { class: 'token-history', testid: 'token-game-history', start: 0 });
    this.count = h('input', { testid: 'token-random-count', type: 'number', min: 1, step: 1, value: '10', style: 'width: 4.5em', title: 'how many random firings' });
    this.seed = h('input', { testid: 'token-random-seed', type: 'number', step: 1, value: '1', style: 'width: 4.5em', title: 'seed of the random draws (the same seed, the same firings)' });
    const button = (testid, label, action, title) =>
      h('button', { type: 'button', testid, title, onclick: () => this.guard(() => this.core.actions.run(action)) }, label);
    this.backBtn = button('btn-token-back', '◀ back', 'token-game.back', 'undo the last firing of the game');
    this.forwardBtn = button('btn-token-forward', 'forward ▶', 'token-game.forward', 'redo the next firing of the game');
    this.root.replaceChildren(
      h('p', { class: 'hint' }, 'Click a green transition to fire it; a click on another says why it cannot fire. Nothing here changes the net.'),
      events.length
        ? h(
            'fieldset',
            { class: 'token-events', testid: 'token-game-events' },
            h('legend', {}, 'Events (the conditions hold by these)'),
            events.map((e) =>
              h('label', {}, h('input', { type: 'checkbox', testid: `token-event-${e}`, onchange: (ev) => this.setEvent(e, ev.target.checked) }), ` ${e} `),
            ),
          )
        : null,
      h('div', { class: 'run-line' }, this.backBtn, this.forwardBtn, button('btn-token-reset', 'initial marking', 'token-game.reset-view', 'back to m0 (the history stays)')),
      h('div', { class: 'run-line' }, button('btn-fire-random', 'fire random', 'token-game.random', 'fire N random enabled transitions'), ' N ', this.count, ' seed ', this.seed),
      this.why,
      h('div', { class: 'token-history-scroll' }, this.history),
    );
    this.history.append(this.historyItem(0, null));
    this.reserveRoom();
  }

  /**
   * The list's height in whole pages of lines, so that its scroller's
   * content keeps its size for a page of firings: in Chrome a scroller whose
   * content grows changes its scroll node, and the frame then layerizes the
   * whole page again (traced on the 1,000 + 1,000 net: 1-1.5 ms of a click).
   */
  reserveRoom() {
    const pages = Math.max(1, Math.ceil(this.history.children.length / PAGE_LINES));
    const px = `${pages * PAGE_LINES * LINE_PX}px`;
    if (this.history.style.minHeight !== px) this.history.style.minHeight = px;
  }

  historyItem(i, t) {
    const li = h('li', { 'data-step': i, 'data-transition': t ?? '', title: t ? `transition id ${t}` : 'the initial marking' }, t ? this.name(t) : 'm0 (initial marking)');
    li.addEventListener('click', () => this.goTo(i));
    return li;
  }

  /** Draw the current marking and the enabled transitions; only what changed is written. */
  paint(affected = null) {
    const game = this.game;
    if (!game) return;
    this.renderer.patchMarking(game.marking);
    const ids = affected ?? game.rule.transitions;
    const flags = new Map();
    for (const t of ids) flags.set(t, game.whyNot(t) === null);
    this.renderer.setEnabledFlags(flags);
    for (const li of this.history.querySelectorAll('li.current')) li.classList.remove('current');
    this.history.querySelector(`li[data-step="${game.at}"]`)?.classList.add('current');
    this.history.dataset.at = String(game.at);
    this.history.dataset.steps = String(game.steps.length);
    this.backBtn.disabled = !game.canBack();
    this.forwardBtn.disabled = !game.canForward();
  }

  /** Fire t now, repainting only the places it touches and the transitions they feed. */
  fireTransition(t) {
    const game = this.game;
    const why = game.whyNot(t);
    if (why) {
      this.say(`${this.name(t)} cannot fire: ${why.message}`);
      return false;
    }
    const truncated = game.at < game.steps.length;
    game.fire(t);
    if (truncated) for (const li of [...this.history.children]) if (Number(li.dataset.step) >= game.at) li.remove();
    this.history.append(this.historyItem(game.at, t));
    while (this.history.children.length > HISTORY_SHOWN) this.history.firstChild.remove();
    this.reserveRoom();
    this.say('');
    this.paint(game.rule.affectedBy(t));
    this.renderer.flash([t]);
    return true;
  }

  say(text) {
    if (this.why.textContent !== text) this.why.textContent = text;
  }

  setEvent(name, on) {
    this.game.setEvent(name, on);
    this.paint();
  }

  move(d) {
    if (d < 0) this.game.back();
    else this.game.forward();
    this.paint();
  }

  goTo(i) {
    this.game.goTo(i);
    this.paint();
  }

  fireRandom() {
    const n = Math.max(1, Math.floor(Number(this.count.value) || 1));
    const seed = Math.floor(Number(this.seed.value) || 0);
    const before = this.game.at;
    const fired = this.game.fireRandom(n, seed);
    // Rebuild the list from the first new entry: the draws may have cut off later history.
    for (const li of [...this.history.children]) if (Number(li.dataset.step) > before) li.remove();
    fired.forEach((t, k) => this.history.append(this.historyItem(before + k + 1, t)));
    while (this.history.children.length > HISTORY_SHOWN) this.history.firstChild.remove();
    this.reserveRoom();
    this.say(fired.length < n ? `dead marking after ${fired.length} firing(s): no transition is enabled` : '');
    this.paint();
  }

  guard(fn) {
    try {
      const out = fn();
      if (out instanceof Promise) out.catch((err) => this.core.messages.notify(err));
    } catch (err) {
      this.core.messages.notify(err);
    }
  }

  /** The canvas: a click on a transition fires it. */
  clicked(hit) {
    if (hit.type === 'transition') this.fireTransition(hit.id);
  }
}
