// Automatic layout with ELK (core/elk_layout.js): the bundle is loaded on
// the first layout (a script of 1.6 MB that most sessions never need), the
// drawing is aimed at the canvas's aspect ratio, and labels are measured in
// the canvas's font. Used by Layout (one undoable command) and by opening a
// net without positions.

import { layoutNet } from '../core/elk_layout.js';

const ELK_SRC = 'vendor/elkjs/elk.bundled.js';
const LABEL_FONT = '11px system-ui, sans-serif';

export class Layout {
  static id = 'layout';

  elk = null;
  ctx = null;

  constructor(core) {
    this.core = core;
  }

  /** The ELK instance, loading the vendored bundle on first use. */
  async engine() {
    if (this.elk) return this.elk;
    if (!window.ELK) {
      await new Promise((resolve, reject) => {
        const s = document.createElement('script');
        s.src = new URL(`../../${ELK_SRC}`, import.meta.url).href;
        s.onload = resolve;
        s.onerror = () => reject(new Error(`the layout library (${ELK_SRC}) could not be loaded`));
        document.head.appendChild(s);
      });
    }
    this.elk = new window.ELK();
    return this.elk;
  }

  measure(text) {
    this.ctx ??= document.createElement('canvas').getContext('2d');
    this.ctx.font = LABEL_FONT;
    return Math.ceil(this.ctx.measureText(String(text)).width) + 4;
  }

  /** Positions, waypoints and label offsets for doc, near the canvas's aspect ratio. */
  async compute(doc) {
    const { width, height } = this.core.viewport.size();
    return layoutNet(await this.engine(), doc, { aspect: width / height, measure: (t) => this.measure(t) });
  }
}
