// Pointer and keyboard interaction on the canvas: tools (select, place,
// transition, arc, inhibitor arc), click to create, drag to move (one undo
// step per gesture), rubber-band multi-select, arc waypoints, label drag,
// zoom about the cursor, pan, and the keyboard shortcuts (listed in help.js).
// Edits go through app.stack only.

import { bbox, inRect, labelOffset, rectFromPoints, snap, toWorld, waypointInsertIndex, zoomAt } from '../core/geometry.js';

const DRAG_THRESHOLD = 3;

export class CanvasController {
  constructor(app, svg) {
    this.app = app;
    this.svg = svg;
    this.gesture = null;
    this.pendingArc = null; // {source, waypoints}
    this.space = false;
    svg.addEventListener('pointerdown', (e) => this.down(e));
    svg.addEventListener('pointermove', (e) => this.move(e));
    svg.addEventListener('pointerup', (e) => this.up(e));
    svg.addEventListener('dblclick', (e) => this.dblclick(e));
    svg.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    svg.addEventListener('contextmenu', (e) => e.preventDefault());
    window.addEventListener('keydown', (e) => this.key(e));
    window.addEventListener('keyup', (e) => {
      if (e.code === 'Space') this.space = false;
    });
  }

  screen(e) {
    const r = this.svg.getBoundingClientRect();
    return { x: e.clientX - r.left, y: e.clientY - r.top };
  }

  world(e) {
    const s = this.screen(e);
    return toWorld(this.app.view, s.x, s.y);
  }

  snapped(p) {
    return this.app.snapOn ? { x: snap(p.x), y: snap(p.y) } : { x: Math.round(p.x), y: Math.round(p.y) };
  }

  /** What is under the pointer. Not e.target: with pointer capture that is the canvas itself. */
  hit(e) {
    const under = document.elementFromPoint(e.clientX, e.clientY) ?? e.target;
    const handle = under.closest?.('.handle');
    if (handle) return { type: 'handle', arc: handle.getAttribute('data-arc'), index: Number(handle.getAttribute('data-index')) };
    const g = under.closest?.('[data-id]');
    if (!g || !this.svg.contains(g)) return { type: 'empty' };
    const kind = g.getAttribute('data-kind');
    if (kind !== 'arc' && under.closest('.label')) return { type: 'label', id: g.getAttribute('data-id'), node: kind };
    return { type: kind, id: g.getAttribute('data-id') };
  }

  /** A label is its node, except for the select tool in the editor, where it is dragged on its own. */
  nodeHit(h) {
    return h.type === 'label' ? { type: h.node, id: h.id } : h;
  }

  down(e) {
    if (e.button === 2) return;
    const app = this.app;
    let h = this.hit(e);
    if (app.mode !== 'edit' || app.tool !== 'select') h = this.nodeHit(h);
    const w = this.world(e);
    try {
      this.svg.setPointerCapture?.(e.pointerId);
    } catch {
      // synthetic events (tests, benchmarks) have no active pointer to capture
    }
    if (e.button === 1 || this.space || (h.type === 'empty' && e.altKey)) {
      this.gesture = { type: 'pan', start: this.screen(e), view: { ...app.view } };
      return;
    }
    if (app.mode === 'monitor') {
      this.gesture = { type: 'monitor-click', hit: h, start: this.screen(e) };
      return;
    }
    const tool = app.tool;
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
        this.gesture = { type: 'arc', start: this.screen(e) };
        this.ghostTo(w);
      } else if (this.pendingArc) {
        this.pendingArc.waypoints.push(this.snapped(w));
        this.ghostTo(w);
      }
      return;
    }
    // select tool
    if (h.type === 'handle') {
      const pts = [...(app.doc.layout.arcs[h.arc] ?? [])];
      this.gesture = { type: 'waypoint', arc: h.arc, index: h.index, pts, start: w, moved: false };
      return;
    }
    if (h.type === 'label') {
      if (!app.selection.has(h.id)) app.select([h.id]);
      const origin = { ...(app.doc.layout.labels[h.id] ?? labelOffset(h.node)) };
      this.gesture = { type: 'label', id: h.id, origin, start: w, startScreen: this.screen(e), moved: false, offset: origin };
      return;
    }
    if (h.type === 'place' || h.type === 'transition' || h.type === 'macro') {
      if (e.shiftKey || e.ctrlKey || e.metaKey) app.toggleSelect(h.id);
      else if (!app.selection.has(h.id)) app.select([h.id]);
      // Macro-places move too: the move command moves the nodes they stand for.
      const ids = [...app.selection].filter((id) => app.renderer.nodeAt(id));
      const origins = new Map(ids.map((id) => [id, { x: app.renderer.nodeAt(id).x, y: app.renderer.nodeAt(id).y }]));
      this.gesture = { type: 'drag', ids, origins, start: w, startScreen: this.screen(e), moved: false, dx: 0, dy: 0 };
      return;
    }
    if (h.type === 'arc') {
      if (e.shiftKey) app.toggleSelect(h.id);
      else app.select([h.id]);
      return;
    }
    this.gesture = { type: 'band', start: w, startScreen: this.screen(e), additive: e.shiftKey, moved: false };
  }

  ghostTo(w) {
    const src = this.app.renderer.nodeAt(this.pendingArc.source);
    this.app.renderer.setGhost([{ x: src.x, y: src.y }, ...this.pendingArc.waypoints, w]);
  }

  move(e) {
    const g = this.gesture;
    const w = this.world(e);
    if (this.pendingArc && (!g || g.type === 'arc')) this.ghostTo(w);
    if (!g) return;
    const app = this.app;
    if (g.type === 'pan') {
      const s = this.screen(e);
      app.setView({ k: g.view.k, x: g.view.x + s.x - g.start.x, y: g.view.y + s.y - g.start.y });
    } else if (g.type === 'drag') {
      const s = this.screen(e);
      if (!g.moved && Math.hypot(s.x - g.startScreen.x, s.y - g.startScreen.y) < DRAG_THRESHOLD) return;
      g.moved = true;
      let dx = w.x - g.start.x;
      let dy = w.y - g.start.y;
      const lead = g.ids.find((id) => app.renderer.nodeAt(id)?.kind !== 'macro');
      if (app.snapOn && lead) {
        const o = g.origins.get(lead);
        dx = snap(o.x + dx) - o.x;
        dy = snap(o.y + dy) - o.y;
      } else if (app.snapOn) {
        // Only macro-places (drawn at a centroid, off the grid): whole grid steps keep their nodes on it.
        dx = snap(dx);
        dy = snap(dy);
      }
      g.dx = dx;
      g.dy = dy;
      app.renderer.previewMove(g.ids, g.origins, dx, dy);
    } else if (g.type === 'band') {
      const s = this.screen(e);
      if (!g.moved && Math.hypot(s.x - g.startScreen.x, s.y - g.startScreen.y) < DRAG_THRESHOLD) return;
      g.moved = true;
      g.rect = rectFromPoints(g.start, w);
      app.renderer.setBand(g.rect);
    } else if (g.type === 'label') {
      const s = this.screen(e);
      if (!g.moved && Math.hypot(s.x - g.startScreen.x, s.y - g.startScreen.y) < DRAG_THRESHOLD) return;
      g.moved = true;
      g.offset = { x: Math.round(g.origin.x + w.x - g.start.x), y: Math.round(g.origin.y + w.y - g.start.y) };
      app.renderer.previewLabel(g.id, g.offset);
    } else if (g.type === 'waypoint') {
      g.moved = true;
      const p = this.snapped(w);
      g.pts[g.index] = p;
      app.renderer.previewWaypoints(g.arc, g.pts);
    }
  }

  up(e) {
    const g = this.gesture;
    this.gesture = null;
    const app = this.app;
    if (!g) return;
    try {
      if (g.type === 'create') {
        const name = g.kind === 'place' ? 'place.create' : 'transition.create';
        const res = app.stack.execute(name, { x: g.at.x, y: g.at.y });
        app.select(res.created);
      } else if (g.type === 'select-only') {
        if (g.hit.id) app.select([g.hit.id]);
      } else if (g.type === 'arc') {
        const h = this.hit(e);
        if ((h.type === 'place' || h.type === 'transition') && h.id !== this.pendingArc?.source) this.finishArc(h.id);
      } else if (g.type === 'drag') {
        try {
          if (g.moved && (g.dx || g.dy)) app.stack.execute('elements.move', { ids: g.ids, dx: g.dx, dy: g.dy });
          else if (g.moved) app.refresh(new Set(g.ids));
        } finally {
          app.renderer.endDrag();
        }
      } else if (g.type === 'band') {
        app.renderer.setBand(null);
        if (!g.moved) {
          if (!g.additive) app.select([]);
          return;
        }
        const inside = app.graph.nodes.filter((n) => inRect(n, g.rect)).map((n) => n.id);
        if (g.additive) app.select([...app.selection, ...inside]);
        else app.select(inside);
      } else if (g.type === 'label') {
        if (g.moved) app.stack.execute('label.move', { id: g.id, offset: g.offset });
      } else if (g.type === 'waypoint') {
        if (g.moved) app.stack.execute('arc.waypoints', { id: g.arc, points: g.pts });
      } else if (g.type === 'monitor-click') {
        const s = this.screen(e);
        if (Math.hypot(s.x - g.start.x, s.y - g.start.y) < DRAG_THRESHOLD) app.monitorClick(g.hit);
      }
    } catch (err) {
      app.notify(err);
      app.refresh(new Set(['*']));
    }
  }

  finishArc(target) {
    const app = this.app;
    const { source, waypoints } = this.pendingArc;
    this.cancelArc();
    try {
      const res = app.stack.execute('arc.create', { source, target, kind: app.tool === 'inhibitor' ? 'inhibitor' : 'normal', waypoints });
      app.select(res.created);
    } catch (err) {
      app.notify(err);
    }
  }

  cancelArc() {
    this.pendingArc = null;
    this.app.renderer.setGhost(null);
  }

  dblclick(e) {
    const app = this.app;
    if (app.mode !== 'edit') return;
    const h = this.nodeHit(this.hit(e));
    try {
      if (h.type === 'handle') {
        const pts = [...(app.doc.layout.arcs[h.arc] ?? [])];
        pts.splice(h.index, 1);
        app.stack.execute('arc.waypoints', { id: h.arc, points: pts });
        app.select([h.arc]);
      } else if (h.type === 'arc') {
        const rec = app.renderer.arcs.get(h.id);
        if (!rec || rec.arc.folded) return;
        const w = this.snapped(this.world(e));
        const pts = [...(app.doc.layout.arcs[h.id] ?? [])];
        pts.splice(waypointInsertIndex(rec.points, w), 0, w);
        app.stack.execute('arc.waypoints', { id: h.id, points: pts });
        app.select([h.id]);
      } else if (h.type === 'macro') {
        app.unfold(h.id);
      } else if (h.type === 'place' || h.type === 'transition') {
        app.focusProperty('name');
      }
    } catch (err) {
      app.notify(err);
    }
  }

  wheel(e) {
    e.preventDefault();
    const s = this.screen(e);
    const factor = Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015));
    this.app.setView(zoomAt(this.app.view, factor, s.x, s.y));
  }

  key(e) {
    const t = e.target;
    const typing = t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA' || t.tagName === 'SELECT' || t.isContentEditable);
    // Ctrl+S saves from a field too (not the browser's "save page"), with what was typed there applied first.
    if (typing && (e.ctrlKey || e.metaKey) && (e.key === 's' || e.key === 'S') && !document.querySelector('dialog[open]')) {
      e.preventDefault();
      t.blur(); // fires the field's change: its command runs before the save
      this.app.save();
      return;
    }
    if (typing) return;
    if (document.querySelector('dialog[open]')) return;
    const app = this.app;
    const ctrl = e.ctrlKey || e.metaKey;
    const k = e.key;
    if (e.code === 'Space') {
      this.space = true;
      e.preventDefault();
      return;
    }
    let handled = true;
    try {
      if (ctrl && (k === 'z' || k === 'Z') && !e.shiftKey) app.undo();
      else if (ctrl && ((k === 'z' || k === 'Z') && e.shiftKey)) app.redo();
      else if (ctrl && (k === 'y' || k === 'Y')) app.redo();
      else if (ctrl && k === 'c') app.copy();
      else if (ctrl && k === 'x') app.cut();
      else if (ctrl && k === 'v') app.paste();
      else if (ctrl && k === 'a') app.select(app.graph.nodes.map((n) => n.id));
      else if (ctrl && k === 's') app.save();
      else if (ctrl) handled = false;
      else if (k === 'Delete' || k === 'Backspace') app.deleteSelection();
      else if (k === 'Escape') {
        this.cancelArc();
        app.select([]);
      } else if (k === 'v' || k === 's') app.setTool('select');
      else if (k === 'p') app.setTool('place');
      else if (k === 't') app.setTool('transition');
      else if (k === 'a') app.setTool('arc');
      else if (k === 'i') app.setTool('inhibitor');
      else if (k === 'f') app.fit();
      else if (k === 'g') app.toggleGrid();
      else if (k === 'h') app.toggleHideErrors();
      else if (k === '?') app.showHelp();
      else if (k === '+' || k === '=') app.bumpTokens(1);
      else if (k === '-') app.bumpTokens(-1);
      else if (k.startsWith('Arrow')) {
        const step = e.shiftKey ? 1 : 20;
        const d = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[k];
        app.nudge(d[0], d[1]);
      } else handled = false;
    } catch (err) {
      app.notify(err);
    }
    if (handled) e.preventDefault();
  }
}

/** The bounding box of the drawn nodes, for fit. */
export function graphBox(graph) {
  return bbox(graph.nodes);
}
