// Live plots on canvas 2D: a metric against iteration, the triangle angle histogram, and a
// sweep's or process's branch.

function setup(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || canvas.width, h = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(w * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  // The context keeps its state between calls: start each drawing from the same settings.
  ctx.textAlign = 'left';
  ctx.textBaseline = 'top';
  ctx.lineWidth = 1;
  return { ctx, w, h };
}

const fmt = (v) => {
  if (!Number.isFinite(v)) return '–';
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(2) : v.toPrecision(5);
};

/**
 * Plots series {x: iteration[], y: value[]} with a title; log: a log10 axis (values <= 0 are
 * skipped).
 */
export function linePlot(canvas, { title, x, y, log = false, colour = '#1f5fa8' }) {
  const { ctx, w, h } = setup(canvas);
  const pad = { l: 58, r: 6, t: 14, b: 14 };
  ctx.font = '10px sans-serif';
  ctx.fillStyle = '#333';
  ctx.textBaseline = 'top';
  ctx.fillText(title + (y.length ? `  ${fmt(y[y.length - 1])}` : ''), pad.l, 1);
  const pts = [];
  for (let i = 0; i < x.length; ++i) {
    const v = log ? (y[i] > 0 ? Math.log10(y[i]) : NaN) : y[i];
    if (Number.isFinite(v)) pts.push([x[i], v]);
  }
  ctx.strokeStyle = '#bbb';
  ctx.strokeRect(pad.l, pad.t, w - pad.l - pad.r, h - pad.t - pad.b);
  if (pts.length === 0) return;
  let x0 = pts[0][0], x1 = pts[pts.length - 1][0];
  let y0 = Infinity, y1 = -Infinity;
  for (const [, v] of pts) { y0 = Math.min(y0, v); y1 = Math.max(y1, v); }
  if (x1 === x0) x1 = x0 + 1;
  if (y1 - y0 < 1e-12 * Math.max(1, Math.abs(y1))) { y0 -= 0.5; y1 += 0.5; }
  const X = (v) => pad.l + ((v - x0) / (x1 - x0)) * (w - pad.l - pad.r);
  const Y = (v) => h - pad.b - ((v - y0) / (y1 - y0)) * (h - pad.t - pad.b);
  ctx.strokeStyle = colour;
  ctx.lineWidth = 1.3;
  ctx.beginPath();
  pts.forEach(([a, b], i) => (i ? ctx.lineTo(X(a), Y(b)) : ctx.moveTo(X(a), Y(b))));
  ctx.stroke();
  ctx.fillStyle = '#555';
  ctx.textAlign = 'right';
  const label = (v) => (log ? `1e${v.toFixed(1)}` : fmt(v));
  ctx.fillText(label(y1), pad.l - 3, pad.t);
  ctx.textBaseline = 'bottom';
  ctx.fillText(label(y0), pad.l - 3, h - pad.b);
  ctx.textBaseline = 'top';
  ctx.fillText(String(x1), w - pad.r, h - pad.b + 2);
  ctx.textAlign = 'left';
  ctx.fillText(String(x0), pad.l, h - pad.b + 2);
}

/** The angle histogram (bins of binDeg degrees); angles below 30 degrees in red. */
export function histogramPlot(canvas, hist) {
  const { ctx, w, h } = setup(canvas);
  const pad = { l: 8, r: 6, t: 14, b: 14 };
  ctx.font = '10px sans-serif';
  ctx.fillStyle = '#333';
  ctx.textBaseline = 'top';
  ctx.fillText(hist ? `triangle angles (min ${hist.min.toFixed(1)}°)` : 'triangle angles', pad.l, 1);
  ctx.strokeStyle = '#bbb';
  ctx.strokeRect(pad.l, pad.t, w - pad.l - pad.r, h - pad.t - pad.b);
  if (!hist) return;
  const max = Math.max(1, ...hist.bins);
  const bw = (w - pad.l - pad.r) / hist.bins.length;
  hist.bins.forEach((n, i) => {
    const bh = (n / max) * (h - pad.t - pad.b);
    ctx.fillStyle = (i + 1) * hist.binDeg <= 30 ? '#d0302a' : '#4a78b0';
    ctx.fillRect(pad.l + i * bw + 0.5, h - pad.b - bh, Math.max(1, bw - 1), bh);
  });
  ctx.fillStyle = '#555';
  ctx.textBaseline = 'top';
  for (const deg of [0, 30, 60, 90, 120, 180]) {
    ctx.textAlign = deg === 0 ? 'left' : deg === 180 ? 'right' : 'center';
    ctx.fillText(`${deg}`, pad.l + (deg / 180) * (w - pad.l - pad.r), h - pad.b + 2);
  }
}

/** One branch panel: points {x, y, stable} in order, joined by lines. */
export function branchPlot(canvas, all, title) {
  canvas.hidden = false;
  const pts = all.filter((p) => Number.isFinite(p.x) && Number.isFinite(p.y));
  const { ctx, w, h } = setup(canvas);
  ctx.font = '10px sans-serif';
  ctx.fillStyle = '#333';
  ctx.textBaseline = 'top';
  ctx.fillText(title, 8, 1);
  const pad = { l: 40, r: 6, t: 14, b: 14 };
  ctx.strokeStyle = '#bbb';
  ctx.strokeRect(pad.l, pad.t, w - pad.l - pad.r, h - pad.t - pad.b);
  canvas.dataset.points = String(pts.length);
  canvas.dataset.stable = String(pts.filter((p) => p.stable).length);
  canvas.dataset.unstable = String(pts.filter((p) => !p.stable).length);
  if (!pts.length) return;
  let x0 = Math.min(...pts.map((p) => p.x)), x1 = Math.max(...pts.map((p) => p.x));
  let y0 = Math.min(...pts.map((p) => p.y)), y1 = Math.max(...pts.map((p) => p.y));
  if (x1 - x0 < 1e-12) { x0 -= 0.5; x1 += 0.5; }
  if (y1 - y0 < 1e-12) { y0 -= 0.5; y1 += 0.5; }
  const X = (v) => pad.l + ((v - x0) / (x1 - x0)) * (w - pad.l - pad.r);
  const Y = (v) => h - pad.b - ((v - y0) / (y1 - y0)) * (h - pad.t - pad.b);
  for (let i = 1; i < pts.length; ++i) {
    const both = pts[i - 1].stable && pts[i].stable;
    ctx.strokeStyle = both ? '#1f5fa8' : '#d0302a';
    ctx.setLineDash(both ? [] : [4, 3]);
    ctx.beginPath();
    ctx.moveTo(X(pts[i - 1].x), Y(pts[i - 1].y));
    ctx.lineTo(X(pts[i].x), Y(pts[i].y));
    ctx.stroke();
  }
  ctx.setLineDash([]);
  for (const p of pts) {
    ctx.beginPath();
    ctx.arc(X(p.x), Y(p.y), 3, 0, 2 * Math.PI);
    if (p.stable) {
      ctx.fillStyle = '#1f5fa8';
      ctx.fill();
    } else {
      ctx.strokeStyle = '#d0302a';
      ctx.stroke();
    }
  }
  ctx.fillStyle = '#555';
  ctx.textAlign = 'right';
  ctx.fillText(y1.toPrecision(4), pad.l - 3, pad.t);
  ctx.textBaseline = 'bottom';
  ctx.fillText(y0.toPrecision(4), pad.l - 3, h - pad.b);
  ctx.textBaseline = 'top';
  ctx.fillText(x1.toPrecision(4), w - pad.r, h - pad.b + 2);
  ctx.textAlign = 'left';
  ctx.fillText(x0.toPrecision(4), pad.l, h - pad.b + 2);
}
