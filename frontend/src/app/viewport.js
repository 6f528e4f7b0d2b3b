// What the canvas shows and how: pan and zoom (the view transform), fit,
// the grid, snapping, and hiding the error-recovery branches. None of it is
// an edit of the net.

import { bbox, fitView, identityView, zoomAt } from '../core/geometry.js';

// Level of detail: labels and the grid are unreadable when zoomed far out, and costly to paint.
const LOD_ZOOM = 0.45;
const ZOOM_STEP = 1.25;

export class Viewport {
  static id = 'viewport';

  constructor(core) {
    this.core = core;
    this.view = identityView();
    this.snapOn = true;
    this.gridOn = true;
    this.hideErrors = false;
    const act = core.actions.owned(this);
    act('fit', () => this.fit());
    act('zoom.in', () => this.zoom(ZOOM_STEP));
    act('zoom.out', () => this.zoom(1 / ZOOM_STEP));
    act('grid', () => this.toggleGrid());
    act('snap', () => this.toggleSnap());
    act('hide-errors', () => this.toggleHideErrors());
    core.bus.on('state.changed', () => {
      core.$('btn-hide-errors').classList.toggle('active', this.hideErrors);
      core.$('btn-snap').classList.toggle('active', this.snapOn);
    });
    window.addEventListener('resize', () => core.renderer.setView(this.view));
  }

  setView(v) {
    this.view = v;
    const svg = this.core.svg;
    const far = v.k < LOD_ZOOM;
    if (svg.classList.contains('lod-far') !== far) svg.classList.toggle('lod-far', far);
    this.core.renderer.setView(v);
    this.core.bus.emit('view.changed', { view: v });
  }

  /** The canvas size in pixels (800 x 600 before it is laid out). */
  size() {
    const r = this.core.svg.getBoundingClientRect();
    return { width: r.width || 800, height: r.height || 600 };
  }

  fit() {
    const { width, height } = this.size();
    this.setView(fitView(bbox(this.core.graph.nodes), width, height));
  }

  /** Zoom about the centre, within the floor and ceiling of the wheel's. */
  zoom(factor) {
    const r = this.core.svg.getBoundingClientRect();
    this.setView(zoomAt(this.view, factor, r.width / 2, r.height / 2));
  }

  toggleGrid() {
    this.gridOn = !this.gridOn;
    this.core.renderer.setGrid(this.gridOn);
  }

  toggleSnap() {
    this.snapOn = !this.snapOn;
    this.core.bus.emit('state.changed');
  }

  toggleHideErrors() {
    const core = this.core;
    this.hideErrors = !this.hideErrors;
    if (this.hideErrors) {
      const hidden = new Set(core.doc.interpretation.hidden);
      core.selected.retain((id) => !hidden.has(id));
    }
    core.refresh();
    core.bus.emit('state.changed');
  }
}
