// Node test of the web client's pure modules (no browser): the interlaced-rings band is
// embedded and its boundary loops are the curves the engine will see, in the order and
// direction the client assumes for warm starts; the cube is a closed, outward, unit-volume
// mesh; the analytic areas match METHOD.md section 8; every message the client builds is valid
// under protocol/schema/client_message.schema.json; error pointers map to the right fields.
//
// Usage: node tests/web/client_modules_test.mjs      (prints "N passed, N failed")
import path from 'node:path';
import { readFileSync, readdirSync } from 'node:fs';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { repoRoot, requireFromWeb } from '../tools/node_modules_path.mjs';

const web = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../web/src');
const load = (name) => import(pathToFileURL(path.join(web, name)).href);
const { PRESETS, bandMesh, cubeObj, analyticArea } = await load('presets.js');
const { engineBoundaryLoops } = await load('geometry.js');
const P = await load('protocol.js');
const { problemJson, boundaryJson } = P;
const { parseMesh } = await load('importer.js');

let passed = 0, failed = 0;
function check(name, ok, detail = '') {
  if (ok) passed += 1; else failed += 1;
  console.log(`${ok ? 'ok' : 'not ok'} - ${name}${detail ? ` (${detail})` : ''}`);
}

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

// Does segment pq cross the interior of triangle abc (Moller-Trumbore, open segment)?
function segmentHitsTriangle(p, q, a, b, c) {
  const e1 = sub(b, a), e2 = sub(c, a), d = sub(q, p);
  const h = cross(d, e2);
  const det = dot(e1, h);
  if (Math.abs(det) < 1e-14) return false;
  const s = sub(p, a);
  const u = dot(s, h) / det;
  if (u < 0 || u > 1) return false;
  const qv = cross(s, e1);
  const v = dot(d, qv) / det;
  if (v < 0 || u + v > 1) return false;
  const t = dot(e2, qv) / det;
  return t > 1e-9 && t < 1 - 1e-9;
}

/** Pairs of triangles sharing no vertex that cross each other (bounding boxes prune). */
function selfIntersections(positions, indices) {
  const P = (i) => [positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]];
  const tris = [];
  for (let f = 0; f < indices.length; f += 3) {
    const v = [indices[f], indices[f + 1], indices[f + 2]];
    const pts = v.map(P);
    const lo = [0, 1, 2].map((k) => Math.min(...pts.map((p) => p[k])));
    const hi = [0, 1, 2].map((k) => Math.max(...pts.map((p) => p[k])));
    tris.push({ v, pts, lo, hi });
  }
  let count = 0;
  for (let i = 0; i < tris.length; ++i) {
    for (let j = i + 1; j < tris.length; ++j) {
      const A = tris[i], B = tris[j];
      if (A.v.some((x) => B.v.includes(x))) continue;
      if ([0, 1, 2].some((k) => A.hi[k] < B.lo[k] || B.hi[k] < A.lo[k])) continue;
      let hit = false;
      for (let e = 0; e < 3 && !hit; ++e) {
        hit = segmentHitsTriangle(A.pts[e], A.pts[(e + 1) % 3], ...B.pts) ||
          segmentHitsTriangle(B.pts[e], B.pts[(e + 1) % 3], ...A.pts);
      }
      if (hit) count += 1;
    }
  }
  return count;
}

// The band between the interlaced rings.
{
  const state = { ...PRESETS.interlaced.make(), boundaryMode: 'slide', maxIterations: 100, tolerance: 1e-7 };
  const [a, b] = state.boundaries;
  const band = bandMesh(a, b, state.vertices);
  const n = band.positions.length / 3;
  check('the band has about the requested vertex count', Math.abs(n - state.vertices) < 0.1 * state.vertices, `${n} vertices`);
  const crossings = selfIntersections(band.positions, band.indices);
  check('the band spanning both rings does not intersect itself', crossings === 0, `${crossings} crossing triangle pairs of ${band.indices.length / 3}`);

  // The problem sends the band as OBJ; the engine's curves are its boundary loops.
  const problem = problemJson(state);
  const mesh = parseMesh(problem.initial.data, 'obj');
  const loops = engineBoundaryLoops(mesh.indices, mesh.positions.length / 3);
  check('the band has two boundary loops', loops.length === 2, `${loops.length}`);
  // set_boundaries must give, per loop, points at the same parameters: the loop's own vertices.
  let worst = 0;
  loops.forEach((loop, l) => {
    const sent = boundaryJson(state.boundaries[l]).points;
    if (sent.length !== loop.length) worst = Infinity;
    loop.forEach((v, k) => {
      const p = [mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]];
      worst = Math.max(worst, Math.hypot(...sub(p, sent[k] || [Infinity, 0, 0])));
    });
  });
  check('set_boundaries lists each ring as its engine loop, same start and direction', worst < 1e-6, `largest distance ${worst.toExponential(2)}`);
}

// The cube: closed, oriented outward, volume 1, no degenerate faces.
{
  const mesh = parseMesh(cubeObj(13), 'obj');
  const n = mesh.positions.length / 3;
  const loops = engineBoundaryLoops(mesh.indices, n);
  let volume = 0, repeated = 0;
  const P = (i) => [mesh.positions[3 * i], mesh.positions[3 * i + 1], mesh.positions[3 * i + 2]];
  for (let f = 0; f < mesh.indices.length; f += 3) {
    const [i, j, k] = [mesh.indices[f], mesh.indices[f + 1], mesh.indices[f + 2]];
    if (i === j || j === k || k === i) repeated += 1;
    volume += dot(P(i), cross(P(j), P(k))) / 6;
  }
  check('the cube mesh is closed with no repeated vertex in a face', loops.length === 0 && repeated === 0, `${n} vertices, ${loops.length} loops, ${repeated} bad faces`);
  check('the cube mesh encloses volume +1 (outward faces)', Math.abs(volume - 1) < 1e-9, `volume ${volume}`);
}

// Analytic areas (METHOD.md section 8).
{
  const cat = analyticArea(PRESETS.catenoid.make());
  const expected = Math.PI * (1.2 + Math.sinh(1.2));
  check('catenoid analytic area is pi (1.2 + sinh 1.2)', cat && Math.abs(cat.area - expected) < 1e-9 * expected, cat && `${cat.area}`);
  const cap = analyticArea(PRESETS.cap.make());
  // V = 0.85085 is the cap of height h = 0.5 on the unit ring: area pi (1 + 0.25).
  check('cap analytic area for V = pi h (3 + h^2) / 6 at h = 0.5', cap && Math.abs(cap.area - Math.PI * 1.25) < 1e-4, cap && `${cap.area}`);
  const sphere = analyticArea(PRESETS.sphere.make());
  check('sphere of volume 1 has area (36 pi)^(1/3) = 4.835976', sphere && Math.abs(sphere.area - 4.835976) < 1e-6, sphere && `${sphere.area}`);
}

// Imports: the same square (two triangles) as OBJ, OFF and ASCII PLY; polylines as text.
{
  const { parsePolylines } = await load('importer.js');
  const obj = 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n';
  const off = 'OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n';
  const ply = 'ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n' +
    'property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n' +
    '0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n';
  const shapes = [['obj', obj], ['off', off], ['ply', ply]].map(([f, text]) => {
    const m = parseMesh(text, f);
    return `${m.positions.length / 3}v/${m.indices.length / 3}f/${engineBoundaryLoops(m.indices, 4).map((l) => l.length)}`;
  });
  check('OBJ, OFF and ASCII PLY import as the same mesh with one boundary loop', shapes.every((x) => x === '4v/2f/4'), shapes.join(' '));
  const loops = parsePolylines('# two loops\n0 0 0\n1 0 0\n0 1 0\n\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n');
  check('a polyline text file gives one loop per blank-line-separated block', loops.length === 2 && loops[1].length === 4, loops.map((l) => l.length).join('+'));
}

// Every message the client sends, for every preset, against the protocol's schema.
{
  const Ajv2020 = requireFromWeb('ajv/dist/2020').default;
  const ajv = new Ajv2020({ strict: true, strictRequired: false, strictTypes: false, allErrors: true });
  const schemaDir = path.join(repoRoot, 'protocol', 'schema');
  let clientId = null;
  for (const name of readdirSync(schemaDir).filter((n) => n.endsWith('.schema.json'))) {
    const schema = JSON.parse(readFileSync(path.join(schemaDir, name), 'utf8'));
    ajv.addSchema(schema);
    if (name === 'client_message.schema.json') clientId = schema.$id;
  }
  const validate = ajv.getSchema(clientId);
  const bad = [];
  const expect = (what, msg) => {
    if (!validate(msg)) bad.push(`${what}: ${validate.errors.slice(0, 2).map((e) => `${e.instancePath} ${e.message}`).join('; ')}`);
  };
  for (const [id, preset] of Object.entries(PRESETS)) {
    const state = { ...preset.make(), boundaryMode: 'slide', maxIterations: 20000, tolerance: 1e-7 };
    expect(`${id} start`, P.startMessage(problemJson(state), { frame_format: 'draco', max_frame_rate: 20 }));
    expect(`${id} set_boundaries`, P.setBoundariesMessage(state.boundaries.map(boundaryJson)));
    for (const mode of ['t', 't_auto', 'pressure', 'volume']) {
      expect(`${id} set_control ${mode}`, P.setControlMessage(P.controlJson({ mode, value: 0.5 })));
    }
  }
  for (const m of [P.setVerticesMessage(1000), P.pauseMessage(), P.resumeMessage(), P.stepMessage(10),
    P.stopMessage(), P.exportMessage('glb'), P.exportMessage('obj'), P.exportMessage('stl')]) expect(m.type, m);
  check('every message the client builds is valid under client_message.schema.json', bad.length === 0, bad.slice(0, 3).join(' | '));
  // A broken message must fail, or the check above proves nothing.
  check('the schema rejects a ring with a negative radius', !validate(P.setBoundariesMessage([{ type: 'circle', center: [0, 0, 0], normal: [0, 0, 1], radius: -1 }])));
}

// Error pointers to the error slot beside the field at fault.
{
  const cases = [
    ['/problem/boundaries/0/radius', 'b0-radius-err'], ['/boundaries/1/center/2', 'b1-center-err'],
    ['/boundaries/0/points/3', 'b0-points-err'], ['/boundaries/2', 'b2-err'], ['/boundaries', 'boundaries-err'],
    ['/problem/control/t', 'control-err'], ['/control', 'control-err'], ['/vertices', 'vertices-err'],
    ['/problem/initial/data', 'initial-err'], ['/type', 'run-err'], ['', 'run-err'],
  ];
  const wrong = cases.filter(([ptr, id]) => P.errorSlotsForPointer(ptr)[0] !== id).map(([ptr]) => `${ptr} -> ${P.errorSlotsForPointer(ptr)[0]}`);
  check('error pointers map to the slot beside their field', wrong.length === 0, wrong.join(', '));
}

console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
