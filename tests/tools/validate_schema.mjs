// Validates JSON documents against Plateau's JSON Schemas (protocol/schema/, draft 2020-12)
// with ajv, every schema loaded so that cross-file $refs resolve.
// Usage: node tests/tools/validate_schema.mjs SCHEMA.schema.json DOCS.jsonl [--invalid]
//   DOCS.jsonl holds one JSON document per line. Without --invalid every document must be
//   valid; with it every document must be rejected (so the schema is known not to be vacuous).
// Prints one JSON line per document ({line, valid, errors}); exits 0 when every document met
// the expectation, 1 otherwise, 2 on bad usage, 3 when web/node_modules is missing.
import { readFileSync, readdirSync } from 'node:fs';
import path from 'node:path';
import { repoRoot, requireFromWeb } from './node_modules_path.mjs';

const Ajv2020 = requireFromWeb('ajv/dist/2020').default;
const args = process.argv.slice(2);
const expectInvalid = args.includes('--invalid');
const positional = args.filter((a) => a !== '--invalid');
if (positional.length !== 2) {
  process.stderr.write('usage: node validate_schema.mjs SCHEMA.schema.json DOCS.jsonl [--invalid]\n');
  process.exit(2);
}

const schemaDir = path.join(repoRoot, 'protocol', 'schema');
// Strict mode turns unknown keywords and other schema mistakes into errors at compile time;
// strictRequired and strictTypes stay off because if/then conditions name properties and use
// keywords whose types are fixed elsewhere in the schema.
const ajv = new Ajv2020({
  strict: true, strictRequired: false, strictTypes: false, allErrors: true,
});
const ids = new Map();
for (const name of readdirSync(schemaDir).filter((n) => n.endsWith('.schema.json')).sort()) {
  const schema = JSON.parse(readFileSync(path.join(schemaDir, name), 'utf8'));
  ajv.addSchema(schema);
  ids.set(name, schema.$id);
}
const wanted = path.basename(positional[0]);
if (!ids.has(wanted)) {
  process.stderr.write(`no schema ${wanted} in ${schemaDir}\n`);
  process.exit(2);
}
let validate;
try {
  validate = ajv.getSchema(ids.get(wanted));
} catch (e) {
  process.stderr.write(`schema ${wanted} does not compile: ${e.message}\n`);
  process.exit(1);
}

const lines = readFileSync(positional[1], 'utf8').split('\n').filter((l) => l.trim() !== '');
let ok = true;
lines.forEach((text, index) => {
  const valid = validate(JSON.parse(text));
  const errors = valid ? [] : validate.errors.slice(0, 5).map(
    (e) => `${e.instancePath || '(root)'} ${e.message}`);
  process.stdout.write(JSON.stringify({ line: index + 1, valid, errors }) + '\n');
  if (valid === expectInvalid) ok = false;
});
if (lines.length === 0) {
  process.stderr.write('no documents to validate\n');
  ok = false;
}
process.exit(ok ? 0 : 1);
