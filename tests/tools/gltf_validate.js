// Runs the Khronos glTF validator (npm package gltf-validator) on one file and prints its
// counts as JSON; exits 1 when it reports errors. Used by the tests through
// AUTORIG_GLTF_VALIDATOR (see .ci/run). NODE_PATH must reach the package.
const fs = require('fs');
const v = require('gltf-validator');
const f = process.argv[2];
v.validateBytes(new Uint8Array(fs.readFileSync(f)), { uri: f }).then((r) => {
  console.log(JSON.stringify({
    errors: r.issues.numErrors,
    warnings: r.issues.numWarnings,
    infos: r.issues.numInfos,
    messages: r.issues.messages.slice(0, 8).map((m) => `${m.code} ${m.message} ${m.pointer || ''}`),
  }));
  process.exit(r.issues.numErrors > 0 ? 1 : 0);
}, (e) => { console.log(String(e)); process.exit(1); });
