// Copies the files of npm package `three` that the page imports into web/vendor/three/, so the
// server serves the web root as plain static files (no CDN, no bundler). Run by `npm run vendor`.
import { copyFileSync, mkdirSync, rmSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const web = join(dirname(fileURLToPath(import.meta.url)), '..');
const three = join(web, 'node_modules', 'three');
const out = join(web, 'vendor', 'three');

// [source inside the package, destination inside vendor/three/]
const files = [
  ['build/three.module.js', 'three.module.js'],
  ['build/three.core.js', 'three.core.js'],       // imported by three.module.js
  ['examples/jsm/controls/OrbitControls.js', 'addons/controls/OrbitControls.js'],
  ['LICENSE', 'LICENSE'],
];

rmSync(out, { recursive: true, force: true });
for (const [from, to] of files) {
  mkdirSync(dirname(join(out, to)), { recursive: true });
  copyFileSync(join(three, from), join(out, to));
}
console.log(`vendor: ${files.length} files of three copied into ${out}`);
