// Preset problems. Each returns the editable client state of a problem: boundaries (rings
// carry their own plane frame u, v so a drag can rotate them), the initial surface, the shape
// control and its slider range. Mesh-initial presets generate their mesh here in JS.
import { planeFrame, ringPoint, boundaryPoints, sub, norm, dot, normalize, cross } from './geometry.js';

/** A ring; u (optional, unit, normal to the normal) fixes where its angle parameter starts. */
export function ring(center, normal, radius, u) {
  const n = normalize(normal);
  const frame = u ? { u: u.slice(), v: cross(n, u) } : planeFrame(n);
  return { type: 'circle', center: center.slice(), normal: n, frameNormal: n, radius, ...frame };
}

const COSH06 = Math.cosh(0.6);

/**
 * The Moebius band's boundary: the double loop c(s) = ((R + w cos(s/2)) cos s,
 * (R + w cos(s/2)) sin s, w sin(s/2)), s in [0, 4 pi), at n points s_k = 4 pi k / n. It winds
 * twice about the z axis and closes at s = 4 pi (c(4 pi) = c(0) = (R + w, 0, 0)); the points
 * of the same k at two widths are the same parameter, so a process interpolates them point by
 * point.
 */
export function moebiusCurve(R, w, n, pinch = 0) {
  const points = [];
  for (let k = 0; k < n; ++k) {
    const s = (4 * Math.PI * k) / n;
    // The half-width narrows toward theta = pi by `pinch`, bringing the two strands together
    // there (gap 2 w (1 - pinch)): w(s) = w (1 - pinch ((1 - cos s) / 2)^6).
    const ws = w * (1 - pinch * ((1 - Math.cos(s)) / 2) ** 6);
    const r = R + ws * Math.cos(s / 2);
    points.push([r * Math.cos(s), r * Math.sin(s), ws * Math.sin(s / 2)]);
  }
  return points;
}

const TABLE = () => ({ type: 'plane', point: [0, 0, 0], normal: [0, 0, 1] });
const body = (center, volume) => ({ center, mode: 'volume', value: volume, radius: 0 });
const CLUSTER_RANGES = { t: [-1, 1], pressure: [-3, 3], volume: [0.1, 4] };

export const PRESETS = {
  catenoid: {
    label: 'Catenoid between two rings',
    note: 'Rings of radius cosh 0.6 at z = ±0.6, t = 0: the analytic area is π(1.2 + sinh 1.2).',
    make: () => ({
      boundaries: [ring([0, 0, 0.6], [0, 0, 1], COSH06), ring([0, 0, -0.6], [0, 0, 1], COSH06)],
      initial: { type: 'auto' },
      control: { mode: 't', value: 0 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.5, 12] },
      vertices: 1000,
    }),
  },
  interlaced: {
    label: 'Two interlaced rings (Figure 1)',
    note: 'Two unit rings, each through the other\'s centre. The initial surface is a ruled band ' +
      'spanning both without self-intersection, generated here and sent as a mesh.',
    make: () => ({
      boundaries: [ring([0, 0, 0], [0, 0, 1], 1, [1, 0, 0]), ring([1, 0, 0], [0, -1, 0], 1, [1, 0, 0])],
      initial: { type: 'band' },  // client-side: becomes {"type": "mesh"} at start
      control: { mode: 't', value: 0 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.05, 4] },
      vertices: 1200,
    }),
  },
  saddle: {
    label: 'Saddle boundary',
    note: 'The polyline (cos s, sin s, 0.5 cos 2s), 128 points; drag its points to reshape it.',
    make: () => {
      const points = [];
      for (let k = 0; k < 128; ++k) {
        const s = (2 * Math.PI * k) / 128;
        points.push([Math.cos(s), Math.sin(s), 0.5 * Math.cos(2 * s)]);
      }
      return {
        boundaries: [{ type: 'polyline', points }],
        initial: { type: 'auto' },
        control: { mode: 't', value: 0 },
        ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.05, 3] },
        vertices: 1000,
      };
    },
  },
  cap: {
    label: 'Ring inflated into a cap',
    note: 'A unit ring under a volume: a spherical cap of height h with V = πh(3 + h²)/6 and ' +
      'area π(1 + h²).',
    make: () => ({
      boundaries: [ring([0, 0, 0], [0, 0, 1], 1)],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 0.85085 },
      ranges: { t: [-1, 1], pressure: [-1.9, 1.9], volume: [0.05, 4] },
      vertices: 1000,
    }),
  },
  cap_sweep: {
    label: 'Cap: volume sweep through the hemisphere',
    note: 'A unit ring inflated from V = 0.5 to 4 in 14 steps, each analysed for stability: the ' +
      'pressure rises to 2 at the hemisphere and falls again; past it the cap is stable under ' +
      'fixed volume and unstable under fixed pressure.',
    make: () => ({
      boundaries: [ring([0, 0, 0], [0, 0, 1], 1)],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 0.5 },
      ranges: { t: [-1, 1], pressure: [-1.9, 1.9], volume: [0.05, 4] },
      vertices: 500,
      sweep: { control: 'volume', from: 0.5, to: 4, steps: 14 },
      stability: true,
      units: { length: 'm', tension: 1 },
    }),
  },
  sphere: {
    label: 'Closed sphere (volume 1)',
    note: 'No boundary; a sphere of volume 1 has area (36π)^(1/3) = 4.835976.',
    make: () => ({
      boundaries: [],
      initial: { type: 'sphere', center: [0, 0, 0] },
      control: { mode: 'volume', value: 1 },
      ranges: { t: [-3, 0], pressure: [0.5, 6], volume: [0.1, 4] },
      vertices: 1000,
    }),
  },
  cube: {
    label: 'Closed cube relaxing to a sphere',
    note: 'A unit cube mesh (generated here) under volume 1 rounds into the sphere of area 4.835976.',
    make: () => ({
      boundaries: [],
      initial: { type: 'mesh', format: 'obj', data: cubeObj(13), generated: 'cube' },
      control: { mode: 'volume', value: 1 },
      ranges: { t: [-3, 0], pressure: [0.5, 6], volume: [0.1, 4] },
      vertices: 6 * 13 * 13 + 2,
    }),
  },
  bubble_table: {
    label: 'Bubble on a table',
    note: 'A free contact line on the table z = 0, starting as the circle of radius 1.3, under ' +
      'volume 2π/3: the film becomes the hemisphere of radius 1 (area 2π) meeting the table at 90°.',
    make: () => ({
      boundaries: [{ type: 'on_surface', surface: TABLE(), center: [0, 0, 0], radius: 1.3 }],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: (2 * Math.PI) / 3 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.1, 6] },
      vertices: 1000,
    }),
  },
  plates_bridge: {
    label: 'Liquid bridge between two plates',
    note: 'Free contact lines on the plates z = ±0.5 (normals into the gap) under volume 2: the ' +
      'cylinder of radius √(2/π) = 0.797885, area 2πr = 5.013257, meeting both plates at 90°. ' +
      'Drag the plates apart past h = (2π)^(1/3) = 1.845 and the bridge drains onto one plate.',
    make: () => ({
      boundaries: [
        { type: 'on_surface', surface: { type: 'plane', point: [0, 0, -0.5], normal: [0, 0, 1] }, center: [0, 0, -0.5], radius: 0.7 },
        { type: 'on_surface', surface: { type: 'plane', point: [0, 0, 0.5], normal: [0, 0, -1] }, center: [0, 0, 0.5], radius: 0.7 },
      ],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 2 },
      ranges: { t: [-1, 1], pressure: [0.2, 3], volume: [0.2, 6] },
      vertices: 1000,
    }),
  },
  ring_table: {
    label: 'Ring over a table (half catenoid)',
    note: 'A ring of radius cosh 0.6 at z = 0.6 over the table z = 0, t = 0: half the catenoid ' +
      'r = cosh z, area π(1.2 + sinh 1.2)/2 = 4.256012, its neck the contact circle of radius 1.',
    make: () => ({
      boundaries: [
        ring([0, 0, 0.6], [0, 0, 1], COSH06),
        { type: 'on_surface', surface: TABLE(), center: [0, 0, 0], radius: 1.1 },
      ],
      initial: { type: 'auto' },
      control: { mode: 't', value: 0 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.5, 6] },
      vertices: 1000,
    }),
  },
  square_cable: {
    label: 'Square frame with a cable',
    note: 'Three sides of the unit square are fixed; the fourth, from (1, 0, 0) to (1, 1, 0), ' +
      'is a cable of length 1.2: the flat film pulls it into the circular arc of that length and chord.',
    make: () => ({
      boundaries: [
        { type: 'polyline', closed: false, points: [[1, 1, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0]] },
        { type: 'cable', from: [1, 0, 0], to: [1, 1, 0], length: 1.2 },
      ],
      initial: { type: 'auto' },
      control: { mode: 't', value: 0 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.05, 2] },
      vertices: 1000,
    }),
  },
  double_bubble: {
    label: 'Double bubble (volumes 1 and 1)',
    note: 'Two bodies of volume 1: the standard double bubble, three spherical caps meeting at ' +
      '120° (the wall between equal bubbles is flat).',
    make: () => ({
      boundaries: [],
      bodies: [body([-0.33, 0, 0], 1), body([0.33, 0, 0], 1)],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 1 },
      ranges: CLUSTER_RANGES,
      vertices: 1500,
    }),
  },
  double_bubble_unequal: {
    label: 'Unequal double bubble (volumes 1 and 0.5)',
    note: 'Bodies of volume 1 and 0.5: the wall bulges into the larger bubble with curvature ' +
      '1/r₃ = 1/r₂ - 1/r₁.',
    make: () => ({
      boundaries: [],
      bodies: [body([-0.28, 0, 0], 1), body([0.34, 0, 0], 0.5)],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 1 },
      ranges: CLUSTER_RANGES,
      vertices: 1500,
    }),
  },
  triple_bubble: {
    label: 'Triple bubble (a chain of three)',
    note: 'Three bodies of volume 1 in a row, each touching its neighbours: two walls, two ' +
      'Plateau borders.',
    make: () => ({
      boundaries: [],
      bodies: [body([-0.66, 0, 0], 1), body([0, 0, 0], 1), body([0.66, 0, 0], 1)],
      initial: { type: 'auto' },
      control: { mode: 'volume', value: 1 },
      ranges: CLUSTER_RANGES,
      vertices: 2000,
    }),
  },
  cluster_table: {
    label: 'Three bubbles on a table (Figure 17)',
    note: 'Three bodies of volume 1 resting on the table z = 0, centres on a triangle of side ' +
      '0.85: each pair shares a wall, the three walls meet on a border that ends on the table.',
    make: () => {
      const side = 0.85, rc = side / Math.sqrt(3);
      const at = (k) => [rc * Math.cos((2 * Math.PI * k) / 3), rc * Math.sin((2 * Math.PI * k) / 3), 0];
      return {
        boundaries: [],
        bodies: [body(at(0), 1), body(at(1), 1), body(at(2), 1)],
        support: TABLE(),
        initial: { type: 'auto' },
        control: { mode: 'volume', value: 1 },
        ranges: CLUSTER_RANGES,
        vertices: 2000,
      };
    },
  },
  moebius: {
    label: 'Moebius band process (Figure 12)',
    note: 'The double loop c(s) = ((1 + w cos(s/2)) cos s, (1 + w cos(s/2)) sin s, w sin(s/2)), ' +
      '240 points, w = 0.3, spanned by a one-sided band; the process pinches its two strands ' +
      'together at theta = pi in 10 steps (w there falls to 0.015), the film is cut across ' +
      'there and turns two-sided.',
    make: () => ({
      boundaries: [{ type: 'polyline', points: moebiusCurve(1, 0.3, 240) }],
      process: { to: [{ type: 'polyline', points: moebiusCurve(1, 0.3, 240, 0.95) }], steps: 10 },
      initial: { type: 'one_sided_band' },
      control: { mode: 't', value: 0 },
      ranges: { t: [-1, 1], pressure: [-3, 3], volume: [0.05, 3] },
      vertices: 300,
    }),
  },
};

/** A deterministic pseudo-random generator (mulberry32) so generated meshes repeat. */
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

/**
 * The ruled band P(s, w) = (1 - w) A(s) + w B(s) between rings A and B, both at the angle s of
 * their own frames. For the preset's rings (A(s) = (cos s, sin s, 0), B(s) = (1 + cos s, 0,
 * sin s)) it is embedded: a brute-force triangle-triangle test finds
 * no crossing at 96 x 16 or 48 x 8. Ring A's vertices come first (0..ns-1, half-edges running
 * 0 -> 1 -> ...), so the engine calls it loop 0. Returns {positions, indices, ns}.
 */
export function bandMesh(a, b, vertices) {
  const la = 2 * Math.PI * a.radius, lb = 2 * Math.PI * b.radius;
  let width = 0;
  for (let k = 0; k < 64; ++k) {
    const s = (2 * Math.PI * k) / 64;
    width += norm(sub(ringPoint(b, s), ringPoint(a, s))) / 64;
  }
  const circ = 0.5 * (la + lb);
  // Rows x columns ~ vertices with roughly square cells.
  const ns = Math.max(12, Math.round(Math.sqrt((vertices * circ) / width)));
  const nw = Math.max(2, Math.round(vertices / ns) - 1);
  const random = rng(7);
  const positions = [];
  for (let j = 0; j <= nw; ++j) {
    const w0 = j / nw;
    for (let i = 0; i < ns; ++i) {
      // Interior rows are staggered and jittered: a regular lattice biases CVT (docs/METHOD.md section 6).
      const interior = j > 0 && j < nw;
      const s = (2 * Math.PI * (i + (interior ? 0.5 * (j % 2) + 0.3 * (random() - 0.5) : 0))) / ns;
      const w = interior ? w0 + (0.3 * (random() - 0.5)) / nw : w0;
      const p = ringPoint(a, s), q = ringPoint(b, s);
      positions.push((1 - w) * p[0] + w * q[0], (1 - w) * p[1] + w * q[1], (1 - w) * p[2] + w * q[2]);
    }
  }
  const indices = [];
  for (let j = 0; j < nw; ++j) {
    for (let i = 0; i < ns; ++i) {
      const i1 = (i + 1) % ns;
      const p = j * ns + i, q = j * ns + i1, r = (j + 1) * ns + i, t = (j + 1) * ns + i1;
      indices.push(p, q, t, p, t, r);
    }
  }
  return { positions, indices, ns };
}

export function meshToObj(positions, indices) {
  const lines = ['# generated by the Plateau web client'];
  for (let i = 0; i < positions.length; i += 3) {
    lines.push(`v ${positions[i].toPrecision(9)} ${positions[i + 1].toPrecision(9)} ${positions[i + 2].toPrecision(9)}`);
  }
  for (let f = 0; f < indices.length; f += 3) {
    lines.push(`f ${indices[f] + 1} ${indices[f + 1] + 1} ${indices[f + 2] + 1}`);
  }
  return lines.join('\n') + '\n';
}

/** A closed unit cube centred at the origin, k x k squares per face, outward triangles. */
export function cubeObj(k) {
  const index = new Map();
  const positions = [];
  const vid = (p) => {
    const key = p.map((x) => Math.round(2 * x * k)).join(',');
    if (!index.has(key)) {
      index.set(key, positions.length / 3);
      positions.push(...p);
    }
    return index.get(key);
  };
  const indices = [];
  for (let axis = 0; axis < 3; ++axis) {
    for (const side of [-1, 1]) {
      const a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      const at = (i, j) => {
        const p = [0, 0, 0];
        p[axis] = 0.5 * side;
        p[a1] = i / k - 0.5;
        p[a2] = j / k - 0.5;
        return vid(p);
      };
      for (let i = 0; i < k; ++i) {
        for (let j = 0; j < k; ++j) {
          const p = at(i, j), q = at(i + 1, j), r = at(i + 1, j + 1), s = at(i, j + 1);
          // (a1, a2, axis) is right-handed: counter-clockwise seen from +axis is outward.
          // Alternate the diagonals so the faces are not one regular lattice.
          if ((i + j) % 2 === 0) {
            if (side > 0) indices.push(p, q, r, p, r, s); else indices.push(p, r, q, p, s, r);
          } else if (side > 0) {
            indices.push(p, q, s, q, r, s);
          } else {
            indices.push(p, s, q, q, s, r);
          }
        }
      }
    }
  }
  return meshToObj(positions, indices);
}

/** Larger-root c of c cosh(h / c) = R (the stable catenoid), or null when none exists. */
function catenoidNeck(h, R) {
  // f(c) = c cosh(h/c) - R is convex in c with its minimum at h/c = 1.19968; the stable branch
  // is the larger root, found by bisection between that minimum and R.
  const cMin = h / 1.19967864;
  const f = (c) => c * Math.cosh(h / c) - R;
  if (f(cMin) > 0) return null;
  let lo = cMin, hi = R;
  for (let it = 0; it < 200; ++it) {
    const mid = 0.5 * (lo + hi);
    if (f(mid) > 0) hi = mid; else lo = mid;
  }
  return 0.5 * (lo + hi);
}

/**
 * The analytic area of the current problem when one is known (coaxial equal rings at t = 0,
 * a ring's cap under a volume or a pressure, a closed surface under a volume), else null
 * (docs/METHOD.md section 8).
 */
export function analyticArea(problem) {
  const bs = problem.boundaries;
  const c = problem.control;
  const bodies = problem.bodies || [];
  if (bodies.length === 2 && !problem.support && bodies.every((b) => b.mode === 'volume' && b.value > 0)) {
    const d = standardDoubleBubble(bodies[0].value, bodies[1].value);
    return { area: d.area, what: 'standard double bubble' };
  }
  if (bodies.length) return null;
  if (problem.process) return null;
  if (bs.length === 1 && bs[0].type === 'on_surface' && bs[0].surface.type === 'plane' &&
      c.mode === 'volume' && c.value > 0) {
    // Contact angle 90 degrees: the hemisphere of volume V, r = (3V / 2 pi)^(1/3), area 2 pi r².
    const r = Math.cbrt((3 * c.value) / (2 * Math.PI));
    return { area: 2 * Math.PI * r * r, what: 'hemisphere on the table' };
  }
  if (bs.length === 2 && bs.every((b) => b.type === 'on_surface' && b.surface.type === 'plane') &&
      c.mode === 'volume' && c.value > 0) {
    // Parallel plates facing each other, the gap h: the cylinder pi r² h = V meets both at 90°.
    const [a, b] = bs.map((x) => x.surface);
    const na = normalize(a.normal), nb = normalize(b.normal);
    const h = dot(sub(b.point, a.point), na);
    if (Math.abs(dot(na, nb) + 1) < 1e-12 && h > 0) {
      const r = Math.sqrt(c.value / (Math.PI * h));
      if (h <= Math.PI * r) return { area: 2 * Math.PI * r * h, what: 'cylinder between the plates' };
    }
    return null;
  }
  if (bs.length === 2 && bs[0].type === 'circle' && bs[1].type === 'on_surface' && bs[1].surface.type === 'plane' &&
      c.mode === 't' && c.value === 0) {
    // A ring over a table at height z0 with its axis along the table's normal: half the catenoid
    // r = a cosh(z / a) with its neck on the table, a cosh(z0 / a) = R (the stable root).
    const ring = bs[0], table = bs[1].surface, n = normalize(table.normal);
    const z0 = dot(sub(ring.center, table.point), n);
    if (!(z0 > 0) || Math.abs(Math.abs(dot(normalize(ring.normal), n)) - 1) > 1e-9) return null;
    const a = catenoidNeck(z0, ring.radius);
    if (a === null) return null;
    return { area: (Math.PI * a * (2 * z0 + a * Math.sinh((2 * z0) / a))) / 2, what: 'half catenoid' };
  }
  if (bs.some((b) => b.type !== 'circle' && b.type !== 'polyline')) return null;
  if (c.mode === 'volume' && (problem.initial.type === 'sphere' || problem.initial.generated === 'cube')) {
    return { area: Math.cbrt(36 * Math.PI * c.value * c.value), what: 'sphere of the same volume' };
  }
  if (bs.length === 2 && bs.every((b) => b.type === 'circle') && c.mode === 't' && c.value === 0 &&
      problem.initial.type === 'auto') {
    const [a, b] = bs;
    const axis = sub(b.center, a.center);
    const h2 = norm(axis);
    if (h2 === 0 || Math.abs(a.radius - b.radius) > 1e-12 * a.radius) return null;
    const dir = axis.map((x) => x / h2);
    if (Math.abs(Math.abs(dot(dir, a.normal)) - 1) > 1e-9 || Math.abs(Math.abs(dot(dir, b.normal)) - 1) > 1e-9) return null;
    const neck = catenoidNeck(h2 / 2, a.radius);
    if (neck === null) return null;
    return { area: Math.PI * neck * (h2 + neck * Math.sinh(h2 / neck)), what: 'catenoid' };
  }
  if (bs.length === 1 && bs[0].type === 'circle' && c.mode === 'pressure' && problem.initial.type === 'auto' && c.value !== 0) {
    // p = 2H = 2 / R_s; the cap over a ring of radius R is the smaller one, h = R_s - sqrt(R_s² - R²).
    const R = bs[0].radius, Rs = 2 / Math.abs(c.value);
    if (Rs < R) return null;
    const h = Rs - Math.sqrt(Rs * Rs - R * R);
    return { area: Math.PI * (R * R + h * h), what: 'spherical cap' };
  }
  if (bs.length === 1 && bs[0].type === 'circle' && c.mode === 'volume' && problem.initial.type === 'auto') {
    const R = bs[0].radius;
    // Unit-ring formula scaled by R: V = π h (3R² + h²) / 6, A = π (R² + h²).
    let h = R;
    for (let it = 0; it < 100; ++it) {
      const f = (Math.PI * h * (3 * R * R + h * h)) / 6 - c.value;
      const df = (Math.PI * (3 * R * R + 3 * h * h)) / 6;
      h -= f / df;
    }
    return { area: Math.PI * (R * R + h * h), what: 'spherical cap' };
  }
  return null;
}

const capVolume = (r, h) => (Math.PI * h * h * (3 * r - h)) / 3;

/**
 * The standard double bubble enclosing volumes v1 and v2 (docs/METHOD.md section 8): outer spheres
 * of radii r1 >= r2 whose centres are d apart with d² = r1² + r2² - r1 r2 (the caps meet at
 * 120°), and the wall, a cap of radius r3 with 1/r3 = 1/r2 - 1/r1 bulging into the larger
 * bubble. The shape depends on q = r2 / r1 only; q is found by bisection on v2 / v1 (increasing
 * in q), then the size from v1. Returns {area, r1, r2, r3, d}, the bodies in the given order's
 * sizes (r1 for max(v1, v2)).
 */
export function standardDoubleBubble(v1, v2) {
  const big = Math.max(v1, v2), small = Math.min(v1, v2);
  const shape = (r1, r2) => {
    const d = Math.sqrt(r1 * r1 + r2 * r2 - r1 * r2);
    const a = (r1 * r1 - r2 * r2 + d * d) / (2 * d);  // the junction circle's plane, from centre 1
    const rho2 = r1 * r1 - a * a;                      // its radius squared
    let lens = 0, wall = Math.PI * rho2, r3 = Infinity;
    if (r2 < r1) {
      r3 = 1 / (1 / r2 - 1 / r1);
      const h3 = r3 - Math.sqrt(r3 * r3 - rho2);
      lens = capVolume(r3, h3);
      wall = 2 * Math.PI * r3 * h3;
    }
    const h1 = r1 - a, h2 = r2 - (d - a);  // the caps cut off each ball by the junction plane
    return {
      v1: (4 / 3) * Math.PI * r1 ** 3 - capVolume(r1, h1) - lens,
      v2: (4 / 3) * Math.PI * r2 ** 3 - capVolume(r2, h2) + lens,
      area: 4 * Math.PI * r1 * r1 - 2 * Math.PI * r1 * h1 + 4 * Math.PI * r2 * r2 - 2 * Math.PI * r2 * h2 + wall,
      r3, d,
    };
  };
  let lo = 1e-6, hi = 1;
  for (let it = 0; it < 200; ++it) {
    const q = 0.5 * (lo + hi);
    const s = shape(1, q);
    if (s.v2 / s.v1 < small / big) lo = q; else hi = q;
  }
  const q = 0.5 * (lo + hi);
  const unit = shape(1, q);
  const k = Math.cbrt(big / unit.v1);
  return { area: unit.area * k * k, r1: k, r2: q * k, r3: unit.r3 * k, d: unit.d * k };
}

export { boundaryPoints };
