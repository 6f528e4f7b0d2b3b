// The learning view of the monitor (paper III.C, eqs. 8-10): per primitive
// task and alternative action the trials, errors, R̂ with its 95 % interval,
// Ĵ = 1 - R̂ + ρC and p, with the action of the last selection marked and
// why it was chosen; and a learning curve per task (p and R̂ of each action
// at every selection across the runs, a mark where each run starts).
//
// Wording matters here: p is eq. (9)'s running average of λ (eq. 10's
// winner), what the learner currently believes best; the action that runs
// is drawn from q = (1 - ε) p + ε / k, so an exploration draw can run an
// action whose p is 0. Every dispatch record says which kind of draw it was.

import { wilsonInterval } from '../core/timeline.js';
import { h } from '../editor/dom.js';

const NS = 'http://www.w3.org/2000/svg';
const COLOURS = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b'];
const CURVE_W = 340;
const CURVE_H = 120;

export const LEARNING_NOTE =
  'p is what eq. (9) converges to: the running share of selections in which the action had the least Ĵ (eq. 10); ' +
  'an untried action counts as R̂ = 1, so it leads until it is tried. The action that runs is drawn from ' +
  'q = (1 − ε)·p + ε/k: with probability ε an exploration draw (uniform), else a draw from p. ' +
  '"last" marks the action of the newest selection and says which kind of draw it was.';

const fmt = (x, d = 3) => (typeof x === 'number' && Number.isFinite(x) ? x.toFixed(d) : '–');

/**
 * The table of one task. `last` is the newest dispatch record of the task
 * (with its `selection`), or null.
 */
export function taskTable(place, task, last) {
  const rows = (task.actions ?? []).map((a) => {
    const successes = Math.round(a.estimate * a.trials);
    const ci = wilsonInterval(successes, a.trials);
    const isLast = last?.action === a.name;
    return h(
      'tr',
      { 'data-action': a.name, 'data-trials': a.trials, 'data-errors': a.errors, 'data-p': a.probability, class: isLast ? 'last' : null },
      h('td', {}, a.name, task.best === a.name ? ' ★' : ''),
      h('td', {}, String(a.trials)),
      h('td', {}, String(a.errors)),
      h('td', { title: ci ? `95 % Wilson interval of ${successes}/${a.trials}` : 'untried: the optimistic prior R̂ = 1' }, fmt(a.estimate), h('small', {}, ci ? ` [${fmt(ci[0], 2)}, ${fmt(ci[1], 2)}]` : ' (prior)')),
      h('td', {}, fmt(a.J_hat)),
      h('td', {}, fmt(a.probability)),
      h('td', {}, isLast ? 'last' : ''),
    );
  });
  const why = last?.selection
    ? h('p', { class: 'why', testid: 'learned-why', 'data-draw': last.selection.draw, 'data-action': last.action }, `last selection: ${last.action} (#${last.seq}): ${last.selection.reason}`)
    : h('p', { class: 'why', testid: 'learned-why' }, 'no selection in this run yet');
  return h(
    'div',
    { class: 'learned-task', 'data-task': place, 'data-steps': task.steps },
    h('strong', {}, place),
    ` ${task.steps} steps, p favours ${task.best ?? '?'}`,
    h('table', { class: 'learned-table' }, h('tr', {}, ...['action', 'trials', 'errors', 'R̂ [95 %]', 'Ĵ', 'p', ''].map((x) => h('th', {}, x))), ...rows),
    why,
  );
}

function svg(tag, attrs = {}) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) el.setAttribute(k, String(v));
  return el;
}

/** The learning curve of one task: p (solid) and R̂ (dashed) per action against the selection index. */
export function curveChart(curve) {
  const pts = curve.points ?? [];
  const chart = svg('svg', { class: 'chart learning-curve', 'data-testid': 'learning-curve', 'data-task': curve.task, 'data-points': pts.length, 'data-runs': (curve.run_starts ?? []).length, width: CURVE_W, height: CURVE_H, viewBox: `0 0 ${CURVE_W} ${CURVE_H}` });
  const left = 28;
  const top = 6;
  const w = CURVE_W - left - 4;
  const hh = CURVE_H - top - 18;
  const x = (i) => left + (pts.length > 1 ? (i / (pts.length - 1)) * w : 0);
  const y = (v) => top + (1 - v) * hh;
  chart.append(svg('line', { x1: left, y1: y(0), x2: left + w, y2: y(0), class: 'axis' }), svg('line', { x1: left, y1: y(0), x2: left, y2: y(1), class: 'axis' }));
  for (const [v, label] of [[0, '0'], [1, '1']]) {
    const t = svg('text', { x: left - 4, y: y(v) + 4, 'text-anchor': 'end', class: 'tick' });
    t.textContent = label;
    chart.append(t);
  }
  const xl = svg('text', { x: left + w, y: CURVE_H - 4, 'text-anchor': 'end', class: 'tick' });
  xl.textContent = `selections (${pts.length}), | = a run starts`;
  chart.append(xl);
  for (const s of curve.run_starts ?? []) chart.append(svg('line', { x1: x(s.point), y1: y(0), x2: x(s.point), y2: y(1), class: 'run-start', 'data-run': s.run_id }));
  const names = pts.length ? Object.keys(pts[0].probabilities) : [];
  names.forEach((name, k) => {
    const colour = COLOURS[k % COLOURS.length];
    const line = (key, dash) =>
      svg('polyline', { points: pts.map((p, i) => `${x(i).toFixed(1)},${y(p[key][name] ?? 0).toFixed(1)}`).join(' '), fill: 'none', stroke: colour, 'stroke-dasharray': dash, 'data-action': name, 'data-series': key });
    chart.append(line('probabilities', null), line('estimates', '3 2'));
    const t = svg('text', { x: left + 4, y: top + 10 + k * 11, fill: colour, class: 'legend' });
    t.textContent = `${name} p — R̂ - -`;
    chart.append(t);
  });
  return chart;
}
