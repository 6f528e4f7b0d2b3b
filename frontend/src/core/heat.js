// Heat levels of a conformance result (token-based replay, van der Aalst,
// Process Mining, 2016, sec. 8.2) for the canvas: a place is as hot as the
// tokens replay found missing there plus those left there; a transition as
// hot as the firings logged while it was not enabled. Levels 1..LEVELS are
// shares of the hottest element, so the worst place is always level LEVELS.

export const LEVELS = 4;

/**
 * @param {{missing_by_place?: Object<string, number>, remaining_by_place?: Object<string, number>,
 *          failing_transitions?: Object<string, number>}} result
 * @returns {Map<string, number>} element id -> level 1..LEVELS (absent: no failure there)
 */
export function heatLevels(result, levels = LEVELS) {
  const count = new Map();
  const add = (table) => {
    for (const [id, n] of Object.entries(table ?? {})) if (n > 0) count.set(id, (count.get(id) ?? 0) + n);
  };
  add(result.missing_by_place);
  add(result.remaining_by_place);
  add(result.failing_transitions);
  const top = Math.max(0, ...count.values());
  const out = new Map();
  for (const [id, n] of count) out.set(id, Math.max(1, Math.ceil((levels * n) / top)));
  return out;
}
