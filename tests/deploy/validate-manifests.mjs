// Offline checks of deploy/k8s (issue 15): render each kustomization with
// `kubectl kustomize` (no cluster needed), validate every object against the
// Kubernetes API schema (npm kubernetes-models: types, required fields,
// enums), then check the project's rules: TLS on and no insecure flag in the
// base, a NetworkPolicy that admits only labelled namespaces on the gRPC port,
// and the insecure setting only in the overlay named dev-insecure; the
// postgresql overlay runs several replicas on a shared volume, TLS still on.
//
//   node tests/deploy/validate-manifests.mjs [REPO_ROOT]
//
// Exit 0 when everything holds, 1 with one line per problem otherwise.
import { execFileSync } from "node:child_process";
import { readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { parseAllDocuments } from "yaml";

const root = path.resolve(process.argv[2] ?? fileURLToPath(new URL("../..", import.meta.url)));
const problems = [];
const fail = (where, what) => problems.push(`${where}: ${what}`);

function render(dir) {
  const out = execFileSync("kubectl", ["kustomize", path.join(root, dir)], { encoding: "utf8" });
  return parse(out, dir);
}

function parse(text, where) {
  return parseAllDocuments(text).flatMap((doc) => {
    if (doc.errors.length > 0) fail(where, doc.errors[0].message);
    const obj = doc.toJS();
    return obj ? [obj] : [];
  });
}

// The model class for apiVersion/kind: "apps/v1" + Deployment ->
// kubernetes-models/apps/v1/Deployment; "v1" + Secret -> kubernetes-models/v1/Secret.
async function validateSchema(obj, where) {
  const name = `${where} ${obj.kind}/${obj.metadata?.name}`;
  let model;
  try {
    model = await import(`kubernetes-models/${obj.apiVersion}/${obj.kind}`);
  } catch {
    fail(name, `no schema for apiVersion ${obj.apiVersion} kind ${obj.kind}`);
    return;
  }
  try {
    new model[obj.kind](obj).validate();
  } catch (e) {
    fail(name, `schema: ${e.message}`);
  }
}

const container = (objs) =>
  objs.find((o) => o.kind === "Deployment")?.spec?.template?.spec?.containers?.[0];
const envOf = (c) => Object.fromEntries((c?.env ?? []).map((e) => [e.name, e.value]));
const probes = (c) => [c?.startupProbe, c?.readinessProbe, c?.livenessProbe];

function checkBase(objs) {
  const where = "deploy/k8s/base";
  const c = container(objs);
  if (!c) return fail(where, "no Deployment with a container");
  const env = envOf(c);
  if ("POINTMARK_ALLOW_INSECURE_REMOTE" in env) fail(where, "sets POINTMARK_ALLOW_INSECURE_REMOTE");
  for (const v of ["POINTMARK_TLS_CERT", "POINTMARK_TLS_KEY"]) {
    if (!env[v]) fail(where, `${v} is not set: TLS must be on by default`);
  }
  const mounts = (c.volumeMounts ?? []).map((m) => m.mountPath);
  if (!env.POINTMARK_TLS_CERT?.startsWith("/etc/pointmark/tls/") || !mounts.includes("/etc/pointmark/tls")) {
    fail(where, "the certificate is not read from the mounted Secret at /etc/pointmark/tls");
  }
  const volumes = objs.find((o) => o.kind === "Deployment").spec.template.spec.volumes ?? [];
  if (!volumes.some((v) => v.secret?.secretName === "pointmark-tls")) {
    fail(where, "no volume from the Secret pointmark-tls");
  }
  for (const p of probes(c)) {
    const cmd = p?.exec?.command ?? [];
    if (!(cmd[0] === "pointmark" && cmd[1] === "health" && cmd.includes("--tls-ca"))) {
      fail(where, `probe is not a TLS health check: ${JSON.stringify(p)}`);
    }
  }
  const policy = objs.find((o) => o.kind === "NetworkPolicy");
  if (!policy) return fail(where, "no NetworkPolicy");
  const podLabels = objs.find((o) => o.kind === "Deployment").spec.template.metadata.labels;
  const selects = Object.entries(policy.spec.podSelector?.matchLabels ?? {});
  if (selects.length === 0 || !selects.every(([k, v]) => podLabels[k] === v)) {
    fail(where, "the NetworkPolicy does not select the server's pods");
  }
  if (!policy.spec.policyTypes?.includes("Ingress")) fail(where, "the NetworkPolicy has no Ingress type");
  for (const rule of policy.spec.ingress ?? []) {
    if (!rule.from || rule.from.length === 0) fail(where, "an ingress rule admits every source");
    for (const peer of rule.from ?? []) {
      const labels = peer.namespaceSelector?.matchLabels ?? {};
      if (Object.keys(labels).length === 0 || peer.ipBlock) {
        fail(where, `an ingress peer is not a labelled namespace: ${JSON.stringify(peer)}`);
      }
    }
    const ports = (rule.ports ?? []).map((p) => p.port);
    if (ports.length !== 1 || ports[0] !== 50051) fail(where, `ingress ports ${JSON.stringify(ports)}`);
  }
}

function checkDevOverlay(objs) {
  const where = "deploy/k8s/overlays/dev-insecure";
  const c = container(objs);
  const env = envOf(c);
  if (env.POINTMARK_ALLOW_INSECURE_REMOTE !== "true") fail(where, "does not set the insecure flag");
  if (env.POINTMARK_TLS_CERT || env.POINTMARK_TLS_KEY) fail(where, "still configures TLS");
  for (const p of probes(c)) {
    if (p?.exec || p?.grpc?.port !== 50051) fail(where, `probe is not a gRPC probe: ${JSON.stringify(p)}`);
  }
  if (!objs.some((o) => o.kind === "NetworkPolicy")) fail(where, "lost the NetworkPolicy");
}

// Replicas on one PostgreSQL: several pods, rolling updates, the database URL
// from a Secret (never a literal), a ReadWriteMany volume, TLS as in the base.
function checkPostgresOverlay(objs) {
  const where = "deploy/k8s/overlays/postgresql";
  const deployment = objs.find((o) => o.kind === "Deployment");
  const c = container(objs);
  if (!(deployment?.spec?.replicas >= 2)) fail(where, `replicas ${deployment?.spec?.replicas}, needs >= 2`);
  if (deployment?.spec?.strategy?.type !== "RollingUpdate") fail(where, "strategy is not RollingUpdate");
  const db = (c?.env ?? []).find((e) => e.name === "POINTMARK_DATABASE");
  if (!db?.valueFrom?.secretKeyRef?.name || db.value !== undefined) {
    fail(where, "POINTMARK_DATABASE is not read from a Secret");
  }
  const env = envOf(c);
  for (const v of ["POINTMARK_TLS_CERT", "POINTMARK_TLS_KEY"]) {
    if (!env[v]) fail(where, `${v} is not set: TLS must stay on`);
  }
  if ("POINTMARK_ALLOW_INSECURE_REMOTE" in env) fail(where, "sets POINTMARK_ALLOW_INSECURE_REMOTE");
  const pvc = objs.find((o) => o.kind === "PersistentVolumeClaim");
  if (JSON.stringify(pvc?.spec?.accessModes) !== JSON.stringify(["ReadWriteMany"])) {
    fail(where, `the blob volume is ${JSON.stringify(pvc?.spec?.accessModes)}, needs ReadWriteMany`);
  }
  const policy = objs.find((o) => o.kind === "NetworkPolicy");
  if (!policy) return fail(where, "lost the NetworkPolicy");
  // Egress only to PostgreSQL (5432) and DNS (53), each to a selected peer.
  const egressPorts = new Set();
  for (const rule of policy.spec.egress ?? []) {
    if (!rule.to || rule.to.length === 0) fail(where, "an egress rule admits every destination");
    for (const p of rule.ports ?? []) egressPorts.add(p.port);
  }
  if (JSON.stringify([...egressPorts].sort()) !== JSON.stringify([53, 5432])) {
    fail(where, `egress ports ${JSON.stringify([...egressPorts])}, expected 5432 and 53`);
  }
  if (JSON.stringify(policy.spec.ingress) !== JSON.stringify(base.find((o) => o.kind === "NetworkPolicy").spec.ingress)) {
    fail(where, "changed the ingress rules");
  }
}

try {
  execFileSync("kubectl", ["version", "--client"], { stdio: "ignore" });
} catch {
  console.log("kubectl not found: the Kubernetes manifests were NOT checked (skipped)");
  process.exit(77);
}
const base = render("deploy/k8s/base");
const dev = render("deploy/k8s/overlays/dev-insecure");
const pg = render("deploy/k8s/overlays/postgresql");
// The Secret templates are not in the kustomization (no real key is ever
// committed) but must still be valid objects.
const templates = [
  "base/secret.yaml",
  "base/tls-secret.yaml",
  "overlays/postgresql/database-secret.yaml",
].flatMap((f) => parse(readFileSync(path.join(root, "deploy/k8s", f), "utf8"), `deploy/k8s/${f}`));
// The CloudNativePG Cluster has no schema here (a CRD): it must parse and name
// the Secret the overlay reads (<cluster>-app).
const cnpg = parse(
  readFileSync(path.join(root, "deploy/k8s/overlays/postgresql/cnpg-cluster.yaml"), "utf8"),
  "cnpg-cluster.yaml",
);
if (cnpg[0]?.kind !== "Cluster" || `${cnpg[0]?.metadata?.name}-app` !== "pointmark-db-app") {
  fail("cnpg-cluster.yaml", "is not a Cluster named pointmark-db (Secret pointmark-db-app)");
}
for (const [where, objs] of [
  ["base", base],
  ["dev-insecure", dev],
  ["postgresql", pg],
  ["templates", templates],
]) {
  if (objs.length === 0) fail(where, "renders no object");
  for (const obj of objs) await validateSchema(obj, where);
}
checkBase(base);
checkDevOverlay(dev);
checkPostgresOverlay(pg);

const kinds = (objs) => objs.map((o) => o.kind).join(", ");
if (problems.length > 0) {
  for (const p of problems) console.log(p);
  console.log(`${problems.length} problem(s)`);
  process.exit(1);
}
console.log(`base: ${base.length} objects valid (${kinds(base)})`);
console.log(`overlays/dev-insecure: ${dev.length} objects valid (${kinds(dev)})`);
console.log(`overlays/postgresql: ${pg.length} objects valid (${kinds(pg)})`);
console.log(`templates: ${templates.length} objects valid (${kinds(templates)})`);
