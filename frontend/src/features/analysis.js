// The analyses from the editor: a job per run with progress and cancel;
// the qualitative report with its witnesses replayed on the canvas
// (deadlock trace, non-reversibility path, a non-exclusive conflict with its
// event assignment); the coverability tree drawn as a tree, a click on a
// node showing its marking on the net and the omega places marked; the
// quantitative results (task strings with R, C and J, the optimal one
// highlighted), distributions and learning curves as SVG charts.

import { pathTo } from '../core/graph_layout.js';
import { replayTrace } from '../core/replay.js';
import { RuleError } from '../core/rules.js';
import { h } from '../editor/dom.js';
import { lineChart, textWidth } from './chart_view.js';
import { reachabilitySvg } from './reachability_view.js';

/** Markings drawn in the reachability graph view unless asked for more (the route's default too). */
export const GRAPH_LIMIT = 500;

const NS = 'http://www.w3.org/2000/svg';
const KINDS = ['qualitative', 'coverability', 'evaluate', 'gspn', 'reliability', 'learn'];

// Element.append turns null into the text "null": the optional parts of a
// result (no dead transitions, no task table) are dropped here instead.
const add = (parent, ...parts) => parent.append(...parts.flat().filter((x) => x !== null && x !== undefined && x !== false));

const yesNo = (v) => (v === true ? 'yes' : v === false ? 'no' : v === null || v === undefined ? 'unknown' : String(v));

export class AnalysisPanel {
  static id = 'analysis';

  job = null;
  busy = false;
  result = null;
  decor = { highlight: [], conflict: [], omega: [], marking: null };

  constructor(core) {
    this.core = core;
    this.root = core.$('analysis');
    this.build();
    core.actions.register('analyze', () => this.start(this.kind.value), { owner: this, enabled: () => !this.busy });
    core.bus.on('doc.replaced', () => {
      this.clear();
      this.unsaved.replaceChildren();
    });
    core.bus.on('doc.saved', () => this.unsaved.replaceChildren());
    core.bus.on('doc.changed', () => this.netChanged());
    core.bus.on('canvas.redrawn', () => this.redecorate(), this);
  }

  activate() {
    this.redecorate();
  }

  build() {
    this.kind = h('select', { testid: 'analysis-kind' }, KINDS.map((k) => h('option', { value: k }, k)));
    this.params = h('input', { testid: 'analysis-params', placeholder: 'params (JSON), e.g. {"deadlines": [1, 2, 5]}', spellcheck: 'false' });
    this.progress = h('span', { class: 'progress', testid: 'analysis-progress' });
    this.cancelBtn = h('button', { type: 'button', testid: 'btn-cancel-analysis', disabled: true, onclick: () => this.cancel() }, 'Cancel');
    this.out = h('div', { class: 'analysis-result', testid: 'analysis-result' });
    this.unsaved = h('div', { class: 'unsaved', testid: 'analysis-unsaved' });
    this.graphMax = h('input', { testid: 'rg-max-states', type: 'number', min: 1, step: 1, value: String(GRAPH_LIMIT), style: 'width: 5em', title: 'draw at most this many markings' });
    const graphBtn = h('button', { type: 'button', testid: 'btn-reachability-graph', onclick: () => this.showGraph().catch((e) => this.core.messages.notify(e)) }, 'Reachability graph');
    this.root.append(
      h('div', { class: 'analysis-bar' }, this.kind, this.cancelBtn, this.progress),
      this.params,
      h('div', { class: 'analysis-bar' }, graphBtn, ' up to ', this.graphMax, ' markings'),
      this.unsaved,
      this.out,
    );
  }

  clear() {
    this.result = null;
    this.out.textContent = '';
    this.progress.textContent = '';
    this.decorate({});
  }

  /** Canvas decoration of the current witness / tree node; re-applied after every redraw. */
  decorate({ highlight = [], conflict = [], omega = [], marking = null }) {
    this.decor = { highlight, conflict, omega, marking };
    this.redecorate();
  }

  /** The net was edited: a marking shown from a result (tree node, witness step) no longer holds; show the net's own again. */
  netChanged() {
    if (this.decor.marking) this.decor = { ...this.decor, marking: null };
  }

  redecorate() {
    if (!this.active) return;
    const r = this.core.renderer;
    r.markSet('highlight', this.decor.highlight);
    r.markSet('conflict', this.decor.conflict);
    r.markSet('omega', this.decor.omega);
    r.setMarking(this.decor.marking);
  }

  /** The params of the params field; a bad one is refused here, naming the field. */
  readParams() {
    const text = this.params.value.trim();
    if (!text) return {};
    let v;
    try {
      v = JSON.parse(text);
    } catch (err) {
      throw new RuleError('analysis params', `not valid JSON (${err.message})`);
    }
    if (typeof v !== 'object' || v === null || Array.isArray(v)) throw new RuleError('analysis params', 'must be a JSON object');
    return v;
  }

  /**
   * Analyses run on the saved revision and never save: on a net never
   * saved they offer to save first; with unsaved edits they say so (and
   * offer to save and run again). Returns false when there is nothing saved to analyse.
   */
  checkSaved(again) {
    const { documents, stack } = this.core;
    documents.requireServer();
    const offer = (text) =>
      this.unsaved.replaceChildren(
        h('span', {}, text, ' '),
        h('button', { type: 'button', testid: 'btn-save-and-analyze', onclick: () => this.saveThen(again) }, 'save, then analyse'),
      );
    if (documents.netId === null) {
      offer('This net is not saved yet: analyses run on a saved revision.');
      this.unsaved.dataset.state = 'never-saved';
      return false;
    }
    if (stack.isDirty()) {
      offer(`Analysing saved revision ${documents.revision}: your unsaved edits are not included.`);
      this.unsaved.dataset.state = 'edits-excluded';
    } else {
      this.unsaved.replaceChildren();
      delete this.unsaved.dataset.state;
    }
    return true;
  }

  async saveThen(again) {
    if (await this.core.actions.run('save')) await again();
  }

  async start(kind) {
    const core = this.core;
    if (this.busy) return;
    const params = this.readParams();
    if (!this.checkSaved(() => this.start(kind))) return;
    this.clear();
    this.busy = true;
    core.bus.emit('state.changed');
    this.cancelBtn.disabled = false;
    this.progress.textContent = `${kind}: queued`;
    try {
      let job = await this.runJob(kind, params);
      // P(T <= t) needs times: without deadlines given, ask again on a grid up to 4x the mean completion time.
      if (kind === 'reliability' && job.state === 'done' && !params.deadlines && job.result?.mean_time > 0) {
        const top = 4 * job.result.mean_time;
        job = await this.runJob(kind, { ...params, deadlines: Array.from({ length: 41 }, (_, i) => (top * i) / 40) });
      }
      if (job.state === 'done') {
        this.progress.textContent = `${kind}: done`;
        this.show(kind, job.result);
      } else if (job.state === 'failed') {
        this.progress.textContent = `${kind}: failed`;
        core.messages.notify(job.error?.message ?? 'analysis failed');
      } else this.progress.textContent = `${kind}: ${job.state}`;
    } finally {
      this.job = null;
      this.busy = false;
      core.bus.emit('state.changed');
      this.cancelBtn.disabled = true;
    }
  }

  async runJob(kind, params) {
    const { api, documents } = this.core;
    const { job_id: jobId } = await api.startJob(documents.netId, kind, params);
    this.job = jobId;
    return api.waitJob(jobId, {
      onProgress: (j) => {
        // 'done' is said once the result is shown (a reliability job may be followed by a second one).
        if (j.state === 'done') return;
        const p = j.progress ?? {};
        this.progress.textContent = `${kind}: ${j.state}${p.stage ? ` · ${p.stage}` : ''}${p.count ? ` · ${p.count}` : ''}`;
      },
    });
  }

  async cancel() {
    if (!this.job) return;
    try {
      await this.core.api.cancelJob(this.job);
      this.progress.textContent = 'cancelling…';
    } catch (err) {
      this.core.messages.notify(err);
    }
  }

  show(kind, result) {
    this.result = { kind, result };
    this.out.textContent = '';
    if (kind === 'qualitative') this.showQualitative(result);
    else if (kind === 'coverability') this.showTree(result);
    else if (kind === 'evaluate') this.showEvaluation(result);
    else if (kind === 'learn') this.showLearning(result);
    else if (kind === 'gspn') this.showSteadyState(result);
    else this.showDistribution(kind, result);
  }

  // ---- names -------------------------------------------------------------

  /** The name the canvas shows for a place or transition id (the id when it has none). */
  nameOf(id) {
    const doc = this.core.doc;
    const e = doc.net.places.find((p) => p.id === id) ?? doc.net.transitions.find((t) => t.id === id);
    return e?.name || id;
  }

  /** A name in a table or a list, the id on hover. */
  named(id) {
    return h('span', { class: 'named', 'data-element': id, title: `id ${id}` }, this.nameOf(id));
  }

  /** Names joined by sep, each with its id on hover. */
  namedList(ids, sep = ', ') {
    return ids.flatMap((id, i) => (i ? [sep, this.named(id)] : [this.named(id)]));
  }

  /** A marking {place: n} as "name:n ..." (ω for omega), unmarked places left out. */
  markingText(marking) {
    return Object.entries(marking).filter(([, v]) => v !== 0).map(([k, v]) => `${this.nameOf(k)}:${v === 'omega' ? 'ω' : v}`).join(' ');
  }

  // ---- reachability graph ------------------------------------------------

  /** The reachability graph of the saved revision (GET .../reachability-graph), drawn; a click paints a marking. */
  async showGraph() {
    const core = this.core;
    if (!this.checkSaved(() => this.showGraph())) return;
    const max = Math.max(1, Math.floor(Number(this.graphMax.value) || GRAPH_LIMIT));
    const netId = core.documents.netId;
    this.progress.textContent = 'reachability graph: exploring';
    const g = await core.api.reachabilityGraph(netId, max);
    this.clear();
    this.result = { kind: 'reachability-graph', result: g };
    this.progress.textContent = 'reachability graph: done';
    const places = core.doc.net.places.map((p) => p.id);
    const info = h('div', { class: 'cov-info', testid: 'rg-info' }, 'click a marking to show it on the net');
    const path = h('div', { testid: 'rg-path' });
    const exportAt = g.total_states ?? g.total_states_at_least ?? max;
    const exports = ['dot', 'graphml'].map((f) =>
      h('a', { href: core.api.reachabilityGraphUrl(netId, f, Math.min(exportAt, 1_000_000)), download: `${netId}.${f}`, testid: `rg-export-${f}` }, f === 'dot' ? 'DOT (Graphviz)' : 'GraphML (yEd, Gephi)'),
    );
    const total = g.total_states !== null ? `${g.total_states}` : `more than ${g.total_states_at_least}`;
    const svg = reachabilitySvg(g, places, (n, node) => {
      for (const other of svg.querySelectorAll('.rg-node.selected')) other.classList.remove('selected');
      node.classList.add('selected');
      const marks = [n.initial ? 'm0' : null, n.dead ? 'dead' : null, n.home ? 'home' : null, n.terminal_scc !== null ? `terminal SCC ${n.terminal_scc}` : null].filter(Boolean);
      info.textContent = `M${n.id}${marks.length ? ` (${marks.join(', ')})` : ''}: ${this.markingText(n.marking) || 'empty marking'}`;
      const full = Object.fromEntries(places.map((p) => [p, n.marking[p] ?? 0]));
      this.decorate({ marking: full, highlight: n.via ? [n.via] : [] });
      const trace = pathTo(g, n.id);
      path.replaceChildren(this.witness(`Shortest firing sequence from m0 to M${n.id}`, trace, 'rg-path'));
    });
    add(
      this.out,
      h('h4', { testid: 'rg-summary' }, `Reachability graph: ${g.n_states} markings, ${g.n_edges} firings${g.complete ? '' : ' (cut)'}${g.terminal_sccs !== null ? `; ${g.terminal_sccs} terminal SCC${g.terminal_sccs === 1 ? '' : 's'}` : ''}`),
      g.complete
        ? null
        : h('p', { class: 'warning', testid: 'rg-limit' }, `The net has ${total} reachable markings, more than the ${max} drawn here. Export the graph: `, exports[0], ' · ', exports[1]),
      h('p', { class: 'legend' }, h('span', { class: 'rg-key initial' }, '● m0 '), h('span', { class: 'rg-key dead' }, '● dead '), h('span', { class: 'rg-key home' }, '◎ home '), h('span', { class: 'rg-key terminal' }, '● terminal SCC'), g.complete ? [' · export ', exports[0], ' · ', exports[1]] : null),
      h('div', { class: 'tree-scroll' }, svg),
      info,
      path,
    );
  }

  // ---- qualitative -----------------------------------------------------

  showQualitative(r) {
    const figures = [
      ['bounded', yesNo(r.bounded)],
      ['safe', yesNo(r.safe)],
      ['live', yesNo(r.live)],
      ['reversible', yesNo(r.reversible)],
      ['reachable markings', r.reachable_markings ?? '—'],
      ['deadlock markings', r.deadlock_markings ?? '—'],
      ['home markings', r.home_markings ?? '—'],
      ['coverability nodes', r.coverability_nodes ?? '—'],
      ['max tokens in a marking', r.max_tokens_in_marking ?? '—'],
      ['omega places', (r.omega_places ?? []).map((p) => this.nameOf(p)).join(', ') || 'none'],
      ['P-semiflows', (r.p_semiflows ?? []).length],
      ['T-semiflows', (r.t_semiflows ?? []).length],
    ];
    const dead = Object.entries(r.transition_liveness ?? {}).filter(([, v]) => v === 'dead').map(([t]) => t);
    add(
      this.out,
      h('h4', {}, 'Qualitative report', r.partial ? ' (partial)' : ''),
      h('table', { class: 'figures', testid: 'qualitative-figures' }, figures.map(([k, v]) => h('tr', { 'data-figure': k }, h('th', {}, k), h('td', {}, String(v))))),
      dead.length ? h('p', { testid: 'dead-transitions' }, 'dead transitions: ', this.namedList(dead)) : null,
      this.semiflows(r.p_semiflows ?? [], r.t_semiflows ?? []),
      r.deadlock_trace ? this.witness('Deadlock trace', r.deadlock_trace, 'deadlock') : null,
      r.reversibility_counterexample ? this.witness('Non-reversibility path (no way back to m0 from its end)', r.reversibility_counterexample, 'reversibility') : null,
      this.conflicts(r.conflicts ?? []),
      (r.notes ?? []).length ? h('ul', { class: 'notes' }, r.notes.map((n) => h('li', {}, n))) : null,
    );
    this.decorate({ omega: r.omega_places ?? [] });
  }

  /** A stepper replaying a trace on the canvas: step i shows the marking after i firings. */
  witness(title, trace, name) {
    const { markings, error } = replayTrace(this.core.doc, trace);
    let i = 0;
    const label = h('span', { testid: `witness-${name}-step` });
    const show = () => {
      label.textContent = `step ${i} / ${trace.length}${i ? `: fired ${this.nameOf(trace[i - 1])}` : ' (m0)'}`;
      label.title = i ? `transition id ${trace[i - 1]}` : '';
      this.decorate({ highlight: i ? [trace[i - 1]] : [], marking: markings[Math.min(i, markings.length - 1)], omega: this.result?.result?.omega_places ?? [] });
    };
    return h(
      'div',
      { class: 'witness', testid: `witness-${name}` },
      h('h4', {}, `${title}: `, trace.length ? this.namedList(trace, ' → ') : '(empty: m0 itself)'),
      error ? h('p', { class: 'warning' }, `cannot replay on the current net: ${error}`) : null,
      h('button', { type: 'button', testid: `witness-${name}-replay`, onclick: () => { i = 0; show(); } }, 'replay'),
      h('button', { type: 'button', testid: `witness-${name}-prev`, onclick: () => { i = Math.max(0, i - 1); show(); } }, '◀'),
      h('button', { type: 'button', testid: `witness-${name}-next`, onclick: () => { i = Math.min(markings.length - 1, i + 1); show(); } }, '▶'),
      h('button', { type: 'button', onclick: () => this.decorate({ omega: this.result?.result?.omega_places ?? [] }) }, 'clear'),
      label,
    );
  }

  /**
   * The P- and T-semiflows with their weights (Murata 1989, sec. VI: y·C = 0
   * and C·x = 0). A P-semiflow y conserves the weighted token sum y·m = y·m0
   * over every reachable marking (eq. 30), shown with its value; a click marks
   * the support (the places or transitions with a non-zero weight) on the canvas.
   */
  semiflows(pFlows, tFlows) {
    if (!pFlows.length && !tFlows.length) return h('p', { testid: 'semiflow-list' }, 'no P- or T-semiflows');
    const m0 = Object.fromEntries(this.core.doc.net.places.map((p) => [p.id, p.initial_tokens]));
    const terms = (flow) =>
      Object.entries(flow).flatMap(([id, w], i) => [i ? ' + ' : '', w === 1 ? '' : `${w}·`, this.named(id)]);
    const item = (kind, flow, i) => {
      const support = Object.keys(flow);
      const sum = kind === 'p' ? Object.entries(flow).reduce((acc, [p, w]) => acc + w * (m0[p] ?? 0), 0) : null;
      const li = h(
        'li',
        { 'data-kind': kind, 'data-support': support.join(' '), 'data-weights': JSON.stringify(flow), 'data-conserved': sum === null ? null : String(sum), testid: `semiflow-${kind}-${i}`, title: 'click: mark the support on the net' },
        `${kind.toUpperCase()}${i + 1}: `,
        terms(flow),
        kind === 'p' ? ` = ${sum} in every reachable marking` : ' (fired with these counts, a sequence returns to its marking)',
      );
      li.addEventListener('click', () => {
        for (const other of li.parentElement.querySelectorAll('li.selected')) other.classList.remove('selected');
        li.classList.add('selected');
        this.decorate({ highlight: support, omega: this.result?.result?.omega_places ?? [] });
      });
      return li;
    };
    return h(
      'div',
      { class: 'semiflows' },
      h('h4', {}, 'Invariants (semiflows)'),
      h('ul', { testid: 'semiflow-list' }, pFlows.map((f, i) => item('p', f, i)), tFlows.map((f, i) => item('t', f, i))),
    );
  }

  conflicts(list) {
    if (!list.length) return h('p', {}, 'no structural conflicts');
    return h(
      'div',
      { class: 'conflicts' },
      h('h4', {}, 'Conflicts (paper II.A: at most one condition of a conflict set true at a time)'),
      h(
        'ul',
        { testid: 'conflict-list' },
        list.map((c) => {
          const detail = c.witness
            ? ` — ${c.witness.transitions.map((t) => this.nameOf(t)).join(' and ')} both enabled when ${Object.entries(c.witness.events).map(([e, v]) => `${e}=${v}`).join(', ') || 'no events'}`
            : '';
          return h(
            'li',
            {
              class: c.exclusive ? 'exclusive' : 'non-exclusive',
              'data-place': c.place,
              onclick: () => this.decorate({ conflict: [c.place, ...(c.witness ? c.witness.transitions : c.transitions)], omega: this.result?.result?.omega_places ?? [] }),
            },
            this.named(c.place),
            ': ',
            this.namedList(c.transitions),
            ` ${c.exclusive ? '✓ exclusive' : '✗ not exclusive'}${detail}`,
          );
        }),
      ),
    );
  }

  // ---- coverability tree ------------------------------------------------

  showTree(r) {
    const nodes = r.nodes ?? [];
    const kids = new Map();
    for (const n of nodes) if (n.parent !== null && n.parent !== undefined) (kids.get(n.parent) ?? kids.set(n.parent, []).get(n.parent)).push(n);
    // Tidy enough: leaves get consecutive columns, parents sit over their children.
    const x = new Map();
    let next = 0;
    const place = (n) => {
      const ch = kids.get(n.id) ?? [];
      if (!ch.length) x.set(n.id, next++);
      else {
        ch.forEach(place);
        x.set(n.id, (x.get(ch[0].id) + x.get(ch[ch.length - 1].id)) / 2);
      }
    };
    const roots = nodes.filter((n) => n.parent === null || n.parent === undefined);
    // Iterative guard against very deep trees: fall back to depth-first order numbering.
    try {
      roots.forEach(place);
    } catch {
      nodes.forEach((n, i) => x.set(n.id, i));
    }
    // Each edge's transition name sits centred just above its child node, and
    // nodes of one depth are at least a column apart: a column as wide as the
    // longest name keeps the names of one row apart (9 px text, measured; else 0.62 em a character).
    const nameWidth = textWidth(9) ?? ((t) => t.length * 9 * 0.62);
    const longest = Math.max(0, ...[...new Set(nodes.map((n) => (n.via ? this.nameOf(n.via) : '')))].map(nameWidth));
    const dx = Math.max(46, Math.ceil(longest) + 10);
    const dy = 56;
    const maxDepth = Math.max(0, ...nodes.map((n) => n.depth ?? 0));
    const width = Math.max(200, (next + 1) * dx);
    const height = (maxDepth + 1) * dy + 30;
    const svg = document.createElementNS(NS, 'svg');
    svg.setAttribute('class', 'cov-tree');
    svg.setAttribute('data-testid', 'coverability-tree');
    svg.setAttribute('width', width);
    svg.setAttribute('height', height);
    const pos = (n) => ({ x: 24 + x.get(n.id) * dx, y: 20 + (n.depth ?? 0) * dy });
    const byId = new Map(nodes.map((n) => [n.id, n]));
    for (const n of nodes) {
      if (n.parent === null || n.parent === undefined) continue;
      const a = pos(byId.get(n.parent));
      const b = pos(n);
      const line = document.createElementNS(NS, 'line');
      for (const [k, v] of Object.entries({ x1: a.x, y1: a.y, x2: b.x, y2: b.y, class: 'cov-edge' })) line.setAttribute(k, v);
      svg.appendChild(line);
      // The name on the edge, the id on hover (a <title> beside the text, so the text holds the name only).
      const via = document.createElementNS(NS, 'g');
      const tip = document.createElementNS(NS, 'title');
      tip.textContent = n.via ? `transition id ${n.via}` : '';
      via.appendChild(tip);
      const t = document.createElementNS(NS, 'text');
      t.setAttribute('x', b.x);
      t.setAttribute('y', b.y - 13);
      t.setAttribute('text-anchor', 'middle');
      t.setAttribute('class', 'cov-via');
      t.setAttribute('data-transition', n.via ?? '');
      t.textContent = n.via ? this.nameOf(n.via) : '';
      via.appendChild(t);
      svg.appendChild(via);
    }
    const info = h('div', { class: 'cov-info', testid: 'coverability-info' }, 'click a node to show its marking on the net');
    for (const n of nodes) {
      const p = pos(n);
      const g = document.createElementNS(NS, 'g');
      g.setAttribute('class', `cov-node kind-${n.kind}`);
      g.setAttribute('data-testid', `cov-node-${n.id}`);
      g.setAttribute('data-kind', n.kind);
      g.setAttribute('transform', `translate(${p.x} ${p.y})`);
      const c = document.createElementNS(NS, 'circle');
      c.setAttribute('r', 9);
      g.appendChild(c);
      const t = document.createElementNS(NS, 'text');
      t.setAttribute('y', 4);
      t.textContent = String(n.id);
      g.appendChild(t);
      g.addEventListener('click', () => {
        const omega = Object.entries(n.marking).filter(([, v]) => v === 'omega').map(([k]) => k);
        const m = this.markingText(n.marking);
        info.textContent = `node ${n.id} (${n.kind}${n.duplicate_of !== null && n.duplicate_of !== undefined ? ` of ${n.duplicate_of}` : ''}), depth ${n.depth}${n.via ? `, via ${this.nameOf(n.via)}` : ''}: ${m || 'empty marking'}`;
        for (const other of svg.querySelectorAll('.cov-node.selected')) other.classList.remove('selected');
        g.classList.add('selected');
        this.decorate({ marking: n.marking, omega, highlight: n.via ? [n.via] : [] });
      });
      svg.appendChild(g);
    }
    add(
      this.out,
      h('h4', {}, `Coverability tree: ${nodes.length} nodes${r.complete === false ? ' (incomplete)' : ''}; omega places: ${(r.omega_places ?? []).map((p) => this.nameOf(p)).join(', ') || 'none'}`),
      h('p', { class: 'legend' }, h('span', { class: 'kind-new' }, '● new '), h('span', { class: 'kind-duplicate' }, '● duplicate '), h('span', { class: 'kind-terminal' }, '● terminal')),
      h('div', { class: 'tree-scroll' }, svg),
      info,
    );
    this.decorate({ omega: r.omega_places ?? [] });
  }

  // ---- quantitative ------------------------------------------------------

  showEvaluation(r) {
    const all = r.strings ?? [];
    // The service ranks by J, the best first, but names as best a complete
    // string: one cut by the cycle bound (truncated) may rank above it. The
    // star goes on that one row, which is shown even when it ranks below 200.
    const best = r.best ?? null;
    const bestIndex = best ? all.findIndex((s) => s.string === best.string && Boolean(s.truncated) === Boolean(best.truncated) && s.J === best.J) : -1;
    const strings = all.slice(0, 200);
    if (bestIndex >= strings.length) strings.push(all[bestIndex]);
    const optimal = bestIndex >= 0 ? all[bestIndex] : null;
    const cut = strings.some((s) => s.truncated);
    add(
      this.out,
      h('h4', {}, `Task strings (J = 1 - R + ρC, eq. 5; ρ = ${fmt(r.rho)})${all.length > 200 ? `: best 200 of ${all.length}` : ''}`),
      // Above the table: it is up to 200 rows long.
      h(
        'p',
        { class: 'hint', testid: 'task-strings-legend' },
        optimal?.truncated
          ? '… every string is cut by the cycle bound (none reaches the end of the task); ★ the best of them'
          : `★ the best string (least J)${cut ? '; … a string cut by the cycle bound (it does not reach the end of the task), not a candidate' : ''}`,
      ),
      h(
        'table',
        { class: 'strings', testid: 'task-strings' },
        h('tr', {}, h('th', {}, 'string'), h('th', {}, 'R'), h('th', {}, 'C'), h('th', {}, 'J')),
        strings.map((s) =>
          h(
            'tr',
            {
              class: [s === optimal ? 'optimal' : null, s.truncated ? 'truncated' : null].filter(Boolean).join(' ') || null,
              'data-string': s.string,
              'data-truncated': String(Boolean(s.truncated)),
              title: s.truncated ? 'cut by the cycle bound: the string does not reach the end of the task' : null,
              onclick: () => this.decorate({ highlight: s.transitions ?? [] }),
            },
            h('td', {}, s.string || '(no primitive task)', s.truncated ? ' …' : '', s === optimal ? ' ★' : ''),
            h('td', {}, fmt(s.R)),
            h('td', {}, fmt(s.C)),
            h('td', {}, fmt(s.J)),
          ),
        ),
      ),
      r.tasks
        ? h(
            'table',
            { class: 'tasks' },
            h('tr', {}, h('th', {}, 'primitive task'), h('th', {}, 'action'), h('th', {}, 'R'), h('th', {}, 'C'), h('th', {}, 'J')),
            Object.entries(r.tasks).map(([p, t]) => h('tr', { 'data-task': p }, h('td', {}, this.named(p)), h('td', {}, t.action ?? ''), h('td', {}, fmt(t.R)), h('td', {}, fmt(t.C)), h('td', {}, fmt(t.J)))),
          )
        : null,
    );
  }

  showDistribution(kind, r) {
    const series = distributionSeries(r);
    add(
      this.out,
      h('h4', {}, 'Task reliability and completion time'),
      h(
        'table',
        { class: 'figures', testid: 'reliability-figures' },
        [['P(success)', r.p_success], ['P(failure)', r.p_failure], ['mean completion time (s)', r.mean_time], ['tangible markings', r.tangible_markings, String]]
          .filter(([, v]) => v !== undefined)
          .map(([k, v, show = fmt]) => h('tr', { 'data-figure': k }, h('th', {}, k), h('td', {}, v === null ? '—' : show(v)))),
      ),
    );
    if (series.length)
      add(this.out, lineChart(series, { title: 'P(T ≤ t): completion-time distribution', xLabel: 'time t (s)', yLabel: 'P(T ≤ t)', yMin: 0, yMax: 1, testid: 'distribution-chart' }));
  }

  showSteadyState(r) {
    const table = (title, obj, testid) =>
      h('div', {}, h('h4', {}, title), h('table', { class: 'figures', testid }, Object.entries(obj ?? {}).map(([k, v]) => h('tr', { 'data-id': k }, h('th', { title: `id ${k}` }, this.nameOf(k)), h('td', {}, fmt(v))))));
    add(
      this.out,
      h('p', {}, `${r.tangible_markings} tangible, ${r.vanishing_markings} vanishing markings; ${r.method ?? ''} residual ${fmt(r.residual)}`),
      table('Mean tokens in steady state', r.mean_tokens, 'gspn-mean-tokens'),
      table('Throughput (firings/s)', r.throughput, 'gspn-throughput'),
    );
  }

  showLearning(r) {
    for (const [place, t] of Object.entries(r.tasks ?? {})) {
      const names = (t.final?.actions ?? t.actions ?? []).map((a) => a.name);
      const rows = t.curve ?? t.curves ?? [];
      const curve = (key) =>
        names.map((name, i) => ({
          name,
          points: rows.map((c) => ({ x: c.episode, y: Array.isArray(c[key]) ? c[key][i] : c[key]?.[name] })).filter((p) => Number.isFinite(p.y)),
        }));
      add(
      this.out,
        h('h4', { 'data-task': place, title: `id ${place}` }, `${this.nameOf(place)}: optimal ${t.optimal ?? '?'}, learned ${t.final_choice ?? '?'}`),
        lineChart(curve('probabilities'), { title: `${this.nameOf(place)}: selection probabilities (eq. 10)`, xLabel: 'episode', yLabel: 'probability', yMin: 0, yMax: 1, testid: `learning-probabilities-${place}` }),
      );
      if (rows.some((c) => c.estimates))
        add(this.out, lineChart(curve('estimates'), { title: `${this.nameOf(place)}: reliability estimates (eq. 8)`, xLabel: 'episode', yLabel: 'estimate', yMin: 0, yMax: 1, testid: `learning-estimates-${place}` }));
      const fin = t.final?.actions ?? [];
      if (fin.length)
        add(
      this.out,
          h('table', { class: 'figures' }, h('tr', {}, ['action', 'p', 'estimate', 'trials', 'errors'].map((c) => h('th', {}, c))), fin.map((a) => h('tr', { class: a.name === t.optimal ? 'optimal' : null }, h('td', {}, a.name), h('td', {}, fmt(a.probability)), h('td', {}, fmt(a.estimate)), h('td', {}, String(a.trials)), h('td', {}, String(a.errors))))),
        );
    }
  }
}

function fmt(v) {
  return typeof v === 'number' ? (Math.abs(v) >= 1000 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(3) : v.toFixed(4)) : String(v ?? '');
}

/** Series of a distribution result: [{t, p}] lists (cdf, cdf_success), or parallel arrays {times|t, cdf|...}. */
export function distributionSeries(r) {
  const out = [];
  for (const [key, name] of [['cdf', 'P(T ≤ t)'], ['cdf_success', 'P(T ≤ t, success)']]) {
    const v = r?.[key];
    if (Array.isArray(v) && v.length && typeof v[0] === 'object') out.push({ name, points: v.map((q) => ({ x: q.t, y: q.p })), step: false });
  }
  if (out.length) return out;
  const xs = r?.times ?? r?.t;
  for (const key of ['cdf', 'probabilities', 'reliability']) {
    const ys = r?.[key];
    if (Array.isArray(xs) && Array.isArray(ys) && xs.length === ys.length) out.push({ name: key, points: xs.map((x, i) => ({ x, y: ys[i] })) });
  }
  return out;
}
