// Real-browser test of the web client: Debian chromium driven by npm playwright-core
// against a real `plateau serve` on free ports.
//
// Usage: node tests/web/client_test.mjs PLATEAU_BINARY [--out DIR] [--page-screenshot PNG]
//   --out DIR              where the canvas screenshot goes (default: a temporary directory)
//   --page-screenshot PNG  also save a screenshot of the whole page (docs/screenshot.png)
//
// Checks, each printed as "ok" or "not ok", closing with "N passed, N failed":
//  - the page loads with no script errors and connects to the WebSocket;
//  - the catenoid preset runs to convergence and the area shown is within 0.1 % of
//    pi (1.2 + sinh 1.2) = 8.512024 (docs/METHOD.md section 8: rings of radius cosh 0.6 at z = +-0.6,
//    neck radius 1; the engine lands about +4e-5 relative at 1000 vertices);
//  - a saved screenshot of the canvas is not blank: luminance variance above 50 (a uniform
//    background has 0; the shaded, curvature-coloured catenoid measures in the hundreds);
//  - moving the t slider changes the volume shown;
//  - an invalid number shows an error next to its field: "abc" in the vertex count (the
//    client's check) and a negative ring radius (the server's error, mapped by its JSON
//    pointer /boundaries/0/radius to the radius field);
//  - dragging a ring's centre handle edits the ring and warm-starts the live session;
//  - export over the session gives a file; a batch job finishes and lists download links;
//  - a dropped connection reconnects and says so;
//  - SIGTERM: the page shows the server's going-away message and reconnects;
//  - a cable shorter than its chord is refused beside its length field (the client's
//    check, with the server's pointer /boundaries/1/length); bodies are added and removed; the
//    cluster's table is drawn; the bubble on a table (volume 2 pi / 3) ends with the contact angle
//    shown and the area within 0.3 % of the hemisphere's 2 pi; the square frame's cable ends with
//    its reported length and the length measured on the last frame both within 1e-3 of 1.2
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { decodePng, luminanceStats } from './png.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, '../..');
const webDir = path.join(repo, 'web');
const CHROMIUM = process.env.PLATEAU_CHROMIUM || '/usr/bin/chromium';
const CATENOID_AREA = Math.PI * (1.2 + Math.sinh(1.2));  // 8.512024

const args = process.argv.slice(2);
const binary = args[0];
const option = (name) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : null; };
if (!binary) {
  console.error('usage: node client_test.mjs PLATEAU_BINARY [--out DIR] [--page-screenshot PNG]');
  process.exit(2);
}
const scratch = mkdtempSync(path.join(tmpdir(), 'plateau-web-test-'));
const outDir = option('--out') || scratch;
mkdirSync(outDir, { recursive: true });
const pageShot = option('--page-screenshot');

let passed = 0, failed = 0;
const t0 = Date.now();
function check(name, ok, detail = '') {
  const secs = ((Date.now() - t0) / 1000).toFixed(1);
  if (ok) { passed += 1; console.log(`ok - ${name}${detail ? ` (${detail})` : ''} [${secs} s]`); }
  else { failed += 1; console.log(`not ok - ${name}${detail ? ` (${detail})` : ''} [${secs} s]`); }
  return ok;
}

function startServer(ports = { http: 0, ws: 0 }) {
  return new Promise((resolve, reject) => {
    const proc = spawn(binary, ['serve', '--port', String(ports.http), '--ws-port', String(ports.ws), '--data', path.join(scratch, 'data'),
      '--web', webDir, '--log-level', 'info', '--drain-timeout', '5'], { stdio: ['ignore', 'ignore', 'pipe'] });
    let log = '';
    const timer = setTimeout(() => reject(new Error(`server did not start:\n${log}`)), 15000);
    proc.stderr.on('data', (d) => {
      log += d;
      const m = /http:\/\/[^:]+:(\d+)\/ and ws:\/\/[^:]+:(\d+)\//.exec(log);
      if (m && !proc.ports) {
        proc.ports = { http: Number(m[1]), ws: Number(m[2]) };
        clearTimeout(timer);
        resolve(proc);
      }
    });
    proc.on('exit', (code) => reject(new Error(`server exited with ${code}:\n${log}`)));
    proc.logText = () => log;
  });
}

async function main() {
  const { chromium } = await import(pathToFileURL(path.join(webDir, 'node_modules/playwright-core/index.mjs')).href);
  let server = await startServer();
  const base = `http://127.0.0.1:${server.ports.http}`;
  const browser = await chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  try {
    const context = await browser.newContext({ viewport: { width: 1440, height: 900 }, acceptDownloads: true });
    const page = await context.newPage();
    const pageErrors = [];
    page.on('pageerror', (e) => pageErrors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });

    // The first load is slow (seconds): the server brotli-compresses three.js on every request.
    await page.goto(base + '/', { timeout: 60000 });
    await page.waitForSelector('body[data-ready="true"]', { timeout: 60000 });
    await page.waitForSelector('#conn[data-state="open"]', { timeout: 20000 });
    check('page loads and connects', pageErrors.length === 0, pageErrors.join('; '));

    // Catenoid to convergence.
    await page.selectOption('#preset', 'catenoid');
    await page.click('#btn-start');
    await page.waitForSelector('body[data-session="converged"]', { timeout: 60000 });
    await page.waitForFunction(() => Number(document.body.dataset.frames || 0) > 0);
    const area = Number(await page.getAttribute('#m-area', 'data-value'));
    const rel = (area - CATENOID_AREA) / CATENOID_AREA;
    const iterations = await page.getAttribute('#m-iteration', 'data-value');
    check('catenoid converges with the area within 0.1 % of pi (1.2 + sinh 1.2)', Math.abs(rel) < 1e-3,
      `area ${area}, analytic ${CATENOID_AREA.toFixed(6)}, relative ${rel.toExponential(2)}, ${iterations} iterations`);
    const shown = await page.textContent('#m-analytic');
    check('the analytic area and the deviation are shown', /8\.512024/.test(shown), shown);

    // The canvas is not blank.
    await page.waitForTimeout(300);
    const shot = path.join(outDir, 'canvas.png');
    await page.locator('#view > canvas:not(#legend)').screenshot({ path: shot });
    const stats = luminanceStats(decodePng(readFileSync(shot)));
    check('the canvas screenshot is not blank', stats.variance > 50 && stats.colours > 50,
      `luminance variance ${stats.variance.toFixed(1)}, ${stats.colours} colours, ${shot}`);
    if (pageShot) {
      await page.screenshot({ path: pageShot });
      console.log(`# page screenshot saved to ${pageShot}`);
    }

    // Export over the session.
    const download = page.waitForEvent('download', { timeout: 15000 });
    await page.click('#btn-export-obj');
    const file = await download;
    const saved = path.join(scratch, 'export.obj');
    await file.saveAs(saved);
    const obj = readFileSync(saved, 'utf8');
    check('OBJ export of the live surface', /^v /m.test(obj) && /^f /m.test(obj), `${obj.length} bytes`);

    // The t slider changes the volume.
    const v0 = Number(await page.getAttribute('#m-volume', 'data-value'));
    const slider = await page.locator('#control-slider').boundingBox();
    await page.mouse.click(slider.x + slider.width * 0.8, slider.y + slider.height / 2);
    const tValue = await page.inputValue('#control-value');
    let v1 = v0;
    try {
      await page.waitForFunction((v) => {
        const x = Number(document.getElementById('m-volume').dataset.value);
        return Number.isFinite(x) && Math.abs(x - v) > 1e-3 * Math.max(1, Math.abs(v));
      }, v0, { timeout: 20000 });
      v1 = Number(await page.getAttribute('#m-volume', 'data-value'));
    } catch { /* reported below */ }
    check('moving the t slider changes the volume shown', v1 !== v0, `t ${tValue}: volume ${v0} -> ${v1}`);

    // Invalid numbers: the client's own check, then the server's error by its pointer.
    await page.fill('#vertices', 'abc');
    await page.press('#vertices', 'Enter');
    const vErr = (await page.textContent('#vertices-err')).trim();
    check('"abc" as the vertex count shows an error next to the field', /not a number/.test(vErr), vErr);
    await page.fill('#vertices', '1000');
    await page.press('#vertices', 'Enter');
    await page.fill('#b0-radius', '-1');
    await page.press('#b0-radius', 'Enter');
    let rErr = '';
    try {
      await page.waitForFunction(() => document.getElementById('b0-radius-err').textContent.trim() !== '', null, { timeout: 10000 });
      rErr = (await page.textContent('#b0-radius-err')).trim();
    } catch { /* reported below */ }
    const source = await page.getAttribute('#b0-radius-err', 'data-source');
    check('a negative ring radius shows the server\'s error next to the radius field',
      rErr !== '' && source === 'server' && /radius/.test(rErr), rErr);
    // Back to a valid radius: the error clears.
    await page.fill('#b0-radius', '1.1854652182');
    await page.press('#b0-radius', 'Enter');
    check('a valid value clears the error', (await page.textContent('#b0-radius-err')).trim() === '');

    // Dragging ring 1's centre handle moves the ring, updates its fields and warm-starts.
    const centre = async () => Promise.all(['x', 'y', 'z'].map((c) => page.inputValue(`#b0-center-${c}`)));
    const before = await centre();
    const at = await page.evaluate(() => window.plateau.handleOnPage(0, 'center'));
    await page.mouse.move(at.x, at.y);
    await page.mouse.down();
    await page.mouse.move(at.x + 30, at.y - 20, { steps: 6 });
    await page.mouse.up();
    const after = await centre();
    let warm = false;
    try {
      await page.waitForFunction(() => [...document.querySelectorAll('#events li')].some((li) => /warm start/.test(li.textContent)), null, { timeout: 10000 });
      warm = true;
    } catch { /* reported below */ }
    check('dragging a ring\'s centre handle moves it and warm-starts the session',
      after.join() !== before.join() && warm, `centre (${before}) -> (${after})`);

    // A batch job of the same problem, listed with download links when done.
    await page.click('#btn-submit-job');
    let jobState = '';
    try {
      await page.waitForSelector('#jobs tr[data-state="done"] a', { timeout: 90000 });
      jobState = 'done';
    } catch {
      jobState = (await page.getAttribute('#jobs tbody tr', 'data-state')) || 'none';
    }
    const links = await page.locator('#jobs tr[data-state="done"] a').count();
    check('a batch job finishes and lists its download links', jobState === 'done' && links >= 3, `state ${jobState}, ${links} links`);
    if (links) {
      const href = await page.getAttribute('#jobs tr[data-state="done"] a', 'href');
      const res = await fetch(base + href);
      check('the job result downloads', res.ok && (await res.arrayBuffer()).byteLength > 100, `${href} -> ${res.status}`);
    }

    // A dropped connection reconnects and says so.
    await page.evaluate(() => window.plateau.connection.drop());
    await page.waitForSelector('#conn[data-state="lost"]', { timeout: 5000 }).catch(() => {});
    const lostText = await page.textContent('#conn');
    await page.waitForSelector('#conn[data-state="open"]', { timeout: 15000 }).catch(() => {});
    const backText = await page.textContent('#conn');
    check('a lost connection reconnects and says so', /lost/.test(lostText) && /reconnected/.test(backText), `"${lostText}" then "${backText}"`);

    // Free boundaries, in the page alone: the client's checks, bodies, the table.
    await page.selectOption('#preset', 'square_cable');
    await page.fill('#b1-length', '0.9');
    await page.press('#b1-length', 'Enter');
    const lenErr = (await page.textContent('#b1-length-err')).trim();
    await page.click('#btn-start');
    const refused = (await page.textContent('#run-err')).trim();
    check('a cable shorter than its chord is refused beside its length field', /longer/.test(lenErr) && /\/boundaries\/1\/length/.test(lenErr) &&
      /fix the fields/.test(refused), `${lenErr} | ${refused}`);
    await page.fill('#b1-length', '1.2');
    await page.press('#b1-length', 'Enter');
    check('a valid cable length clears the error', (await page.textContent('#b1-length-err')).trim() === '');
    await page.selectOption('#preset', 'double_bubble');
    await page.click('#btn-add-body');
    const added = await page.locator('#bodies .boundary').count();
    await page.click('#body2-remove');
    const removed = await page.locator('#bodies .boundary').count();
    check('a body is added and removed', added === 3 && removed === 2, `${added} then ${removed} bodies`);
    await page.selectOption('#preset', 'cluster_table');
    const supports = await page.evaluate(() => window.plateau.viewer.supports.children.length);
    check('the cluster\'s table is drawn as a ground plane', supports > 0, `${supports} objects`);

    // Free-boundary and cable runs. Each waits for its result or
    // for an error in the event list (the newest entry comes first).
    const resultOrError = (sel) => page.waitForFunction((s) => {
      const el = document.querySelector(s);
      if (el && el.dataset.value) return true;
      const li = document.querySelector('#events li');
      if (li && /error \(/.test(li.textContent)) throw new Error(li.textContent);
      return false;
    }, sel, { timeout: 120000 });
    await page.selectOption('#preset', 'bubble_table');
    await page.click('#btn-start');
    let contact = NaN, tableArea = NaN;
    try {
      await resultOrError('#r-contact0-mean');
      contact = Number(await page.getAttribute('#r-contact0-mean', 'data-value'));
      tableArea = Number(await page.getAttribute('#m-area', 'data-value'));
    } catch { /* reported below */ }
    check('the bubble on a table ends with its contact angle shown and the area within 0.3 % of 2 pi',
      Number.isFinite(contact) && Math.abs(tableArea - 2 * Math.PI) < 3e-3 * 2 * Math.PI,
      `contact ${contact} deg, area ${tableArea}; ${await page.textContent('#events li')}`);
    await page.selectOption('#preset', 'square_cable');
    await page.click('#btn-start');
    let reported = NaN, onFrame = NaN;
    try {
      await resultOrError('#r-cable0-tension');
      reported = Number(await page.getAttribute('#r-cable0-length', 'data-value'));
      onFrame = Number(await page.getAttribute('#b1-now', 'data-value'));
    } catch { /* reported below */ }
    check('the cable\'s reported length and its length on the last frame are within 1e-3 of 1.2',
      Math.abs(reported - 1.2) < 1e-3 && Math.abs(onFrame - 1.2) < 1e-3,
      `reported ${reported}, on the frame ${onFrame}; ${await page.textContent('#events li')}`);
    // Live: the cable's slider lengthens it; the session warm-starts and the film follows.
    await page.evaluate(() => {
      const slider = document.querySelector('#b1-length-slider');
      slider.value = '1.3';
      slider.dispatchEvent(new Event('input'));
    });
    let cableWarm = false, relengthed = NaN;
    try {
      await page.waitForFunction(() => [...document.querySelectorAll('#events li')].some((li) => /new cable lengths/.test(li.textContent)), null, { timeout: 15000 });
      cableWarm = true;
      await page.waitForFunction(() => {
        const el = document.querySelector('#r-cable0-length');
        return el && Math.abs(Number(el.dataset.value) - 1.3) < 1e-3;
      }, null, { timeout: 60000 });
      relengthed = Number(await page.getAttribute('#r-cable0-length', 'data-value'));
    } catch { /* reported below */ }
    check('the cable slider changes its length live: a warm start, then the film with a 1.3 cable',
      cableWarm && Math.abs(relengthed - 1.3) < 1e-3, `warm start ${cableWarm}, length ${relengthed}; ${await page.textContent('#events li')}`);

    // A volume sweep through the hemisphere: every step analysed, the branch plot drawn with
    // its stable steps, the verdict in the metrics panel, the reaction arrow on the ring.
    await page.selectOption('#preset', 'cap_sweep');
    await page.click('#btn-start');
    let verdict = '', points = 0, stable = 0, arrows = 0, areaPoints = 0;
    try {
      await resultOrError('#m-stability');
      verdict = await page.textContent('#m-stability');
      points = Number(await page.getAttribute('#plot-branch', 'data-points'));
      stable = Number(await page.getAttribute('#plot-branch', 'data-stable'));
      areaPoints = Number(await page.getAttribute('#plot-branch-area', 'data-points'));
      arrows = Number(await page.evaluate(() => document.body.dataset.forceArrows || 0));
    } catch { /* reported below */ }
    check('the volume sweep shows its branch plot (15 steps, all stable under fixed volume) and the stability verdict',
      points === 15 && stable === 15 && /^stable under fixed volume \(index 0/.test(verdict),
      `${points} points, ${stable} stable, verdict "${verdict}"; ${await page.textContent('#events li')}`);
    check('the sweep also plots area against the swept volume (15 steps)', areaPoints === 15, `${areaPoints} points`);
    check('the ring\'s reaction is drawn as an arrow', arrows === 1, `${arrows} arrows`);
    const branchShot = path.join(outDir, 'branch.png');
    await page.locator('#plot-branch').screenshot({ path: branchShot });
    const branchStats = luminanceStats(decodePng(readFileSync(branchShot)));
    check('the branch plot is not blank', branchStats.variance > 5, `luminance variance ${branchStats.variance.toFixed(1)}, ${branchShot}`);
    await page.selectOption('#view-colour', 'mode');
    const hasMode = await page.waitForFunction(() => {
      const m = window.plateau.viewer.surface;
      return Boolean(m && m.geometry && m.geometry.attributes._mode);
    }, null, { timeout: 15000 }).then(() => true, () => false);
    check('the last frame carries the lowest mode (_MODE) to colour by', hasMode, String(hasMode));

    // SIGTERM: the server tells the page it is going away; the page shows it and reconnects, here
    // to a second server on the same ports (behind a proxy: another replica).
    const ports = server.ports;
    const errorsBefore = pageErrors.length;
    const exited = new Promise((r) => server.once('exit', r));
    server.kill('SIGTERM');
    await page.waitForFunction(() => window.plateau.goingAway > 0, null, { timeout: 15000 }).catch(() => {});
    const awayText = await page.textContent('#conn');
    const awayLogged = await page.evaluate(() => [...document.querySelectorAll('#events li')].some((li) => /going away: this server is shutting down/.test(li.textContent)));
    await exited;
    server = await startServer(ports);
    await page.waitForSelector('#conn[data-state="open"]', { timeout: 20000 }).catch(() => {});
    const againText = await page.textContent('#conn');
    // Between the two servers nothing listens: the browser logs the refused reconnect attempts
    // and job-list polls (behind a proxy another replica answers at once). Only those are
    // expected.
    const gap = pageErrors.splice(errorsBefore);
    pageErrors.push(...gap.filter((e) => !/net::ERR_CONNECTION_REFUSED/.test(e)));
    check('SIGTERM: the page shows the going-away message and reconnects to the next server',
      /going away|went away/.test(awayText) && awayLogged && /reconnected/.test(againText), `"${awayText}" then "${againText}"`);

    check('no script errors during the run', pageErrors.length === 0, pageErrors.slice(0, 3).join('; '));
  } finally {
    await browser.close();
    if (server.exitCode === null && server.signalCode === null) {
      const gone = new Promise((r) => server.once('exit', r));
      server.kill('SIGTERM');
      await gone;
    }
  }
}

main().catch((e) => {
  failed += 1;
  console.log(`not ok - the test could not run: ${e && e.stack ? e.stack : e}`);
}).finally(() => {
  console.log(`${passed} passed, ${failed} failed`);
  rmSync(scratch, { recursive: true, force: true });
  process.exit(failed === 0 && passed > 0 ? 0 : 1);
});
