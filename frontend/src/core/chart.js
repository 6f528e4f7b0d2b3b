// Axis arithmetic for the SVG charts (reliability and completion-time
// distribution, learning curves): "nice" tick steps of 1, 2 or 5 times a
// power of ten (Heckbert 1990, "Nice numbers for graph labels", Graphics
// Gems I), linear scales and polyline paths. DOM-free: the chart view turns
// these into SVG elements.

/** A nice number near x: rounded (round=true) or the next one up. */
export function niceNumber(x, round) {
  const exp = Math.floor(Math.log10(x));
  const f = x / 10 ** exp;
  let nf;
  if (round) nf = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
  else nf = f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10;
  return nf * 10 ** exp;
}

/** Ticks covering [min, max] with about `count` labels: {min, max, step, ticks}. */
export function niceTicks(min, max, count = 5) {
  if (!(Number.isFinite(min) && Number.isFinite(max))) throw new Error('niceTicks needs finite bounds');
  if (max < min) [min, max] = [max, min];
  if (max === min) {
    const pad = min === 0 ? 1 : Math.abs(min) * 0.1;
    min -= pad;
    max += pad;
  }
  const range = niceNumber(max - min, false);
  const step = niceNumber(range / Math.max(1, count - 1), true);
  const lo = Math.floor(min / step) * step;
  const hi = Math.ceil(max / step) * step;
  const ticks = [];
  const digits = Math.max(0, -Math.floor(Math.log10(step)));
  for (let v = lo; v <= hi + step / 2; v += step) ticks.push(Number(v.toFixed(digits)));
  return { min: lo, max: hi, step, ticks };
}

/** A linear map from [d0, d1] onto [r0, r1]. */
export function linearScale(d0, d1, r0, r1) {
  const k = d1 === d0 ? 0 : (r1 - r0) / (d1 - d0);
  return (v) => r0 + (v - d0) * k;
}

/** SVG path data "M x y L x y ..." of points through the scales. */
export function linePath(points, sx, sy) {
  return points.map((p, i) => `${i ? 'L' : 'M'}${sx(p.x).toFixed(2)} ${sy(p.y).toFixed(2)}`).join(' ');
}

/** The layout of a chart: plot area inside width x height after the margins, the scales and ticks. */
export function chartFrame(series, { width = 420, height = 240, margin = { l: 52, r: 12, t: 12, b: 40 }, yMin = null, yMax = null } = {}) {
  const xs = series.flatMap((s) => s.points.map((p) => p.x));
  const ys = series.flatMap((s) => s.points.map((p) => p.y));
  const xt = niceTicks(xs.length ? Math.min(...xs) : 0, xs.length ? Math.max(...xs) : 1);
  const yt = niceTicks(yMin ?? (ys.length ? Math.min(...ys) : 0), yMax ?? (ys.length ? Math.max(...ys) : 1));
  const sx = linearScale(xt.min, xt.max, margin.l, width - margin.r);
  const sy = linearScale(yt.min, yt.max, height - margin.b, margin.t);
  return { width, height, margin, xt, yt, sx, sy };
}

/**
 * Legend entries (a swatch and a name) flowed left to right in rows between
 * `left` and `right`: an entry that would pass `right` starts a new row, a
 * name wider than a whole row is cut with an ellipsis. `measure(text)` gives
 * a name's width in px (the chart view measures the real font); without it
 * the width is `charWidth` px a character.
 * @returns {{items: Array<{x: number, row: number, text: string}>, rows: number}}
 */
export function legendLayout(names, { left, right, charWidth = 6.2, swatch = 14, gap = 12, measure = null } = {}) {
  const width = measure ?? ((text) => text.length * charWidth);
  const room = right - left - swatch;
  const items = [];
  let x = left;
  let row = 0;
  for (const name of names) {
    let text = name;
    while (text.length > 1 && width(text) > room) text = `${text.slice(0, text.endsWith('…') ? -2 : -1)}…`;
    const w = swatch + width(text);
    if (x > left && x + w > right) {
      row += 1;
      x = left;
    }
    items.push({ x, row, text, width: w });
    x += w + gap;
  }
  return { items, rows: items.length ? row + 1 : 0 };
}
