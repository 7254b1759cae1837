// validate.mjs FILE... -- check every document of the given Kubernetes YAML
// files against the API schema bundled in kubernetes-models (no network).
// Prints "ok FILE KIND/NAME" or "error FILE KIND/NAME: message" per document,
// exits 1 if any failed.  Kustomization files are skipped (not API objects).
import { readFileSync } from "node:fs";
import { parseAllDocuments } from "yaml";

let failed = 0;
for (const file of process.argv.slice(2)) {
  for (const doc of parseAllDocuments(readFileSync(file, "utf8"))) {
    if (doc.errors.length) {
      console.log(`error ${file}: YAML: ${doc.errors[0].message}`);
      failed++;
      continue;
    }
    const obj = doc.toJS();
    if (obj === null) continue;
    const { apiVersion, kind } = obj;
    const id = `${kind}/${obj.metadata?.name}`;
    if (typeof apiVersion !== "string" || typeof kind !== "string") {
      console.log(`error ${file} ${id}: no apiVersion or kind`);
      failed++;
      continue;
    }
    if (apiVersion.startsWith("kustomize.config.k8s.io/")) {
      console.log(`skip ${file} ${id}`);
      continue;
    }
    // core group "v1" -> kubernetes-models/v1/Kind; "apps/v1" -> kubernetes-models/apps/v1/Kind
    let mod;
    try {
      mod = await import(`kubernetes-models/${apiVersion}/${kind}`);
    } catch (e) {
      console.log(`error ${file} ${id}: no such apiVersion/kind ${apiVersion} ${kind}`);
      failed++;
      continue;
    }
    try {
      new mod[kind](obj).validate();
      console.log(`ok ${file} ${id}`);
    } catch (e) {
      console.log(`error ${file} ${id}: ${e.message}`);
      failed++;
    }
  }
}
process.exit(failed ? 1 : 0);
