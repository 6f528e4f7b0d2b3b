// SVG line charts with axes, ticks, axis labels and a legend (reliability,
// completion-time distribution, learning curves). Arithmetic in core/chart.js.

import { chartFrame, legendLayout, linePath } from '../core/chart.js';

const NS = 'http://www.w3.org/2000/svg';
const LEGEND_ROW = 14;
const COLORS = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf', '#8c564b', '#e377c2'];

function s(name, attrs = {}, parent = null, text = null) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== null) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}

/** A measure of text width in `px` px text of the page's font (a detached SVG cannot be measured by layout); null without a 2D canvas. */
export function textWidth(px = 10) {
  const ctx = document.createElement('canvas').getContext?.('2d');
  if (!ctx) return null;
  ctx.font = `${px}px ${getComputedStyle(document.body).fontFamily || 'sans-serif'}`;
  return (text) => ctx.measureText(text).width;
}

/**
 * @param {Array<{name: string, points: Array<{x: number, y: number}>, step?: boolean}>} series
 * @param {{title?: string, xLabel: string, yLabel: string, yMin?: number, yMax?: number, testid?: string}} o
 */
export function lineChart(series, o) {
  const f = chartFrame(series, { yMin: o.yMin ?? null, yMax: o.yMax ?? null });
  // The legend below the plot, in as many rows as the names need.
  const legend = legendLayout(series.map((ser) => ser.name), { left: f.margin.l + 8, right: f.width - f.margin.r, measure: textWidth() });
  const full = f.height + 4 + LEGEND_ROW * Math.max(1, legend.rows);
  const svg = s('svg', { class: 'chart', viewBox: `0 0 ${f.width} ${full}`, width: f.width, height: full, role: 'img' });
  if (o.testid) svg.setAttribute('data-testid', o.testid);
  if (o.title) s('title', {}, svg, o.title);
  const { l, r, t, b } = f.margin;
  const axes = s('g', { class: 'axes' }, svg);
  s('line', { x1: l, y1: f.height - b, x2: f.width - r, y2: f.height - b, class: 'axis' }, axes);
  s('line', { x1: l, y1: t, x2: l, y2: f.height - b, class: 'axis' }, axes);
  for (const v of f.xt.ticks) {
    const x = f.sx(v);
    s('line', { x1: x, y1: f.height - b, x2: x, y2: f.height - b + 4, class: 'tick' }, axes);
    s('text', { x, y: f.height - b + 15, class: 'tick-label', 'text-anchor': 'middle' }, axes, String(v));
  }
  for (const v of f.yt.ticks) {
    const y = f.sy(v);
    s('line', { x1: l - 4, y1: y, x2: l, y2: y, class: 'tick' }, axes);
    s('line', { x1: l, y1: y, x2: f.width - r, y2: y, class: 'gridline' }, axes);
    s('text', { x: l - 6, y: y + 3, class: 'tick-label', 'text-anchor': 'end' }, axes, String(v));
  }
  s('text', { x: (l + f.width - r) / 2, y: f.height - 6, class: 'axis-label', 'text-anchor': 'middle' }, axes, o.xLabel);
  s('text', { x: 12, y: (t + f.height - b) / 2, class: 'axis-label', 'text-anchor': 'middle', transform: `rotate(-90 12 ${(t + f.height - b) / 2})` }, axes, o.yLabel);
  series.forEach((ser, i) => {
    let pts = ser.points;
    if (ser.step) pts = pts.flatMap((p, j) => (j ? [{ x: p.x, y: pts[j - 1].y }, p] : [p]));
    s('path', { d: linePath(pts, f.sx, f.sy), class: 'series', stroke: COLORS[i % COLORS.length], fill: 'none', 'data-series': ser.name }, svg);
    const { x: lx, row, text } = legend.items[i];
    const ly = f.height + 10 + row * LEGEND_ROW;
    s('rect', { x: lx, y: ly - 7, width: 10, height: 3, fill: COLORS[i % COLORS.length] }, svg);
    const label = s('text', { x: lx + 14, y: ly - 3, class: 'legend' }, svg, text);
    if (text !== ser.name) s('title', {}, label, ser.name); // the whole name of a cut one on hover
  });
  return svg;
}
