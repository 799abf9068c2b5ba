#!/usr/bin/env node
// Runs the Khronos glTF validator (npm gltf-validator, pinned in package.json) on each .glb/.gltf
// given, prints one summary line per file and the errors/warnings, exits 1 when any file has an
// error. Used by tests/test_io.cpp; install with `make tools/validate_gltf/node_modules`.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    console.error('usage: validate.js FILE.glb...');
    process.exit(2);
  }
  let failed = false;
  for (const f of files) {
    const bytes = new Uint8Array(fs.readFileSync(f));
    const report = await validator.validateBytes(bytes, {
      uri: path.basename(f),
      maxIssues: 100,
      externalResourceFunction: () => Promise.reject(new Error('no external resources')),
    });
    const is = report.issues;
    console.log(`${f}: errors=${is.numErrors} warnings=${is.numWarnings} infos=${is.numInfos} hints=${is.numHints}`);
    for (const m of is.messages) {
      if (m.severity <= 1) console.log(`  [${m.severity === 0 ? 'error' : 'warning'}] ${m.code} ${m.pointer || ''}: ${m.message}`);
    }
    if (is.numErrors > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
}
main().catch((e) => {
  console.error(e && e.stack ? e.stack : String(e));
  process.exit(2);
});
