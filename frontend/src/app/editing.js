// The modeler's edits that are not gestures: the tools, undo and redo,
// delete, nudge, tokens + and -, automatic layout, error-recovery branches
// marked hidden, folding and unfolding macro-places, and the waypoint
// handles of a selected arc. Every edit is a command of the stack
// (core/commands.js), so each is one undo step; the properties panel runs
// its commands through the 'execute' action, which exists only here.

import { concurrentRegion, errorBranches } from '../core/fold.js';
import { findPlace } from '../core/model.js';
import { RuleError } from '../core/rules.js';

export const TOOLS = ['select', 'place', 'transition', 'arc', 'inhibitor'];

export class Editing {
  static id = 'editing';

  constructor(core) {
    this.core = core;
    this.tool = 'select';
    const act = core.actions.owned(this);
    for (const t of TOOLS) act(`tool.${t}`, () => this.setTool(t));
    act('undo', () => core.stack.undo(), () => core.stack.canUndo());
    act('redo', () => core.stack.redo(), () => core.stack.canRedo());
    act('execute', (name, params) => core.stack.execute(name, params));
    act('delete', () => this.deleteSelection());
    act('nudge', (dx, dy) => this.nudge(dx, dy));
    act('tokens.more', () => this.bumpTokens(1));
    act('tokens.less', () => this.bumpTokens(-1));
    act('layout', () => this.autoLayout());
    act('mark-errors', () => this.markErrorBranches());
    act('fold.selection', () => this.foldSelection());
    act('fold.branches', (a, b) => this.foldBranches(a, b));
    act('unfold', (id) => this.unfold(id));
    core.bus.on('selection.changed', () => this.showArcHandles(), this);
    core.bus.on('canvas.redrawn', () => this.showArcHandles(), this);
    core.bus.on('state.changed', () => this.showTools());
  }

  activate() {
    this.showArcHandles();
  }

  deactivate() {
    this.tool = 'select';
    this.core.renderer.showHandles(null);
    this.core.bus.emit('tool.changed', { tool: this.tool });
  }

  get selection() {
    return this.core.selected;
  }

  setTool(tool) {
    this.tool = tool;
    this.core.bus.emit('tool.changed', { tool });
    this.core.bus.emit('state.changed');
  }

  /** The tool buttons: the active one pressed; all but Select off outside the modeler. */
  showTools() {
    const core = this.core;
    for (const t of TOOLS) {
      const b = core.$(`tool-${t}`);
      const on = this.active && this.tool === t;
      b.classList.toggle('active', on || (!this.active && t === 'select'));
      b.setAttribute('aria-pressed', String(on));
    }
    core.svg.dataset.tool = this.active ? this.tool : 'select';
  }

  showArcHandles() {
    const sel = [...this.selection.ids];
    const arc = sel.length === 1 && this.core.doc.net.arcs.some((a) => a.id === sel[0]) ? sel[0] : null;
    this.core.renderer.showHandles(arc);
  }

  deleteSelection() {
    if (this.selection.size === 0) return;
    this.core.stack.execute('elements.delete', { ids: [...this.selection.ids] });
    this.selection.select([]);
  }

  nudge(dx, dy) {
    const doc = this.core.doc;
    const ids = [...this.selection.ids].filter((id) => doc.layout.nodes[id] || doc.layout.folds[id]);
    if (ids.length) this.core.stack.execute('elements.move', { ids, dx, dy });
  }

  bumpTokens(delta) {
    const { stack } = this.core;
    stack.transaction('tokens', () => {
      for (const id of this.selection.ids) {
        const p = findPlace(this.core.doc, id);
        if (p) stack.execute('tokens.set', { id, tokens: Math.max(0, p.initial_tokens + delta) });
      }
    });
  }

  /** Lay the net out with ELK (app/layout.js): positions, waypoints and labels in one undo step. */
  async autoLayout() {
    const { stack } = this.core;
    const version = stack.version;
    const laid = await this.core.layout.compute(this.core.doc);
    // An edit made while ELK worked would be overwritten with positions computed without it.
    if (stack.version !== version) throw new RuleError('layout', 'the net changed while it was being laid out; press Layout again');
    stack.execute('nodes.position', { positions: laid.positions, waypoints: laid.waypoints, labels: laid.labels, clearWaypoints: true });
    this.core.viewport.fit();
  }

  /** Mark the computed error-recovery branches hidden (one undo step). */
  markErrorBranches() {
    const notify = (t, l) => this.core.messages.notify(t, l);
    const ids = errorBranches(this.core.doc);
    if (!ids.length) return notify('no error or failure exits are declared on the primitive tasks', 'info');
    this.core.stack.execute('hidden.set', { ids, hidden: true });
    return notify(`${ids.length} elements of error-recovery branches marked hidden`, 'info');
  }

  /** Fold the selected nodes into one macro-place (one undo step; saved in layout.folds). */
  foldSelection() {
    const graph = this.core.graph;
    const members = [...this.selection.ids].filter((id) => graph.nodes.some((n) => n.id === id && n.kind !== 'macro'));
    if (members.length < 2) return;
    const res = this.core.stack.execute('fold.create', { members });
    this.selection.select(res.created);
  }

  /**
   * Fold the concurrent branches between a fork and a join transition into
   * their macro-place (paper II.C, Fig. 1 b: t1 ... t4 around (p2 p4) || (p3 p5)).
   * Either order of the two selected transitions works.
   */
  foldBranches(a, b) {
    const doc = this.core.doc;
    let members = concurrentRegion(doc, a, b);
    if (members.length === 0) members = concurrentRegion(doc, b, a);
    if (members.length < 2) throw new RuleError(`fold ${a} ... ${b}`, `no concurrent branches lead from one of ${a}, ${b} to the other`);
    const res = this.core.stack.execute('fold.create', { members });
    this.selection.select(res.created);
  }

  unfold(id) {
    const members = this.core.doc.layout.folds[id] ?? [];
    this.core.stack.execute('fold.remove', { id });
    this.selection.select(members.filter((m) => this.selection.exists(m)));
  }
}
