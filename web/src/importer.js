// Imports a user file: an OBJ, OFF or ASCII PLY mesh becomes the initial surface (its boundary
// loops the curves); a text file of "x y z" lines (blank lines between loops) or a JSON array
// of points, of loops, or a whole problem document gives boundary polylines.
import { engineBoundaryLoops } from './geometry.js';

/** Parses a mesh file's text into {positions, indices}; fans polygons into triangles. */
export function parseMesh(text, format) {
  const positions = [], indices = [];
  const polygon = (ids) => {
    for (let k = 1; k + 1 < ids.length; ++k) indices.push(ids[0], ids[k], ids[k + 1]);
  };
  if (format === 'obj') {
    for (const line of text.split('\n')) {
      const t = line.trim().split(/\s+/);
      if (t[0] === 'v') positions.push(+t[1], +t[2], +t[3]);
      else if (t[0] === 'f') {
        const n = positions.length / 3;
        polygon(t.slice(1).map((s) => { const i = parseInt(s, 10); return i < 0 ? n + i : i - 1; }));
      }
    }
  } else {
    const lines = text.split('\n').map((l) => l.trim()).filter((l) => l && !l.startsWith('#') && !l.startsWith('comment'));
    let nv = 0, nf = 0, at = 0;
    if (format === 'off') {
      let head = lines[at++].split(/\s+/);
      if (head[0].endsWith('OFF')) head = head.length > 1 ? head.slice(1) : lines[at++].split(/\s+/);
      [nv, nf] = head.map(Number);
    } else {
      if (!/^ply/.test(lines[0]) || !lines.some((l) => /^format ascii/.test(l))) throw new Error('only ASCII PLY can be imported');
      for (; at < lines.length && lines[at] !== 'end_header'; ++at) {
        const m = /^element (\w+) (\d+)/.exec(lines[at]);
        if (m && m[1] === 'vertex') nv = +m[2];
        if (m && m[1] === 'face') nf = +m[2];
      }
      ++at;
    }
    for (let i = 0; i < nv; ++i) {
      const t = lines[at++].split(/\s+/).map(Number);
      positions.push(t[0], t[1], t[2]);
    }
    for (let i = 0; i < nf; ++i) {
      const t = lines[at++].split(/\s+/).map(Number);
      polygon(t.slice(1, 1 + t[0]));
    }
  }
  if (positions.length === 0 || indices.length === 0) throw new Error('no vertices or faces found');
  if (positions.some((x) => !Number.isFinite(x))) throw new Error('a vertex coordinate is not a number');
  return { positions, indices };
}

/** Parses polyline loops from text lines or JSON. Returns an array of point arrays. */
export function parsePolylines(text) {
  const trimmed = text.trim();
  if (trimmed.startsWith('[') || trimmed.startsWith('{')) {
    const doc = JSON.parse(trimmed);
    if (Array.isArray(doc) && Array.isArray(doc[0]) && typeof doc[0][0] === 'number') return [doc];
    if (Array.isArray(doc)) return doc;
    throw new Error('expected an array of [x, y, z] points or of loops');
  }
  const loops = [[]];
  for (const line of trimmed.split('\n')) {
    const t = line.trim();
    if (t.startsWith('#')) continue;
    if (t === '') { if (loops[loops.length - 1].length) loops.push([]); continue; }
    const v = t.split(/[\s,;]+/).map(Number);
    if (v.length < 3 || v.slice(0, 3).some((x) => !Number.isFinite(x))) throw new Error(`not a point: "${t}"`);
    loops[loops.length - 1].push(v.slice(0, 3));
  }
  return loops.filter((l) => l.length);
}

/**
 * Reads a File into a partial client state: {kind: 'mesh', initial, mesh, boundaries} or
 * {kind: 'polylines', boundaries} or {kind: 'problem', doc}.
 */
export async function importFile(file) {
  const text = await file.text();
  const ext = (file.name.split('.').pop() || '').toLowerCase();
  if (ext === 'obj' || ext === 'off' || ext === 'ply') {
    const mesh = parseMesh(text, ext);
    const n = mesh.positions.length / 3;
    const loops = engineBoundaryLoops(mesh.indices, n);
    const p = (i) => [mesh.positions[3 * i], mesh.positions[3 * i + 1], mesh.positions[3 * i + 2]];
    return {
      kind: 'mesh',
      mesh,
      initial: { type: 'mesh', format: ext, data: text },
      boundaries: loops.map((loop) => ({ type: 'polyline', points: loop.map(p), fromMesh: true })),
    };
  }
  if (ext === 'json') {
    const doc = JSON.parse(text);
    if (doc && !Array.isArray(doc) && typeof doc === 'object') return { kind: 'problem', doc };
  }
  return { kind: 'polylines', boundaries: parsePolylines(text).map((points) => ({ type: 'polyline', points })) };
}
