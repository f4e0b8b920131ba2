// Diverging blue-white-red colour map for the mean curvature, and its legend.

const STOPS = [
  [0.0, [0.23, 0.3, 0.75]],
  [0.25, [0.47, 0.62, 0.97]],
  [0.5, [0.87, 0.87, 0.87]],
  [0.75, [0.96, 0.6, 0.48]],
  [1.0, [0.71, 0.02, 0.15]],
];

/** RGB in [0, 1] for x in [0, 1] (clamped). */
export function colour(x) {
  const t = Math.max(0, Math.min(1, Number.isFinite(x) ? x : 0.5));
  for (let i = 1; i < STOPS.length; ++i) {
    if (t <= STOPS[i][0]) {
      const [t0, c0] = STOPS[i - 1], [t1, c1] = STOPS[i];
      const w = (t - t0) / (t1 - t0);
      return [c0[0] + w * (c1[0] - c0[0]), c0[1] + w * (c1[1] - c0[1]), c0[2] + w * (c1[2] - c0[2])];
    }
  }
  return STOPS[STOPS.length - 1][1];
}

/**
 * The colour range of curvature values: centred on the median, wide enough for the 2nd to
 * 98th percentiles, so a CMC surface shows its deviations from constant H.
 */
export function curvatureRange(values) {
  const finite = Array.from(values).filter(Number.isFinite).sort((a, b) => a - b);
  if (finite.length === 0) return { lo: -1, mid: 0, hi: 1 };
  const q = (f) => finite[Math.min(finite.length - 1, Math.floor(f * finite.length))];
  const mid = q(0.5);
  const half = Math.max(Math.abs(q(0.02) - mid), Math.abs(q(0.98) - mid), 1e-6 * Math.max(1, Math.abs(mid)));
  return { lo: mid - half, mid, hi: mid + half };
}

/** Draws the legend bar and its labels into a 2D canvas. */
export function drawLegend(canvas, range, title) {
  const ctx = canvas.getContext('2d');
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  const barTop = 16, barH = 12;
  for (let x = 0; x < w; ++x) {
    const [r, g, b] = colour(x / (w - 1));
    ctx.fillStyle = `rgb(${Math.round(255 * r)},${Math.round(255 * g)},${Math.round(255 * b)})`;
    ctx.fillRect(x, barTop, 1, barH);
  }
  ctx.fillStyle = '#222';
  ctx.font = '11px sans-serif';
  ctx.textBaseline = 'top';
  ctx.textAlign = 'left';
  ctx.fillText(title, 0, 0);
  const fmt = (v) => (Math.abs(v) < 1e-3 && v !== 0 ? v.toExponential(1) : v.toFixed(3));
  ctx.fillText(fmt(range.lo), 0, barTop + barH + 2);
  ctx.textAlign = 'center';
  ctx.fillText(fmt(range.mid), w / 2, barTop + barH + 2);
  ctx.textAlign = 'right';
  ctx.fillText(fmt(range.hi), w, barTop + barH + 2);
}
