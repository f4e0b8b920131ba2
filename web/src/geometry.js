// Small vector and mesh helpers shared by the presets, the viewer and the boundary editor.
// Vectors are plain [x, y, z] arrays; meshes are {positions: Float32Array|number[] (3N),
// indices: Uint32Array|number[] (3M)}.

export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
  a[0] * b[1] - a[1] * b[0]];
export const norm = (a) => Math.hypot(a[0], a[1], a[2]);
export const normalize = (a) => {
  const n = norm(a);
  return n > 0 ? scale(a, 1 / n) : [0, 0, 1];
};

/** An orthonormal frame (u, v) of the plane normal to n (n need not be unit). */
export function planeFrame(n) {
  const w = normalize(n);
  const helper = Math.abs(w[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
  const u = normalize(cross(helper, w));
  return { u, v: cross(w, u) };
}

/** Rotates vector x by the smallest rotation that takes unit a to unit b (Rodrigues). */
export function rotateBetween(x, a, b) {
  const axis = cross(a, b);
  const s = norm(axis);
  const c = dot(a, b);
  if (s < 1e-12) return c > 0 ? x.slice() : scale(x, -1);
  const k = scale(axis, 1 / s);
  const kx = cross(k, x);
  return add(add(scale(x, c), scale(kx, s)), scale(k, dot(k, x) * (1 - c)));
}

/** The point of ring {center, radius, u, v} at angle s (radians). */
export function ringPoint(ring, s) {
  const c = Math.cos(s) * ring.radius, d = Math.sin(s) * ring.radius;
  return [ring.center[0] + c * ring.u[0] + d * ring.v[0],
    ring.center[1] + c * ring.u[1] + d * ring.v[1],
    ring.center[2] + c * ring.u[2] + d * ring.v[2]];
}

/** Points along a boundary (circle or polyline) for drawing, closed implicitly. */
export function boundaryPoints(b, samples = 128) {
  if (b.type === 'circle') {
    const pts = [];
    for (let k = 0; k < samples; ++k) pts.push(ringPoint(b, (2 * Math.PI * k) / samples));
    return pts;
  }
  return b.points;
}

/**
 * Boundary loops of a triangle mesh exactly as the engine finds them (engine/src/mesh.cpp,
 * build_topology): boundary edges in ascending (min, max) vertex order, each as the half-edge
 * runs in its face, walked from -> to. The engine turns loop l into curve l of the model, with
 * its parameter starting at loop[0], so set_boundaries for a mesh-initial session must list
 * curves in this order and direction.
 */
export function engineBoundaryLoops(indices, numVertices) {
  const m = indices.length / 3;
  const count = new Map();
  const halfEdge = new Map();
  for (let f = 0; f < m; ++f) {
    for (let k = 0; k < 3; ++k) {
      const u = indices[3 * f + k], w = indices[3 * f + ((k + 1) % 3)];
      const key = Math.min(u, w) * numVertices + Math.max(u, w);
      count.set(key, (count.get(key) || 0) + 1);
      halfEdge.set(key, [u, w]);
    }
  }
  const keys = [...count.keys()].filter((k) => count.get(k) === 1).sort((a, b) => a - b);
  const boundary = keys.map((k) => halfEdge.get(k));
  const outgoing = new Map();
  boundary.forEach(([from], h) => {
    if (!outgoing.has(from)) outgoing.set(from, []);
    outgoing.get(from).push(h);
  });
  const used = new Uint8Array(boundary.length);
  const loops = [];
  for (let h0 = 0; h0 < boundary.length; ++h0) {
    if (used[h0]) continue;
    const loop = [];
    let h = h0;
    while (h >= 0 && !used[h]) {
      used[h] = 1;
      loop.push(boundary[h][0]);
      let next = -1;
      for (const cand of outgoing.get(boundary[h][1]) || []) {
        if (!used[cand]) { next = cand; break; }
      }
      h = next;
    }
    loops.push(loop);
  }
  return loops;
}

/** Connected components through shared vertices: per-vertex component id and the count. */
export function vertexComponents(indices, numVertices) {
  const parent = new Int32Array(numVertices);
  for (let i = 0; i < numVertices; ++i) parent[i] = i;
  const find = (x) => {
    while (parent[x] !== x) { parent[x] = parent[parent[x]]; x = parent[x]; }
    return x;
  };
  for (let f = 0; f < indices.length; f += 3) {
    const a = find(indices[f]), b = find(indices[f + 1]), c = find(indices[f + 2]);
    parent[b] = a;
    parent[find(c)] = a;
  }
  const id = new Int32Array(numVertices).fill(-1);
  const label = new Map();
  const used = new Uint8Array(numVertices);
  for (let f = 0; f < indices.length; ++f) used[indices[f]] = 1;
  for (let v = 0; v < numVertices; ++v) {
    if (!used[v]) continue;
    const r = find(v);
    if (!label.has(r)) label.set(r, label.size);
    id[v] = label.get(r);
  }
  return { id, count: label.size };
}

/** Histogram of all triangle angles in degrees, bins of binDeg from 0 to 180, and the minimum. */
export function angleHistogram(positions, indices, binDeg = 5) {
  const bins = new Array(Math.round(180 / binDeg)).fill(0);
  let min = 180;
  const p = (i) => [positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]];
  for (let f = 0; f < indices.length; f += 3) {
    const a = p(indices[f]), b = p(indices[f + 1]), c = p(indices[f + 2]);
    const corners = [[a, b, c], [b, c, a], [c, a, b]];
    for (const [o, x, y] of corners) {
      const e1 = sub(x, o), e2 = sub(y, o);
      const n1 = norm(e1), n2 = norm(e2);
      if (!(n1 > 0 && n2 > 0)) continue;
      const cos = Math.max(-1, Math.min(1, dot(e1, e2) / (n1 * n2)));
      const deg = (Math.acos(cos) * 180) / Math.PI;
      min = Math.min(min, deg);
      bins[Math.min(bins.length - 1, Math.floor(deg / binDeg))] += 1;
    }
  }
  return { bins, binDeg, min };
}
