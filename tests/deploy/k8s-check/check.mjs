// Offline check of the Kubernetes manifests in docker/k8s/ (no cluster, no network):
// 1. every object validates against the Kubernetes API schema of npm kubernetes-models (pinned
//    in this directory's package-lock.json);
// 2. no object has a key its type does not define: the schemas accept unknown keys, so a
//    misspelt field would pass 1 and be dropped silently by the API server. The keys each type
//    defines are read from the models' TypeScript declarations, which list every field;
// 3. the deployment's own rules (probes, resources, drain, DSN from a Secret, /ws routing, the
//    autoscaler's target) hold across the files;
// 4. negative cases: a misspelt field and a value of the wrong type are both caught.
// Usage: node check.mjs [DIR]   (default: docker/k8s/ of this repository)
// Ends with "N passed, M failed".
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';
import yaml from 'js-yaml';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(import.meta.url);
const dir = process.argv[2] || path.join(here, '..', '..', '..', 'docker', 'k8s');
const modelsRoot = path.dirname(require.resolve('kubernetes-models/package.json'));
const machineryRoot = path.dirname(require.resolve('@kubernetes-models/apimachinery/package.json'));

let passed = 0;
let failed = 0;
function check(ok, what) {
  if (ok) passed += 1;
  else failed += 1;
  console.log(`${ok ? 'ok   ' : 'FAIL '} ${what}`);
  return ok;
}

// ---- The fields of every type, from the .d.ts files ----------------------------------------
// interfaces: global alias ("IIoK8sApiAppsV1DeploymentSpec") -> {props: {name: type text}}
const interfaces = new Map();
const fileInterface = new Map(); // .d.ts path -> its exported alias of the main interface
function walk(root) {
  for (const entry of fs.readdirSync(root, { withFileTypes: true })) {
    const p = path.join(root, entry.name);
    if (entry.isDirectory()) {
      if (entry.name !== 'node_modules') walk(p);
    } else if (entry.name.endsWith('.d.ts')) {
      parseDeclarations(p);
    }
  }
}
function parseDeclarations(file) {
  const text = fs.readFileSync(file, 'utf8');
  const local = new Map();
  const lines = text.split('\n');
  for (let i = 0; i < lines.length; i++) {
    const m = /^export interface (\w+)(?: extends ([\w, ]+))? \{$/.exec(lines[i]);
    if (!m) continue;
    const props = {};
    for (i += 1; i < lines.length && lines[i] !== '}'; i++) {
      const p = /^ {4}"([^"]+)"\??: (.*?);?$/.exec(lines[i]);
      if (p) props[p[1]] = p[2];
    }
    if (m[2] && m[2].split(',').map((s) => s.trim()).includes('TypeMeta')) {
      props.apiVersion ??= 'string';
      props.kind ??= 'string';
    }
    local.set(m[1], { props });
  }
  for (const m of text.matchAll(/export \{([^}]*)\}/g)) {
    for (const part of m[1].split(',')) {
      const a = /^\s*(\w+) as (\w+)\s*$/.exec(part);
      if (a && local.has(a[1])) {
        interfaces.set(a[2], local.get(a[1]));
        if (!fileInterface.has(file)) fileInterface.set(file, a[2]);
      }
    }
  }
}
walk(modelsRoot);
walk(machineryRoot);

// Keys not defined by the type at `where`, recursively.
function unknownKeys(value, typeName, where, out) {
  const type = interfaces.get(typeName);
  if (!type || value === null || typeof value !== 'object' || Array.isArray(value)) return out;
  for (const [key, child] of Object.entries(value)) {
    const t = type.props[key];
    const at = `${where}/${key}`;
    if (t === undefined) {
      out.push(at);
      continue;
    }
    const arr = /^Array<(I\w+)>$/.exec(t);
    if (arr && Array.isArray(child)) {
      child.forEach((item, k) => unknownKeys(item, arr[1], `${at}/${k}`, out));
    } else if (/^I\w+$/.test(t)) {
      unknownKeys(child, t, at, out);
    }
  }
  return out;
}

// ---- One object: schema, then unknown keys --------------------------------------------------
async function modelFor(doc) {
  const version = String(doc.apiVersion || '');
  const file = path.join(modelsRoot, version, `${doc.kind}.d.ts`);
  if (!version || !doc.kind || !fs.existsSync(file)) return null;
  const mod = await import(`kubernetes-models/${version}/${doc.kind}`);
  return { Model: mod[doc.kind], typeName: fileInterface.get(file) };
}

// The problems of one object, as "where: what" strings ([] when it is valid).
async function problems(doc) {
  const model = await modelFor(doc);
  if (!model) return [`/: no Kubernetes type ${doc.apiVersion} ${doc.kind}`];
  const out = [];
  try {
    new model.Model(doc).validate();
  } catch (e) {
    out.push(`schema: ${e.message}`);
  }
  for (const at of unknownKeys(doc, model.typeName, '', [])) out.push(`${at}: unknown key`);
  return out;
}

// ---- The manifests ---------------------------------------------------------------------------
const docs = [];
for (const name of fs.readdirSync(dir).filter((n) => /\.ya?ml$/.test(n)).sort()) {
  for (const doc of yaml.loadAll(fs.readFileSync(path.join(dir, name), 'utf8'))) {
    if (doc) docs.push({ name, doc });
  }
}
check(docs.length >= 4, `${docs.length} objects in ${dir}`);
check(interfaces.size > 500, `${interfaces.size} types read from kubernetes-models' declarations`);
for (const { name, doc } of docs) {
  const found = await problems(doc);
  check(found.length === 0, `${name}: ${doc.kind} ${doc.metadata?.name} is valid${found.length ? ': ' + found.join('; ') : ''}`);
}

const byKind = (kind) => docs.map((d) => d.doc).filter((d) => d.kind === kind);
const [deployment] = byKind('Deployment');
const [service] = byKind('Service');
const [ingress] = byKind('Ingress');
const [hpa] = byKind('HorizontalPodAutoscaler');
if (check(deployment && service && ingress && hpa, 'a Deployment, a Service, an Ingress and a HorizontalPodAutoscaler')) {
  const pod = deployment.spec.template.spec;
  const c = pod.containers[0];
  check(deployment.spec.replicas >= 2, `the Deployment runs ${deployment.spec.replicas} replicas`);
  check(c.readinessProbe?.httpGet?.path === '/healthz', 'readiness on /healthz (503 while draining)');
  check(Boolean(c.livenessProbe?.httpGet), 'a liveness probe');
  check(c.resources?.requests?.cpu && c.resources?.requests?.memory && c.resources?.limits?.cpu && c.resources?.limits?.memory,
    'CPU and memory requests and limits');
  const args = c.args.join(' ');
  const drain = Number(/--drain-timeout (\S+)/.exec(args)?.[1]);
  const preStop = Number(c.lifecycle?.preStop?.exec?.command?.at(-1));
  check(Number.isFinite(drain) && Number.isFinite(preStop), `a preStop (${preStop} s) and plateau's --drain-timeout (${drain} s)`);
  check(pod.terminationGracePeriodSeconds > preStop + drain,
    `terminationGracePeriodSeconds ${pod.terminationGracePeriodSeconds} covers preStop and the drain`);
  const store = /--store (\S+)/.exec(args)?.[1];
  const envName = /^\$\((\w+)\)$/.exec(store || '')?.[1];
  const env = c.env.find((e) => e.name === envName);
  check(Boolean(env?.valueFrom?.secretKeyRef?.name && env.valueFrom.secretKeyRef.key), `--store comes from a Secret (${env?.valueFrom?.secretKeyRef?.name})`);
  const labels = deployment.spec.template.metadata.labels;
  check(Object.entries(service.spec.selector).every(([k, v]) => labels[k] === v), "the Service selects the Deployment's pods");
  const portNames = new Set(c.ports.map((p) => p.name));
  check(service.spec.ports.every((p) => portNames.has(p.targetPort)), "the Service's target ports are the container's");
  const paths = ingress.spec.rules.flatMap((r) => r.http.paths);
  const ws = paths.find((p) => p.path === '/ws');
  const wsPort = service.spec.ports.find((p) => p.name === ws?.backend?.service?.port?.name);
  check(wsPort && wsPort.targetPort === 'ws' && Number(/--ws-port (\S+)/.exec(args)?.[1]) === c.ports.find((p) => p.name === 'ws').containerPort,
    "the Ingress routes /ws to the WebSocket listener");
  const ann = ingress.metadata.annotations || {};
  check(Number(ann['nginx.ingress.kubernetes.io/proxy-read-timeout']) >= 600 && Number(ann['nginx.ingress.kubernetes.io/proxy-send-timeout']) >= 600,
    'the Ingress keeps WebSocket connections open (read and send timeouts)');
  check(hpa.spec.scaleTargetRef.kind === 'Deployment' && hpa.spec.scaleTargetRef.name === deployment.metadata.name &&
    hpa.spec.metrics.some((m) => m.resource?.name === 'cpu'), 'the autoscaler scales the Deployment on CPU');

  // ---- Negative cases: the check must catch them ------------------------------------------
  const misspelt = structuredClone(deployment);
  const mc = misspelt.spec.template.spec.containers[0];
  mc.readinesProbe = mc.readinessProbe;
  delete mc.readinessProbe;
  const found = await problems(misspelt);
  check(found.some((p) => p.startsWith('/spec/template/spec/containers/0/readinesProbe: unknown key')),
    `a misspelt field (readinesProbe) fails: ${found.join('; ')}`);
  const wrongType = structuredClone(deployment);
  wrongType.spec.replicas = 'two';
  const typeFound = await problems(wrongType);
  check(typeFound.some((p) => p.startsWith('schema:') && p.includes('replicas')), `a wrong type (replicas: "two") fails: ${typeFound.join('; ')}`);
  const missing = structuredClone(service);
  delete missing.spec.ports[0].port;
  const missFound = await problems(missing);
  check(missFound.some((p) => p.startsWith('schema:')), `a missing required field (Service port) fails: ${missFound.join('; ')}`);
}

console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
