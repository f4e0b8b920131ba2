// Offline check of the OpenAPI document that `plateau serve` publishes at /api/v1/openapi.json,
// against a real server on free loopback ports.
//
// Usage: node tests/web/openapi_test.mjs PLATEAU_BINARY
//
// Checks, each printed as "ok" or "not ok", closing with "N passed, N failed":
//  - @apidevtools/swagger-parser (pinned in web/package-lock.json) validates the document: the
//    OpenAPI 3.1 structure, and every $ref resolving from the document root;
//  - every schema sits under components/schemas, no $id, $schema or $defs is left inside one, and
//    every $ref has the form #/components/schemas/NAME[/...] and names an existing component;
//  - every schema compiles under ajv's 2020-12 build (ajv/dist/2020, pinned beside the
//    validator) in strict mode (as tests/web/client_modules_test.mjs: without ajv's strictRequired and
//    strictTypes lint rules), and every example in the document (media types, parameters)
//    validates against its schema;
//  - the POST /api/v1/jobs body has examples, and the server accepts each of them (202; the job
//    is cancelled at once), so the examples are true of the server and not only of the schema;
//  - a deliberately broken example (a negative radius) fails ajv, so the check can fail.
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, '../..');
const require = createRequire(path.join(repo, 'web', 'package.json'));
const SwaggerParser = require('@apidevtools/swagger-parser');
const Ajv2020 = require('ajv/dist/2020').default;

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node openapi_test.mjs PLATEAU_BINARY');
  process.exit(2);
}
const scratch = mkdtempSync(path.join(tmpdir(), 'plateau-openapi-test-'));

let passed = 0, failed = 0;
function check(name, ok, detail = '') {
  if (ok) passed += 1; else failed += 1;
  console.log(`${ok ? 'ok' : 'not ok'} - ${name}${detail ? ` (${detail})` : ''}`);
  return ok;
}

function startServer() {
  return new Promise((resolve, reject) => {
    const proc = spawn(binary, ['serve', '--host', '127.0.0.1', '--port', '0', '--ws-port', '0',
      '--data', path.join(scratch, 'data'), '--workers', '1', '--log-level', 'info'],
    { stdio: ['ignore', 'ignore', 'pipe'] });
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
    proc.on('exit', (code) => { if (!proc.ports) reject(new Error(`server exited with ${code}:\n${log}`)); });
  });
}

// JSON pointer token escaping (RFC 6901).
const token = (s) => String(s).replace(/~/g, '~0').replace(/\//g, '~1');

// Every media type or parameter object with example(s) and a schema: [pointer, schema, name, value].
function collectExamples(doc) {
  const out = [];
  const visit = (node, pointer) => {
    if (!node || typeof node !== 'object') return;
    if (pointer.startsWith('/components/schemas')) return;  // schemas carry no OpenAPI examples
    if (!Array.isArray(node) && node.schema && typeof node.schema === 'object') {
      if ('example' in node) out.push([pointer, node.schema, 'example', node.example]);
      for (const [name, ex] of Object.entries(node.examples || {})) {
        if (ex && typeof ex === 'object' && 'value' in ex) out.push([pointer, node.schema, name, ex.value]);
      }
    }
    for (const [k, v] of Object.entries(node)) visit(v, `${pointer}/${token(k)}`);
  };
  visit(doc, '');
  return out;
}

function walkRefs(node, fn, pointer = '') {
  if (!node || typeof node !== 'object') return;
  for (const [k, v] of Object.entries(node)) {
    if (k === '$ref' && typeof v === 'string') fn(v, pointer);
    else walkRefs(v, fn, `${pointer}/${token(k)}`);
  }
}

function resolvePointer(doc, pointer) {
  let node = doc;
  for (const part of pointer.split('/').slice(1)) {
    const key = part.replace(/~1/g, '/').replace(/~0/g, '~');
    if (!node || typeof node !== 'object' || !(key in node)) return undefined;
    node = node[key];
  }
  return node;
}

let server;
try {
  server = await startServer();
  const base = `http://127.0.0.1:${server.ports.http}`;
  const response = await fetch(`${base}/api/v1/openapi.json`);
  check('GET /api/v1/openapi.json answers 200 with JSON', response.status === 200 &&
    (response.headers.get('content-type') || '').startsWith('application/json'));
  const doc = await response.json();
  check('the document is OpenAPI 3.1', /^3\.1\./.test(doc.openapi), doc.openapi);

  // 1. swagger-parser: structure and references. It dereferences in place, so give it a copy.
  let parserError = '';
  try {
    await SwaggerParser.validate(structuredClone(doc));
  } catch (e) {
    parserError = e.message;
  }
  check('@apidevtools/swagger-parser validates the document', parserError === '', parserError.slice(0, 400));

  // 2. Flat components: no embedded schema resources, every $ref into components/schemas.
  const schemas = doc.components?.schemas || {};
  const names = Object.keys(schemas);
  check('components/schemas holds the protocol schemas and their $defs',
    ['Problem', 'ProblemCircle', 'ProblemVec3', 'Report', 'Job', 'JobTime', 'ServerMessage',
      'ServerMessageErrorBody', 'ClientMessage', 'ClientMessageStart', 'JobView', 'Error']
      .every((n) => names.includes(n)), `${names.length} schemas`);
  const leftovers = [];
  const findKeys = (node, pointer) => {
    if (!node || typeof node !== 'object') return;
    for (const [k, v] of Object.entries(node)) {
      if (['$id', '$schema', '$defs', 'definitions', '$anchor'].includes(k)) leftovers.push(`${pointer}/${k}`);
      findKeys(v, `${pointer}/${token(k)}`);
    }
  };
  findKeys(doc, '');
  check('no $id, $schema, $defs or $anchor is left in the document', leftovers.length === 0,
    leftovers.slice(0, 5).join(', '));
  let refs = 0;
  const badRefs = [];
  walkRefs(doc, (ref, pointer) => {
    refs += 1;
    const m = /^#(\/components\/schemas\/[A-Za-z0-9._-]+(\/.*)?)$/.exec(ref);
    if (!m || resolvePointer(doc, m[1]) === undefined) badRefs.push(`${pointer}: ${ref}`);
  });
  check('every $ref is #/components/schemas/... and resolves from the document root',
    refs > 50 && badRefs.length === 0, `${refs} refs${badRefs.length ? `; bad: ${badRefs.slice(0, 5).join(', ')}` : ''}`);

  // 3. ajv 2020-12: the schemas compile strictly, the examples validate.
  const ajv = new Ajv2020({ strict: true, strictRequired: false, strictTypes: false, allErrors: true });
  // The document's non-schema members: annotations to ajv, so strict mode accepts the root.
  for (const keyword of ['openapi', 'info', 'jsonSchemaDialect', 'servers', 'paths', 'components']) {
    ajv.addKeyword({ keyword });
  }
  const docId = 'https://plateau.invalid/openapi.json';
  ajv.addSchema(doc, docId);
  let compileError = '';
  for (const name of names) {
    try {
      ajv.getSchema(`${docId}#/components/schemas/${token(name)}`);
    } catch (e) {
      compileError += `${name}: ${e.message}; `;
    }
  }
  check('every component schema compiles under ajv 2020-12 (strict)', compileError === '', compileError.slice(0, 400));

  const examples = collectExamples(doc);
  const bodyPointer = '/paths/~1api~1v1~1jobs/post/requestBody/content/application~1json';
  const bodyExamples = examples.filter(([p]) => p === bodyPointer);
  check('the POST /api/v1/jobs body carries examples', bodyExamples.length >= 3, `${bodyExamples.length} examples`);
  const requestBodies = [];
  const visitBodies = (node, pointer) => {
    if (!node || typeof node !== 'object') return;
    if (node.requestBody) {
      for (const [type, media] of Object.entries(node.requestBody.content || {})) {
        requestBodies.push([`${pointer}/requestBody/content/${token(type)}`, media]);
      }
    }
    for (const [k, v] of Object.entries(node)) visitBodies(v, `${pointer}/${token(k)}`);
  };
  visitBodies(doc.paths, '/paths');
  const bare = requestBodies.filter(([, media]) => !media.example && !Object.keys(media.examples || {}).length);
  check('every request body has an example', requestBodies.length > 0 && bare.length === 0,
    `${requestBodies.length} request bodies${bare.length ? `; without: ${bare.map(([p]) => p).join(', ')}` : ''}`);

  check('the document has examples to check', examples.length >= 5, `${examples.length} examples`);
  for (const [pointer, , name, value] of examples) {
    const validate = ajv.getSchema(`${docId}#${pointer}/schema`);
    const ok = validate(value);
    check(`example ${name} at ${pointer} validates against its schema`, ok,
      ok ? '' : ajv.errorsText(validate.errors).slice(0, 400));
  }

  // The check can fail: a broken copy of the catenoid example is refused.
  const validateBody = ajv.getSchema(`${docId}#${bodyPointer}/schema`);
  const broken = structuredClone(bodyExamples.find(([, , n]) => n === 'catenoid')?.[3] || {});
  if (broken.boundaries) broken.boundaries[0].radius = -1;
  check('a catenoid example with radius -1 fails the body schema', !validateBody(broken));

  // 4. The server accepts every request-body example.
  for (const [, , name, value] of bodyExamples) {
    const r = await fetch(`${base}/api/v1/jobs`, {
      method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(value) });
    const body = await r.json();
    check(`the server accepts the body example ${name}`, r.status === 202, `${r.status} ${JSON.stringify(body).slice(0, 200)}`);
    if (r.status === 202) await fetch(`${base}/api/v1/jobs/${body.id}`, { method: 'DELETE' });
  }
} catch (e) {
  check('the test ran to its end', false, e.stack || String(e));
} finally {
  if (server) {
    server.kill('SIGTERM');
    await new Promise((r) => { server.on('exit', r); setTimeout(r, 5000); });
  }
  rmSync(scratch, { recursive: true, force: true });
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 && passed > 0 ? 0 : 1);
