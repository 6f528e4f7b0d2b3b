// Pointer and keyboard input on the canvas, shared by every module set:
// hit testing, pan (middle drag, Space or Alt drag), zoom about the cursor,
// and the keyboard shortcuts (listed in help.js), which run named actions
// (core/actions.js) so that a key does what its module set allows. Every
// other gesture goes to the canvas's gesture handler of the active set: the
// modeler's tools (editor/gestures.js), the monitor's click, the token game.

import { toWorld, zoomAt } from '../core/geometry.js';

/** A pointer that moves less than this (px) clicks rather than drags. */
export const DRAG_THRESHOLD = 3;

/** Keys without Ctrl -> action (and its arguments). */
const KEYS = {
  v: ['tool.select'],
  s: ['tool.select'],
  p: ['tool.place'],
  t: ['tool.transition'],
  a: ['tool.arc'],
  i: ['tool.inhibitor'],
  f: ['fit'],
  g: ['grid'],
  h: ['hide-errors'],
  '?': ['help'],
  '+': ['tokens.more'],
  '=': ['tokens.more'],
  '-': ['tokens.less'],
  Delete: ['delete'],
  Backspace: ['delete'],
};

/** Keys with Ctrl (or Cmd) -> action. */
const CTRL_KEYS = { z: 'undo', Z: 'undo', y: 'redo', Y: 'redo', c: 'copy', x: 'cut', v: 'paste', a: 'select.all', s: 'save' };

export class CanvasController {
  static id = 'canvas';

  constructor(core) {
    this.core = core;
    const svg = core.svg;
    this.svg = svg;
    this.pan = null;
    this.space = false;
    this.handlers = []; // gesture handlers of the module sets; the active one gets the pointer
    svg.addEventListener('pointerdown', (e) => this.down(e));
    svg.addEventListener('pointermove', (e) => this.move(e));
    svg.addEventListener('pointerup', (e) => this.up(e));
    svg.addEventListener('dblclick', (e) => this.handler()?.dblclick?.(e));
    svg.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    svg.addEventListener('contextmenu', (e) => e.preventDefault());
    window.addEventListener('keydown', (e) => this.key(e));
    window.addEventListener('keyup', (e) => {
      if (e.code === 'Space') this.space = false;
    });
  }

  /** Give the pointer to `handler` ({down, move, up, dblclick}; e.g. a NodeClicks) while its module is active. */
  use(handler) {
    this.handlers.push(handler);
  }

  handler() {
    return this.handlers.find((x) => x.active !== false) ?? null;
  }

  screen(e) {
    const r = this.svg.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  world(e) {
    const s = this.screen(e);
    return toWorld(this.core.viewport.view, s.x, s.y);
  }

  /**
   * What is under the pointer. Not e.target once the pointer is captured
   * (that is the canvas itself); at the press, before the capture, it is,
   * and it saves a second hit test through thousands of SVG elements.
   */
  hit(e) {
    const pressed = e.type === 'pointerdown' && e.target !== this.svg && this.svg.contains(e.target);
    const under = (pressed ? e.target : document.elementFromPoint(e.clientX, e.clientY)) ?? e.target;
    const handle = under.closest?.('.handle');
    if (handle) return { type: 'handle', arc: handle.getAttribute('data-arc'), index: Number(handle.getAttribute('data-index')) };
    const g = under.closest?.('[data-id]');
    if (!g || !this.svg.contains(g)) return { type: 'empty' };
    const kind = g.getAttribute('data-kind');
    if (kind !== 'arc' && under.closest('.label')) return { type: 'label', id: g.getAttribute('data-id'), node: kind };
    return { type: kind, id: g.getAttribute('data-id') };
  }

  /** A label stands for its node (only the modeler's select tool drags a label on its own). */
  nodeHit(h) {
    return h.type === 'label' ? { type: h.node, id: h.id } : h;
  }

  down(e) {
    if (e.button === 2) return;
    const h = this.hit(e);
    try {
      this.svg.setPointerCapture?.(e.pointerId);
    } catch {
      // synthetic events (tests, benchmarks) have no active pointer to capture
    }
    if (e.button === 1 || this.space || (h.type === 'empty' && e.altKey)) {
      this.pan = { start: this.screen(e), view: { ...this.core.viewport.view } };
      return;
    }
    this.handler()?.down(e, h);
  }

  move(e) {
    if (this.pan) {
      const s = this.screen(e);
      const { view, start } = this.pan;
      this.core.viewport.setView({ k: view.k, x: view.x + s.x - start.x, y: view.y + s.y - start.y });
      return;
    }
    this.handler()?.move?.(e);
  }

  up(e) {
    if (this.pan) {
      this.pan = null;
      return;
    }
    this.handler()?.up?.(e);
  }

  wheel(e) {
    e.preventDefault();
    const s = this.screen(e);
    const factor = Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015));
    this.core.viewport.setView(zoomAt(this.core.viewport.view, factor, s.x, s.y));
  }

  key(e) {
    const { actions, messages } = this.core;
    const t = e.target;
    const typing = t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA' || t.tagName === 'SELECT' || t.isContentEditable);
    // Ctrl+S saves from a field too (not the browser's "save page"), with what was typed there applied first.
    if (typing && (e.ctrlKey || e.metaKey) && (e.key === 's' || e.key === 'S') && !document.querySelector('dialog[open]')) {
      e.preventDefault();
      t.blur(); // fires the field's change: its command runs before the save
      actions.run('save');
      return;
    }
    if (typing) return;
    if (document.querySelector('dialog[open]')) return;
    const ctrl = e.ctrlKey || e.metaKey;
    const k = e.key;
    if (e.code === 'Space') {
      this.space = true;
      e.preventDefault();
      return;
    }
    let run = null;
    if (ctrl) {
      const name = (k === 'z' || k === 'Z') && e.shiftKey ? 'redo' : CTRL_KEYS[k];
      if (name) run = [name];
    } else if (k === 'Escape') {
      this.core.bus.emit('escape');
      run = ['select.none'];
    } else if (k.startsWith('Arrow')) {
      const step = e.shiftKey ? 1 : 20;
      run = ['nudge', ...{ ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[k]];
    } else run = KEYS[k] ?? null;
    if (!run) return;
    e.preventDefault();
    try {
      const out = actions.run(...run);
      if (out instanceof Promise) out.catch((err) => messages.notify(err));
    } catch (err) {
      messages.notify(err);
    }
  }
}

/**
 * A gesture handler for modes in which the canvas is only clicked: a press
 * and release on about the same spot (not a drag) is a click on the node (or
 * arc) that was under the press; subclasses say what a click does (clicked).
 */
export class NodeClicks {
  constructor(core) {
    this.core = core;
    this.pressed = null;
    core.canvas.use(this);
  }

  down(e, hit) {
    this.pressed = { hit: this.core.canvas.nodeHit(hit), start: this.core.canvas.screen(e) };
  }

  up(e) {
    const g = this.pressed;
    this.pressed = null;
    if (!g) return;
    const s = this.core.canvas.screen(e);
    if (Math.hypot(s.x - g.start.x, s.y - g.start.y) < DRAG_THRESHOLD) this.clicked(g.hit);
  }

  /** @param {{type: string, id?: string}} hit what was under the pointer (canvas.nodeHit) */
  clicked(hit) {} // eslint-disable-line no-unused-vars
}
