// Replaying an analysis witness on the canvas. The server found the trace
// (a deadlock trace or a non-reversibility path: transition ids in firing
// order, backend/analysis/properties.py shortest_path) and owns the firing
// rule; the browser only needs the markings along that trace to show them,
// so it applies the state equation m' = m - Pre(., t) + Post(., t) (Murata
// 1989, eq. 6) step by step and reports a step it cannot take rather than
// guessing. DOM-free.

import { incidenceOf } from './incidence.js';
import { initialMarking } from './model.js';

/**
 * Markings m0, m1, ..., mk along the trace.
 *
 * @returns {{markings: Array<Object<string, number>>, error: string|null}}
 *   error names the first step whose preset is not covered (the trace does
 *   not belong to this net, e.g. after an edit).
 */
export function replayTrace(doc, trace, start = null) {
  const inc = incidenceOf(doc);
  let m = { ...(start ?? initialMarking(doc)) };
  const markings = [m];
  for (let i = 0; i < trace.length; i += 1) {
    const t = trace[i];
    const { pre, post } = inc[t] ?? { pre: {}, post: {} };
    const next = { ...m };
    for (const [p, w] of Object.entries(pre)) {
      if ((next[p] ?? 0) < w) return { markings, error: `step ${i + 1}: ${t} needs ${w} token(s) in ${p}` };
      next[p] -= w;
    }
    for (const [p, w] of Object.entries(post)) next[p] = (next[p] ?? 0) + w;
    m = next;
    markings.push(m);
  }
  return { markings, error: null };
}
