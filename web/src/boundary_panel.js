// The problem panel: numeric fields for each boundary (a ring's centre, normal and radius; an
// on_surface boundary's support surface and initial contact circle; a cable's ends and length;
// a line per polyline, whose points are dragged in the view), the separation of two rings, a
// cluster's bodies (add, remove) and its table, and a boundary process (steps, "to" curves).
// Every field names the state value it edits (data-path) and has an error slot whose id is the
// one protocol.js errorSlotsForPointer gives for the field's JSON pointer, so the client's and
// the server's errors land beside it. Edits change the state and call onChange(ids of the
// fields being typed in), or onChange(null) after a change of structure (redraw the panel).
import { setRingNormal } from './editor.js';
import { readNumber, localErrors, num } from './fields.js';
import { sub, norm, add, scale, normalize } from './geometry.js';

const $ = (id) => document.getElementById(id);
const XYZ = 'xyz';

/** The value at a dotted path ("boundaries.0.surface.normal") of the state. */
function getPath(state, path) {
  return path.split('.').reduce((o, k) => (o === undefined || o === null ? undefined : o[k]), state);
}

function setPath(state, path, value) {
  const keys = path.split('.');
  const last = keys.pop();
  const parent = keys.reduce((o, k) => o[k], state);
  parent[last] = value;
}

/** A row of three coordinate fields editing the vector at `path`; its error slot is `${id}-err`. */
function vecRow(id, label, v, path, extra = '') {
  const inputs = v.map((x, k) => `<input type="text" class="coord" id="${id}-${XYZ[k]}" data-path="${path}" data-k="${k}" data-err="${id}-err"${extra} value="${num(x)}">`).join('');
  return `<div class="vec"><span>${label}</span>${inputs}</div><div class="err" id="${id}-err"></div>`;
}

/** One numeric field editing the number at `path`. */
function numRow(id, label, x, path, { integer = false, errId = `${id}-err` } = {}) {
  return `<div class="vec"><span>${label}</span><input type="text" class="coord" id="${id}" data-path="${path}" data-err="${errId}"${integer ? ' data-integer="1"' : ''} value="${num(x)}"></div>` +
    (errId === `${id}-err` ? `<div class="err" id="${errId}"></div>` : '');
}

const SURFACE_DEFAULTS = {
  plane: (c) => ({ type: 'plane', point: c.slice(), normal: [0, 0, 1] }),
  sphere: (c) => ({ type: 'sphere', center: [c[0], c[1], c[2] - 1], radius: 1 }),
  cylinder: (c) => ({ type: 'cylinder', point: [c[0], c[1], c[2] - 1], axis: [1, 0, 0], radius: 1 }),
};

function surfaceFields(id, s, path) {
  const select = `<div class="vec"><span>surface</span><select id="${id}-type" data-structure="surface" data-path="${path}">` +
    ['plane', 'sphere', 'cylinder'].map((t) => `<option value="${t}"${t === s.type ? ' selected' : ''}>${t}</option>`).join('') +
    `</select></div><div class="err" id="${id}-type-err"></div>`;
  if (s.type === 'plane') return select + vecRow(`${id}-point`, 'point', s.point, `${path}.point`) + vecRow(`${id}-normal`, 'normal', s.normal, `${path}.normal`);
  if (s.type === 'sphere') return select + vecRow(`${id}-center`, 'centre', s.center, `${path}.center`) + numRow(`${id}-radius`, 'radius', s.radius, `${path}.radius`);
  return select + vecRow(`${id}-point`, 'point', s.point, `${path}.point`) + vecRow(`${id}-axis`, 'axis', s.axis, `${path}.axis`) +
    numRow(`${id}-radius`, 'radius', s.radius, `${path}.radius`);
}

function boundaryHtml(b, i) {
  const at = `boundaries.${i}`;
  if (b.type === 'circle') {
    return `<div class="title">Ring ${i + 1}</div>` +
      vecRow(`b${i}-center`, 'centre', b.center, `${at}.center`) +
      vecRow(`b${i}-normal`, 'normal', b.normal, `${at}.normal`, ' data-setter="ring-normal"') +
      numRow(`b${i}-radius`, 'radius', b.radius, `${at}.radius`);
  }
  if (b.type === 'on_surface') {
    return `<div class="title">Free contact line ${i + 1} (on a surface)</div>` +
      surfaceFields(`b${i}-surface`, b.surface, `${at}.surface`) + '<div class="err" id="b' + i + '-surface-err"></div>' +
      '<div class="note">initial contact circle about the surface point nearest:</div>' +
      vecRow(`b${i}-center`, 'centre', b.center, `${at}.center`) +
      numRow(`b${i}-radius`, 'radius', b.radius, `${at}.radius`);
  }
  if (b.type === 'cable') {
    const chord = norm(sub(b.to, b.from));
    return `<div class="title cable">Cable ${i + 1}</div>` +
      vecRow(`b${i}-from`, 'from', b.from, `${at}.from`) + vecRow(`b${i}-to`, 'to', b.to, `${at}.to`) +
      numRow(`b${i}-length`, 'length', b.length, `${at}.length`) +
      sliderRow(`b${i}-length-slider`, `${at}.length`, chord * 1.001, Math.max(2 * chord, 1.2 * b.length), b.length) +
      `<div class="note">chord <span id="b${i}-chord">${num(chord)}</span>; now <span id="b${i}-now" data-value="">–</span></div>`;
  }
  const open = b.closed === false;
  return `<div class="title">${open ? 'Open polyline' : 'Polyline'} ${i + 1}</div><div class="note">${b.points.length} points` +
    `${open ? ', open: closed by cables' : ''}${b.points.length <= 400 ? ': drag them in the view' : ''}</div>` +
    `<div class="err" id="b${i}-points-err"></div><div class="err" id="b${i}-closed-err"></div>`;
}

/** A slider beside a number field (same data-path): dragging it edits the value live. */
function sliderRow(id, path, lo, hi, value) {
  return `<div class="vec"><input type="range" class="live-slider" id="${id}" data-slider-path="${path}" ` +
    `min="${lo}" max="${hi}" step="${(hi - lo) / 400}" value="${value}"></div>`;
}

function bodyHtml(b, i, count) {
  const at = `bodies.${i}`;
  const mode = `<select id="body${i}-mode" data-structure="body-mode" data-index="${i}">` +
    ['volume', 'pressure'].map((m) => `<option value="${m}"${m === b.mode ? ' selected' : ''}>${m}</option>`).join('') + '</select>';
  return `<div class="title">Body ${i + 1}${count > 1 ? ` <button class="small" id="body${i}-remove" data-structure="body-remove" data-index="${i}">remove</button>` : ''}</div>` +
    vecRow(`body${i}-center`, 'centre', b.center, `${at}.center`) +
    `<div class="vec"><span class="wide">${mode}</span><input type="text" class="coord" id="body${i}-value" data-path="${at}.value" data-err="body${i}-value-err" value="${num(b.value)}"></div>` +
    '<div class="err" id="body' + i + '-value-err"></div>' +
    sliderRow(`body${i}-slider`, `${at}.value`, 0.2 * b.value, 3 * b.value, b.value) +
    numRow(`body${i}-radius`, 'radius', b.radius, `${at}.radius`) +
    `<div class="note">radius 0: from the volume${b.mode === 'pressure' ? ' (a pressure body needs one)' : ''}</div>`;
}

function processHtml(state) {
  const p = state.process;
  if (!p) {
    // A process moves the problem's own curves: not a mesh's boundary loops.
    const eligible = state.boundaries.length > 0 && !(state.bodies && state.bodies.length) &&
      state.initial.type !== 'mesh' && state.initial.type !== 'band' &&
      state.boundaries.every((b) => b.type === 'circle' || (b.type === 'polyline' && b.closed !== false));
    return eligible ? '<div class="note">Move the boundaries in steps after the first solve.</div>' +
      '<button id="btn-add-process" data-structure="process-add">Add a process</button>' : '';
  }
  let html = '<div class="boundary">' + numRow('process-steps', 'steps', p.steps, 'process.steps', { integer: true }) + '</div>' +
    '<div class="note">the boundaries move in equal steps to:</div>';
  p.to.forEach((t, i) => {
    html += `<div class="boundary" id="process-to${i}"><div class="title">to ${i + 1}</div>`;
    if (t.type === 'circle') {
      html += vecRow(`process-to${i}-center`, 'centre', t.center, `process.to.${i}.center`) +
        vecRow(`process-to${i}-normal`, 'normal', t.normal, `process.to.${i}.normal`, ' data-setter="ring-normal"') +
        numRow(`process-to${i}-radius`, 'radius', t.radius, `process.to.${i}.radius`);
    } else {
      html += `<div class="note">${t.type === 'polyline' ? `polyline, ${t.points.length} points` : t.type}</div>`;
    }
    html += `<div class="err" id="process-to${i}-err"></div></div>`;
  });
  return html + '<div class="err" id="process-to-err"></div><button id="btn-remove-process" data-structure="process-remove">Remove the process</button>';
}

export function renderBoundaryPanel(state, onChange) {
  const box = $('boundaries');
  box.textContent = '';
  const bodies = state.bodies || [];
  const rings = state.boundaries.filter((b) => b.type === 'circle');
  if (state.boundaries.length === 0) {
    box.innerHTML = `<p class="note">${bodies.length ? 'No boundary: a bubble cluster (its bodies below).' : 'No boundary: a closed surface.'}</p>`;
  }
  state.boundaries.forEach((b, i) => {
    const div = document.createElement('div');
    div.className = 'boundary';
    div.id = `b${i}`;
    div.dataset.type = b.type;
    div.innerHTML = boundaryHtml(b, i);
    div.insertAdjacentHTML('beforeend', `<div class="err" id="b${i}-err"></div>`);
    box.appendChild(div);
  });
  if (rings.length === 2 && state.boundaries.length === 2) {
    const d = norm(sub(rings[1].center, rings[0].center));
    box.insertAdjacentHTML('beforeend', `<div class="vec"><span>separation</span><input type="text" class="coord" id="separation" value="${num(d)}"></div><div class="err" id="separation-err"></div>`);
    $('separation').addEventListener('change', () => {
      const d2 = readNumber($('separation'), $('separation-err'));
      if (d2 === null) return;
      const [a, b] = state.boundaries;
      const mid = scale(add(a.center, b.center), 0.5);
      let axis = sub(b.center, a.center);
      axis = norm(axis) > 1e-12 ? normalize(axis) : normalize(a.normal);
      a.center = add(mid, scale(axis, -d2 / 2));
      b.center = add(mid, scale(axis, d2 / 2));
      onChange(['separation']);
    });
  }

  // Bodies and the table of a cluster.
  const bodyBox = $('bodies');
  $('bodies-section').hidden = bodies.length === 0;
  bodyBox.textContent = '';
  bodies.forEach((b, i) => {
    const div = document.createElement('div');
    div.className = 'boundary';
    div.id = `body${i}`;
    div.innerHTML = bodyHtml(b, i, bodies.length) + `<div class="err" id="body${i}-err"></div>`;
    bodyBox.appendChild(div);
  });
  const support = $('support');
  support.innerHTML = !bodies.length ? '' : state.support
    ? '<div class="boundary"><div class="title">Table (support plane) <button class="small" id="btn-support" data-structure="support-remove">remove</button></div>' +
      '<div class="err" id="support-type-err"></div>' +
      vecRow('support-point', 'point', state.support.point, 'support.point') + vecRow('support-normal', 'normal', state.support.normal, 'support.normal') +
      '<div class="note">height along the normal (or drag the table handle in the view)</div>' +
      sliderRow('support-height', 'support.height', -2, 2, 0) + '</div>'
    : '<button id="btn-support" data-structure="support-add">Rest the cluster on a table</button>';

  const proc = $('process');
  proc.innerHTML = processHtml(state);
  $('process-section').hidden = proc.innerHTML === '';

  for (const root of [box, bodyBox, support, proc]) {
    root.querySelectorAll('input[data-path]').forEach((input) => input.addEventListener('change', () => onField(state, input, onChange)));
    root.querySelectorAll('input[data-slider-path]').forEach((input) => input.addEventListener('input', () => onSlider(state, input, onChange)));
    root.querySelectorAll('[data-structure]').forEach((el) => el.addEventListener(el.tagName === 'SELECT' ? 'change' : 'click', () => {
      onStructure(state, el);
      onChange(null);
    }));
  }
}

/** A numeric field changed: parse it (the error beside it), write it to the state. */
function onField(state, input, onChange) {
  const err = $(input.dataset.err);
  const path = input.dataset.path;
  const integer = Boolean(input.dataset.integer);
  if (input.dataset.k === undefined) {
    const v = readNumber(input, err, { integer });
    if (v === null) return;
    setPath(state, path, v);
  } else {
    const base = input.id.slice(0, -2);
    const values = [0, 1, 2].map((k) => readNumber($(`${base}-${XYZ[k]}`), err));
    if (values.some((v) => v === null)) return;
    if (input.dataset.setter === 'ring-normal') setRingNormal(getPath(state, path.split('.').slice(0, -1).join('.')), values);
    else setPath(state, path, values);
  }
  onChange([input.id]);
}

/** A slider moved: its value into the state (a table's height moves its point along the normal). */
function onSlider(state, input, onChange) {
  const v = Number(input.value);
  if (!Number.isFinite(v)) return;
  const path = input.dataset.sliderPath;
  if (path === 'support.height') {
    const s = state.support;
    const n = normalize(s.normal);
    const base = input.dataset.base ? JSON.parse(input.dataset.base) : s.point.slice();
    input.dataset.base = JSON.stringify(base);
    s.point = add(base, scale(n, v));
  } else {
    setPath(state, path, v);
  }
  onChange([input.id]);
}

/** Adds or removes a body, the table or the process; switches a surface's type or a body's kind. */
function onStructure(state, el) {
  const kind = el.dataset.structure;
  const i = Number(el.dataset.index);
  if (kind === 'surface') {
    const s = getPath(state, el.dataset.path);
    const anchor = s.point || s.center || [0, 0, 0];
    setPath(state, el.dataset.path, SURFACE_DEFAULTS[el.value](anchor));
  } else if (kind === 'body-mode') {
    const b = state.bodies[i];
    b.mode = el.value;
    if (b.mode === 'pressure' && !(b.radius > 0)) b.radius = 0.5;
  } else if (kind === 'body-remove') {
    state.bodies.splice(i, 1);
  } else if (kind === 'support-add') {
    const lowest = Math.min(...state.bodies.map((b) => b.center[2]));
    state.support = { type: 'plane', point: [0, 0, lowest], normal: [0, 0, 1] };
  } else if (kind === 'support-remove') {
    state.support = null;
  } else if (kind === 'process-add') {
    state.process = { to: state.boundaries.map((b) => JSON.parse(JSON.stringify(b))), steps: 10 };
  } else if (kind === 'process-remove') {
    state.process = null;
  }
}

/** A new body beside the last one (volume 1), for the "Add body" button. */
export function addBody(state) {
  const last = state.bodies[state.bodies.length - 1];
  const center = last ? add(last.center, [0.66, 0, 0]) : [0, 0, 0];
  state.bodies.push({ center, mode: 'volume', value: 1, radius: 0 });
}

/** Writes the state back into the fields (except those being typed in or holding an error). */
export function syncPanelValues(state, skip = []) {
  for (const el of document.querySelectorAll('#panel input[data-path]')) {
    if (skip.includes(el.id) || localErrors.has(el.id)) continue;
    const v = getPath(state, el.dataset.path);
    const x = el.dataset.k === undefined ? v : (Array.isArray(v) ? v[Number(el.dataset.k)] : undefined);
    if (Number.isFinite(x)) el.value = num(x);
  }
  state.boundaries.forEach((b, i) => {
    const chord = $(`b${i}-chord`);
    if (chord && b.type === 'cable') chord.textContent = num(norm(sub(b.to, b.from)));
  });
  const sep = $('separation');
  if (sep && !skip.includes('separation') && state.boundaries.length === 2) {
    sep.value = num(norm(sub(state.boundaries[1].center, state.boundaries[0].center)));
  }
}
