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

/**
 * Points along a boundary for drawing: a circle or closed polyline (closed implicitly), an open
 * polyline, an on_surface boundary's initial contact circle, a cable's chord (its end points;
 * the engine starts it as an arc, and frames show where it goes).
 */
export function boundaryPoints(b, samples = 128) {
  if (b.type === 'circle') {
    const pts = [];
    for (let k = 0; k < samples; ++k) pts.push(ringPoint(b, (2 * Math.PI * k) / samples));
    return pts;
  }
  if (b.type === 'on_surface') return contactCirclePoints(b, samples);
  if (b.type === 'cable') return [b.from, b.to];
  return b.points;
}

/** Does the boundary's drawn curve close back to its first point? */
export const boundaryCloses = (b) => b.type === 'circle' || b.type === 'on_surface' ||
  (b.type === 'polyline' && b.closed !== false);

// ---------------------------------------------------------------------------------------------
// Support surfaces (engine/surface.hpp): {type: 'plane', point, normal},
// {type: 'sphere', center, radius}, {type: 'cylinder', point, axis, radius}. The film rests on
// the plane's normal side, outside a sphere or cylinder.

/** The surface point closest to p (a sphere's centre or a point on the axis: the +z pole side). */
export function surfaceClosestPoint(s, p) {
  if (s.type === 'plane') {
    const n = normalize(s.normal);
    return sub(p, scale(n, dot(sub(p, s.point), n)));
  }
  if (s.type === 'sphere') {
    const d = sub(p, s.center);
    const dir = norm(d) > 0 ? scale(d, 1 / norm(d)) : [0, 0, 1];
    return add(s.center, scale(dir, s.radius));
  }
  const a = normalize(s.axis);
  const d = sub(p, s.point);
  const along = add(s.point, scale(a, dot(d, a)));
  let radial = sub(p, along);
  if (!(norm(radial) > 0)) radial = planeFrame(a).u;
  return add(along, scale(normalize(radial), s.radius));
}

/** Unit normal of the surface at its point closest to p, toward the film's side. */
export function surfaceNormalAt(s, p) {
  if (s.type === 'plane') return normalize(s.normal);
  const q = surfaceClosestPoint(s, p);
  if (s.type === 'sphere') return normalize(sub(q, s.center));
  const a = normalize(s.axis);
  const d = sub(q, s.point);
  return normalize(sub(d, scale(a, dot(d, a))));
}

/**
 * An on_surface boundary's initial contact line, as the engine starts it (problem.hpp,
 * SurfaceBoundary): the circle of `radius` about the surface point nearest `center`, in the
 * tangent plane there, each point projected onto the surface.
 */
export function contactCirclePoints(b, samples = 128) {
  const c = surfaceClosestPoint(b.surface, b.center);
  const n = surfaceNormalAt(b.surface, b.center);
  const { u, v } = planeFrame(n);
  const ring = { center: c, radius: b.radius, u, v };
  const pts = [];
  for (let k = 0; k < samples; ++k) pts.push(surfaceClosestPoint(b.surface, ringPoint(ring, (2 * Math.PI * k) / samples)));
  return pts;
}

/**
 * The radius a cluster body starts with (problem.hpp, BodySpec): its own radius when given,
 * else the radius whose ball has the body's volume, cut by the support plane when there is one
 * (the part on the plane's normal side counts). Overlaps with other bodies are ignored: this is
 * for drawing the start. Pressure bodies need a radius (0 is returned without one).
 */
export function bodyStartRadius(body, support = null) {
  if (body.radius > 0) return body.radius;
  if (body.mode !== 'volume' || !(body.value > 0)) return 0;
  const ballAbove = (r) => {
    if (!support) return (4 / 3) * Math.PI * r * r * r;
    const h = dot(sub(body.center, support.point), normalize(support.normal));  // centre height
    if (h >= r) return (4 / 3) * Math.PI * r * r * r;
    if (h <= -r) return 0;
    const cap = r - h;  // the cut-off cap below the plane, height r - h
    return (4 / 3) * Math.PI * r * r * r - (Math.PI * cap * cap * (3 * r - cap)) / 3;
  };
  let lo = 0, hi = 1;
  while (ballAbove(hi) < body.value && hi < 1e9) hi *= 2;
  for (let it = 0; it < 200; ++it) {
    const mid = 0.5 * (lo + hi);
    if (ballAbove(mid) < body.value) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

/** Distance from p to the segment ab. */
export function segmentDistance(p, a, b) {
  const ab = sub(b, a);
  const len2 = dot(ab, ab);
  const t = len2 > 0 ? Math.max(0, Math.min(1, dot(sub(p, a), ab) / len2)) : 0;
  return norm(sub(p, add(a, scale(ab, t))));
}

/**
 * The cables' current paths measured on a frame's mesh: per cable {length, points} (the
 * boundary vertices it runs through, end to end), or null where it cannot be told. A cable runs along the mesh boundary from the vertex nearest its `from` to the one
 * nearest its `to`, over edges that are off the loop's fixed polylines (an edge is on a
 * polyline when its midpoint is within `tol` of one of its segments: sliding vertices stay on
 * the polyline, and its corners are pinned, so no boundary edge cuts a corner). Draco
 * quantisation moves vertices by about 1e-4 of the model size; tol defaults to 1e-3 of it.
 * `boundaries` are the client boundaries (open polylines and cables).
 */
export function cableLengthsFromMesh(positions, indices, boundaries, tol = null) {
  const cables = boundaries.filter((b) => b.type === 'cable');
  if (cables.length === 0) return [];
  const n = positions.length / 3;
  const P = (i) => [positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]];
  if (tol === null) {
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < n; ++i) for (let k = 0; k < 3; ++k) {
      lo[k] = Math.min(lo[k], positions[3 * i + k]);
      hi[k] = Math.max(hi[k], positions[3 * i + k]);
    }
    tol = 1e-3 * Math.max(1e-12, norm(sub(hi, lo)));
  }
  const fixed = boundaries.filter((b) => b.type === 'polyline').flatMap((b) => {
    const segs = [];
    for (let k = 0; k + 1 < b.points.length; ++k) segs.push([b.points[k], b.points[k + 1]]);
    if (b.closed !== false && b.points.length > 2) segs.push([b.points[b.points.length - 1], b.points[0]]);
    return segs;
  });
  const onFixed = (i, j) => {
    const m = scale(add(P(i), P(j)), 0.5);
    return fixed.some(([a, b]) => segmentDistance(m, a, b) <= tol);
  };
  // Boundary neighbours of each boundary vertex (edges with one face, either direction).
  const count = new Map();
  for (let f = 0; f < indices.length; f += 3) {
    for (let k = 0; k < 3; ++k) {
      const u = indices[f + k], w = indices[f + ((k + 1) % 3)];
      const key = Math.min(u, w) * n + Math.max(u, w);
      count.set(key, (count.get(key) || 0) + 1);
    }
  }
  const nbrs = new Map();
  for (const [key, c] of count) {
    if (c !== 1) continue;
    const u = Math.floor(key / n), w = key % n;
    if (!nbrs.has(u)) nbrs.set(u, []);
    if (!nbrs.has(w)) nbrs.set(w, []);
    nbrs.get(u).push(w);
    nbrs.get(w).push(u);
  }
  const nearest = (p) => {
    let best = -1, bd = Infinity;
    for (const v of nbrs.keys()) {
      const d = norm(sub(P(v), p));
      if (d < bd) { bd = d; best = v; }
    }
    return { v: best, d: bd };
  };
  return cables.map((c) => {
    const a = nearest(c.from), b = nearest(c.to);
    if (a.v < 0 || a.d > 10 * tol || b.d > 10 * tol || a.v === b.v) return null;
    // Walk from a's vertex along the boundary edge that leaves the fixed polylines.
    for (const first of nbrs.get(a.v)) {
      if (onFixed(a.v, first)) continue;
      let prev = a.v, cur = first, length = norm(sub(P(first), P(a.v)));
      const points = [P(a.v), P(first)];
      let ok = true;
      for (let steps = 0; cur !== b.v; ++steps) {
        const next = (nbrs.get(cur) || []).filter((w) => w !== prev);
        if (next.length !== 1 || steps > n || onFixed(cur, next[0])) { ok = false; break; }
        length += norm(sub(P(next[0]), P(cur)));
        points.push(P(next[0]));
        prev = cur;
        cur = next[0];
      }
      if (ok) return { length, points };
    }
    return null;
  });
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
