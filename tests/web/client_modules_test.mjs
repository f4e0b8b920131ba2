// Node test of the web client's pure modules (no browser): the interlaced-rings band is
// embedded and its boundary loops are the curves the engine will see, in the order and
// direction the client assumes for warm starts; the cube is a closed, outward, unit-volume
// mesh; the analytic areas match docs/METHOD.md section 8; every message the client builds is valid
// under protocol/schema/client_message.schema.json; error pointers map to the right fields.
// Every free-boundary and cluster preset (bubble on a table, square frame with a cable, double, unequal
// double and triple bubbles, three bubbles on a table, the Moebius process) is a problem valid
// under protocol/schema/problem.schema.json as the repository has it ; the Moebius curve closes and its
// process target has the same point count; the cable loop closes end to end; the client's
// problem checks name the right pointers; cable lengths measured on a mesh; the standard double
// bubble; the results panel's view of a report; pointers of the new fields.
//
// Usage: node tests/web/client_modules_test.mjs      (prints "N passed, N failed")
//        PLATEAU_SCHEMA_DIR=DIR node tests/web/client_modules_test.mjs   (schemas from DIR)
import path from 'node:path';
import { readFileSync, readdirSync } from 'node:fs';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { repoRoot, requireFromWeb } from '../tools/node_modules_path.mjs';

const web = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../web/src');
const load = (name) => import(pathToFileURL(path.join(web, name)).href);
const { PRESETS, bandMesh, cubeObj, analyticArea, moebiusCurve, standardDoubleBubble } = await load('presets.js');
const { engineBoundaryLoops, contactCirclePoints, cableLengthsFromMesh, bodyStartRadius } = await load('geometry.js');
const { checkProblem } = await load('checks.js');
const { resultsView } = await load('results.js');
// The free-boundary, cable and cluster presets; the others are fixed-boundary ones.
const FREE_PRESETS = ['bubble_table', 'plates_bridge', 'ring_table', 'square_cable', 'double_bubble', 'double_bubble_unequal', 'triple_bubble',
  'cluster_table', 'moebius'];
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

// Analytic areas (docs/METHOD.md section 8).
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
  // PLATEAU_SCHEMA_DIR: validate against another checkout's schemas (a branch not merged yet).
  const schemaDir = process.env.PLATEAU_SCHEMA_DIR || path.join(repoRoot, 'protocol', 'schema');
  let clientId = null;
  for (const name of readdirSync(schemaDir).filter((n) => n.endsWith('.schema.json'))) {
    const schema = JSON.parse(readFileSync(path.join(schemaDir, name), 'utf8'));
    ajv.addSchema(schema);
    if (name === 'client_message.schema.json') clientId = schema.$id;
  }
  const validate = ajv.getSchema(clientId);
  const validateProblem = ajv.getSchema(JSON.parse(readFileSync(path.join(schemaDir, 'problem.schema.json'), 'utf8')).$id);
  const bad = [], bad7 = [];
  const why = (v) => v.errors.slice(0, 2).map((e) => `${e.instancePath} ${e.message}`).join('; ');
  const expectIn = (list) => (what, msg) => { if (!validate(msg)) list.push(`${what}: ${why(validate)}`); };
  const problems = {};
  for (const [id, preset] of Object.entries(PRESETS)) {
    const expect = expectIn(FREE_PRESETS.includes(id) ? bad7 : bad);
    const state = { ...preset.make(), boundaryMode: 'slide', maxIterations: 20000, tolerance: 1e-7 };
    const problem = problemJson(state);
    problems[id] = problem;
    expect(`${id} start`, P.startMessage(problem, { frame_format: 'draco', max_frame_rate: 20 }));
    if (FREE_PRESETS.includes(id) && !validateProblem(problem)) bad7.push(`${id} problem: ${why(validateProblem)}`);
    // set_boundaries goes out only for problems a live session can warm-start with new curves.
    if (P.liveEditable(state)) expect(`${id} set_boundaries`, P.setBoundariesMessage(state.boundaries.map(P.movedBoundaryJson)));
    for (const mode of ['t', 't_auto', 'pressure', 'volume']) {
      expect(`${id} set_control ${mode}`, P.setControlMessage(P.controlJson({ mode, value: 0.5 })));
    }
    // A cluster's body controls, its table and cable lengths go live as set_control and
    // set_boundaries.
    const shape = P.liveShape(state);
    if (shape.bodies || shape.cables) expect(`${id} set_control shape`, P.setShapeMessage(shape));
    if (shape.support) expect(`${id} set_boundaries table`, P.setBoundariesMessage([{ type: 'on_surface', surface: shape.support }]));
  }
  {  // What changes live and what needs a restart.
    const cluster = PRESETS.cluster_table.make();
    const a = P.liveShape(cluster);
    cluster.bodies[0].value *= 1.5;
    cluster.support.point = [0, 0, cluster.support.point[2] + 0.1];
    const b = P.liveShape(cluster);
    check('a body volume and the table height change live, the rest stays fixed',
      a.fixed === b.fixed && b.bodies[0].volume === 1.5 * a.bodies[0].volume && b.support.point[2] === a.support.point[2] + 0.1 &&
      a.cables === null, JSON.stringify(b.bodies));
    cluster.bodies[1].center = [9, 9, 9];
    check('moving a body centre is a restart edit', P.liveShape(cluster).fixed !== a.fixed);
    const frame = PRESETS.square_cable.make();
    const c = P.liveShape(frame);
    frame.boundaries.find((x) => x.type === 'cable').length += 0.2;
    const d = P.liveShape(frame);
    check('a cable length changes live', c.fixed === d.fixed && d.cables[0] === c.cables[0] + 0.2 && d.bodies === null,
      JSON.stringify(d.cables));
    const m = P.setShapeMessage({ bodies: null, cables: d.cables });
    check('the cable message carries lengths only', !('bodies' in m) && m.cables[0].length === d.cables[0]);
  }
  const expect = expectIn(bad);
  for (const m of [P.setVerticesMessage(1000), P.pauseMessage(), P.resumeMessage(), P.stepMessage(10),
    P.stopMessage(), P.exportMessage('glb'), P.exportMessage('obj'), P.exportMessage('stl')]) expect(m.type, m);
  check('every message the client builds is valid under client_message.schema.json', bad.length === 0, bad.slice(0, 3).join(' | '));
  check(`every free-boundary preset (${FREE_PRESETS.length}) is a valid problem and start message under the repository's schema`,
    bad7.length === 0, bad7.join(' | '));
  // A broken message must fail, or the check above proves nothing.
  check('the schema rejects a ring with a negative radius', !validate(P.setBoundariesMessage([{ type: 'circle', center: [0, 0, 0], normal: [0, 0, 1], radius: -1 }])));
  // The documents say what json.md says: a cluster has bodies and no control or boundaries; the
  // cable loop's open polyline says closed: false; the process carries its target and steps.
  const db = problems.double_bubble_unequal, ct = problems.cluster_table, sc = problems.square_cable, mo = problems.moebius;
  check('a cluster problem has its bodies, no control and no boundaries; the table is its support',
    db.bodies.length === 2 && db.bodies[1].volume === 0.5 && !('control' in db) && !('boundaries' in db) && !('radius' in db.bodies[0]) &&
      ct.bodies.length === 3 && ct.support.type === 'plane' && ct.support.normal[2] === 1 && problems.triple_bubble.bodies.length === 3,
    JSON.stringify(db.bodies));
  check('the cable problem sends an open polyline and a cable of length 1.2',
    sc.boundaries[0].closed === false && sc.boundaries[0].points.length === 4 && sc.boundaries[1].type === 'cable' &&
      sc.boundaries[1].length === 1.2 && !('closed' in problems.saddle.boundaries[0]), JSON.stringify(sc.boundaries));
  const bt = problems.bubble_table.boundaries[0];
  check('the bubble on a table: on_surface plane z = 0, radius 1.3, volume 2 pi / 3',
    bt.type === 'on_surface' && bt.surface.type === 'plane' && bt.radius === 1.3 &&
      Math.abs(problems.bubble_table.control.volume - (2 * Math.PI) / 3) < 1e-15 && !('center' in bt.surface), JSON.stringify(bt));
  check('the Moebius problem carries its process: 10 steps to a polyline, from a band', mo.process.steps === 10 && mo.initial.type === 'band' &&
    mo.process.to.length === 1 && mo.process.to[0].type === 'polyline', JSON.stringify(Object.keys(mo)));
}

// The Moebius curve: c(s) at s_k = 4 pi k / 240 closes at s = 4 pi without a jump, and the process
// target is the same curve pinched at theta = pi (w = 0.3 (1 - 0.95) there), point k at the same s.
{
  const state = PRESETS.moebius.make();
  const pts = state.boundaries[0].points, to = state.process.to[0].points;
  const seg = (p, q) => Math.hypot(...sub(q, p));
  const lengths = pts.map((p, k) => seg(p, pts[(k + 1) % pts.length]));
  const closing = lengths[lengths.length - 1];
  const sorted = lengths.slice(0, -1).sort((a, b) => a - b);
  const median = sorted[Math.floor(sorted.length / 2)];
  // c(4 pi) = ((R + w cos 2 pi) cos 4 pi, ..., w sin 2 pi) = (R + w, 0, 0) = c(0).
  const end = moebiusCurve(1, 0.3, 1)[0];
  check('the Moebius curve has 240 points and closes at s = 4 pi without a jump',
    pts.length === 240 && Math.hypot(...sub(end, [1.3, 0, 0])) < 1e-15 && closing > 0.5 * median && closing < 2 * median &&
      Math.min(...lengths) > 0, `closing segment ${closing.toFixed(5)}, median ${median.toFixed(5)}`);
  // Point 60 is s = pi: ((1 + w cos(pi/2)) cos pi, 0, w sin(pi/2)) = (-1, 0, w), w = 0.3 (1 - pinch);
  // s = 0 is not pinched: (1.3, 0, 0).
  check('the Moebius process target has the same 240 points pinched at theta = pi, point by point',
    to.length === pts.length && Math.hypot(...sub(to[60], [-1, 0, 0.015])) < 1e-12 && Math.hypot(...sub(pts[60], [-1, 0, 0.3])) < 1e-12 &&
      Math.hypot(...sub(to[0], [1.3, 0, 0])) < 1e-15, `to[60] = ${to[60].map((x) => x.toFixed(6))}`);
  // The double loop winds twice about the z axis: the angle of (x, y) turns by 4 pi.
  let turn = 0;
  for (let k = 0; k < pts.length; ++k) {
    const a = Math.atan2(pts[k][1], pts[k][0]), b = Math.atan2(pts[(k + 1) % pts.length][1], pts[(k + 1) % pts.length][0]);
    turn += Math.atan2(Math.sin(b - a), Math.cos(b - a));
  }
  check('the Moebius curve winds twice about the axis', Math.abs(turn - 4 * Math.PI) < 1e-9, `${(turn / Math.PI).toFixed(6)} pi`);
  check('the client finds nothing to fix in the Moebius process', checkProblem(state).length === 0, JSON.stringify(checkProblem(state)));
  const short = PRESETS.moebius.make();
  short.process.to[0].points.pop();
  const f = checkProblem(short);
  check('a process target with a point missing is found at /process/to/0/points', f.length === 1 && f[0].pointer === '/process/to/0/points', JSON.stringify(f));
}

// The cable loop: the open polyline runs (1,1,0) -> (0,1,0) -> (0,0,0) -> (1,0,0), the cable
// from its end (1,0,0) back to its start (1,1,0), longer than its chord 1.
{
  const state = PRESETS.square_cable.make();
  const [poly, cable] = state.boundaries;
  const gap1 = Math.hypot(...sub(poly.points[poly.points.length - 1], cable.from));
  const gap2 = Math.hypot(...sub(cable.to, poly.points[0]));
  check('the cable preset\'s loop closes end to end', gap1 === 0 && gap2 === 0 && cable.length > Math.hypot(...sub(cable.to, cable.from)),
    `gaps ${gap1}, ${gap2}`);
  check('the client finds nothing to fix in the cable preset', checkProblem(state).length === 0, JSON.stringify(checkProblem(state)));
  const broken = PRESETS.square_cable.make();
  broken.boundaries[1].to = [1, 1.1, 0];
  const f1 = checkProblem(broken);
  const slack = PRESETS.square_cable.make();
  slack.boundaries[1].length = 0.99;
  const f2 = checkProblem(slack);
  const alone = PRESETS.square_cable.make();
  alone.boundaries.pop();
  const f3 = checkProblem(alone);
  check('a cable that misses the loop\'s start, a cable shorter than its chord and an open polyline without cables are found at their fields',
    f1.length === 1 && f1[0].pointer === '/boundaries/1/to' && f2.length === 1 && f2[0].pointer === '/boundaries/1/length' &&
      f3.length === 1 && f3[0].pointer === '/boundaries/0/closed',
    JSON.stringify([f1, f2, f3].map((f) => f.map((x) => x.pointer))));
  const bodies = PRESETS.double_bubble.make();
  bodies.bodies[1] = { center: [0.33, 0, 0], mode: 'pressure', value: 3, radius: 0 };
  const f4 = checkProblem(bodies);
  // A cluster's body under fixed pressure has no stable equilibrium (the engine refuses it at
  // /bodies/K/pressure): the client says so beside the field, and asks for the radius too.
  check('a body under pressure is refused at /bodies/1/pressure and without a radius at /bodies/1/radius',
    f4.length === 2 && f4[0].pointer === '/bodies/1/pressure' && /no stable equilibrium/.test(f4[0].message) &&
      f4[1].pointer === '/bodies/1/radius', JSON.stringify(f4));
  const cylinder = PRESETS.cluster_table.make();
  cylinder.support = { type: 'cylinder', point: [0, 0, 0], axis: [1, 0, 0], radius: 1 };
  const f5 = checkProblem(cylinder);
  check('a cluster resting on a cylinder is found at /support/type', f5.length === 1 && f5[0].pointer === '/support/type', JSON.stringify(f5));
  const ok = FREE_PRESETS.filter((id) => checkProblem(PRESETS[id].make()).length !== 0);
  check('the client finds nothing to fix in any free-boundary preset', ok.length === 0, ok.join(', '));
}

// A cable's length measured on a mesh: the square frame's film with its fourth side the
// circular arc of length 1.2 on the chord from (1,0,0) to (1,1,0), as a fan from (0.5,0.5,0).
// The arc's half angle a solves sin(a) / a = chord / length = 1 / 1.2 (a = 1.0335); its
// radius is 1 / (2 sin a) and it bulges toward -x. Sampled at 40 edges, the polygon is
// shorter than the arc by about L (a / 40)² / 6 ~ 1.3e-4, so the measure must equal the
// polygon's length (computed here) to round-off, and the arc's to 2e-4.
{
  let a = 1;
  for (let it = 0; it < 100; ++it) a -= (Math.sin(a) / a - 1 / 1.2) / ((a * Math.cos(a) - Math.sin(a)) / (a * a));
  const R = 1 / (2 * Math.sin(a)), cx = 1 + R * Math.cos(a);  // arc centre (cx, 0.5) on the +x side
  const loop = [];
  for (let k = 0; k <= 10; ++k) loop.push([1 - k / 10, 1, 0]);      // top, (1,1) -> (0,1)
  for (let k = 1; k <= 10; ++k) loop.push([0, 1 - k / 10, 0]);      // left, down to (0,0)
  for (let k = 1; k <= 10; ++k) loop.push([k / 10, 0, 0]);          // bottom, to (1,0)
  const arc = [];
  for (let k = 1; k < 40; ++k) {
    const phi = Math.PI + a - (2 * a * k) / 40;                     // from (1,0) round to (1,1)
    arc.push([cx + R * Math.cos(phi), 0.5 + R * Math.sin(phi), 0]);
  }
  loop.push(...arc);
  const positions = [0.5, 0.5, 0, ...loop.flat()];
  const indices = [];
  for (let k = 0; k < loop.length; ++k) indices.push(0, 1 + k, 1 + ((k + 1) % loop.length));
  const path = [[1, 0, 0], ...arc, [1, 1, 0]];
  let polygon = 0;
  for (let k = 0; k + 1 < path.length; ++k) polygon += Math.hypot(...sub(path[k + 1], path[k]));
  const [m] = cableLengthsFromMesh(positions, indices, PRESETS.square_cable.make().boundaries);
  check('a cable\'s length measured on the frame mesh is its boundary run between its ends',
    m && Math.abs(m.length - polygon) < 1e-12 && Math.abs(m.length - 1.2) < 2e-4 && m.points.length === 41,
    m ? `measured ${m.length.toFixed(9)}, polygon ${polygon.toFixed(9)}, arc 1.2, ${m.points.length} points` : 'not found');
}

// Support surfaces: the initial contact circle lies on its surface, at the given radius.
{
  const b = PRESETS.bubble_table.make().boundaries[0];
  const pts = contactCirclePoints(b, 64);
  const worst = Math.max(...pts.map((p) => Math.abs(p[2]) + Math.abs(Math.hypot(p[0], p[1]) - 1.3)));
  const sphere = { type: 'on_surface', surface: { type: 'sphere', center: [0, 0, -2], radius: 2 }, center: [0.3, 0, 1], radius: 0.5 };
  const onSphere = Math.max(...contactCirclePoints(sphere, 64).map((p) => Math.abs(Math.hypot(p[0], p[1], p[2] + 2) - 2)));
  const cyl = { type: 'on_surface', surface: { type: 'cylinder', point: [0, 0, 0], axis: [1, 0, 0], radius: 1 }, center: [0, 0, 3], radius: 0.4 };
  const onCyl = Math.max(...contactCirclePoints(cyl, 64).map((p) => Math.abs(Math.hypot(p[1], p[2]) - 1)));
  check('the initial contact circle lies on its plane, sphere or cylinder', worst < 1e-12 && onSphere < 1e-12 && onCyl < 1e-12,
    `plane ${worst.toExponential(1)}, sphere ${onSphere.toExponential(1)}, cylinder ${onCyl.toExponential(1)}`);
  // A body of volume 1 centred on the table starts as the hemisphere of that volume: r = (3 / 2 pi)^(1/3).
  const r = bodyStartRadius({ center: [0, 0, 0], mode: 'volume', value: 1, radius: 0 }, { type: 'plane', point: [0, 0, 0], normal: [0, 0, 1] });
  check('a body on the table starts as the hemisphere of its volume', Math.abs(r - Math.cbrt(3 / (2 * Math.PI))) < 1e-12, `${r}`);
}

// Analytic areas of the free-boundary and cluster presets (docs/METHOD.md section 8).
{
  // Equal volumes: R = (8 / 9 pi)^(1/3) (each body is the ball less a cap of height R / 2,
  // 9 pi R³ / 8 = 1), two outer surfaces of 3 pi R² each and a flat wall of radius R sqrt(3) / 2.
  const R = Math.cbrt(8 / (9 * Math.PI));
  const eq = standardDoubleBubble(1, 1);
  check('the standard double bubble of volumes 1 and 1 has area 27 pi R² / 4 with R = (8 / 9 pi)^(1/3)',
    Math.abs(eq.area - 6.75 * Math.PI * R * R) < 1e-9, `${eq.area} (R = ${R.toFixed(6)})`);
  // Volumes 1 and 0.5: the three caps meet at 120 degrees, i.e. their unit tangents at the junction
  // circle, pointing away along each film, sum to zero.
  const u = standardDoubleBubble(1, 0.5);
  const { r1, r2, r3, d } = u;
  const x = (r1 * r1 - r2 * r2 + d * d) / (2 * d), rho = Math.sqrt(r1 * r1 - x * x);
  const c3 = x + Math.sqrt(r3 * r3 - rho * rho);
  const tangent = (cx, r, sign, axis) => {
    const t = [-rho / r, (x - cx) / r];  // perpendicular to the radius (x - cx, rho) / r
    return t[axis] * sign >= 0 ? t : [-t[0], -t[1]];
  };
  const t1 = tangent(0, r1, -1, 0), t2 = tangent(d, r2, 1, 0), t3 = tangent(c3, r3, -1, 1);
  const residual = Math.hypot(t1[0] + t2[0] + t3[0], t1[1] + t2[1] + t3[1]);
  const separate = Math.cbrt(36 * Math.PI) * (1 + Math.cbrt(0.25));
  check('the standard double bubble of volumes 1 and 0.5: caps at 120 degrees, area below two separate spheres',
    residual < 1e-9 && u.area < separate && u.area > Math.cbrt(36 * Math.PI * 2.25),
    `area ${u.area.toFixed(6)}, separate spheres ${separate.toFixed(6)}, tangent sum ${residual.toExponential(1)}`);
  const table = analyticArea(PRESETS.bubble_table.make());
  check('the bubble on a table of volume 2 pi / 3 has the hemisphere\'s area 2 pi', table && Math.abs(table.area - 2 * Math.PI) < 1e-12, table && `${table.area}`);
  const dbl = analyticArea({ ...PRESETS.double_bubble_unequal.make() });
  check('the unequal double bubble preset shows the standard double bubble\'s area', dbl && Math.abs(dbl.area - u.area) < 1e-12, dbl && `${dbl.area}`);
}

// The results panel's view of a done report (json.md's report fields) and of a running process.
{
  const state = { ...PRESETS.square_cable.make(), process: null };
  const report = {
    orientable: true, cables: [{ length: 1.2000001, target: 1.2, tension: 0.4412 }],
    contacts: [{ surface: 0, mean_deg: 90.2, min_deg: 89.1, max_deg: 91.3 }],
  };
  const v = resultsView({ report, status: null, frameCables: [1.19], state });
  check('the results show a cable\'s reported length, target and tension over the frame\'s measure, and the contacts',
    v.cables.length === 1 && v.cables[0].length === 1.2000001 && v.cables[0].tension === 0.4412 && !v.cables[0].measured &&
      v.contacts[0].mean === 90.2 && v.sides === 'two-sided', JSON.stringify(v));
  const running = resultsView({ report: null, status: { orientable: false }, frameCables: [1.19], state });
  check('while running: the frame\'s cable length and a one-sided film', running.cables[0].length === 1.19 && running.cables[0].measured &&
    running.cables[0].target === 1.2 && running.sides === 'one-sided', JSON.stringify(running));
  const mo = PRESETS.moebius.make();
  const step = resultsView({ report: null, status: { step: 3 }, state: mo });
  const done = resultsView({
    report: {
      orientable: true,
      process: { steps: 12, steps_done: 12, per_step: [{ step: 0, iteration: 900, area: 3.1, orientable: false }, { step: 1, iteration: 1000, area: 3.3, orientable: true }] },
      events: [{ iteration: 950, kind: 'topology', description: 'bridge cut: the film is two-sided', vertices_before: 1200, vertices_after: 1202, step: 1 },
        { iteration: 960, kind: 'vertex_count', description: 'density', vertices_before: 1202, vertices_after: 1190, step: 1 }],
    },
    status: null, state: mo,
  });
  check('a process shows its step while running, the steps done with each step\'s sides and its topology events with their steps',
    step.step.current === 3 && step.step.total === 10 && done.step.current === 12 && done.step.done &&
      done.perStep.length === 2 && done.perStep[0].sides === 'one-sided' && done.perStep[1].sides === 'two-sided' &&
      done.events.length === 1 && done.events[0].step === 1 && done.sides === 'two-sided', JSON.stringify([step.step, done.perStep, done.events]));
  const cl = PRESETS.double_bubble_unequal.make();
  const bodies = resultsView({ report: { bodies: [{ volume: 1, target: 1, pressure: 3.1 }, { volume: 0.5, target: 0.5, pressure: 3.7 }] }, state: cl });
  const before = resultsView({ state: cl });
  check('the results show each body\'s volume, target and pressure (the targets before the run)',
    bodies.bodies.length === 2 && bodies.bodies[1].pressure === 3.7 && before.bodies.length === 2 && before.bodies[1].target === 0.5 &&
      before.bodies[1].volume === null, JSON.stringify(bodies.bodies));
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
  // The free-boundary fields: the cable's ends and length, an open polyline's closed flag, a
  // support surface's fields, the bodies' volume or pressure (one field), the table, a process.
  const cases7 = [
    ['/problem/boundaries/2/length', 'b2-length-err'], ['/boundaries/1/from/0', 'b1-from-err'], ['/boundaries/1/to', 'b1-to-err'],
    ['/boundaries/0/closed', 'b0-closed-err'], ['/boundaries/0/surface/normal/2', 'b0-surface-normal-err'],
    ['/boundaries/0/surface/radius', 'b0-surface-radius-err'], ['/boundaries/0/surface/axis', 'b0-surface-axis-err'],
    ['/boundaries/0/surface', 'b0-surface-err'], ['/boundaries/0/surface/type', 'b0-surface-type-err'],
    ['/boundaries/0/center', 'b0-center-err'], ['/bodies/1/volume', 'body1-value-err'], ['/bodies/0/pressure', 'body0-value-err'],
    ['/problem/bodies/2/radius', 'body2-radius-err'], ['/bodies/1/center/1', 'body1-center-err'], ['/bodies/3', 'body3-err'],
    ['/bodies', 'bodies-err'], ['/support/normal', 'support-normal-err'], ['/support/point/0', 'support-point-err'],
    ['/support', 'support-err'], ['/process/steps', 'process-steps-err'], ['/process/to/0/points', 'process-to0-err'],
    ['/process/to', 'process-to-err'], ['/process', 'process-err'],
  ];
  const wrong7 = cases7.filter(([ptr, id]) => P.errorSlotsForPointer(ptr)[0] !== id).map(([ptr]) => `${ptr} -> ${P.errorSlotsForPointer(ptr)[0]}`);
  check('free-boundary error pointers map to the slot beside their field', wrong7.length === 0, wrong7.join(', '));
  // Fallbacks when a field has no slot of its own: the boundary's, then the list's.
  const chain = P.errorSlotsForPointer('/boundaries/0/surface/normal').join(' ');
  const bodyChain = P.errorSlotsForPointer('/bodies/1/volume').join(' ');
  check('the slots fall back from a field to its boundary or body, then to the list',
    chain === 'b0-surface-normal-err b0-surface-err b0-err boundaries-err' && bodyChain === 'body1-value-err body1-err bodies-err',
    `${chain} | ${bodyChain}`);
  // An engine pointer into its own cable or on_surface list goes to the document's boundary.
  const bs = PRESETS.square_cable.make().boundaries;
  const engine = [P.errorSlotsForPointer('/cables/0/length', bs)[0], P.errorSlotsForPointer('/surface_boundaries/0/radius', PRESETS.bubble_table.make().boundaries)[0],
    P.errorSlotsForPointer('/cables/0/length')[0]];
  check('engine pointers /cables/k and /surface_boundaries/k map to the k-th cable or on_surface boundary',
    engine.join() === 'b1-length-err,b0-radius-err,boundaries-err', engine.join());
}

console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
