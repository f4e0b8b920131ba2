// Mesh quality of every web preset: each preset's problem, exactly as the client sends it
// (problemJson of preset.make() with the client's defaults: boundary mode "slide", 20000
// iterations, the server's stopping test), is written to OUT_DIR/ID.json and solved by the
// mesh-quality tool (tests/tools/film_quality.cpp --check): smallest angle >= 35 deg, at most
// 2 % of triangles below 40 deg, the run and its polish converged, at the end of every step.
// Cluster presets (bodies) are listed as skipped: the cluster floor is not held yet; so are the
// presets named by --skip (single films still below the floor, tests/CMakeLists.txt says why).
//
// Usage: node tests/web/presets_quality_test.mjs FILM_QUALITY_BINARY OUT_DIR [--skip ID,ID] [ID...]
import path from 'node:path';
import { mkdirSync, writeFileSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { fileURLToPath, pathToFileURL } from 'node:url';

const [tool, outDir, ...rest] = process.argv.slice(2);
const skipAt = rest.indexOf('--skip');
const below = skipAt >= 0 ? rest[skipAt + 1].split(',') : [];
const only = skipAt >= 0 ? rest.filter((_, i) => i !== skipAt && i !== skipAt + 1) : rest;
if (!tool || !outDir) {
  console.error('usage: presets_quality_test.mjs FILM_QUALITY_BINARY OUT_DIR [ID...]');
  process.exit(2);
}
const web = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../web/src');
const load = (name) => import(pathToFileURL(path.join(web, name)).href);
const { PRESETS } = await load('presets.js');
const { problemJson } = await load('protocol.js');

mkdirSync(outDir, { recursive: true });
let passed = 0, failed = 0;
const skipped = [], belowFloor = [];
for (const [id, preset] of Object.entries(PRESETS)) {
  if (only.length && !only.includes(id)) continue;
  // The state main.js starts from (boundaryMode 'slide', maxIterations 20000, tolerance null).
  const state = { ...preset.make(), boundaryMode: 'slide', maxIterations: 20000, tolerance: null };
  const problem = problemJson(state);
  if (problem.bodies) {
    skipped.push(id);
    continue;
  }
  if (below.includes(id)) {
    belowFloor.push(id);
    continue;
  }
  const file = path.join(outDir, `${id}.json`);
  writeFileSync(file, JSON.stringify(problem));
  const run = spawnSync(tool, ['--check', file], { encoding: 'utf8' });
  const out = (run.stdout || '') + (run.stderr || '');
  const ok = run.status === 0;
  if (ok) passed += 1; else failed += 1;
  const row = out.split('\n').find((l) => l.startsWith(`| ${id} |`)) || out.trim();
  console.log(`${ok ? 'ok' : 'not ok'} - preset ${id}: ${row}`);
  if (!ok) console.log(out);
}
if (skipped.length) console.log(`skipped (clusters): ${skipped.join(', ')}`);
if (belowFloor.length) console.log(`skipped (below the floor, known): ${belowFloor.join(', ')}`);
const unknown = below.filter((id) => !(id in PRESETS));
if (unknown.length) {
  console.log(`not ok - --skip names no preset: ${unknown.join(', ')}`);
  failed += 1;
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 && passed > 0 ? 0 : 1);
