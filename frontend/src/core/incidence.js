// Pre and Post of the transitions of a net document, from its normal arcs
// (Murata 1989, section II: the incidence matrix C = Post - Pre; inhibitor
// arcs move no tokens and are not part of it). One helper for the monitor's
// reducer, the witness replay and the token game. DOM-free.

/**
 * Pre and Post of every transition, as {transition: {pre: {place: w}, post: {place: w}}}.
 *
 * @example
 * // t1 takes 2 from p1 and puts 1 in p2:
 * // incidenceOf(doc).t1 -> {pre: {p1: 2}, post: {p2: 1}}
 */
export function incidenceOf(doc) {
  const inc = {};
  for (const t of doc.net.transitions) inc[t.id] = { pre: {}, post: {} };
  for (const a of doc.net.arcs) {
    if (a.kind !== 'normal') continue;
    if (inc[a.target]) inc[a.target].pre[a.source] = (inc[a.target].pre[a.source] ?? 0) + a.weight;
    if (inc[a.source]) inc[a.source].post[a.target] = (inc[a.source].post[a.target] ?? 0) + a.weight;
  }
  return inc;
}
