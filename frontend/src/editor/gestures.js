// The modeler's gestures on the canvas: the tools (select, place,
// transition, arc, inhibitor arc), click to create, drag to move (one undo
// step per gesture), rubber-band multi-select, arc waypoints, label drag,
// and double-click (unfold, add or remove a waypoint, edit the name). Edits
// go through the command stack only.

import { inRect, labelOffset, rectFromPoints, snap, waypointInsertIndex } from '../core/geometry.js';
import { DRAG_THRESHOLD } from './canvas.js';

export class EditGestures {
  static id = 'gestures';

  constructor(core) {
    this.core = core;
    this.gesture = null;
    this.pendingArc = null; // {source, waypoints}
    core.canvas.use(this);
    core.bus.on('tool.changed', () => this.cancelArc());
    core.bus.on('escape', () => this.cancelArc(), this);
  }

  deactivate() {
    this.gesture = null;
    this.cancelArc();
  }

  get canvas() {
    return this.core.canvas;
  }

  get tool() {
    return this.core.editing.tool;
  }

  snapped(p) {
    return this.core.viewport.snapOn ? { x: snap(p.x), y: snap(p.y) } : { x: Math.round(p.x), y: Math.round(p.y) };
  }

  down(e, hit) {
    const { core, canvas } = this;
    const sel = core.selected;
    const renderer = core.renderer;
    const h = this.tool === 'select' ? hit : canvas.nodeHit(hit);
    const w = canvas.world(e);
    const tool = this.tool;
    if (tool === 'place' || tool === 'transition') {
      if (h.type === 'empty') this.gesture = { type: 'create', kind: tool, at: this.snapped(w) };
      else this.gesture = { type: 'select-only', hit: h };
      return;
    }
    if (tool === 'arc' || tool === 'inhibitor') {
      if (h.type === 'place' || h.type === 'transition') {
        if (this.pendingArc && this.pendingArc.source !== h.id) {
          this.finishArc(h.id);
          return;
        }
        this.pendingArc = { source: h.id, waypoints: [] };
        this.gesture = { type: 'arc', start: canvas.screen(e) };
        this.ghostTo(w);
      } else if (this.pendingArc) {
        this.pendingArc.waypoints.push(this.snapped(w));
        this.ghostTo(w);
      }
      return;
    }
    // select tool
    if (h.type === 'handle') {
      const pts = [...(core.doc.layout.arcs[h.arc] ?? [])];
      this.gesture = { type: 'waypoint', arc: h.arc, index: h.index, pts, start: w, moved: false };
      return;
    }
    if (h.type === 'label') {
      if (!sel.has(h.id)) sel.select([h.id]);
      const origin = { ...(core.doc.layout.labels[h.id] ?? labelOffset(h.node)) };
      this.gesture = { type: 'label', id: h.id, origin, start: w, startScreen: canvas.screen(e), moved: false, offset: origin };
      return;
    }
    if (h.type === 'place' || h.type === 'transition' || h.type === 'macro') {
      if (e.shiftKey || e.ctrlKey || e.metaKey) sel.toggle(h.id);
      else if (!sel.has(h.id)) sel.select([h.id]);
      // Macro-places move too: the move command moves the nodes they stand for.
      const ids = [...sel.ids].filter((id) => renderer.nodeAt(id));
      const origins = new Map(ids.map((id) => [id, { x: renderer.nodeAt(id).x, y: renderer.nodeAt(id).y }]));
      this.gesture = { type: 'drag', ids, origins, start: w, startScreen: canvas.screen(e), moved: false, dx: 0, dy: 0 };
      return;
    }
    if (h.type === 'arc') {
      if (e.shiftKey) sel.toggle(h.id);
      else sel.select([h.id]);
      return;
    }
    this.gesture = { type: 'band', start: w, startScreen: canvas.screen(e), additive: e.shiftKey, moved: false };
  }

  ghostTo(w) {
    const src = this.core.renderer.nodeAt(this.pendingArc.source);
    this.core.renderer.setGhost([{ x: src.x, y: src.y }, ...this.pendingArc.waypoints, w]);
  }

  move(e) {
    const g = this.gesture;
    const { core, canvas } = this;
    const w = canvas.world(e);
    if (this.pendingArc && (!g || g.type === 'arc')) this.ghostTo(w);
    if (!g) return;
    const renderer = core.renderer;
    const snapOn = core.viewport.snapOn;
    const far = () => {
      const s = canvas.screen(e);
      return Math.hypot(s.x - g.startScreen.x, s.y - g.startScreen.y) >= DRAG_THRESHOLD;
    };
    if (g.type === 'drag') {
      if (!g.moved && !far()) return;
      g.moved = true;
      let dx = w.x - g.start.x;
      let dy = w.y - g.start.y;
      const lead = g.ids.find((id) => renderer.nodeAt(id)?.kind !== 'macro');
      if (snapOn && lead) {
        const o = g.origins.get(lead);
        dx = snap(o.x + dx) - o.x;
        dy = snap(o.y + dy) - o.y;
      } else if (snapOn) {
        // Only macro-places (drawn at a centroid, off the grid): whole grid steps keep their nodes on it.
        dx = snap(dx);
        dy = snap(dy);
      }
      g.dx = dx;
      g.dy = dy;
      renderer.previewMove(g.ids, g.origins, dx, dy);
    } else if (g.type === 'band') {
      if (!g.moved && !far()) return;
      g.moved = true;
      g.rect = rectFromPoints(g.start, w);
      renderer.setBand(g.rect);
    } else if (g.type === 'label') {
      if (!g.moved && !far()) return;
      g.moved = true;
      g.offset = { x: Math.round(g.origin.x + w.x - g.start.x), y: Math.round(g.origin.y + w.y - g.start.y) };
      renderer.previewLabel(g.id, g.offset);
    } else if (g.type === 'waypoint') {
      g.moved = true;
      g.pts[g.index] = this.snapped(w);
      renderer.previewWaypoints(g.arc, g.pts);
    }
  }

  up(e) {
    const g = this.gesture;
    this.gesture = null;
    const core = this.core;
    const { stack, renderer } = core;
    const sel = core.selected;
    if (!g) return;
    try {
      if (g.type === 'create') {
        const name = g.kind === 'place' ? 'place.create' : 'transition.create';
        const res = stack.execute(name, { x: g.at.x, y: g.at.y });
        sel.select(res.created);
      } else if (g.type === 'select-only') {
        if (g.hit.id) sel.select([g.hit.id]);
      } else if (g.type === 'arc') {
        const h = this.canvas.hit(e);
        if ((h.type === 'place' || h.type === 'transition') && h.id !== this.pendingArc?.source) this.finishArc(h.id);
      } else if (g.type === 'drag') {
        try {
          if (g.moved && (g.dx || g.dy)) stack.execute('elements.move', { ids: g.ids, dx: g.dx, dy: g.dy });
          else if (g.moved) core.refresh(new Set(g.ids));
        } finally {
          renderer.endDrag();
        }
      } else if (g.type === 'band') {
        renderer.setBand(null);
        if (!g.moved) {
          if (!g.additive) sel.select([]);
          return;
        }
        const inside = core.graph.nodes.filter((n) => inRect(n, g.rect)).map((n) => n.id);
        if (g.additive) sel.select([...sel.ids, ...inside]);
        else sel.select(inside);
      } else if (g.type === 'label') {
        if (g.moved) stack.execute('label.move', { id: g.id, offset: g.offset });
      } else if (g.type === 'waypoint') {
        if (g.moved) stack.execute('arc.waypoints', { id: g.arc, points: g.pts });
      }
    } catch (err) {
      core.messages.notify(err);
      core.refresh(new Set(['*']));
    }
  }

  finishArc(target) {
    const core = this.core;
    const { source, waypoints } = this.pendingArc;
    this.cancelArc();
    try {
      const res = core.stack.execute('arc.create', { source, target, kind: this.tool === 'inhibitor' ? 'inhibitor' : 'normal', waypoints });
      core.selected.select(res.created);
    } catch (err) {
      core.messages.notify(err);
    }
  }

  cancelArc() {
    this.pendingArc = null;
    this.core.renderer.setGhost(null);
  }

  dblclick(e) {
    const core = this.core;
    const { stack } = core;
    const h = this.canvas.nodeHit(this.canvas.hit(e));
    try {
      if (h.type === 'handle') {
        const pts = [...(core.doc.layout.arcs[h.arc] ?? [])];
        pts.splice(h.index, 1);
        stack.execute('arc.waypoints', { id: h.arc, points: pts });
        core.selected.select([h.arc]);
      } else if (h.type === 'arc') {
        const rec = core.renderer.arcs.get(h.id);
        if (!rec || rec.arc.folded) return;
        const w = this.snapped(this.canvas.world(e));
        const pts = [...(core.doc.layout.arcs[h.id] ?? [])];
        pts.splice(waypointInsertIndex(rec.points, w), 0, w);
        stack.execute('arc.waypoints', { id: h.id, points: pts });
        core.selected.select([h.id]);
      } else if (h.type === 'macro') {
        core.actions.run('unfold', h.id);
      } else if (h.type === 'place' || h.type === 'transition') {
        core.properties.focus('name');
      }
    } catch (err) {
      core.messages.notify(err);
    }
  }
}
