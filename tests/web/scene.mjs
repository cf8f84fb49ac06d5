// web.scene: the page keeps one three.js object per entity and updates it in place. Over 60 /scene
// messages (6 s at 10 Hz) or more, until a new /model has come too, while W moves the drones, the
// drones' and the virtual drone's objects, geometries and materials stay the same ones (their
// poses change), the model keeps its one mesh and material, and the renderer's counts of GPU
// geometries, textures and shader programs stay constant: nothing is rebuilt or leaked. The φ
// map's colormap, from serverInfo, is heat_color at the fixture's sample points.
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { check, checkPageHealthy, openAndTakeControl, runTest, sleep, stopServer, waitFor } from './harness.mjs';

const SCENES = 60;
// recon::heat_color at sample points (tests/serve/test_protocol.cpp checks them against it).
const HEAT = JSON.parse(readFileSync(new URL('./fixtures/heat_colormap.json', import.meta.url), 'utf8'));

const census = (page) => page.evaluate(() => ({ ...window.stealthcov.census(), counts: { ...window.stealthcov.counts } }));
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

await runTest('web.scene', async ({ options, server, browser }) => {
  const { page } = browser;
  await openAndTakeControl(page, server);
  await waitFor(page, () => window.stealthcov.counts['/model'] > 0 && window.stealthcov.counts['/importance'] > 0 &&
    window.stealthcov.counts['/scene'] > 2, 'the first /model, /importance and /scene', 60000);
  // The command arrows on the virtual drone are drawn (and their geometries uploaded) from the first
  // command on: the baseline is taken while W is held.
  await page.keyboard.down('KeyW');
  await waitFor(page, () => window.stealthcov.marker.command > 0, 'the command arrow on the virtual drone');
  const first = await census(page);
  const movers = Object.keys(first.entities).filter((id) => id.startsWith('drone/') || id === 'virtual');
  check(movers.length === 4, `expected drone/0..2 and virtual, the page draws ${Object.keys(first.entities).join(', ')}`);
  console.log(`first: ${JSON.stringify({ ...first, entities: undefined })}, model of ${first.entities.model.vertices} vertices`);

  const samples = [first];
  const deadline = Date.now() + 90000;
  const enough = (s) => s.counts['/scene'] >= first.counts['/scene'] + SCENES && s.counts['/model'] > first.counts['/model'];
  while (!enough(samples.at(-1))) {
    check(Date.now() < deadline, `no ${SCENES} /scene and a new /model within 90 s: ${JSON.stringify(samples.at(-1).counts)}`);
    await sleep(500);
    if (samples.length === 4) await page.keyboard.up('KeyW');
    samples.push(await census(page));
  }
  if (samples.length < 4) await page.keyboard.up('KeyW');
  const last = samples.at(-1);
  const models = new Set(samples.map((s) => s.entities.model.geometries[0]));
  console.log(`last: ${JSON.stringify({ ...last, entities: undefined })}; ${samples.length} samples, ` +
    `${last.counts['/model'] - first.counts['/model']} /model messages between, ${models.size} model geometries ` +
    `(${[...new Set(samples.map((s) => s.entities.model.vertices))].join(', ')} vertices)`);

  for (const s of samples) {
    const at = `after ${s.counts['/scene'] - first.counts['/scene']} more /scene`;
    for (const key of ['gpuGeometries', 'gpuTextures', 'programs', 'geometries', 'materials']) {
      check(s[key] === first[key], `${key} went from ${first[key]} to ${s[key]} ${at}`);
    }
    for (const id of movers) {
      const [a, b] = [first.entities[id], s.entities[id]];
      check(b && same([a.objects, a.geometries, a.materials], [b.objects, b.geometries, b.materials]),
        `${id}'s three.js objects were replaced ${at}`);
    }
    const model = s.entities.model;
    check(model.geometries.length === 1 && same(model.materials, first.entities.model.materials) &&
      same(model.objects, first.entities.model.objects), `the model's mesh or material was replaced ${at}`);
    check(s.entities.phi?.texture === first.entities.phi.texture, `the φ map's texture was replaced ${at}`);
  }
  for (const id of movers) {
    const [a, b] = [first.entities[id].position, last.entities[id].position];
    check(Math.hypot(b[0] - a[0], b[1] - a[1], b[2] - a[2]) > 0.05,
      `${id} did not move on the page (${a} → ${b}): the updates did not reach its object`);
  }

  // The φ map's colours are the figures' heat_color, from the map this server sent in serverInfo.
  const colours = await page.evaluate((samples) => samples.map(([f]) => window.stealthcov.heatColor(f ?? NaN)), HEAT.samples);
  HEAT.samples.forEach(([f, ...rgb], k) => check(colours[k].every((c, i) => Math.abs(c - rgb[i]) < 1e-6),
    `the page colours φ fraction ${f} as ${colours[k]}, heat_color as ${rgb}`));

  const png = await page.screenshot();
  writeFileSync(join(options.artifacts ?? server.out, 'web_scene.png'), png);
  await checkPageHealthy(page, browser);
  await stopServer(server);
});
