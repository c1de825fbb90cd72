#!/usr/bin/env node
// Validates glTF assets (.glb or .gltf) with the Khronos glTF validator.
//
// Usage: node validate.mjs FILE... [--full]
// Prints one JSON object per file: the path, the counts of errors, warnings,
// infos and hints, the validator's version, and the messages of severity
// error or warning (all messages with --full). Exits 1 when any file has an
// error or cannot be read, 2 on a usage error, 0 otherwise.
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const args = process.argv.slice(2);
const full = args.includes('--full');
const files = args.filter((a) => a !== '--full');
if (files.length === 0) {
  console.error('usage: node validate.mjs FILE.glb... [--full]');
  process.exit(2);
}

let failed = false;
for (const file of files) {
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (e) {
    console.log(JSON.stringify({ file, error: `cannot read: ${e.message}` }));
    failed = true;
    continue;
  }
  const dir = path.dirname(file);
  let report;
  try {
    report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 1000,
      // External buffers/images of a .gltf resolve next to the file.
      externalResourceFunction: (uri) =>
        readFile(path.resolve(dir, decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
    });
  } catch (e) {
    console.log(JSON.stringify({ file, error: `not a glTF asset: ${e.message ?? e}` }));
    failed = true;
    continue;
  }
  const issues = report.issues;
  const shown = issues.messages.filter((m) => full || m.severity <= 1);
  console.log(
    JSON.stringify({
      file,
      validator: report.validatorVersion,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: shown,
    }),
  );
  if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
