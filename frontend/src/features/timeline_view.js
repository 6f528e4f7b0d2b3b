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
    this.svg = svg('svg', { class: 'timeline', 'data-testid': 'run-timeline', width: WIDTH, height: AXIS_H + LANE_H, viewBox: `0 0 ${WIDTH} ${AXIS_H + LANE_H}` });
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
    for (const bar of m.take()) this.drawBar(bar);
    while (this.marksDrawn < m.marks.length) {
      const mk = m.marks[this.marksDrawn++];
      const y = this.laneRows.get(OPERATOR_LANE) ?? 0;
      this.marksG.append(svg('rect', { x: mk.t, y: y + 2, width: 0.0001, height: LANE_H - 4, class: `tl-mark tl-${mk.kind}`, 'data-kind': mk.kind, 'data-seq': mk.seq }));
    }
    const end = Math.max(m.end, now ?? 0, 0.001);
    const open = m.open();
    for (const bar of open) this.rects.get(bar.id)?.setAttribute('width', String(Math.max(0, end - bar.start)));
    if (end !== this.shownEnd) {
      this.shownEnd = end;
      // One attribute: bars are in seconds; the nested svg maps [0, end] onto the plot's width.
      this.plot.setAttribute('viewBox', `0 0 ${end} ${Math.max(1, m.lanes.length) * LANE_H}`);
      // Marks keep a visible width whatever the scale.
      const px = end / (WIDTH - LABEL_W);
      for (const r of this.marksG.children) r.setAttribute('width', String(2 * px));
      this.axis.textContent = `${end.toFixed(1)} s`;
    }
    this.svg.dataset.bars = String(m.bars.length);
    this.svg.dataset.running = String(open.length);
  }

  layoutLanes() {
    const m = this.model;
    this.shownLanes = m.lanes.length;
    const height = AXIS_H + m.lanes.length * LANE_H;
    this.svg.setAttribute('height', String(height));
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

  drawBar(bar) {
    let rect = this.rects.get(bar.id);
    if (!rect) {
      rect = svg('rect', { class: 'tl-bar', 'data-id': bar.id, 'data-action': bar.action, 'data-place': bar.place, 'data-lane': bar.lane });
      const title = svg('title');
      title.textContent = `${bar.action} (${bar.place}) on ${bar.lane}`;
      rect.append(title);
      this.rects.set(bar.id, rect);
      this.bars.append(rect);
    }
    this.placeBar(bar, rect);
    rect.dataset.outcome = bar.outcome;
  }

  placeBar(bar, rect) {
    if (!rect) return;
    rect.setAttribute('x', String(bar.start));
    rect.setAttribute('y', String((this.laneRows.get(bar.lane) ?? 0) + 3));
    rect.setAttribute('height', String(LANE_H - 6));
    rect.setAttribute('width', String(Math.max(0, (bar.end ?? this.model.end) - bar.start)));
  }
}
