// Automatic layout with ELK (core/elk_layout.js): the bundle is loaded on
// the first layout (a script of 1.6 MB that most sessions never need), the
// drawing is aimed at the canvas's aspect ratio, and labels are measured in
// the canvas's font. Used by Layout (one undoable command) and by opening a
// net without positions.

import { elkLayout } from '../core/elk_layout.js';

const ELK_SRC = 'vendor/elkjs/elk.bundled.js';
const LABEL_FONT = '11px system-ui, sans-serif';
/** A result whose aspect ratio is further than this factor from the canvas's is laid out the other way too. */
const ASPECT_TOLERANCE = 3;
/** Above this many nodes a second direction is not tried (each ELK run is linear-ish but not cheap). */
const RETRY_MAX_NODES = 400;

export class Layout {
  static id = 'layout';

  constructor(core) {
    this.core = core;
    this.elk = null;
    this.ctx = null;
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
    const elk = await this.engine();
    const { width, height } = this.core.viewport.size();
    const aspect = width / height;
    const measure = (t) => this.measure(t);
    const off = (r) => Math.abs(Math.log((r.box.width || 1) / (r.box.height || 1) / aspect));
    let best = await elkLayout(elk, doc, { aspect, measure, direction: 'RIGHT' });
    const n = doc.net.places.length + doc.net.transitions.length;
    if (off(best) > Math.log(ASPECT_TOLERANCE) && n <= RETRY_MAX_NODES) {
      const down = await elkLayout(elk, doc, { aspect, measure, direction: 'DOWN' });
      if (off(down) < off(best)) best = down;
    }
    return best;
  }
}
