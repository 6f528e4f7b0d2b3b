// Conformance of runs against the net, on the canvas: token-based replay
// (POST /api/nets/{id}/analysis/conformance) of the net's stored runs or of
// an XES log the user picks; the fitness per trace and overall, and a heat
// map of where replay failed (places with missing or remaining tokens,
// transitions fired while not enabled; core/heat.js), kept across redraws.

import { LEVELS, heatLevels } from '../core/heat.js';
import { h } from '../editor/dom.js';

const fmt = (x) => (Number.isFinite(x) ? x.toFixed(4) : String(x));

export class ConformanceView {
  static id = 'conformance';

  result = null;
  levels = new Map();
  busy = false;

  constructor(core) {
    this.core = core;
    this.root = core.$('conformance');
    this.build();
    core.actions.register('conformance.runs', () => this.check({}), { owner: this, enabled: () => !this.busy && Boolean(core.netId) });
    core.bus.on('doc.replaced', () => this.show(null), this);
    core.bus.on('canvas.redrawn', () => this.paint(), this);
  }

  activate() {
    this.paint();
  }

  deactivate() {
    this.paint(new Map());
  }

  build() {
    this.runsBtn = h('button', { type: 'button', testid: 'btn-conformance-runs', title: 'replay every stored run of this net', onclick: () => this.core.actions.run('conformance.runs') }, 'Replay runs');
    this.file = h('input', { type: 'file', accept: '.xes,application/xml,text/xml', testid: 'conformance-file', onchange: () => this.upload() });
    this.clearBtn = h('button', { type: 'button', testid: 'btn-conformance-clear', onclick: () => this.show(null) }, 'Clear');
    this.out = h('div', { class: 'conformance-result', testid: 'conformance-result' });
    this.root.append(h('div', { class: 'analysis-bar' }, this.runsBtn, this.clearBtn), h('label', { class: 'row' }, h('span', { class: 'row-label' }, 'XES log'), this.file), this.out);
  }

  async upload() {
    const f = this.file.files?.[0];
    if (!f) return;
    const xes = await f.text();
    this.file.value = '';
    await this.check({ xes });
  }

  async check(body) {
    const id = this.core.netId;
    if (!id) {
      this.core.notify(new Error('conformance: save the net to the service first'), 'error');
      return;
    }
    this.busy = true;
    this.core.bus.emit('state.changed');
    try {
      this.show(await this.core.api.request('POST', `/api/nets/${encodeURIComponent(id)}/analysis/conformance`, { json: body }));
    } catch (err) {
      this.core.notify(err, 'error');
    } finally {
      this.busy = false;
      this.core.bus.emit('state.changed');
    }
  }

  show(result) {
    this.result = result;
    this.levels = result ? heatLevels(result) : new Map();
    this.out.textContent = '';
    if (result) {
      const worst = result.failing_places.slice(0, 5).map((p) => `${p} (${result.missing_by_place[p] ?? 0} missing, ${result.remaining_by_place[p] ?? 0} left)`);
      const fired = Object.entries(result.failing_transitions).map(([t, n]) => `${t} (${n})`);
      this.out.append(
        h('div', { testid: 'conformance-fitness' }, `fitness ${fmt(result.fitness)} over ${result.traces} trace(s), ${result.fitting_traces} fitting`),
        worst.length ? h('div', { testid: 'conformance-places' }, `places: ${worst.join(', ')}`) : null,
        fired.length ? h('div', { testid: 'conformance-transitions' }, `fired while not enabled: ${fired.join(', ')}`) : null,
        h('ol', { class: 'conformance-traces' }, result.per_trace.filter((t) => t.fitness < 1).slice(0, 20).map((t) => h('li', {}, `${t.name}: ${fmt(t.fitness)}`))),
      );
    }
    this.paint();
  }

  /** The heat map: class heat-k on each failing element (k = 1..LEVELS), nothing elsewhere. */
  paint(levels = this.levels) {
    if (!this.active && levels === this.levels) return;
    const r = this.core.renderer;
    for (let k = 1; k <= LEVELS; k++) r.markSet(`heat-${k}`, [...levels].filter(([, v]) => v === k).map(([id]) => id));
  }
}
