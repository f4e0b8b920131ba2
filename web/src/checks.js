// The client's own checks of a problem before it is sent, for what a number field cannot tell
// by itself: a cable longer than its chord, open polylines and cables chaining into one loop,
// a pressure body's radius, a process's "to" curves matching the boundaries. Each finding is
// {pointer, message} with the JSON pointer the server would name, so the page shows it in the
// same slot as the server's error (protocol.js errorSlotsForPointer). The server checks all of
// this again; these only say it sooner, beside the field.
import { sub, norm } from './geometry.js';

const isVec = (v) => Array.isArray(v) && v.length === 3 && v.every(Number.isFinite);
const fmt = (x) => String(Number(x.toPrecision(6)));
const pt = (p) => `(${p.map(fmt).join(', ')})`;

/** The end points of a loop piece (open polyline or cable), or null for other boundaries. */
function pieceEnds(b) {
  if (b.type === 'cable') return [b.from, b.to];
  if (b.type === 'polyline' && b.closed === false && b.points.length >= 2) return [b.points[0], b.points[b.points.length - 1]];
  return null;
}

function checkSurface(s, at, out, { planeOnly = false } = {}) {
  if (!s || !['plane', 'sphere', 'cylinder'].includes(s.type)) {
    out.push({ pointer: `${at}/type`, message: 'must be plane, sphere or cylinder' });
    return;
  }
  if (planeOnly && s.type !== 'plane') out.push({ pointer: `${at}/type`, message: 'a cluster rests on a plane' });
  const vecField = s.type === 'sphere' ? 'center' : 'point';
  if (!isVec(s[vecField])) out.push({ pointer: `${at}/${vecField}`, message: 'needs three numbers' });
  const dirField = s.type === 'plane' ? 'normal' : s.type === 'cylinder' ? 'axis' : null;
  if (dirField && (!isVec(s[dirField]) || !(norm(s[dirField]) > 0))) {
    out.push({ pointer: `${at}/${dirField}`, message: 'must be a non-zero vector' });
  }
  if (s.type !== 'plane' && !(s.radius > 0)) out.push({ pointer: `${at}/radius`, message: 'must be positive' });
}

/** Findings [{pointer, message}] for the client state (empty: nothing to say). */
export function checkProblem(state) {
  const out = [];
  const bs = state.boundaries || [];
  let scale = 1;
  for (const b of bs) for (const p of [b.center, b.from, b.to, ...(b.points || [])]) if (isVec(p)) scale = Math.max(scale, ...p.map(Math.abs));
  const tol = 1e-9 * scale;

  bs.forEach((b, i) => {
    const at = `/boundaries/${i}`;
    if (b.type === 'cable') {
      const chord = isVec(b.from) && isVec(b.to) ? norm(sub(b.to, b.from)) : NaN;
      if (!(chord > tol)) out.push({ pointer: `${at}/to`, message: 'must differ from the cable\'s start' });
      else if (!(b.length > chord)) {
        out.push({ pointer: `${at}/length`, message: `must be longer than the distance ${fmt(chord)} between its ends` });
      }
    } else if (b.type === 'polyline') {
      const min = b.closed === false ? 2 : 3;
      if (b.points.length < min) out.push({ pointer: `${at}/points`, message: `needs at least ${min} points` });
      if (b.closed === false && !bs.some((c) => c.type === 'cable')) {
        out.push({ pointer: `${at}/closed`, message: 'an open polyline needs cables closing its loop' });
      }
    } else if (b.type === 'on_surface') {
      if (!(b.radius > 0)) out.push({ pointer: `${at}/radius`, message: 'must be positive' });
      checkSurface(b.surface, `${at}/surface`, out);
    }
  });

  // On_surface boundaries span one or two loops with closed curves (a cap, or a tube such as a
  // bridge between two plates or a ring over a table); a loop of open polylines and cables has
  // nothing else beside it.
  const surfaceAt = bs.findIndex((b) => b.type === 'on_surface');
  if (surfaceAt >= 0 && bs.length > 2) {
    out.push({ pointer: '/boundaries', message: `on_surface boundaries span at most 2 loops, got ${bs.length}` });
  }
  const isPiece = (b) => b.type === 'cable' || (b.type === 'polyline' && b.closed === false);
  if (bs.some(isPiece)) {
    bs.forEach((b, i) => {
      if (!isPiece(b)) {
        out.push({ pointer: `/boundaries/${i}`, message: 'a loop of open polylines and cables takes no other boundary' });
      }
    });
  }

  // Open polylines and cables chain into one loop, end to end (in any order and direction).
  const pieces = bs.map((b, i) => ({ i, ends: pieceEnds(b) })).filter((x) => x.ends);
  if (pieces.length && !out.length) {
    const same = (p, q) => norm(sub(p, q)) <= tol;
    const used = new Set([0]);
    const start = pieces[0].ends[0];
    let end = pieces[0].ends[1], last = pieces[0];
    while (used.size < pieces.length) {
      const k = pieces.findIndex((x, j) => !used.has(j) && (same(x.ends[0], end) || same(x.ends[1], end)));
      if (k < 0) break;
      used.add(k);
      end = same(pieces[k].ends[0], end) ? pieces[k].ends[1] : pieces[k].ends[0];
      last = pieces[k];
    }
    if (used.size < pieces.length || !same(end, start)) {
      const field = bs[last.i].type === 'cable' ? 'to' : 'points';
      out.push({
        pointer: `/boundaries/${last.i}/${field}`,
        message: `the loop of open polylines and cables breaks here: ${pt(end)} is no other piece's end` +
          (used.size === pieces.length ? ` and not the loop's start ${pt(start)}` : ''),
      });
    }
  }

  const bodies = state.bodies || [];
  if (bodies.length) {
    if (bs.length) out.push({ pointer: '/boundaries', message: 'must be empty for a bubble cluster' });
    bodies.forEach((b, i) => {
      const at = `/bodies/${i}`;
      if (b.mode === 'volume' && !(b.value > 0)) out.push({ pointer: `${at}/volume`, message: 'must be positive' });
      if (b.mode === 'pressure') {
        out.push({ pointer: `${at}/pressure`, message: 'a bubble under fixed pressure has no stable equilibrium (it inflates or collapses without bound): hold its volume instead' });
      }
      if (b.mode === 'pressure' && !(b.radius > 0)) {
        out.push({ pointer: `${at}/radius`, message: 'a body under pressure needs its starting radius' });
      } else if (!(b.radius >= 0)) {
        out.push({ pointer: `${at}/radius`, message: 'must be positive (or 0: from the volume)' });
      }
    });
    if (state.support) checkSurface(state.support, '/support', out, { planeOnly: true });
  }

  const proc = state.process;
  if (proc && state.initial && (state.initial.type === 'mesh' || state.initial.type === 'band')) {
    out.push({ pointer: '/process', message: 'a process moves the problem\'s own curves: not with a mesh as the initial surface' });
  } else if (proc) {
    if (!Number.isInteger(proc.steps) || proc.steps < 1 || proc.steps > 10000) {
      out.push({ pointer: '/process/steps', message: 'must be a whole number from 1 to 10000' });
    }
    if (proc.to.length !== bs.length) {
      out.push({ pointer: '/process/to', message: `needs ${bs.length} curves, as the boundaries have` });
    } else {
      proc.to.forEach((t, i) => {
        const b = bs[i];
        if (t.type !== b.type || (t.closed === false) !== (b.closed === false)) {
          out.push({ pointer: `/process/to/${i}`, message: `must be the same kind of curve as boundary ${i + 1}` });
        } else if (t.type === 'polyline' && t.points.length !== b.points.length) {
          out.push({ pointer: `/process/to/${i}/points`, message: `needs ${b.points.length} points, as boundary ${i + 1} has` });
        }
      });
    }
    bs.forEach((b, i) => {
      if (b.type !== 'circle' && !(b.type === 'polyline' && b.closed !== false)) {
        out.push({ pointer: `/boundaries/${i}`, message: 'a process moves circles and closed polylines only' });
      }
    });
  }
  return out;
}
