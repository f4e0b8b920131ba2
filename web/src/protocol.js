// The session protocol (protocol/schema/client_message.schema.json): message constructors, the
// problem document built from the client state, and error pointers mapped back to problem
// fields. Knows nothing about sockets or the page.
import { ringPoint } from './geometry.js';
import { bandMesh, meshToObj } from './presets.js';

export const PROTOCOL = 1;

const message = (type, body = {}) => ({ protocol: PROTOCOL, type, ...body });

export const startMessage = (problem, options) => message('start', { problem, options });
export const setControlMessage = (control) => message('set_control', { control });
/** A cluster's body controls and cable lengths mid-run: {bodies: [...]}, {cables: [...]} or both. */
export const setShapeMessage = ({ bodies, cables }) => message('set_control', {
  ...(bodies ? { bodies } : {}),
  ...(cables ? { cables: cables.map((length) => ({ length })) } : {}),
});
export const setBoundariesMessage = (boundaries, warmStart = true) =>
  message('set_boundaries', { boundaries, warm_start: warmStart });
export const setVerticesMessage = (vertices) => message('set_vertices', { vertices });
export const pauseMessage = () => message('pause');
export const resumeMessage = () => message('resume');
export const stepMessage = (count) => message('step', { count });
export const stopMessage = () => message('stop');
export const exportMessage = (format) => message('export', { format });

/** The protocol's control object: {t}, {t: "auto"}, {pressure} or {volume}. */
export function controlJson(control) {
  if (control.mode === 't_auto') return { t: 'auto' };
  return { [control.mode]: control.value };
}

/**
 * One boundary as the protocol has it. A ring whose curve came from a mesh's boundary loop
 * carries `angles` (the loop vertices' angles in its frame) and goes out as the polyline
 * through those angles, so every boundary vertex keeps its arc-length parameter on a warm
 * start (engine/warm_start.hpp).
 */
export function boundaryJson(b) {
  if (b.type === 'circle' && b.angles) {
    return { type: 'polyline', points: b.angles.map((s) => ringPoint(b, s)) };
  }
  if (b.type === 'circle') {
    return { type: 'circle', center: b.center.slice(), normal: b.normal.slice(), radius: b.radius };
  }
  if (b.type === 'on_surface') {
    return { type: 'on_surface', surface: surfaceJson(b.surface), center: b.center.slice(), radius: b.radius };
  }
  if (b.type === 'cable') {
    return { type: 'cable', from: b.from.slice(), to: b.to.slice(), length: b.length };
  }
  const out = { type: 'polyline', points: b.points.map((p) => p.slice()) };
  if (b.closed === false) out.closed = false;
  return out;
}

/** A support surface as the protocol has it: only the fields of its type. */
export function surfaceJson(s) {
  if (s.type === 'plane') return { type: 'plane', point: s.point.slice(), normal: s.normal.slice() };
  if (s.type === 'sphere') return { type: 'sphere', center: s.center.slice(), radius: s.radius };
  return { type: 'cylinder', point: s.point.slice(), axis: s.axis.slice(), radius: s.radius };
}

/** A cluster body: exactly one of volume and pressure; the radius when set (needed with pressure). */
export function bodyJson(b) {
  const out = { center: b.center.slice(), [b.mode]: b.value };
  if (b.radius > 0 || b.mode === 'pressure') out.radius = b.radius;
  return out;
}

/**
 * What a live cluster or cable problem can change without a restart (set_control's bodies and
 * cables, set_boundaries moving a cluster's table): {bodies, cables, support}, each null when the
 * problem has none, and `fixed`, the rest of the problem as text. When `fixed` differs from the
 * started one, the edit needs a restart.
 */
export function liveShape(state) {
  const cluster = Boolean(state.bodies && state.bodies.length);
  const cables = state.boundaries.filter((b) => b.type === 'cable');
  const rest = {
    boundaries: state.boundaries.map((b) => (b.type === 'cable' ? { ...boundaryJson(b), length: null } : boundaryJson(b))),
    bodies: cluster ? state.bodies.map((b) => ({ center: b.center, radius: b.radius })) : [],
    support: state.support ? { type: state.support.type, normal: state.support.normal } : null,
    process: state.process ? true : null,
  };
  return {
    bodies: cluster ? state.bodies.map((b) => ({ [b.mode]: b.value })) : null,
    cables: cables.length ? cables.map((c) => c.length) : null,
    support: cluster && state.support ? surfaceJson(state.support) : null,
    fixed: JSON.stringify(rest),
  };
}

/**
 * Can a live session take boundary edits by set_boundaries (a warm start)? For fixed closed
 * curves and the supports of on_surface boundaries (a plate pushed closer: the contact lines
 * follow it); cables, open polylines, clusters and processes are edited before a start, and the
 * edit applies at the next start.
 */
export function liveEditable(state) {
  return !(state.bodies && state.bodies.length) && !state.process &&
    state.boundaries.every((b) => b.type === 'circle' || b.type === 'on_surface' ||
      (b.type === 'polyline' && b.closed !== false));
}

/** A boundary as set_boundaries carries it: curves as in a problem, a contact line by its support. */
export function movedBoundaryJson(b) {
  if (b.type === 'on_surface') return { type: 'on_surface', surface: surfaceJson(b.surface) };
  return boundaryJson(b);
}

/**
 * The problem document for `start`. A band (two interlaced rings) is generated here as an OBJ
 * mesh; its loops' angles are written back into the rings so later edits map onto the engine's
 * curves. Returns {problem, note}.
 */
export function problemJson(state) {
  const p = {
    control: controlJson(state.control),
    boundary_mode: state.boundaryMode,
    max_iterations: state.maxIterations,
  };
  if (state.tolerance) p.tolerance = state.tolerance;
  if (state.bodies && state.bodies.length) {
    // A cluster: each body has its own volume or pressure; a control would be refused (/control).
    delete p.control;
    p.bodies = state.bodies.map(bodyJson);
    if (state.support) p.support = surfaceJson(state.support);
  }
  if (state.process) {
    p.process = { to: state.process.to.map(boundaryJson), steps: state.process.steps };
  }
  if (state.sweep) {
    // A sweep replaces the control (docs/USAGE.md, Stability, forces and sweeps).
    p.sweep = { ...state.sweep };
  }
  if (state.stability) p.stability = true;
  if (state.units) p.units = { ...state.units };
  const initial = state.initial;
  if (initial.type === 'band') {
    const [a, b] = state.boundaries;
    const mesh = bandMesh(a, b, state.vertices);
    const ns = mesh.ns;
    const angles = [];
    for (let i = 0; i < ns; ++i) angles.push((2 * Math.PI * i) / ns);
    // Loop 0 is ring a from vertex 0 forwards; loop 1 is ring b from vertex 1 backwards
    // (engineBoundaryLoops on this mesh; checked in the band's generator comment).
    a.angles = angles.slice();
    b.angles = angles.map((_, k) => angles[(1 - k + ns) % ns]);
    p.initial = { type: 'mesh', format: 'obj', data: meshToObj(mesh.positions, mesh.indices) };
  } else if (initial.type === 'mesh') {
    p.initial = { type: 'mesh', format: initial.format, data: initial.data };
  } else {
    p.initial = { ...initial };
    delete p.initial.generated;
    // The engine's one-sided band over a double loop (not the client's two-ring band mesh).
    if (p.initial.type === 'one_sided_band') p.initial = { type: 'band' };
    if (!p.bodies) p.boundaries = state.boundaries.map(boundaryJson);
    p.vertices = state.vertices;
  }
  return p;
}

/** A pointer relative to the problem: "/problem/control/t" and "/control/t" both give "/control/t". */
export function problemPointer(pointer) {
  return pointer.startsWith('/problem/') || pointer === '/problem' ? pointer.slice('/problem'.length) : pointer;
}

/**
 * The ids of the error slots for an error's JSON pointer, most specific first: the page shows
 * the message in the first slot it has. "/problem/boundaries/0/radius" and the set_boundaries
 * pointer "/boundaries/0/radius" both give b0-radius-err, then b0-err, then boundaries-err.
 * A support surface's fields: "/boundaries/0/surface/normal/1" gives b0-surface-normal-err,
 * b0-surface-err, b0-err, boundaries-err; "/support/normal" support-normal-err, support-err.
 * Bodies: "/bodies/1/volume" and "/bodies/1/pressure" give body1-value-err (one field with
 * its kind beside it), then body1-err, bodies-err. Processes: "/process/steps" gives
 * process-steps-err; "/process/to/0/points" process-to0-err, process-to-err, process-err.
 *
 * The engine keeps on_surface boundaries and cables in their own lists: should a pointer
 * "/cables/k/..." or "/surface_boundaries/k/..." come back untranslated, `boundaries` (the
 * document's boundaries, or the client's) turns it into "/boundaries/j/..." of the k-th cable
 * or on_surface boundary.
 * Anything else ("", "/type", "/format") goes to run-err, which the caller may replace by
 * the slot of the action that failed (a batch job's).
 */
export function errorSlotsForPointer(pointer, boundaries = null) {
  let p = problemPointer(pointer);
  const engineList = /^\/(cables|surface_boundaries)\/(\d+)(.*)$/.exec(p);
  if (engineList && boundaries) {
    const kind = engineList[1] === 'cables' ? 'cable' : 'on_surface';
    const at = boundaries.map((b, j) => (b.type === kind ? j : -1)).filter((j) => j >= 0)[Number(engineList[2])];
    if (at !== undefined) p = `/boundaries/${at}${engineList[3]}`;
  }
  const surf = /^\/boundaries\/(\d+)\/surface(?:\/(type|point|normal|center|radius|axis))?/.exec(p);
  if (surf) {
    const i = surf[1];
    return [...(surf[2] ? [`b${i}-surface-${surf[2]}-err`] : []), `b${i}-surface-err`, `b${i}-err`, 'boundaries-err'];
  }
  const m = /^\/boundaries\/(\d+)(?:\/(center|normal|radius|points|closed|from|to|length))?/.exec(p);
  if (m) return [...(m[2] ? [`b${m[1]}-${m[2]}-err`] : []), `b${m[1]}-err`, 'boundaries-err'];
  const body = /^\/bodies\/(\d+)(?:\/(center|volume|pressure|radius))?/.exec(p);
  if (body) {
    const field = body[2] === 'volume' || body[2] === 'pressure' ? 'value' : body[2];
    return [...(field ? [`body${body[1]}-${field}-err`] : []), `body${body[1]}-err`, 'bodies-err'];
  }
  const support = /^\/support(?:\/(type|point|normal))?/.exec(p);
  if (support) return [...(support[1] ? [`support-${support[1]}-err`] : []), 'support-err'];
  const to = /^\/process\/to(?:\/(\d+))?/.exec(p);
  if (to) return [...(to[1] !== undefined ? [`process-to${to[1]}-err`] : []), 'process-to-err', 'process-err'];
  if (/^\/process\/steps(\/|$)/.test(p)) return ['process-steps-err', 'process-err'];
  const table = [
    ['/control', 'control-err'], ['/vertices', 'vertices-err'], ['/boundaries', 'boundaries-err'],
    ['/initial', 'initial-err'], ['/boundary_mode', 'boundary-mode-err'], ['/options', 'options-err'],
    ['/bodies', 'bodies-err'], ['/process', 'process-err'], ['/support', 'support-err'],
    ['/cables', 'boundaries-err'], ['/surface_boundaries', 'boundaries-err'],
  ];
  for (const [prefix, id] of table) if (p === prefix || p.startsWith(prefix + '/')) return [id];
  return ['run-err'];
}
