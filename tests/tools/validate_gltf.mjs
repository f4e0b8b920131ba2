// Runs the Khronos glTF validator (npm gltf-validator) on .glb files.
// Usage: node tests/tools/validate_gltf.mjs FILE.glb...
// Prints one JSON line per file ({file, errors, warnings, infos, messages}); exits 0 when no
// file has an error, 1 when one has, 2 on bad usage, 3 when web/node_modules is missing.
import { readFileSync } from 'node:fs';
import { requireFromWeb } from './node_modules_path.mjs';

const validator = requireFromWeb('gltf-validator');
const files = process.argv.slice(2);
if (files.length === 0) {
  process.stderr.write('usage: node validate_gltf.mjs FILE.glb...\n');
  process.exit(2);
}

let failed = false;
for (const file of files) {
  const bytes = new Uint8Array(readFileSync(file));
  // A frame is self-contained: any external resource request is itself a defect.
  const report = await validator.validateBytes(bytes, {
    uri: file,
    maxIssues: 100,
    externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
  });
  const issues = report.issues;
  const summary = {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map((m) => ({
      code: m.code, severity: m.severity, pointer: m.pointer, message: m.message,
    })),
  };
  process.stdout.write(JSON.stringify(summary) + '\n');
  if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
