// The results panel: per-body volume and pressure of a cluster, each cable's length and tension,
// the contact angles on support surfaces, whether the film is one-sided or two-sided, and a
// process's step. resultsView gathers them from the last status, the done report and the cable
// lengths measured on the frames (pure, tested under Node); renderResults draws them.

const pick = (...values) => values.find((v) => v !== undefined && v !== null);

/**
 * What the panel shows. report: the done message's report (or null while running); status: the
 * last status message; frameCables: cable lengths measured on the last frame (null entries
 * where they could not be told); state: the client state (for the targets and the step count).
 * Returns {sides, step, bodies, cables, contacts, perStep, events} (events: the report's
 * topology changes, each with its process step when there is one).
 */
export function resultsView({ report = null, status = null, frameCables = [], state = {} }) {
  const r = report || {};
  const s = status || {};
  const orientable = pick(r.orientable, r.status && r.status.orientable, s.orientable);
  const sides = orientable === undefined ? null : (orientable ? 'two-sided' : 'one-sided');

  let step = null;
  const total = state.process ? state.process.steps : null;
  if (r.process) {
    step = { current: r.process.steps_done, total: pick(r.process.steps, total), done: true };
  } else if (total !== null) {
    const current = pick(s.step, s.process && s.process.step, state.eventStep);
    step = { current: current === undefined ? null : current, total, done: false };
  }

  const targets = (state.bodies || []).map((b) => (b.mode === 'volume' ? b.value : null));
  const bodies = (r.bodies || s.bodies || []).map((b, i) => ({
    volume: pick(b.volume, null), target: pick(b.target, targets[i], null), pressure: pick(b.pressure, null),
  }));
  if (!bodies.length) targets.forEach((t) => bodies.push({ volume: null, target: t, pressure: null }));

  const cableSpecs = (state.boundaries || []).filter((b) => b.type === 'cable');
  const reported = r.cables || s.cables || [];
  const cables = cableSpecs.map((c, i) => {
    const rep = reported[i] || {};
    const live = frameCables[i];
    return {
      length: pick(rep.length, live, null),
      measured: rep.length === undefined && live !== undefined && live !== null,
      target: pick(rep.target, c.length),
      tension: pick(rep.tension, null),
    };
  });

  const contacts = (r.contacts || s.contacts || []).map((c) => ({
    surface: c.surface, mean: pick(c.mean_deg, null), min: pick(c.min_deg, null), max: pick(c.max_deg, null),
  }));

  const perStep = r.process && Array.isArray(r.process.per_step) ? r.process.per_step.map((p, k) => ({
    step: k, iteration: pick(p.iteration, p.iterations, null), area: pick(p.area, null),
    sides: p.orientable === undefined ? null : (p.orientable ? 'two-sided' : 'one-sided'),
  })) : [];
  const events = (r.events || []).filter((e) => e.kind === 'topology').map((e) => ({
    step: pick(e.step, null), iteration: pick(e.iteration, null), description: e.description || '',
  }));
  return { sides, step, bodies, cables, contacts, perStep, events };
}

const fmt = (v, digits = 7) => (v === null || v === undefined || !Number.isFinite(v) ? '–'
  : (v !== 0 && (Math.abs(v) < 1e-4 || Math.abs(v) >= 1e6) ? v.toExponential(3) : Number(v.toPrecision(digits)).toString()));

function cell(tr, text, id, value) {
  const td = document.createElement('td');
  td.textContent = text;
  if (id) td.id = id;
  if (value !== undefined) td.dataset.value = value === null ? '' : String(value);
  tr.appendChild(td);
  return td;
}

function table(title, head, rows) {
  const t = document.createElement('table');
  t.className = 'results';
  const cap = document.createElement('caption');
  cap.textContent = title;
  t.appendChild(cap);
  const hr = document.createElement('tr');
  for (const h of head) {
    const th = document.createElement('th');
    th.textContent = h;
    hr.appendChild(th);
  }
  t.appendChild(hr);
  for (const r of rows) t.appendChild(r);
  return t;
}

/** Draws the view into the container (emptied first); nothing when there is nothing to show. */
export function renderResults(box, view) {
  box.textContent = '';
  const rows = [];
  if (view.sides) rows.push(['film', view.sides, 'r-sides', view.sides]);
  if (view.step) {
    const text = view.step.current === null ? `– of ${view.step.total}`
      : `${view.step.current} of ${view.step.total}${view.step.done ? ' done' : ''}`;
    rows.push(['process step', text, 'r-step', view.step.current]);
  }
  if (rows.length) {
    const t = document.createElement('table');
    t.className = 'results';
    for (const [label, text, id, value] of rows) {
      const tr = document.createElement('tr');
      const th = document.createElement('th');
      th.textContent = label;
      tr.appendChild(th);
      cell(tr, text, id, value);
      t.appendChild(tr);
    }
    box.appendChild(t);
  }
  if (view.bodies.length) {
    box.appendChild(table('bodies', ['body', 'volume', 'target', 'pressure'], view.bodies.map((b, i) => {
      const tr = document.createElement('tr');
      cell(tr, String(i + 1));
      cell(tr, fmt(b.volume), `r-body${i}-volume`, b.volume);
      cell(tr, fmt(b.target), `r-body${i}-target`, b.target);
      cell(tr, fmt(b.pressure, 5), `r-body${i}-pressure`, b.pressure);
      return tr;
    })));
  }
  if (view.cables.length) {
    box.appendChild(table('cables', ['cable', 'length', 'target', 'tension'], view.cables.map((c, i) => {
      const tr = document.createElement('tr');
      cell(tr, String(i + 1));
      const td = cell(tr, fmt(c.length), `r-cable${i}-length`, c.length);
      if (c.measured) td.title = 'measured on the last frame';
      cell(tr, fmt(c.target), `r-cable${i}-target`, c.target);
      cell(tr, fmt(c.tension, 5), `r-cable${i}-tension`, c.tension);
      return tr;
    })));
  }
  if (view.contacts.length) {
    box.appendChild(table('contact angles (°)', ['surface', 'mean', 'min', 'max'], view.contacts.map((c, i) => {
      const tr = document.createElement('tr');
      cell(tr, String(c.surface));
      cell(tr, fmt(c.mean, 4), `r-contact${i}-mean`, c.mean);
      cell(tr, fmt(c.min, 4), `r-contact${i}-min`, c.min);
      cell(tr, fmt(c.max, 4), `r-contact${i}-max`, c.max);
      return tr;
    })));
  }
  if (view.events.length) {
    const cap = document.createElement('div');
    cap.className = 'results-caption';
    cap.textContent = `topology events (${view.events.length})`;
    const ul = document.createElement('ul');
    ul.className = 'results';
    ul.id = 'r-events';
    for (const e of view.events) {
      const li = document.createElement('li');
      li.textContent = `${e.step !== null ? `step ${e.step}, ` : ''}iteration ${e.iteration}: ${e.description}`;
      ul.appendChild(li);
    }
    box.append(cap, ul);
  }
  if (view.perStep.length) {
    box.appendChild(table('process steps', ['step', 'iteration', 'area', 'film'], view.perStep.map((p) => {
      const tr = document.createElement('tr');
      cell(tr, String(p.step));
      cell(tr, fmt(p.iteration));
      cell(tr, fmt(p.area, 6));
      cell(tr, p.sides || '–');
      return tr;
    })));
  }
}
