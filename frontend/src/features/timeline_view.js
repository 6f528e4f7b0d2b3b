// The run timeline drawn: a Gantt chart (SVG) of core/timeline.js's model,
// one lane per task server and one for the operator, one bar per primitive
// action (data-action, data-outcome) from dispatch to finish, coloured by
// outcome, operator records as marks. Drawing is incremental, so a live run
// at 200 records/s costs a few DOM writes per frame: bars are drawn in
// seconds inside one group scaled to the panel's width (one attribute per
// frame when the run grows), new bars are appended, and only the bars still
// running are widened. A click on a bar names it and lists its records.

import { OPERATOR_LANE, TimelineModel } from '../core/timeline.js';
import { h } from '../editor/dom.js';

const NS = 'http://www.w3.org/2000/svg';
const LANE_H = 18;
const LABEL_W = 64;
const WIDTH = 340;
const AXIS_H = 14;

function svg(tag, attrs = {}) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) el.setAttribute(k, String(v));
  return el;
}

export class TimelineView {
  /**
   * @param {{onBar: (bar: object, model: TimelineModel) => void}} o what a click on a bar does
   */
  constructor({ onBar }) {
    this.onBar = onBar;
    this.svg = svg('svg', { class: 'timeline', 'data-testid': 'run-timeline', width: WIDTH, height: AXIS_H + LANE_H, viewBox: `0 0 ${WIDTH} ${AXIS_H + LANE_H}`, style: `width: ${WIDTH}px; height: ${AXIS_H + LANE_H}px` });
    this.details = h('div', { class: 'timeline-details', testid: 'timeline-records' });
    this.el = h('div', { class: 'timeline-box' }, this.svg, this.details);
    this.svg.addEventListener('click', (e) => {
      const id = e.target?.dataset?.id;
      const bar = id && this.model.byRequest.get(id);
      if (bar) this.onBar(bar, this.model);
    });
    this.reset();
  }

  reset() {
    this.model = new TimelineModel();
    this.rects = new Map(); // request id -> rect
    this.laneRows = new Map(); // lane -> y
    this.svg.replaceChildren();
    this.labels = svg('g', { class: 'tl-labels' });
    this.plot = svg('svg', { x: LABEL_W, y: AXIS_H, width: WIDTH - LABEL_W, height: LANE_H, preserveAspectRatio: 'none', viewBox: `0 0 1 1` });
    this.bars = svg('g', { class: 'tl-bars' });
    this.marksG = svg('g', { class: 'tl-marks' });
    this.plot.append(this.bars, this.marksG);
    this.axis = svg('text', { x: WIDTH - 2, y: 10, 'text-anchor': 'end', class: 'tl-axis' });
    this.svg.append(this.labels, this.plot, this.axis);
    this.marksDrawn = 0;
    this.shownEnd = -1;
    this.shownLanes = 0;
    this.details.replaceChildren();
    this.svg.dataset.bars = '0';
  }

  add(records) {
    this.model.add(records);
  }

  /** Draw what changed; `now` (run seconds) is where running bars end. */
  render(now = null) {
    const m = this.model;
    if (m.lanes.length !== this.shownLanes) this.layoutLanes();
    const changed = m.take();
    const fresh = [];
    for (const bar of changed) {
      const rect = this.rects.get(bar.id);
      if (rect) {
        rect.setAttribute('width', String(Math.max(0, (bar.end ?? m.end) - bar.start)));
        rect.dataset.outcome = bar.outcome;
      } else if (!fresh.includes(bar)) fresh.push(bar);
    }
    // New bars in one parse (a 10,000-record run is ~5,000 bars).
    if (fresh.length) {
      this.bars.insertAdjacentHTML('beforeend', fresh.map((b) => this.barHtml(b)).join(''));
      const made = this.bars.children;
      for (let i = made.length - fresh.length, k = 0; i < made.length; i += 1, k += 1) this.rects.set(fresh[k].id, made[i]);
    }
    if (this.marksDrawn < m.marks.length) {
      const y = (this.laneRows.get(OPERATOR_LANE) ?? 0) + 2;
      const html = m.marks.slice(this.marksDrawn).map((mk) => `<rect x="${mk.t}" y="${y}" width="${this.markWidth ?? 0}" height="${LANE_H - 4}" class="tl-mark tl-${mk.kind}" data-kind="${mk.kind}" data-seq="${mk.seq}"></rect>`);
      this.marksG.insertAdjacentHTML('beforeend', html.join(''));
      this.marksDrawn = m.marks.length;
    }
    const end = Math.max(m.end, now ?? 0, 0.001);
    const open = m.open();
    for (const bar of open) this.rects.get(bar.id)?.setAttribute('width', String(Math.max(0, end - bar.start)));
    // Rescale only when the axis grew by a visible step: every rescale restyles each mark.
    if (end > this.shownEnd || end < this.shownEnd / 1.5) {
      this.shownEnd = end * 1.05; // a little room: the next rescales come seldom
      // One attribute: bars are in seconds; the nested svg maps [0, end] onto the plot's width.
      this.plot.setAttribute('viewBox', `0 0 ${this.shownEnd} ${Math.max(1, m.lanes.length) * LANE_H}`);
      // Marks keep a visible width whatever the scale.
      this.markWidth = (2 * this.shownEnd) / (WIDTH - LABEL_W);
      for (const r of this.marksG.children) r.setAttribute('width', String(this.markWidth));
      this.axis.textContent = `${this.shownEnd.toFixed(1)} s`;
    }
    const bars = String(m.bars.length);
    if (this.svg.dataset.bars !== bars) this.svg.dataset.bars = bars;
    if (this.svg.dataset.running !== String(open.length)) this.svg.dataset.running = String(open.length);
  }

  barHtml(bar) {
    const esc = (x) => String(x).replace(/[&<>"]/g, (c) => `&#${c.charCodeAt(0)};`);
    const y = (this.laneRows.get(bar.lane) ?? 0) + 3;
    const w = Math.max(0, (bar.end ?? this.model.end) - bar.start);
    return `<rect class="tl-bar" data-id="${esc(bar.id)}" data-action="${esc(bar.action)}" data-place="${esc(bar.place)}" data-lane="${esc(bar.lane)}" data-outcome="${esc(bar.outcome)}" x="${bar.start}" y="${y}" height="${LANE_H - 6}" width="${w}"></rect>`;
  }

  layoutLanes() {
    const m = this.model;
    this.shownLanes = m.lanes.length;
    const height = AXIS_H + m.lanes.length * LANE_H;
    this.svg.setAttribute('height', String(height));
    this.svg.style.height = `${height}px`; // contain: strict sizes by style, not content
    this.svg.setAttribute('viewBox', `0 0 ${WIDTH} ${height}`);
    this.plot.setAttribute('height', String(m.lanes.length * LANE_H));
    this.labels.replaceChildren();
    m.lanes.forEach((lane, i) => {
      this.laneRows.set(lane, i * LANE_H);
      const t = svg('text', { x: 2, y: AXIS_H + i * LANE_H + 13, class: 'tl-lane', 'data-lane': lane });
      t.textContent = lane;
      this.labels.append(t);
    });
    for (const bar of m.bars) this.placeBar(bar, this.rects.get(bar.id));
    this.shownEnd = -1;
  }

  placeBar(bar, rect) {
    if (!rect) return;
    rect.setAttribute('x', String(bar.start));
    rect.setAttribute('y', String((this.laneRows.get(bar.lane) ?? 0) + 3));
    rect.setAttribute('height', String(LANE_H - 6));
    rect.setAttribute('width', String(Math.max(0, (bar.end ?? this.model.end) - bar.start)));
  }
}
