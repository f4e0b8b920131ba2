// The Plateau web client: one state object, the controls bound to it, the live session over
// WebSocket, and the batch-job list over REST. Speaks only the protocol (protocol/schema/).
import { Connection } from './connection.js';
import { Viewer } from './viewer.js';
import { BoundaryEditor } from './editor.js';
import { renderBoundaryPanel, syncPanelValues, addBody } from './boundary_panel.js';
import { localErrors, showServerError, clearServerErrors, readNumber, num, showChecks, setPointerContext } from './fields.js';
import * as THREE from 'three';
import { PRESETS, analyticArea, bandMesh, ring as presetRing } from './presets.js';
import * as P from './protocol.js';
import { boundaryPoints, boundaryCloses, angleHistogram, sub, norm, add, scale, dot, normalize, ringPoint,
  bodyStartRadius, cableLengthsFromMesh } from './geometry.js';
import { checkProblem } from './checks.js';
import { resultsView, renderResults } from './results.js';
import { linePlot, histogramPlot, branchPlot } from './plots.js';
import { drawLegend } from './colormap.js';
import { importFile, parseMesh } from './importer.js';
import { Jobs } from './jobs.js';

const $ = (id) => document.getElementById(id);

/** Everything the page shows and sends. */
const state = {
  presetId: 'catenoid',
  boundaries: [],
  bodies: [],             // a bubble cluster's bodies: {center, mode: volume | pressure, value, radius}
  support: null,          // the table a cluster rests on: {type: 'plane', point, normal}
  process: null,          // a boundary process: {to: [boundaries], steps}
  frameCables: [],        // cable lengths measured on the last frame
  initial: { type: 'auto' },
  control: { mode: 't', value: 0 },
  ranges: {},
  vertices: 1000,
  boundaryMode: 'slide',
  maxIterations: 20000,
  tolerance: null,       // null: the server's default stopping test (centroid_tolerance)
  frameFormat: 'draco',
  session: 'idle',        // idle | starting | running | paused | converged | stopped
  started: false,         // the server holds a model for this page's session
  status: null,           // the last status message
  report: null,           // the last done message's report
  history: { iteration: [], energy: [], area: [], volume: [], grad: [] },
  components: 0,
  fitPending: true,
  exports: [],
};

let connection = null;
let viewer = null;
let editor = null;
let jobs = null;

// ---------------------------------------------------------------------------------------------
// Sending.

const live = () => state.started && connection && connection.open;

function send(msg) {
  if (!connection || !connection.send(msg)) {
    $('run-err').textContent = 'not connected to the server';
    return false;
  }
  return true;
}

function throttle(fn, ms) {
  let last = 0, timer = null, args = null;
  return (...a) => {
    args = a;
    const now = performance.now();
    clearTimeout(timer);
    if (now - last >= ms) {
      last = now;
      fn(...args);
    } else {
      timer = setTimeout(() => { last = performance.now(); fn(...args); }, ms - (now - last));
    }
  };
}

const sendControl = throttle(() => {
  if (live()) send(P.setControlMessage(P.controlJson(state.control)));
}, 150);

const sendBoundaries = throttle(() => {
  if (live() && P.liveEditable(state)) send(P.setBoundariesMessage(state.boundaries.map(P.movedBoundaryJson), true));
}, 150);

/**
 * A cluster's body controls, its table and cable lengths go to a live session as they change
 * (a warm start); true when the edit was one of those (sent, or waiting for the throttle), false
 * when it changed something only a restart applies.
 */
function shapeEdited() {
  const now = P.liveShape(state);
  if (!state.liveBase || now.fixed !== state.liveBase.fixed || (!now.bodies && !now.cables)) return false;
  sendShape();
  return true;
}

const sendShape = throttle(() => {
  if (!live()) return;
  const now = P.liveShape(state);
  const sent = state.liveSent;
  const changed = (a, b) => JSON.stringify(a) !== JSON.stringify(b);
  const bodies = now.bodies && changed(now.bodies, sent.bodies) ? now.bodies : null;
  const cables = now.cables && changed(now.cables, sent.cables) ? now.cables : null;
  if (bodies || cables) send(P.setShapeMessage({ bodies, cables }));
  if (now.support && changed(now.support, sent.support)) {
    send(P.setBoundariesMessage([{ type: 'on_surface', surface: now.support }], true));
  }
  state.liveSent = now;
}, 150);

/** The client's problem checks beside their fields; true when there is nothing to fix. */
function runChecks() {
  const findings = checkProblem(state);
  showChecks(findings);
  return findings.length === 0;
}

function start() {
  if (localErrors.size || !runChecks()) {
    $('run-err').textContent = 'fix the fields marked in red first';
    return;
  }
  clearServerErrors();
  $('run-err').textContent = '';
  let problem;
  try {
    problem = P.problemJson(state);
  } catch (e) {
    $('initial-err').textContent = String(e.message || e);
    return;
  }
  state.history = { iteration: [], energy: [], area: [], volume: [], grad: [] };
  state.report = null;
  state.components = 0;
  state.fitPending = true;
  state.frameCables = [];
  state.editNoted = false;
  viewer.setOverlays([]);
  if (!send(P.startMessage(problem, { frame_format: state.frameFormat, max_frame_rate: 20 }))) return;
  state.started = true;
  state.session = 'starting';
  state.liveBase = state.liveSent = P.liveShape(state);
  logEvent('start: ' + describeProblem());
  // A mesh-initial problem takes its curves from the mesh; edits made before the start follow.
  if (state.initial.type === 'mesh' && state.boundariesEdited) sendBoundaries();
  state.boundariesEdited = false;
  updateButtons();
  schedulePlots();
}

function describeProblem() {
  const c = state.bodies.length ? state.bodies.map((b) => `${b.mode} ${b.value}`).join(', ')
    : state.control.mode === 't_auto' ? 't = auto' : `${state.control.mode} = ${state.control.value}`;
  return `${PRESETS[state.presetId] ? PRESETS[state.presetId].label : 'imported'}, ${c}`;
}

// ---------------------------------------------------------------------------------------------
// Incoming messages.

function onText(msg) {
  switch (msg.type) {
    case 'status': onStatus(msg); break;
    case 'event': onEvent(msg); break;
    case 'error': onError(msg); break;
    case 'done': onDone(msg); break;
    case 'export_result': onExport(msg); break;
    default: break;
  }
}

function onStatus(s) {
  const first = !state.status || state.session === 'starting';
  state.status = s;
  state.session = s.state;
  if (first) clearServerErrors();
  const h = state.history;
  const n = h.iteration.length;
  if (n && s.iteration < h.iteration[n - 1]) {
    for (const k of Object.keys(h)) h[k].length = 0;
  }
  // The status sent before a run's first iteration has no metrics yet (all zero).
  const empty = s.iteration === 0 && s.area === 0 && s.energy === 0;
  if (!empty && (!n || s.iteration !== h.iteration[h.iteration.length - 1])) {
    h.iteration.push(s.iteration);
    h.energy.push(s.energy);
    h.area.push(s.area);
    h.volume.push(s.volume);
    h.grad.push(s.grad_norm);
    if (h.iteration.length > 4000) for (const k of Object.keys(h)) h[k] = h[k].filter((_, i) => i % 2 === 0);
  }
  if (state.components && s.components !== state.components) {
    // More components: a neck was cut; fewer: a chopped-off piece vanished.
    logEvent(s.components > state.components ? `split into ${s.components} components` : `${s.components} component${s.components > 1 ? 's' : ''} left`);
  }
  state.components = s.components;
  showMetrics();
  showResults();
  updateButtons();
  schedulePlots();
}

function onEvent(e) {
  // Events of a process carry their step (the first solve is step 0).
  const step = e.step !== undefined ? e.step : (e.data && e.data.step);
  if (Number.isInteger(step)) state.eventStep = step;
  const at = Number.isInteger(step) && state.process ? `step ${step}: ` : '';
  if (e.kind === 'process_step') {
    logEvent(`process: ${e.message}`);
    showResults();
  } else if (e.kind === 'topology_change') {
    logEvent(`${at}topology change: ${e.message}`);
  } else if (e.kind === 'converged') {
    logEvent(`converged: ${e.message}`);
  } else if (e.kind === 'going_away') {
    // The server drains (SIGTERM): the connection closes next and the client reconnects.
    window.plateau.goingAway += 1;
    setConn('lost', `the server is going away: ${e.message}`);
    logEvent(`the server is going away: ${e.message}`);
    if (connection) connection.goingAway(e.message);
  } else {
    logEvent(`${at}${e.kind.replace(/_/g, ' ')}: ${e.message}`);
  }
}

function onError(e) {
  showServerError(e);
  logEvent(`error (${e.code}) at ${e.pointer || 'the request'}: ${e.message}`);
  if (state.session === 'starting') {
    state.started = false;
    state.session = 'idle';
  }
  updateButtons();
}

function onDone(d) {
  state.report = d.report;
  state.session = d.reason === 'converged' ? 'converged' : 'stopped';
  logEvent(`done (${d.reason}) after ${d.report.iterations} iterations: area ${d.report.area}`);
  const branch = d.report.sweep || d.report.process;
  if (branch && branch.branch_end) logEvent(`end of the branch: ${branch.branch_message}`);
  showMetrics();
  showResults();
  showStability(d.report);
  showBranch(d.report);
  showForces(d.report);
  updateButtons();
}

/** The stability verdict of a report (problem field stability, or any sweep). */
function showStability(report) {
  const el = $('m-stability');
  const s = report && report.stability;
  if (!s || s.error) {
    el.textContent = s && s.error ? `not analysed: ${s.error}` : '–';
    el.dataset.value = '';
    return;
  }
  const judged = s.judged_under === 'fixed_volume' ? s.fixed_volume : s.fixed_pressure;
  const under = s.judged_under === 'fixed_volume' ? 'fixed volume' : 'fixed pressure';
  const lowest = judged && Number.isFinite(judged.lowest_nonrigid) ? `, λ ${judged.lowest_nonrigid.toPrecision(4)}` : '';
  el.textContent = `${s.stable ? 'stable' : 'unstable'} under ${under} (index ${judged.index}, nullity ${judged.nullity}${lowest})`;
  el.dataset.value = s.stable ? 'stable' : 'unstable';
}

/**
 * The branch plots of a sweep or a stability-judged process: pressure against volume, and area
 * against the swept parameter (a process: against its step), stable steps as filled dots on a
 * solid line, unstable or unconverged ones as open red circles on a dashed one.
 */
function showBranch(report) {
  const canvas = $('plot-branch');
  const areaCanvas = $('plot-branch-area');
  const branch = report && (report.sweep || report.process);
  const steps = branch ? branch.per_step.filter((s) => s.stability || s.converged !== undefined) : [];
  if (!steps.length) {
    canvas.hidden = true;
    areaCanvas.hidden = true;
    canvas.dataset.points = '0';
    areaCanvas.dataset.points = '0';
    return;
  }
  const stable = (s) => Boolean(s.converged && s.stability && s.stability.stable);
  const end = branch.branch_end ? ' (end of the branch)' : '';
  const pv = steps.map((s) => ({ x: s.volume, y: s.stability ? s.stability.pressure : s.pressure, stable: stable(s) }));
  branchPlot(canvas, pv, `branch: pressure against volume${end}`);
  const parameter = report.sweep ? `the ${report.sweep.control}` : 'the step';
  const av = steps.map((s, k) => ({ x: Number.isFinite(s.parameter) ? s.parameter : (Number.isInteger(s.step) ? s.step : k), y: s.area, stable: stable(s) }));
  branchPlot(areaCanvas, av, `branch: area against ${parameter}${end}`);
}


/**
 * Reaction arrows: each boundary's resultant force (report.forces.boundaries, in document
 * order) drawn from the centroid of its curve, scaled so the largest is half the view's span.
 */
function showForces(report) {
  const forces = report && report.forces && report.forces.boundaries;
  state.forceArrows = [];
  if (!forces || !forces.length) return;
  const largest = Math.max(...forces.map((f) => (f ? Math.hypot(...f.force) : 0)));
  if (!(largest > 0)) return;
  const pts = state.boundaries.flatMap((b) => boundaryPoints(b, 32));
  let span = 1;
  if (pts.length) {
    const lo = [0, 1, 2].map((k) => Math.min(...pts.map((p) => p[k])));
    const hi = [0, 1, 2].map((k) => Math.max(...pts.map((p) => p[k])));
    span = Math.max(1e-9, ...[0, 1, 2].map((k) => hi[k] - lo[k]));
  }
  const scale = (0.5 * span) / largest;
  forces.forEach((f, i) => {
    const b = state.boundaries[i];
    if (!f || !b) return;
    const bp = boundaryPoints(b, 32);
    if (!bp.length) return;
    const c = [0, 1, 2].map((k) => bp.reduce((a, p) => a + p[k], 0) / bp.length);
    const d = f.force.map((v) => v * scale);
    const tip = c.map((v, k) => v + d[k]);
    const len = Math.hypot(...d);
    if (!(len > 0)) return;
    // Two head strokes in a plane containing the arrow.
    const u = d.map((v) => v / len);
    const side = Math.abs(u[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
    const n = [u[1] * side[2] - u[2] * side[1], u[2] * side[0] - u[0] * side[2], u[0] * side[1] - u[1] * side[0]];
    const nl = Math.hypot(...n);
    const head = (sgn) => tip.map((v, k) => v - 0.2 * len * u[k] + sgn * 0.1 * len * n[k] / nl);
    state.forceArrows.push({ points: [c, tip], closed: false, colour: FORCE_COLOUR });
    state.forceArrows.push({ points: [head(1), tip, head(-1)], closed: false, colour: FORCE_COLOUR });
  });
  viewer.setOverlays(state.forceArrows);
  document.body.dataset.forceArrows = String(state.forceArrows.length / 2);
}

function onExport(x) {
  let bytes;
  if (x.encoding === 'base64') {
    const bin = atob(x.data);
    bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
  } else {
    bytes = new TextEncoder().encode(x.data);
  }
  state.exports.push({ format: x.format, bytes: bytes.length });
  const types = { glb: 'model/gltf-binary', stl: 'model/stl', obj: 'model/obj' };
  const url = URL.createObjectURL(new Blob([bytes], { type: types[x.format] || 'application/octet-stream' }));
  const a = document.createElement('a');
  a.href = url;
  a.download = `plateau-${state.presetId}.${x.format}`;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
  logEvent(`exported ${x.format.toUpperCase()} (${bytes.length} bytes)`);
}

function onFrame(buffer) {
  viewer.pushFrame(buffer);
}

function onSurface(stats, geometry) {
  const pos = geometry.attributes.position.array;
  const idx = geometry.index ? geometry.index.array : null;
  if (idx) state.angles = angleHistogram(pos, idx);
  measureCables(stats, pos, idx);
  if (state.fitPending) {
    state.fitPending = false;
    fitView();
  }
  $('m-min-angle').textContent = state.angles ? `${state.angles.min.toFixed(1)}°` : '–';
  drawLegendNow();
  schedulePlots();
  document.body.dataset.frames = String(Number(document.body.dataset.frames || 0) + 1);
}

/**
 * Each cable's current length: from the frame's extras when the server puts it there, else
 * measured on the frame's mesh (its boundary run between the cable's ends, geometry.js), and
 * its path drawn over the film.
 */
function measureCables(stats, pos, idx) {
  const cables = state.boundaries.filter((b) => b.type === 'cable');
  if (!cables.length || !idx) return;
  const measured = cableLengthsFromMesh(pos, idx, state.boundaries);
  const extras = (stats.extras && stats.extras.cables) || [];
  state.frameCables = cables.map((_, i) => (extras[i] && Number.isFinite(extras[i].length) ? extras[i].length
    : measured[i] ? measured[i].length : null));
  viewer.setOverlays(measured.filter(Boolean).map((m) => ({ points: m.points, closed: false, colour: CABLE_COLOUR })));
  let k = 0;
  state.boundaries.forEach((b, i) => {
    if (b.type !== 'cable') return;
    const el = $(`b${i}-now`);
    const v = state.frameCables[k++];
    if (el) {
      el.textContent = v === null ? '–' : num(Number(v.toPrecision(7)));
      el.dataset.value = v === null ? '' : String(v);
    }
  });
  showResults();
}

// ---------------------------------------------------------------------------------------------
// Showing.

const CABLE_COLOUR = 0x0a7fc4;
const FORCE_COLOUR = 0x1a9a3a;
const BODY_COLOUR = 0xc0306a;
const TARGET_COLOUR = 0x7a8596;

/** Bodies, per-cable and contact results, the film's sides and the process step. */
function showResults() {
  renderResults($('results'), resultsView({ report: state.report, status: state.status, frameCables: state.frameCables, state }));
}

/** Three great circles of the sphere a body starts from (on a table: the part above it). */
function bodyOutline(body) {
  const r = bodyStartRadius(body, state.support);
  if (!(r > 0)) return [];
  const table = state.support;
  const n = table ? normalize(table.normal) : null;
  return [[[1, 0, 0], [0, 1, 0]], [[0, 1, 0], [0, 0, 1]], [[0, 0, 1], [1, 0, 0]]].map(([u, v]) => {
    const pts = [];
    for (let k = 0; k < 64; ++k) {
      let p = ringPoint({ center: body.center, radius: r, u, v }, (2 * Math.PI * k) / 64);
      const h = n ? dot(sub(p, table.point), n) : 0;
      if (h < 0) p = sub(p, scale(n, h));  // below the table: onto it
      pts.push(p);
    }
    return { points: pts, closed: true, colour: BODY_COLOUR, opacity: 0.7 };
  });
}

/** The boundaries (cables in their own colour, dashed until a frame shows them), a process's
 * target curves, the bodies' starting spheres and the support surfaces. */
function drawScene() {
  const items = state.boundaries.map((b) => ({
    points: boundaryPoints(b), closed: boundaryCloses(b),
    colour: b.type === 'cable' ? CABLE_COLOUR : undefined,
    dashed: b.type === 'cable' ? 0.03 * Math.max(norm(sub(b.to, b.from)), 1e-3) : 0,
  }));
  if (state.process) {
    for (const t of state.process.to) items.push({ points: boundaryPoints(t), closed: boundaryCloses(t), colour: TARGET_COLOUR, opacity: 0.6 });
  }
  for (const body of state.bodies) items.push(...bodyOutline(body));
  viewer.setCurves(items);
  const surfaces = state.boundaries.filter((b) => b.type === 'on_surface').map((b) => b.surface);
  if (state.support && state.bodies.length) surfaces.push(state.support);
  const b = sceneBounds();
  viewer.setSupports(surfaces, b.center, b.radius);
}

/** A sphere about what the problem draws (boundaries, target curves, bodies). */
function sceneBounds() {
  const pts = state.boundaries.flatMap((bd) => boundaryPoints(bd, 32));
  if (state.process) pts.push(...state.process.to.flatMap((bd) => boundaryPoints(bd, 32)));
  for (const body of state.bodies) {
    const r = bodyStartRadius(body, state.support) || 0.5;
    for (const d of [[1, 0, 0], [0, 1, 0], [0, 0, 1]]) pts.push(add(body.center, scale(d, r)), add(body.center, scale(d, -r)));
  }
  if (pts.length === 0) return { center: [0, 0, 0], radius: 1.2 };
  const c = scale(pts.reduce((a, p) => add(a, p), [0, 0, 0]), 1 / pts.length);
  return { center: c, radius: Math.max(1e-3, ...pts.map((p) => norm(sub(p, c)))) };
}

const fmt = (v, digits = 7) => (v === null || v === undefined || !Number.isFinite(v) ? '–' : (Math.abs(v) !== 0 && (Math.abs(v) < 1e-4 || Math.abs(v) >= 1e6) ? v.toExponential(3) : Number(v.toPrecision(digits)).toString()));

function setMetric(id, value, digits) {
  const el = $(id);
  el.textContent = fmt(value, digits);
  el.dataset.value = value === null || value === undefined ? '' : String(value);
}

function showMetrics() {
  const s = state.status;
  if (!s) return;
  setMetric('m-iteration', s.iteration);
  $('m-state').textContent = s.converged ? 'converged' : s.state;
  setMetric('m-area', s.area, 8);
  setMetric('m-volume', s.volume, 8);
  setMetric('m-energy', s.energy, 6);
  setMetric('m-grad', s.grad_norm, 3);
  setMetric('m-t', s.t, 5);
  setMetric('m-pressure', s.pressure, 5);
  $('m-vertices').textContent = `${s.vertices} / ${s.faces}`;
  // The engine's count, as in the status line: a decoded frame's connectivity can part a
  // cluster's sheets at their borders (Draco's connectivity coding splits non-manifold
  // vertices), so counting on the frame said 3 where the engine has 1.
  setMetric('m-components', s.components);
  const exact = analyticArea(state);
  const analytic = $('m-analytic');
  if (exact && Number.isFinite(s.area)) {
    const rel = (s.area - exact.area) / exact.area;
    analytic.textContent = `${exact.area.toFixed(6)} (${rel >= 0 ? '+' : ''}${(100 * rel).toFixed(4)} %)`;
    analytic.dataset.value = String(exact.area);
    analytic.title = exact.what;
  } else {
    analytic.textContent = '–';
    analytic.dataset.value = '';
  }
  document.body.dataset.session = s.converged ? 'converged' : s.state;
  $('status-line').textContent = [
    ...(Number.isInteger(s.step) && state.process ? [`step ${s.step} of ${state.process.steps}`] : []),
    `iteration ${s.iteration}`,
    s.converged ? 'converged' : s.state,
    `${s.components} component${s.components === 1 ? '' : 's'}`,
    `${s.vertices} vertices`,
    `area ${fmt(s.area, 8)}`,
    `volume ${fmt(s.volume, 6)}`,
    `|g| ${fmt(s.grad_norm, 3)}`,
    `${fmt(s.seconds, 3)} s`,
  ].join(' · ');
}

function logEvent(text) {
  const li = document.createElement('li');
  li.textContent = `${new Date().toLocaleTimeString()} ${text}`;
  const list = $('events');
  list.prepend(li);
  while (list.children.length > 40) list.lastChild.remove();
}

let plotsQueued = false;
function schedulePlots() {
  if (plotsQueued) return;
  plotsQueued = true;
  requestAnimationFrame(() => {
    plotsQueued = false;
    const h = state.history;
    linePlot($('plot-energy'), { title: 'energy', x: h.iteration, y: h.energy });
    linePlot($('plot-area'), { title: 'area', x: h.iteration, y: h.area, colour: '#2a8a3a' });
    linePlot($('plot-volume'), { title: 'volume', x: h.iteration, y: h.volume, colour: '#a0522d' });
    linePlot($('plot-grad'), { title: 'gradient norm (log)', x: h.iteration, y: h.grad, log: true, colour: '#7a3aa8' });
    histogramPlot($('plot-angles'), state.angles || null);
  });
}

function drawLegendNow() {
  const legend = $('legend');
  const range = viewer.stats.range;
  legend.style.display = range ? '' : 'none';
  if (range) drawLegend(legend, range, 'mean curvature H (cotangent)');
}

function fitView() {
  const b = viewer.surfaceBounds() || sceneBounds();
  viewer.fit(b.center, b.radius);
  editor.size = 0.03 * b.radius;
  editor.refresh();
}

function updateButtons() {
  const s = state.session;
  const running = s === 'running' || s === 'starting';
  $('btn-pause').disabled = !state.started || !(running || s === 'paused');
  $('btn-pause').textContent = s === 'paused' ? 'Resume' : 'Pause';
  $('btn-step').disabled = !state.started;
  $('btn-start').textContent = state.started ? 'Restart' : 'Start';
  document.body.dataset.session = state.status && state.status.converged && s === 'converged' ? 'converged' : s;
}

// ---------------------------------------------------------------------------------------------
// Boundary edits.

const onPanelChange = (typing) => boundariesChanged(true, { keepPanel: typing });

/** Redraws curves and handles; a final edit of a live session goes to the server. */
function boundariesChanged(final, { keepPanel = null, fromDrag = false } = {}) {
  drawScene();
  editor.refresh();
  if (fromDrag) syncPanelValues(state);
  else if (!keepPanel) renderBoundaryPanel(state, onPanelChange);
  else syncPanelValues(state, keepPanel);
  if (state.initial.type === 'mesh' && !state.started) state.boundariesEdited = true;
  if (state.initial.type === 'band' && !state.started) showInitialPreview();
  if (live() && P.liveEditable(state)) {
    sendBoundaries();
  } else if (live() && shapeEdited()) {
    // sent as set_control (bodies, cables) or set_boundaries (the table)
  } else if (live() && final && !state.editNoted) {
    state.editNoted = true;
    logEvent('live: ring and polyline moves, supports, body volumes and pressures, the table and cable lengths; this edit (curves beside cables, body centres, a process) applies at the next start: Restart');
  }
  if (final) {
    runChecks();
    syncControlWidgets();
    showMetrics();
    showResults();
  }
}

// ---------------------------------------------------------------------------------------------
// Shape control.

function syncControlWidgets() {
  const mode = state.control.mode;
  const slider = $('control-slider'), field = $('control-value');
  const auto = mode === 't_auto';
  // A cluster has no shape control: each body has its own volume or pressure.
  const cluster = state.bodies.length > 0;
  slider.disabled = field.disabled = auto || cluster;
  $('control-mode').disabled = cluster;
  $('control-note').textContent = cluster ? 'A bubble cluster: each body has its own volume or pressure (Bodies).' : '';
  const [lo, hi] = state.ranges[mode === 't_auto' ? 't' : mode] || [-1, 1];
  slider.min = String(lo);
  slider.max = String(hi);
  slider.step = String((hi - lo) / 400);
  if (!auto) {
    slider.value = String(state.control.value);
    field.value = num(state.control.value);
  } else {
    field.value = 'auto';
  }
  $('control-mode').value = mode;
}

function bindControls() {
  $('control-mode').addEventListener('change', () => {
    const mode = $('control-mode').value;
    const s = state.status;
    // Switching keeps the shape: the new control starts from the current measured value.
    let value = 0;
    if (mode === 'pressure' && s && Number.isFinite(s.pressure)) value = s.pressure;
    if (mode === 'volume') value = s && Number.isFinite(s.volume) && s.volume > 0 ? s.volume : (state.ranges.volume || [1, 1])[0];
    if (mode === 't' && s && Number.isFinite(s.t)) value = s.t;
    state.control = { mode, value: Number(value.toPrecision(6)) };
    const [lo, hi] = state.ranges[mode === 't_auto' ? 't' : mode] || [-1, 1];
    if (mode !== 't_auto' && (value < lo || value > hi)) {
      state.ranges[mode] = [Math.min(lo, value), Math.max(hi, value)];
    }
    syncControlWidgets();
    sendControl();
  });
  $('control-slider').addEventListener('input', () => {
    state.control.value = Number($('control-slider').value);
    $('control-value').value = num(state.control.value);
    readNumber($('control-value'), $('control-err'));
    sendControl();
  });
  $('control-value').addEventListener('change', () => {
    const v = readNumber($('control-value'), $('control-err'));
    if (v === null) return;
    state.control.value = v;
    $('control-slider').value = String(v);
    sendControl();
  });
  $('vertices').addEventListener('change', () => {
    const v = readNumber($('vertices'), $('vertices-err'), { integer: true });
    if (v === null || v === state.vertices) return;
    state.vertices = v;
    if (!live()) {
      if (state.initial.type === 'band') showInitialPreview();
    } else if (state.initial.type === 'band') {
      start();  // the band is generated here: a new count is a new initial mesh
    } else if (state.initial.type !== 'mesh') {
      send(P.setVerticesMessage(v));
    }
  });
  $('boundary-mode').addEventListener('change', () => { state.boundaryMode = $('boundary-mode').value; });
  $('btn-add-body').addEventListener('click', () => { addBody(state); boundariesChanged(true); });
  $('frame-format').addEventListener('change', () => { state.frameFormat = $('frame-format').value; });
  $('btn-start').addEventListener('click', start);
  $('btn-pause').addEventListener('click', () => {
    if (state.session === 'paused') send(P.resumeMessage());
    else send(P.pauseMessage());
  });
  $('btn-step').addEventListener('click', () => {
    const n = readNumber($('step-count'), $('run-err'), { integer: true });
    if (n !== null) send(P.stepMessage(n));
  });
  $('btn-reset').addEventListener('click', () => {
    if (live() && (state.session === 'running' || state.session === 'paused')) send(P.stopMessage());
    loadPreset(state.presetId);
  });
  for (const f of ['glb', 'obj', 'stl']) {
    $(`btn-export-${f}`).addEventListener('click', () => {
      $('export-err').textContent = '';
      if (!live()) { $('export-err').textContent = 'start a run first: export saves the live surface'; return; }
      send(P.exportMessage(f));
    });
  }
  $('btn-submit-job').addEventListener('click', () => {
    let problem;
    try { problem = P.problemJson(state); } catch (e) { $('jobs-err').textContent = String(e.message || e); return; }
    jobs.submit(problem, $('job-format').value);
  });
  const view = () => viewer.setOptions({
    shaded: $('view-shaded').checked, wireframe: $('view-wireframe').checked, colour: $('view-colour').value,
  });
  for (const id of ['view-shaded', 'view-wireframe', 'view-colour']) $(id).addEventListener('change', () => { view(); drawLegendNow(); });
  $('view-handles').addEventListener('change', () => { editor.enabled = $('view-handles').checked; editor.refresh(); });
  $('preset').addEventListener('change', () => loadPreset($('preset').value));
  $('import-file').addEventListener('change', async () => {
    const file = $('import-file').files[0];
    if (!file) return;
    $('initial-err').textContent = '';
    try {
      applyImport(await importFile(file), file.name);
    } catch (e) {
      $('initial-err').textContent = `${file.name}: ${e.message || e}`;
    }
  });
}

function applyImport(result, name) {
  if (result.kind === 'problem') {
    const d = result.doc;
    const clientBoundary = (b) => (b.type === 'circle' ? { ...presetRing(b.center, b.normal, b.radius) }
      : b.type === 'polyline' ? { type: 'polyline', points: b.points, ...(b.closed === false ? { closed: false } : {}) }
        : JSON.parse(JSON.stringify(b)));
    state.boundaries = (d.boundaries || []).map(clientBoundary);
    state.bodies = (d.bodies || []).map((b) => ({
      center: b.center, mode: b.pressure !== undefined ? 'pressure' : 'volume',
      value: b.pressure !== undefined ? b.pressure : b.volume, radius: b.radius || 0,
    }));
    state.support = d.support || null;
    state.process = d.process ? { to: (d.process.to || []).map(clientBoundary), steps: d.process.steps || 10 } : null;
    state.sweep = d.sweep || null;
    state.stability = Boolean(d.stability);
    state.units = d.units || null;
    state.initial = d.initial || { type: 'auto' };
    if (d.control) {
      const [mode, value] = Object.entries(d.control)[0];
      state.control = value === 'auto' ? { mode: 't_auto', value: 0 } : { mode, value };
    }
    if (d.vertices) state.vertices = d.vertices;
  } else if (result.kind === 'mesh') {
    Object.assign(state, { bodies: [], support: null, process: null });
    state.boundaries = result.boundaries;
    state.initial = result.initial;
    const m = result.mesh;
    state.vertices = m.positions.length / 3;
  } else {
    Object.assign(state, { bodies: [], support: null, process: null });
    state.boundaries = result.boundaries;
    state.initial = { type: 'auto' };
  }
  state.presetId = 'import';
  ensurePresetOption(name);
  resetSession();
  $('preset-note').textContent = `Imported ${name}: ${state.boundaries.length} boundary loop(s)` +
    (state.initial.type === 'mesh' ? ', the mesh is the initial surface.' : '.');
  refreshAll();
  if (result.kind === 'mesh') showPreviewMesh(result.mesh);
}

/** Shows a mesh-initial preset's generated surface before the run starts. */
function showInitialPreview() {
  if (state.initial.type === 'band') {
    const [a, b] = state.boundaries;
    showPreviewMesh(bandMesh(a, b, state.vertices), false);
  } else if (state.initial.type === 'mesh' && state.initial.generated) {
    showPreviewMesh(parseMesh(state.initial.data, state.initial.format), false);
  }
}

function showPreviewMesh(mesh, fit = true) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(Float32Array.from(mesh.positions), 3));
  g.setIndex(Array.from(mesh.indices));
  viewer.setGeometry(g);
  if (fit) fitView();
}

function ensurePresetOption(name) {
  let opt = $('preset').querySelector('option[value="import"]');
  if (!opt) {
    opt = document.createElement('option');
    opt.value = 'import';
    $('preset').appendChild(opt);
  }
  opt.textContent = `imported: ${name}`;
  $('preset').value = 'import';
}

function resetSession() {
  state.started = false;
  state.session = 'idle';
  state.status = null;
  state.report = null;
  state.angles = null;
  state.components = 0;
  state.history = { iteration: [], energy: [], area: [], volume: [], grad: [] };
  state.fitPending = true;
  state.frameCables = [];
  state.eventStep = undefined;
  viewer.clearSurface();
  viewer.setOverlays([]);
  clearServerErrors();
  showResults();
  for (const id of ['m-iteration', 'm-state', 'm-area', 'm-analytic', 'm-volume', 'm-energy', 'm-grad', 'm-t', 'm-pressure', 'm-vertices', 'm-components', 'm-min-angle']) {
    $(id).textContent = '–';
    $(id).dataset.value = '';
  }
  $('status-line').textContent = 'not started';
}

function refreshAll() {
  renderBoundaryPanel(state, onPanelChange);
  drawScene();
  runChecks();
  editor.refresh();
  syncControlWidgets();
  $('vertices').value = String(state.vertices);
  $('vertices').disabled = state.initial.type === 'mesh';
  updateButtons();
  schedulePlots();
  drawLegendNow();
  fitView();
}

function loadPreset(id) {
  const preset = PRESETS[id];
  if (!preset) return;
  const made = preset.make();
  state.presetId = id;
  state.boundaries = made.boundaries;
  state.bodies = made.bodies || [];
  state.support = made.support || null;
  state.process = made.process || null;
  state.sweep = made.sweep || null;
  state.stability = Boolean(made.stability);
  state.units = made.units || null;
  state.initial = made.initial;
  state.control = made.control;
  state.ranges = made.ranges;
  state.vertices = made.vertices;
  state.boundariesEdited = false;
  $('preset').value = id;
  $('import-file').value = '';  // so the same file can be imported again
  $('preset-note').textContent = preset.note;
  localErrors.clear();
  for (const el of document.querySelectorAll('.err')) el.textContent = '';
  resetSession();
  showInitialPreview();
  refreshAll();
}

// ---------------------------------------------------------------------------------------------
// Connection.

function setConn(stateName, text) {
  const el = $('conn');
  el.dataset.state = stateName;
  el.textContent = text;
}

/**
 * Where the live session connects: /ws relative to this page on its own origin (the server's
 * HTTP port, or the proxy in front of it, passes it to the WebSocket listener), so the page
 * needs one origin and one port. A server without websocket_path gives its websocket_url.
 */
function sessionUrl(config) {
  if (!config.websocket_path) return config.websocket_url;
  const url = new URL(config.websocket_path.replace(/^\//, ''), window.location.href);
  url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
  url.search = '';
  url.hash = '';
  return url.href;
}

async function connect() {
  let config;
  try {
    const res = await fetch('/api/v1/config');
    config = await res.json();
  } catch (e) {
    setConn('lost', 'cannot reach the server; retrying');
    setTimeout(connect, 2000);
    return;
  }
  window.plateau.config = config;
  connection = new Connection(sessionUrl(config), {
    open: (reconnected) => {
      setConn('open', reconnected ? 'reconnected' : 'connected');
      if (!reconnected) return;
      logEvent('reconnected to the server');
      // The server's session ended with the old connection: a run in progress starts again.
      const wasRunning = state.started && ['starting', 'running', 'paused'].includes(state.session);
      state.started = false;
      if (wasRunning) {
        logEvent('the run restarts from the initial surface (the old session ended with the connection)');
        start();
      } else {
        updateButtons();
      }
    },
    close: (info) => {
      window.plateau.connectionLosses += 1;
      if (info.goingAway !== null) {
        setConn('lost', `the server went away (${info.goingAway}); reconnecting in ${(info.delay / 1000).toFixed(1)} s`);
        return;
      }
      setConn('lost', `connection lost; reconnecting in ${(info.delay / 1000).toFixed(1)} s (attempt ${info.attempt})`);
      if (info.attempt === 1) logEvent(`connection lost (code ${info.code}); reconnecting`);
    },
    text: onText,
    binary: onFrame,
  });
  window.plateau.connection = connection;
}

// ---------------------------------------------------------------------------------------------

function init() {
  window.plateau = { state, connectionLosses: 0, goingAway: 0, ready: false };
  for (const [id, p] of Object.entries(PRESETS)) {
    const opt = document.createElement('option');
    opt.value = id;
    opt.textContent = p.label;
    $('preset').appendChild(opt);
  }
  viewer = new Viewer($('view'), { dracoPath: '/node_modules/three/examples/jsm/libs/draco/gltf/' });
  viewer.onSurface = onSurface;
  editor = new BoundaryEditor(viewer, () => state.boundaries, (i, final) => boundariesChanged(final, { fromDrag: true }), () => state.bodies, () => state.support);
  setPointerContext(() => state.boundaries);
  jobs = new Jobs($('jobs').querySelector('tbody'), { onError: (err) => showServerError(err, 'jobs-err'), log: logEvent });
  window.plateau.viewer = viewer;
  // Where a boundary handle is on the page (tests drag it like a person would).
  window.plateau.handleOnPage = (b, kind, k = 0) => {
    const h = viewer.handles.children.find((m) => m.isMesh && m.userData.b === b && m.userData.kind === kind && (kind !== 'point' || m.userData.k === k));
    if (!h) return null;
    const v = h.position.clone().project(viewer.camera);
    const r = viewer.renderer.domElement.getBoundingClientRect();
    return { x: r.left + ((v.x + 1) / 2) * r.width, y: r.top + ((1 - v.y) / 2) * r.height };
  };
  window.plateau.jobs = jobs;
  bindControls();
  loadPreset('catenoid');
  connect();
  jobs.refresh();
  window.addEventListener('resize', schedulePlots);
  window.plateau.ready = true;
  document.body.dataset.ready = 'true';
}

init();
