// web.webxr: an emulated Meta Quest 3 (iwer, injected before the page loads; the page itself never
// loads it) enters immersive-vr, squeezes the right grip, moves the controller +0.3 m in x, holds,
// and lets go; the server's time series must show the virtual drone moving in +x and then still.
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
  analysePush, check, checkPageHealthy, imageStats, openAndTakeControl, readTimeseries, runTest, sleep,
  stopServer, waitFor,
} from './harness.mjs';

const MOVE_M = 0.3;
const HOLD_MS = 1500;
const AFTER_MS = 2500;
const SQUEEZE = 1;  // xr-standard gamepad button index

await runTest('web.webxr', async ({ options, server, browser, iwerBundle }) => {
  const { page, context } = browser;
  await page.addInitScript({ content: readFileSync(iwerBundle, 'utf8') });
  await page.addInitScript(() => {
    // Chromium has a navigator.xr of its own (with no device); the emulator replaces it.
    const device = new window.IWER.XRDevice(window.IWER.metaQuest3);
    device.installRuntime({ forceInstall: true });
    window.iwerDevice = device;
  });
  await openAndTakeControl(page, server);
  await waitFor(page, () => window.stealthcov.xr === 'available', 'navigator.xr to offer immersive-vr');
  await page.click('#vr-button');
  await waitFor(page, () => window.stealthcov.xr === 'active', 'the immersive-vr session');
  const frames = await page.evaluate(() => window.stealthcov.frames);
  await waitFor(page, (n) => window.stealthcov.frames > n + 10, 'XR frames', 10000, frames);

  const remote = (method, params) => page.evaluate(([m, p]) => window.iwerDevice.remote.dispatch(m, p), [method, params]);
  const start = await remote('get_transform', { device: 'controller-right' });
  console.log(`right controller at ${JSON.stringify(start.position)}`);
  await remote('set_gamepad_state', { device: 'controller-right', buttons: [{ index: SQUEEZE, value: 1 }] });
  await sleep(300);
  const { x, y, z } = start.position;
  await remote('set_transform', { device: 'controller-right', position: { x: x + MOVE_M, y, z } });
  await sleep(HOLD_MS);
  const during = await page.evaluate(() => [...window.stealthcov.lastCommand]);
  console.log(`page command while held: ${JSON.stringify(during)}`);
  await remote('set_gamepad_state', { device: 'controller-right', buttons: [{ index: SQUEEZE, value: 0 }] });
  await sleep(AFTER_MS);

  const png = await page.screenshot();
  const shot = join(options.artifacts ?? server.out, 'web_webxr.png');
  writeFileSync(shot, png);
  console.log(`screenshot ${shot}: ${JSON.stringify(await imageStats(context, png))}`);

  await checkPageHealthy(page, browser);
  await stopServer(server);
  const { file, rows } = readTimeseries(server.out);
  console.log(`time series: ${file}, ${rows.length} rows`);
  // 0.3 m/s (gain 1 s⁻¹ × 0.3 m) for 1.5 s of wall time is 0.45 m × speed; ask for a quarter of it.
  const push = analysePush(rows, { minTravel: 0.25 * MOVE_M * (HOLD_MS / 1000) * Number(options.speed) });
  // gain 1 s⁻¹: 0.3 m of hand displacement is 0.3 m/s
  check(Math.abs(push.maxUhVx - MOVE_M) < 0.01, `u_h.vx peaked at ${push.maxUhVx}, expected ${MOVE_M} m/s`);
});
