// The boundary panel: numeric fields for each ring's centre, normal and radius and for the
// separation of two rings, a line per polyline (its points are dragged in the view). Edits
// change the state's boundaries and call onChange(ids of the fields being typed in).
import { setRingNormal } from './editor.js';
import { readNumber, localErrors, num } from './fields.js';
import { sub, norm, add, scale, normalize } from './geometry.js';

const $ = (id) => document.getElementById(id);

export function renderBoundaryPanel(state, onChange) {
  const box = $('boundaries');
  box.textContent = '';
  const rings = state.boundaries.filter((b) => b.type === 'circle');
  if (state.boundaries.length === 0) {
    box.innerHTML = '<p class="note">No boundary: a closed surface.</p>';
  }
  state.boundaries.forEach((b, i) => {
    const div = document.createElement('div');
    div.className = 'boundary';
    div.id = `b${i}`;
    if (b.type === 'circle') {
      div.innerHTML = `<div class="title">Ring ${i + 1}</div>` +
        vecRow(i, 'center', 'centre', b.center) + vecRow(i, 'normal', 'normal', b.normal) +
        `<div class="vec"><span>radius</span><input type="text" class="coord" id="b${i}-radius" value="${num(b.radius)}"></div>` +
        `<div class="err" id="b${i}-radius-err"></div>`;
    } else {
      div.innerHTML = `<div class="title">Polyline ${i + 1}</div><div class="note">${b.points.length} points${b.points.length <= 400 ? ': drag them in the view' : ''}</div>`;
    }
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
  box.querySelectorAll('input[data-b]').forEach((input) => input.addEventListener('change', () => onVecField(state, input, onChange)));
  box.querySelectorAll('input[id$="-radius"]').forEach((input) => input.addEventListener('change', () => {
    const i = Number(input.id.slice(1, input.id.indexOf('-')));
    const r = readNumber(input, $(`b${i}-radius-err`));
    if (r === null) return;
    state.boundaries[i].radius = r;
    onChange([input.id]);
  }));
}

function vecRow(i, field, label, v) {
  const inputs = v.map((x, k) => `<input type="text" class="coord" id="b${i}-${field}-${'xyz'[k]}" data-b="${i}" data-field="${field}" data-k="${k}" value="${num(x)}">`).join('');
  return `<div class="vec"><span>${label}</span>${inputs}</div><div class="err" id="b${i}-${field}-err"></div>`;
}

function onVecField(state, input, onChange) {
  const i = Number(input.dataset.b), field = input.dataset.field;
  const err = $(`b${i}-${field}-err`);
  const values = [0, 1, 2].map((k) => readNumber($(`b${i}-${field}-${'xyz'[k]}`), err));
  if (values.some((v) => v === null)) return;
  const b = state.boundaries[i];
  if (field === 'center') b.center = values;
  else setRingNormal(b, values);
  onChange([input.id]);
}

/** Writes the boundaries back into the existing fields (except those being typed in). */
export function syncPanelValues(state, skip = []) {
  state.boundaries.forEach((b, i) => {
    if (b.type !== 'circle') return;
    for (const field of ['center', 'normal']) {
      b[field].forEach((x, k) => {
        const el = $(`b${i}-${field}-${'xyz'[k]}`);
        if (el && !skip.includes(el.id) && !localErrors.has(el.id)) el.value = num(x);
      });
    }
    const r = $(`b${i}-radius`);
    if (r && !skip.includes(r.id) && !localErrors.has(r.id)) r.value = num(b.radius);
  });
  const sep = $('separation');
  if (sep && !skip.includes('separation') && state.boundaries.length === 2) {
    sep.value = num(norm(sub(state.boundaries[1].center, state.boundaries[0].center)));
  }
}
