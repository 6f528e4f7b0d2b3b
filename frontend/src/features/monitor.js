// The monitor (paper IV): a run's token flow live over the websocket, the
// enabled transitions, the primitive actions running on their task servers,
// the record log, the learned probabilities, and operator control (tokens
// into or out of control places with a reason, step, pause, resume, stop,
// breakpoints). The browser shows what the server says: every change of the
// view comes from a snapshot or a record (core/reducer.js). Redraws are
// coalesced to one per animation frame so 200 updates/s cause no backlog.

import { wsUrl, RunSocket } from '../api/socket.js';
import { findPlace } from '../core/model.js';
import { incidenceOf } from '../core/incidence.js';
import { describeRecord, initialRunState, reduceRun } from '../core/reducer.js';
import { NodeClicks } from '../editor/canvas.js';
import { h, modal } from '../editor/dom.js';
import { curveChart, LEARNING_NOTE, taskTable } from './learning_view.js';
import { ReplayControl } from './replay.js';
import { RunHistory } from './run_history.js';
import { ServerHealthPanel } from './server_health.js';
import { TimelineView } from './timeline_view.js';

/** Records of a run's history fetched on attach (the service's page size). */
const HISTORY_PAGE = 1000;

const LOG_DOM_LIMIT = 400;
const TIMELINE_LIMIT = 100_000; // records fetched for the timeline of a finished run
const SERIES_POLL_MS = 1000; // a series lives in the service: its state is read this often
const ENDED = ['finished', 'stopped', 'failed', 'interrupted'];
const GAP_RESYNC_MS = 1000;
const LEARNING_REFRESH_MS = 1000;
const LOG_REFRESH_MS = 200; // the log is read by people: 5 updates/s; the canvas follows every frame

export class Monitor {
  static id = 'monitor';

  constructor(core) {
    const app = core;
    this.app = core;
    this.root = core.$('monitor');
    const root = this.root;
    this.runId = null;
    this.socket = null;
    this.state = initialRunState();
    this.frame = null;
    this.renderedLast = -1;
    this.renderedCount = 0;
    this.status = 'idle';
    this.gapSince = null;
    this.serverOffset = 0; // server wall clock - browser wall clock, from heartbeats (s)
    this.seenAt = new Map(); // request id -> browser time it was first seen (s)
    this.learned = null;
    this.learnedAt = 0;
    this.log = app.$('record-log');
    this.conn = app.$('connection-status');
    this.runState = h('span', { testid: 'run-state' }, 'no run');
    this.backend = h('select', { testid: 'run-backend', title: 'where primitive actions run' }, h('option', { value: 'servers' }, 'task servers'), h('option', { value: 'simulated' }, 'simulated'));
    this.runningList = h('ul', { class: 'running', testid: 'running-actions' });
    this.learnedBox = h('div', { class: 'learned', testid: 'learned-probabilities' });
    this.viser = h('div', { class: 'viser', testid: 'viser' });
    // What the scene shows, from the records: the action that moves the robot
    // (started) or moved it last (finished), with the request id the scene's
    // own caption carries.
    this.viserCaption = h('div', { class: 'viser-caption', testid: 'viser-caption' }, '');
    this.timeScale = h('input', { testid: 'run-time-scale', type: 'number', min: 0, step: 'any', value: '1', title: 'simulated durations = mean duration x this', style: 'width: 5em' });
    this.repeat = h('input', { testid: 'run-repeat', type: 'number', min: 1, step: 1, value: '1', title: 'runs in a row: the learning scheme (eqs. 8-10) learns across them', style: 'width: 4em' });
    // A conflict whose conditions are not exclusive is refused unless the run
    // resolves it by the declared priority order (docs/execution.md).
    this.acceptPriority = h('input', { type: 'checkbox', testid: 'run-accept-priority' });
    // Step-by-step from the very first firing (paper IV), not only once Step is pressed.
    this.stepMode = h('input', { type: 'checkbox', testid: 'run-step-mode' });
    this.seriesText = h('span', { testid: 'run-series' }, '');
    // Every run of the net, newest first: back to a run left, or to one
    // another operator started (a late attach without the URL).
    this.runList = h('select', { testid: 'run-list', title: 'the runs of this net: pick one to follow it' });
    this.runList.addEventListener('focus', () => this.refreshRuns());
    this.runList.addEventListener('change', () => {
      const id = this.runList.value;
      if (id && id !== this.runId) this.attach(id).catch((e) => app.messages.notify(e));
    });
    this.series = null; // the service's view of the series followed (GET /api/series/{id})
    this.seriesTimer = null;
    this.lastDispatch = {}; // place -> the newest dispatched record of this run (its selection)
    this.curves = {}; // task -> learning curve (GET /api/nets/{id}/learning/curve)
    this.shownNet = null;
    this.learnedNote = h('p', { class: 'note', testid: 'learned-note' }, LEARNING_NOTE);
    this.curveBox = h('div', { class: 'learning-curves' });
    this.timeline = new TimelineView({ onBar: (bar, model) => this.showBar(bar, model) });
    this.replay = new ReplayControl({ api: app.api, onMarking: (m, seq) => this.showReplay(m, seq), onError: (e) => app.messages.notify(e) });
    this.history = new RunHistory({ onOpen: (id) => id !== this.runId && this.attach(id).catch((e) => app.messages.notify(e)) });
    this.health = new ServerHealthPanel(app.api.base);
    app.bus.on('service.status', ({ online }) => online && this.health.start());
    app.bus.on('doc.replaced', ({ netId }) => this.netShown(netId));
    root.append(
      h('div', { class: 'run-line' }, 'Actions on ', this.backend, ' time scale ', this.timeScale, ' runs ', this.repeat),
      h('label', { class: 'run-line', title: 'transitions in conflict whose conditions can hold together fire by GSPN priority, then declaration order' }, this.acceptPriority, ' resolve non-exclusive conflicts by priority order'),
      h('label', { class: 'run-line', title: 'the run starts held: every firing waits for Step (Resume runs freely)' }, this.stepMode, ' start in step mode'),
      h('div', { class: 'run-line' }, 'Run: ', this.runState, ' ', this.seriesText),
      h('div', { class: 'run-line' }, 'Follow ', this.runList),
      h('h4', {}, 'Running primitive actions'), this.runningList,
      h('h4', {}, 'Timeline'), this.timeline.el, this.replay.el, this.viser);
    // Below the record log: the log stays near the top of the panel.
    this.log.after(
      h('div', { class: 'monitor-more' },
        h('h4', {}, 'Learned probabilities'), this.learnedBox, this.learnedNote, this.curveBox,
        h('h4', {}, 'Run history'), this.history.el,
        h('h4', {}, 'Task-server health'), this.health.el),
    );
    // The run's controls, as actions of the toolbar: what the run's state allows.
    const act = app.actions.owned(this);
    const rs = () => this.state.runState;
    const ended = () => ENDED.includes(rs());
    const inRun = () => this.runId !== null;
    // Once a run ended, Run starts the next one at once (no Editor first).
    act('run.start', () => this.startRun(), () => !inRun() || (ended() && !this.seriesRunning()));
    act('run.step', () => this.control('step'), () => inRun() && !ended());
    act('run.pause', () => this.control('pause'), () => inRun() && rs() === 'running');
    act('run.resume', () => this.control('resume'), () => inRun() && (rs() === 'paused' || rs() === 'interrupted'));
    act('run.stop', () => (this.seriesRunning() ? this.stopSeries() : this.control('stop')), () => inRun() && (!ended() || this.seriesRunning()));
    act('run.leave', () => this.detach(), inRun);
    app.bus.on('run.attach', ({ runId }) => this.attach(runId));
    app.bus.on('canvas.redrawn', () => this.redecorate());
    app.bus.on('properties.place', (p) => (inRun() ? this.placeControls(p) : null));
    app.bus.on('properties.transition', (t) => (inRun() ? this.transitionControls(t) : null));
    app.bus.on('properties.learned', (id) => this.learnedFor(id));
    this.setConnection('idle');
    this.ticker = setInterval(() => this.state.running.length && this.scheduleRender(), 250);
    this.showViser(null); // the robot scene from the start, not only once a run is attached
  }

  setConnection(status) {
    this.status = status;
    const label = { idle: 'no run', connecting: 'connecting…', open: 'connected', closed: 'disconnected' }[status] ?? status;
    this.conn.textContent = label;
    this.conn.dataset.state = status;
  }

  /** The toolbar follows the run's state (only when it changes: a frame would else restyle the toolbar). */
  stateChanged() {
    const key = `${this.runId}|${this.state.runState}|${this.series?.state}`;
    if (key === this.shownKey) return;
    this.shownKey = key;
    this.app.bus.emit('state.changed');
  }

  async startRun() {
    const app = this.app;
    if (!(await app.documents.ensureSaved())) return;
    const options = { backend: this.backend.value };
    if (options.backend === 'simulated') options.time_scale = Number(this.timeScale.value) || 0;
    if (this.acceptPriority.checked) options.accept_priority = true;
    if (this.stepMode.checked) options.step_mode = true;
    const total = Math.max(1, Math.floor(Number(this.repeat.value) || 1));
    if (total > 1) {
      // A series lives in the service (POST /api/series): it goes on when this page closes.
      const series = await app.api.createSeries(app.documents.netId, total, options);
      this.follow(series);
      await this.attach(series.current);
      return;
    }
    this.endSeries('', 'idle');
    await this.launch(options);
  }

  async launch(options) {
    const run = await this.app.api.createRun(this.app.documents.netId, options);
    await this.attach(run.id);
    await this.control('start');
  }

  seriesRunning() {
    return this.series?.state === 'running';
  }

  /** Follow a series of the service: show it, and attach each of its runs as it starts. */
  follow(series) {
    this.series = series;
    this.showSeries();
    if (!this.seriesTimer) this.seriesTimer = setInterval(() => this.pollSeries(), SERIES_POLL_MS);
  }

  async pollSeries() {
    const series = this.series;
    if (!series) return;
    let view;
    try {
      view = await this.app.api.getSeries(series.id);
    } catch {
      return; // the service is away for a moment: ask again at the next tick
    }
    if (this.series?.id !== view.id) return;
    this.series = view;
    this.showSeries();
    if (view.state !== 'running') {
      clearInterval(this.seriesTimer);
      this.seriesTimer = null;
    }
    // Each run of the series as it starts (and its last one once it ended).
    if (view.current && view.current !== this.runId) await this.attach(view.current);
    this.stateChanged();
  }

  async stopSeries() {
    const view = await this.app.api.stopSeries(this.series.id, 'operator pressed Stop');
    this.series = view;
    this.showSeries();
    this.stateChanged();
  }

  endSeries(text, state) {
    if (this.seriesTimer) clearInterval(this.seriesTimer);
    this.seriesTimer = null;
    this.series = null;
    this.showSeries(text, state);
  }

  /** A run of a series (its options say so) that still runs: follow the series. */
  async followSeriesOf(run) {
    const id = run.options?.series?.id;
    if (!id || this.series?.id === id) return;
    try {
      const view = await this.app.api.getSeries(id);
      if (view.state === 'running' || this.series === null) this.follow(view);
    } catch {
      // an older service, or the series was deleted: the run alone
    }
  }

  /** Fill the run list from GET /api/runs?net_id= (on attach and whenever the list gets the focus). */
  async refreshRuns() {
    const netId = this.app.documents.netId;
    if (!netId) return;
    let runs;
    try {
      runs = await this.app.api.listRuns(netId);
    } catch {
      return; // no service (a static page): no runs
    }
    runs.sort((a, b) => (b.created_at ?? 0) - (a.created_at ?? 0));
    const when = (t) => (t ? new Date(typeof t === 'number' ? t * 1000 : t).toLocaleTimeString() : '');
    this.runList.replaceChildren(
      h('option', { value: '' }, runs.length ? `${runs.length} run${runs.length > 1 ? 's' : ''} of this net…` : 'no run of this net yet'),
      ...runs.map((r) => h('option', { value: r.id, 'data-state': r.state }, `${r.id} · ${r.state} · ${when(r.created_at)}`)),
    );
    this.runList.value = runs.some((r) => r.id === this.runId) ? this.runId : '';
    this.history.set(runs, this.runId);
  }

  /**
   * The document shown changed (open, New, Import, restore): the monitor's
   * panels belong to a net, so another net's runs, learning and log go.
   */
  netShown(netId) {
    if (netId === this.shownNet) return;
    this.shownNet = netId;
    this.learned = null;
    this.learnedShown = undefined;
    this.curves = {};
    this.curveBox.replaceChildren();
    this.lastDispatch = {};
    this.history.set([], null);
    this.runList.replaceChildren(h('option', { value: '' }, netId ? 'runs of this net…' : 'no run (the net is not saved)'));
    if (this.runId !== null && this.attachedNet !== netId) this.detach();
    this.log.textContent = '';
    this.renderedLast = -1;
    this.renderedCount = 0;
    this.timeline.reset();
    this.replay.close();
    this.renderLearning();
    if (netId) {
      this.refreshRuns();
      this.refreshLearning(true);
      this.app.api.listSeries(netId, 'running').then(
        (list) => list.length && !this.series && this.follow(list[list.length - 1]),
        () => {},
      );
    }
  }

  showSeries(text = null, state = null) {
    const series = this.series;
    if (series && text === null) {
      const k = series.run_list?.length ?? 1;
      if (series.state === 'running') [text, state] = [`run ${k} of ${series.runs}`, 'running'];
      else if (series.state === 'finished') [text, state] = [`series of ${series.runs} runs done`, 'done'];
      else [text, state] = [`series ${series.state} at run ${k} of ${series.runs}${series.message ? `: ${series.message}` : ''}`, 'stopped'];
    }
    state ??= 'idle';
    const t = text ?? '';
    if (this.seriesText.textContent !== t) this.seriesText.textContent = t;
    if (this.seriesText.dataset.state !== state) this.seriesText.dataset.state = state;
  }

  /** Open the monitor on a run (a fresh one, or a running one: late attach shows its state at once). */
  async attach(runId) {
    const app = this.app;
    this.detachSocket();
    this.runId = runId;
    this.closeTokenDialog();
    this.replay.close();
    this.timeline.reset();
    this.replayMarking = null;
    this.lastDispatch = {};
    this.captionSeq = -1;
    this.viserCaption.textContent = '';
    this.renderedLast = -1;
    this.renderedCount = 0;
    this.log.textContent = '';
    this.seenAt.clear();
    this.learned = null;
    app.setMode('monitor');
    this.state = initialRunState(incidenceOf(app.doc));
    // Another attach (the next run of a series, a pick in the run list) may
    // start while this one waits for the service: from then on this one is
    // stale, and what it fetched belongs to a run no longer shown.
    const stale = () => this.runId !== runId;
    try {
      const run = await app.api.getRun(runId);
      if (stale()) return;
      this.attachedNet = run.net_id;
      if (run.net_id && run.net_id !== app.documents.netId) {
        await app.documents.openNet(run.net_id);
        if (stale()) return;
        this.state = initialRunState(incidenceOf(app.doc));
      }
      this.followSeriesOf(run);
      this.showOptions(run.options);
      this.onMessage({ type: 'snapshot', marking: run.marking, enabled: run.enabled, running: run.running, last_seq: run.last_seq ?? -1, state: run.state, breakpoints: run.breakpoints, stepping: run.stepping, step_pending: run.step_pending });
      this.showViser(run.viser_url ?? app.documents.health?.viser_url ?? null);
      this.refreshRuns();
      this.refreshLearning(true);
      // Late attach: the log shows the run's history too (the newest page of
      // it), not only what happens from now on; the reducer backfills records
      // the snapshot already accounts for.
      const last = run.last_seq ?? 0;
      if (last > 0) {
        const records = await app.api.records(runId, Math.max(0, last - HISTORY_PAGE));
        if (stale()) return;
        this.onMessage({ type: 'records', records });
      }
      this.loadTimeline(runId, last);
    } catch (err) {
      if (stale()) return;
      app.messages.notify(err);
    }
    const hash = new URLSearchParams(location.hash.slice(1));
    hash.set('run', runId);
    if (app.documents.netId) hash.set('net', app.documents.netId);
    location.hash = hash.toString();
    this.socket = new RunSocket({
      url: wsUrl(`/ws/runs/${encodeURIComponent(runId)}`, app.api.base),
      lastSeq: () => this.state.lastSeq,
      onMessage: (m) => this.onMessage(m),
      onStatus: (s) => this.setConnection(s),
    });
    this.stateChanged();
    app.refresh();
  }

  /** The timeline of the run from its first record (the log keeps only the newest page). */
  async loadTimeline(runId, last) {
    let after = 0;
    while (after < last && after < TIMELINE_LIMIT && this.runId === runId) {
      const page = await this.app.api.records(runId, after, 10000);
      if (!page.length || this.runId !== runId) break;
      this.timeline.add(page);
      after = page[page.length - 1].seq;
    }
    if (this.runId === runId) this.scheduleRender();
  }

  /** A click on a bar of the timeline: the action and its records. */
  showBar(bar, model) {
    const seqs = new Set(model.records.get(bar.id) ?? []);
    const recs = this.state.log.filter((r) => seqs.has(r.seq));
    const fetched = recs.length === seqs.size ? Promise.resolve(recs) : this.app.api.records(this.runId, Math.min(...seqs) - 1, Math.max(...seqs) - Math.min(...seqs) + 1).then((all) => all.filter((r) => seqs.has(r.seq)));
    fetched.then(
      (list) =>
        this.timeline.details.replaceChildren(
          h('div', { 'data-request': bar.id, 'data-outcome': bar.outcome }, h('strong', {}, `${bar.action}`), ` (${bar.place}) on ${bar.lane}: ${bar.outcome}, ${bar.start.toFixed(2)}–${bar.end === null ? '…' : bar.end.toFixed(2)} s`),
          h('ol', { class: 'bar-records' }, ...list.map((r) => h('li', { 'data-seq': r.seq, 'data-type': r.type }, `#${r.seq} ${describeRecord(r)}`))),
        ),
      (e) => this.app.messages.notify(e),
    );
  }

  /** The replay slider painted the marking after record `seq`. */
  showReplay(marking, seq) {
    this.replayMarking = marking;
    this.replaySeq = seq;
    this.app.renderer.patchMarking(marking);
  }

  /** A token dialog left open when its run ended (or another run is shown) closes. */
  closeTokenDialog() {
    const dlg = document.querySelector('dialog[data-testid="token-dialog"]');
    if (dlg?.open) dlg.close();
  }

  /** The form shows how the attached run was started (after a reload or a late attach too, not the defaults). */
  showOptions(options) {
    const backend = options?.backend;
    if ([...this.backend.options].some((o) => o.value === backend)) this.backend.value = backend;
    if (typeof options?.time_scale === 'number') this.timeScale.value = String(options.time_scale);
    if (typeof options?.accept_priority === 'boolean') this.acceptPriority.checked = options.accept_priority;
    if (typeof options?.step_mode === 'boolean') this.stepMode.checked = options.step_mode;
  }

  detachSocket() {
    const old = this.socket;
    this.socket = null;
    if (!old) return;
    // The old socket's close arrives later: it must not mark the indicator
    // 'disconnected' (or feed records) once another run, or none, is shown.
    old.onStatus = () => {};
    old.onMessage = () => {};
    old.close();
  }

  detach() {
    this.endSeries('', 'idle');
    this.closeTokenDialog();
    this.replay.close();
    const app = this.app;
    this.detachSocket();
    this.runId = null;
    this.setConnection('idle');
    app.setMode('edit');
    app.renderer.setMarking(null);
    app.renderer.markSet('enabled', []);
    app.renderer.markSet('running', []);
    app.renderer.setBadges({});
    const hash = new URLSearchParams(location.hash.slice(1));
    hash.delete('run');
    location.hash = hash.toString();
    this.stateChanged();
    app.refresh();
  }

  async control(verb) {
    if (!this.runId) return;
    await this.app.api.runControl(this.runId, verb);
  }

  onMessage(msg) {
    if (msg.type === 'heartbeat') {
      if (typeof msg.t === 'number') this.serverOffset = msg.t - Date.now() / 1000;
      return;
    }
    if (msg.type === 'error') {
      this.app.messages.notify(`run ${this.runId}: ${msg.message}`);
      this.detachSocket();
      this.setConnection('closed');
    }
    const recs = msg.type === 'record' ? [msg.record] : msg.type === 'records' ? msg.records ?? [] : [];
    if (recs.length) {
      this.timeline.add(recs);
      this.lastRecordAt = performance.now();
      for (const r of recs) {
        if (r.type === 'dispatched' && (this.lastDispatch[r.place]?.seq ?? -1) < r.seq) this.lastDispatch[r.place] = r;
        else if ((r.type === 'action_started' || (r.type === 'action_finished' && !r.ignored)) && r.seq > (this.captionSeq ?? -1)) this.caption(r);
      }
      if (recs.some((r) => r.type === 'action_finished' || r.type === 'dispatched')) this.refreshLearning();
    }
    const before = this.state.runState;
    this.state = reduceRun(this.state, msg);
    if (this.state.runState !== before && ENDED.includes(this.state.runState)) this.runEnded();
    for (const r of this.state.running) if (!this.seenAt.has(r.request_id)) this.seenAt.set(r.request_id, Date.now() / 1000);
    if (this.state.gap) {
      this.gapSince ??= performance.now();
      if (performance.now() - this.gapSince > GAP_RESYNC_MS) this.resync();
    } else this.gapSince = null;
    this.scheduleRender();
  }

  /** The scene's caption follows the record that moved the robot. */
  caption(r) {
    this.captionSeq = r.seq;
    const bar = this.timeline.model.byRequest.get(r.request_id);
    const action = r.action ?? bar?.action ?? r.place ?? '?';
    const text = r.type === 'action_started' ? `moving: ${action} [${r.request_id}]` : `${action}: ${r.status} [${r.request_id}]`;
    this.viserCaption.textContent = `#${r.seq} ${text}`;
    this.viserCaption.dataset.request = r.request_id;
    this.viserCaption.dataset.seq = String(r.seq);
  }

  /** The run ended: its dialog closes, the lists and the learning catch up, its replay is offered. */
  runEnded() {
    this.closeTokenDialog();
    this.refreshRuns();
    this.refreshLearning(true);
    if (this.state.runState !== 'interrupted') this.replay.open(this.runId, this.state.lastSeq);
    if (this.seriesRunning()) this.pollSeries();
    this.stateChanged();
  }

  /** A gap that does not fill by itself (a lost message): fetch the missing records over REST. */
  async resync() {
    this.gapSince = performance.now();
    const runId = this.runId;
    try {
      const recs = await this.app.api.records(runId, this.state.lastSeq);
      if (this.runId !== runId) return; // another run is shown now
      this.onMessage({ type: 'records', records: recs });
    } catch (err) {
      this.app.messages.notify(err);
    }
  }

  scheduleRender() {
    if (this.frame !== null) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = null;
      this.render();
    });
  }

  /** Seconds a primitive action has been running: from its task server's start time (server wall clock) when known, else since the browser first saw it. */
  elapsed(action) {
    const now = Date.now() / 1000;
    if (typeof action.started_at === 'number' && action.started_at > 1e9) return Math.max(0, now + this.serverOffset - action.started_at);
    const seen = this.seenAt.get(action.request_id);
    return seen === undefined ? null : Math.max(0, now - seen);
  }

  /** The learned estimates and selection probabilities of the net's primitive tasks (eqs. 8-10), at most once a second. */
  async refreshLearning(force = false) {
    const docs = this.app.documents;
    if (!docs.server || docs.netId === null) return;
    const now = performance.now();
    if (!force && now - this.learnedAt < LEARNING_REFRESH_MS) {
      if (!this.learnTimer) this.learnTimer = setTimeout(() => { this.learnTimer = null; this.refreshLearning(true); }, LEARNING_REFRESH_MS);
      return;
    }
    this.learnedAt = now;
    const netId = docs.netId;
    try {
      const learned = await this.app.api.learning(netId);
      if (docs.netId !== netId) return;
      this.learned = learned;
      const curves = await Promise.all(Object.keys(learned.tasks ?? {}).map((t) => this.app.api.learningCurve(netId, t).catch(() => null)));
      if (docs.netId !== netId) return;
      this.curves = Object.fromEntries(curves.filter(Boolean).map((c) => [c.task, c]));
      this.scheduleRender();
    } catch {
      this.learned = null; // a net without primitive tasks, or an older service
    }
  }

  render() {
    const app = this.app;
    if (this.runId === null) return;
    const s = this.state;
    const r = app.renderer;
    r.patchMarking(this.replayMarking ?? s.marking);
    const live = !ENDED.includes(s.runState);
    const runNow = live && this.lastRecordAt ? this.timeline.model.end + (performance.now() - this.lastRecordAt) / 1000 : null;
    this.timeline.render(runNow);
    r.markSet('enabled', s.enabled);
    r.markSet('breakpoint', s.breakpoints);
    r.markSet('running', s.running.map((x) => x.place));
    if (s.fired.length) {
      r.flash([...new Set(s.fired)]);
      this.state = reduceRun(this.state, { type: 'consumed_fired' });
    }
    const badges = {};
    for (const x of s.running) {
      const e = this.elapsed(x);
      badges[x.place] = `${x.action}${x.server ? ` @ ${x.server}` : ''}${e !== null ? ` ${e.toFixed(1)} s` : ''}${x.status !== 'running' ? ` (${x.status})` : ''}`;
    }
    r.setBadges(badges);
    // Touch the side panel only where something changed: every write there relayouts it.
    // Step mode (a net without a step place): held, N granted firings to come.
    const stepText = s.stepping ? ` (stepping, ${s.stepPending} pending)` : '';
    const stateText = `${this.runId ?? ''} · ${s.runState ?? 'unknown'}${stepText} · seq ${s.lastSeq}`;
    if (this.runState.textContent !== stateText) this.runState.textContent = stateText;
    if (this.runState.dataset.state !== (s.runState ?? '')) {
      this.runState.dataset.state = s.runState ?? '';
      // The panel's run controls (token buttons) depend on the run's state.
      if (app.selected.size) app.properties.render();
    }
    const stepping = s.stepping ? String(s.stepPending) : '';
    if ((this.runState.dataset.stepping ?? '') !== stepping) {
      if (stepping) this.runState.dataset.stepping = stepping;
      else delete this.runState.dataset.stepping;
    }
    const runningKey = s.running.map((x) => `${x.request_id}:${badges[x.place]}`).join('|');
    if (runningKey !== this.runningKey) {
      this.runningKey = runningKey;
      this.runningList.replaceChildren(...s.running.map((x) => h('li', { 'data-request': x.request_id }, `${x.place}: ${badges[x.place]}`)));
    }
    this.renderLearning();
    // "In this run: N token(s)" of a selected place follows the marking.
    const sel = [...app.selected.ids];
    const tokensKey = sel.map((id) => `${id}:${s.marking[id] ?? 0}`).join('|');
    if (tokensKey !== this.tokensKey) {
      this.tokensKey = tokensKey;
      if (sel.length) app.properties.render();
    }
    const now = performance.now();
    if (now - (this.logAt ?? 0) >= LOG_REFRESH_MS) {
      this.logAt = now;
      this.renderLog();
    } else if (!this.logTimer) {
      this.logTimer = setTimeout(() => {
        this.logTimer = null;
        this.scheduleRender();
      }, LOG_REFRESH_MS);
    }
    this.stateChanged();
  }

  /** The learning view: a table per task (with the last selection and why) and its curve. */
  renderLearning() {
    const key = [this.learned, this.curves, ...Object.values(this.lastDispatch)]; // records by identity: another run's may have the same seq
    if (this.learnedKey && key.length === this.learnedKey.length && key.every((x, i) => x === this.learnedKey[i])) return;
    this.learnedKey = key;
    const tasks = Object.entries(this.learned?.tasks ?? {});
    this.learnedBox.replaceChildren(...tasks.map(([p, t]) => taskTable(p, t, this.lastDispatch[p] ?? null)));
    this.learnedNote.hidden = !tasks.length;
    this.curveBox.replaceChildren(...tasks.filter(([p]) => this.curves[p]).map(([p]) => curveChart(this.curves[p])));
  }

  /** The record log, newest first (prepending needs no scrolling, hence no forced layout per frame). */
  renderLog() {
    const log = this.state.log;
    const last = log.length ? log[log.length - 1].seq : -1;
    if (last === this.renderedLast && log.length === this.renderedCount) return;
    const line = (rec) => h('li', { 'data-seq': rec.seq, 'data-type': rec.type, class: `rec rec-${rec.type}` }, h('span', { class: 'seq' }, `#${rec.seq}`), ' ', describeRecord(rec));
    const appendOnly = log.length >= this.renderedCount && log.length - this.renderedCount <= LOG_DOM_LIMIT && (this.renderedCount === 0 || log[this.renderedCount - 1]?.seq === this.renderedLast);
    const fresh = appendOnly ? log.slice(this.renderedCount) : log.slice(-LOG_DOM_LIMIT);
    const frag = document.createDocumentFragment();
    for (let i = fresh.length - 1; i >= 0; i -= 1) frag.appendChild(line(fresh[i]));
    if (appendOnly) this.log.prepend(frag);
    else this.log.replaceChildren(frag);
    while (this.log.children.length > LOG_DOM_LIMIT) this.log.lastChild.remove();
    this.renderedLast = last;
    this.renderedCount = log.length;
  }

  /** After a full redraw of the canvas, put the run's decoration back. */
  redecorate() {
    if (this.runId === null) return;
    this.app.renderer.tokens.clear();
    this.app.renderer.setMarking(this.state.marking);
    this.scheduleRender();
  }

  // ---- operator control ------------------------------------------------

  click(hit) {
    const app = this.app;
    if (hit.type === 'place' || hit.type === 'transition') app.selected.select([hit.id]);
    else app.selected.select([]);
    if (hit.type === 'place' && findPlace(app.doc, hit.id)?.role === 'control') this.tokenDialog(hit.id);
  }

  /** Whether the service takes a token change now (it needs a running or paused run: docs/execution.md). */
  acceptsTokens() {
    return ['running', 'paused'].includes(this.state.runState);
  }

  async tokenDialog(place, delta = null) {
    if (!this.runId) return;
    // Say so at once rather than after a reason was typed and the service refused.
    if (!this.acceptsTokens()) {
      this.app.messages.notify(`run ${this.runId} is ${this.state.runState ?? 'not started'}: tokens change only while a run is running or paused (Editor, then Run, starts a new one)`, 'info');
      return;
    }
    const n = this.state.marking[place] ?? 0;
    const body = h(
      'div',
      {},
      h('p', {}, `Control place ${place} holds ${n} token(s).`),
      h('label', {}, 'Reason ', h('input', { name: 'reason', testid: 'token-reason', required: true, placeholder: 'why (goes into the log)' })),
    );
    const buttons = [{ label: 'Cancel', value: 'cancel' }];
    if (delta !== 1) buttons.push({ label: 'Remove a token', value: '-1', testid: 'btn-token-remove' });
    if (delta !== -1) buttons.push({ label: 'Insert a token', value: '1', testid: 'btn-token-insert', primary: true });
    const res = await modal(`Operator: tokens of ${place}`, body, buttons, 'token-dialog');
    if (!res) return;
    try {
      await this.app.api.changeTokens(this.runId, place, Number(res.value), res.fields.reason || 'operator');
    } catch (err) {
      this.app.messages.notify(err);
    }
  }

  async setBreakpoint(element, enabled) {
    try {
      await this.app.api.breakpoint(this.runId, element, enabled);
      const bps = new Set(this.state.breakpoints);
      if (enabled) bps.add(element);
      else bps.delete(element);
      this.state = reduceRun(this.state, { type: 'status', breakpoints: [...bps] });
      this.scheduleRender();
    } catch (err) {
      this.app.messages.notify(err);
    }
  }

  breakpointRow(id) {
    return h(
      'label',
      { class: 'row' },
      h('span', { class: 'row-label' }, 'Breakpoint'),
      h('input', { type: 'checkbox', testid: 'prop-breakpoint', checked: this.state.breakpoints.includes(id), onchange: (e) => this.setBreakpoint(id, e.target.checked) }),
    );
  }

  placeControls(p) {
    const n = this.state.marking[p.id] ?? 0;
    return h(
      'div',
      { class: 'run-controls' },
      h('h4', {}, 'In this run'),
      h('p', { testid: 'run-tokens' }, `${n} token(s)`),
      p.role === 'control'
        ? [
            h('button', { type: 'button', testid: 'prop-token-insert', disabled: !this.acceptsTokens(), onclick: () => this.tokenDialog(p.id, 1) }, 'insert a token…'),
            h('button', { type: 'button', testid: 'prop-token-remove', disabled: !this.acceptsTokens(), onclick: () => this.tokenDialog(p.id, -1) }, 'remove a token…'),
          ]
        : null,
      this.breakpointRow(p.id),
    );
  }

  transitionControls(t) {
    return h('div', { class: 'run-controls' }, h('h4', {}, 'In this run'), h('p', {}, this.state.enabled.includes(t.id) ? 'enabled' : 'not enabled'), this.breakpointRow(t.id));
  }

  learnedFor(place) {
    const t = this.learned?.tasks?.[place];
    return t ? Object.fromEntries(t.actions.map((a) => [a.name, a.probability])) : null;
  }

  /**
   * The viser 3D scene of the robot beside the net, embedded with a
   * link to open it in a tab of its own. Without a url the service is asked
   * (GET /api/health): on opening the editor, and on attaching a run when the
   * robot was not up yet. The same url keeps its frame (no reload, no lost
   * camera); "enlarge" widens the side panel and heightens the frame.
   */
  showViser(url) {
    if (!url) {
      this.app.api.health().then(
        (health) => health?.viser_url && this.showViser(health.viser_url),
        () => {}, // no service (a static page): no scene
      );
      return;
    }
    if (this.viser.dataset.url === url) return;
    this.viser.dataset.url = url;
    // First in the monitor: the lists below it grow during a run and would push it down.
    if (this.root.firstChild !== this.viser) this.root.prepend(this.viser);
    const enlarge = h('button', { type: 'button', testid: 'viser-enlarge', 'aria-pressed': 'false', title: 'a larger scene beside the net' }, 'enlarge');
    enlarge.addEventListener('click', () => {
      const large = this.viser.classList.toggle('large');
      // A class on <main> rather than main:has(.viser.large): a :has() rule makes every insertion under <main> (a token dot, a history line) restyle it.
      this.viser.closest('main')?.classList.toggle('viser-large', large);
      enlarge.setAttribute('aria-pressed', String(large));
      enlarge.textContent = large ? 'shrink' : 'enlarge';
      if (large) this.viser.scrollIntoView({ block: 'nearest' }); // the taller frame in view
    });
    const frame = h('iframe', { src: url, title: 'robot scene', class: 'viser-frame', testid: 'viser-frame', loading: 'lazy' });
    const view = h('div', { class: 'viser-view' }, frame);
    this.viser.replaceChildren(
      h('div', { class: 'viser-bar' }, h('h4', {}, '3D scene'), h('a', { href: url, target: '_blank', rel: 'noopener', testid: 'viser-link' }, 'open in a new tab'), enlarge),
      view,
      this.viserCaption,
    );
    fitViserFrame(view, frame);
    this.viserResize?.disconnect();
    this.viserResize = new ResizeObserver(() => fitViserFrame(view, frame));
    this.viserResize.observe(view);
  }
}

/**
 * The viewer's gesture on the canvas: a click (not a drag) on a node selects
 * it, and on a control place opens the operator's token dialog.
 */
export class RunGestures extends NodeClicks {
  static id = 'runGestures';

  clicked(hit) {
    this.core.monitor.click(hit);
  }
}

/**
 * viser lays itself out for phones below 576 px of width: its control panel
 * becomes a bottom sheet over the scene. The side panel is narrower than
 * that, so the frame is laid out at least VISER_LAYOUT_WIDTH wide (the
 * desktop layout, its panel folded by the driver) and scaled down to fit;
 * pointer input follows the transform, so the scene stays interactive.
 */
const VISER_LAYOUT_WIDTH = 720;

function fitViserFrame(view, frame) {
  const w = view.clientWidth;
  const hgt = view.clientHeight;
  if (!w || !hgt) return;
  const scale = Math.min(1, w / VISER_LAYOUT_WIDTH);
  frame.style.width = `${w / scale}px`;
  frame.style.height = `${hgt / scale}px`;
  frame.style.transform = scale < 1 ? `scale(${scale})` : '';
  frame.dataset.scale = String(scale);
}
