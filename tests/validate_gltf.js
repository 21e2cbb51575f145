// Runs the Khronos glTF-Validator (npm gltf-validator) on the GLB files named on the command line and
// prints one JSON report per file ({"file", "errors", "warnings", "issues"}), one per line.
// Used by tests/test_mesh_scene.py: node tests/validate_gltf.js a.glb b.glb
"use strict";
const fs = require("fs");
const path = require("path");
const validator = require(path.join(__dirname, "..", "node_modules", "gltf-validator"));

async function main() {
  for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      maxIssues: 1000,
      externalResourceFunction: () => Promise.reject(new Error("no external resources")),
    });
    console.log(JSON.stringify({
      file,
      errors: report.issues.numErrors,
      warnings: report.issues.numWarnings,
      issues: report.issues.messages.filter((m) => m.severity <= 1),
    }));
  }
}

main().catch((error) => { console.error(error); process.exit(2); });
