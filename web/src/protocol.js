// The session protocol (protocol/schema/client_message.schema.json): message constructors, the
// problem document built from the client state, and error pointers mapped back to problem
// fields. Knows nothing about sockets or the page.
import { ringPoint } from './geometry.js';
import { bandMesh, meshToObj } from './presets.js';

export const PROTOCOL = 1;

const message = (type, body = {}) => ({ protocol: PROTOCOL, type, ...body });

export const startMessage = (problem, options) => message('start', { problem, options });
export const setControlMessage = (control) => message('set_control', { control });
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
  return { type: 'polyline', points: b.points.map((p) => p.slice()) };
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
    tolerance: state.tolerance,
  };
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
    p.boundaries = state.boundaries.map(boundaryJson);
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
 * Anything else ("", "/type", "/format") goes to run-err, which the caller may replace by
 * the slot of the action that failed (a batch job's).
 */
export function errorSlotsForPointer(pointer) {
  const p = problemPointer(pointer);
  const m = /^\/boundaries\/(\d+)(?:\/(center|normal|radius|points))?/.exec(p);
  if (m) return [...(m[2] ? [`b${m[1]}-${m[2]}-err`] : []), `b${m[1]}-err`, 'boundaries-err'];
  const table = [
    ['/control', 'control-err'], ['/vertices', 'vertices-err'], ['/boundaries', 'boundaries-err'],
    ['/initial', 'initial-err'], ['/boundary_mode', 'boundary-mode-err'], ['/options', 'options-err'],
  ];
  for (const [prefix, id] of table) if (p === prefix || p.startsWith(prefix + '/')) return [id];
  return ['run-err'];
}
