// Plane geometry of the canvas: grid snapping, bounding boxes, the view
// transform (zoom about a point, fit), and where an arc meets a node's
// outline. DOM-free.

export const PLACE_RADIUS = 18;
export const TRANSITION_W = 10;
export const TRANSITION_H = 36;
export const GRID = 20;

/** Where a node's label sits when layout.labels has no offset for it: centred below the shape. */
export function labelOffset(kind) {
  return { x: 0, y: kind === 'transition' ? TRANSITION_H / 2 + 14 : kind === 'macro' ? PLACE_RADIUS + 18 : PLACE_RADIUS + 14 };
}

export function snap(value, grid = GRID) {
  return Math.round(value / grid) * grid;
}

export function snapPoint(p, grid = GRID) {
  return { x: snap(p.x, grid), y: snap(p.y, grid) };
}

/** Bounding box {minX, minY, maxX, maxY} of points, or null for none. */
export function bbox(points) {
  let minX = Infinity;
  let minY = Infinity;
  let maxX = -Infinity;
  let maxY = -Infinity;
  for (const p of points) {
    if (p.x < minX) minX = p.x;
    if (p.y < minY) minY = p.y;
    if (p.x > maxX) maxX = p.x;
    if (p.y > maxY) maxY = p.y;
  }
  return minX === Infinity ? null : { minX, minY, maxX, maxY };
}

export function rectFromPoints(a, b) {
  return { minX: Math.min(a.x, b.x), minY: Math.min(a.y, b.y), maxX: Math.max(a.x, b.x), maxY: Math.max(a.y, b.y) };
}

export function inRect(p, r) {
  return p.x >= r.minX && p.x <= r.maxX && p.y >= r.minY && p.y <= r.maxY;
}

/** A view transform: screen = world * k + (x, y). */
export function identityView() {
  return { k: 1, x: 0, y: 0 };
}

export function toWorld(view, sx, sy) {
  return { x: (sx - view.x) / view.k, y: (sy - view.y) / view.k };
}

export function toScreen(view, wx, wy) {
  return { x: wx * view.k + view.x, y: wy * view.k + view.y };
}

export const MIN_ZOOM = 0.05;
export const MAX_ZOOM = 8;

/** Zoom by factor about the screen point (sx, sy), which stays where it is. */
export function zoomAt(view, factor, sx, sy) {
  // The floor is MIN_ZOOM, or the current zoom when Fit went below it for a very large net.
  const k = Math.min(MAX_ZOOM, Math.max(Math.min(MIN_ZOOM, view.k), view.k * factor));
  const w = toWorld(view, sx, sy);
  return { k, x: sx - w.x * k, y: sy - w.y * k };
}

/** The view that shows box inside a width x height viewport with a margin, centred, at most 1:1 zoom by default. */
export function fitView(box, width, height, margin = 40, maxZoom = 1.5) {
  if (!box) return identityView();
  const w = Math.max(box.maxX - box.minX, 1);
  const h = Math.max(box.maxY - box.minY, 1);
  // No MIN_ZOOM floor here: Fit shows the whole net, however large (only a guard against 0).
  const k = Math.max(1e-4, Math.min(maxZoom, (width - 2 * margin) / w, (height - 2 * margin) / h));
  const cx = (box.minX + box.maxX) / 2;
  const cy = (box.minY + box.maxY) / 2;
  return { k, x: width / 2 - cx * k, y: height / 2 - cy * k };
}

/** Where the segment from a node's centre c towards point p leaves the node's outline. */
export function boundaryPoint(kind, c, p) {
  const dx = p.x - c.x;
  const dy = p.y - c.y;
  const len = Math.hypot(dx, dy);
  if (len < 1e-9) return { x: c.x, y: c.y };
  if (kind === 'place') return { x: c.x + (dx / len) * PLACE_RADIUS, y: c.y + (dy / len) * PLACE_RADIUS };
  // Rectangle: scale the direction until it touches a side.
  const hw = TRANSITION_W / 2;
  const hh = TRANSITION_H / 2;
  const s = Math.min(dx !== 0 ? hw / Math.abs(dx) : Infinity, dy !== 0 ? hh / Math.abs(dy) : Infinity);
  return { x: c.x + dx * s, y: c.y + dy * s };
}

/** The polyline of an arc from source outline through waypoints to target outline. */
export function arcPolyline(sourceKind, s, targetKind, t, waypoints = []) {
  const first = waypoints.length ? waypoints[0] : t;
  const last = waypoints.length ? waypoints[waypoints.length - 1] : s;
  return [boundaryPoint(sourceKind, s, first), ...waypoints, boundaryPoint(targetKind, t, last)];
}

/** Squared distance from p to segment ab. */
export function distToSegment2(p, a, b) {
  const vx = b.x - a.x;
  const vy = b.y - a.y;
  const l2 = vx * vx + vy * vy;
  let u = l2 > 0 ? ((p.x - a.x) * vx + (p.y - a.y) * vy) / l2 : 0;
  u = Math.max(0, Math.min(1, u));
  const qx = a.x + u * vx - p.x;
  const qy = a.y + u * vy - p.y;
  return qx * qx + qy * qy;
}

/** Index at which a new waypoint at p belongs among the existing ones (nearest segment). */
export function waypointInsertIndex(points, p) {
  let best = 0;
  let bestD = Infinity;
  for (let i = 0; i + 1 < points.length; i += 1) {
    const d = distToSegment2(p, points[i], points[i + 1]);
    if (d < bestD) {
      bestD = d;
      best = i;
    }
  }
  return best;
}
