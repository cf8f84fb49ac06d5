// web.keyboard: hold W on the page for 1.5 s and release; the server's own time series must show
// the virtual drone moving in +x while the key was held and standing still after. Prints the page's
// frames per second and the latency from key down to the first /state showing the motion.
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
  analysePush, check, checkPageHealthy, imageStats, measureFps, openAndTakeControl, openPage, readTimeseries,
  runTest, sleep, stateLog, stopServer, waitFor,
} from './harness.mjs';

const HOLD_MS = 1500;
const AFTER_MS = 2500;

await runTest('web.keyboard', async ({ options, server, browser }) => {
  const { page, context } = browser;
  await openAndTakeControl(page, server);
  const fps = await measureFps(page, 3000);

  // The key-down time on the page's clock, which also stamps each /state as it arrives.
  await page.evaluate(() => window.addEventListener('keydown', (event) => {
    if (event.code === 'KeyW') window.keyDownAt ??= performance.now();
  }, { capture: true }));
  const before = (await stateLog(page)).at(-1);
  await page.keyboard.down('KeyW');
  await sleep(HOLD_MS);
  await page.keyboard.up('KeyW');
  await sleep(AFTER_MS);

  // The WebGL canvas alone: the text panels are hidden, so that they cannot make it look drawn.
  const png = await page.locator('#view').screenshot({ style: '.panel { visibility: hidden !important; }' });
  const shot = join(options.artifacts ?? server.out, 'web_keyboard.png');
  writeFileSync(shot, png);
  const image = await imageStats(context, png);
  console.log(`screenshot ${shot}: ${JSON.stringify(image)}`);
  check(image.colours >= 16 && image.foreground >= 0.01, `the 3D view looks blank: ${JSON.stringify(image)}`);

  // After the release: one zero, which the server accepted (its last_seq is the page's last seq).
  const after = await page.evaluate(() => ({
    sent: window.stealthcov.sentCommands, last: [...window.stealthcov.lastCommand],
    lastSeq: window.stealthcov.state.last_seq,
  }));
  await sleep(500);
  const sent = await page.evaluate(() => window.stealthcov.sentCommands);
  check(after.last.every((x) => x === 0), `the last command sent is not zero: ${after.last}`);
  check(sent === after.sent, `the page kept sending after the release (${after.sent} → ${sent})`);
  check(after.lastSeq === sent, `the server's last_seq is ${after.lastSeq}, the page sent ${sent} commands`);

  const keyDownAt = await page.evaluate(() => window.keyDownAt);
  const log = await stateLog(page);
  const moved = log.find((s) => s.recv > keyDownAt && s.x > before.x + 1e-4);
  check(moved, `no /state after key down shows the virtual drone past x = ${before.x}`);
  const lastState = log.at(-1);
  console.log(`page: sent ${sent} commands; /state x ${before.x.toFixed(3)} → ${lastState.x.toFixed(3)}`);
  check(lastState.x > before.x, 'the /state frames do not show the virtual drone further along +x');

  // A second page cannot take control while this one holds it, and shows the server's refusal.
  const second = await context.newPage();
  await openPage(second, server);
  await second.click('#control-button');
  await waitFor(second, () => window.stealthcov.lastStatus?.level === 2, 'a status error on the second page');
  const refusal = await second.textContent('#server-status');
  console.log(`second page: ${refusal}`);
  check(await page.evaluate(() => window.stealthcov.holder === window.stealthcov.clientId),
    'the first page lost control to the second');
  await second.close();

  await checkPageHealthy(page, browser);
  await stopServer(server);
  const { file, rows } = readTimeseries(server.out);
  console.log(`time series: ${file}, ${rows.length} rows`);
  // 0.5 m/s for 1.5 s of wall time is 0.75 m × speed; ask for a quarter of it.
  const push = analysePush(rows, { minTravel: 0.25 * 0.5 * (HOLD_MS / 1000) * Number(options.speed) });
  check(Math.abs(push.maxUhVx - 0.5) < 1e-9, `u_h.vx peaked at ${push.maxUhVx}, expected the key's 0.5 m/s`);

  // What the latency spans: the last /state before the key, the first showing motion, and any
  // /model message (large; the server extracts it every ~5 s) that arrived around the key.
  const lastBefore = log.filter((s) => s.recv <= keyDownAt).at(-1);
  const models = (await page.evaluate(() => window.stealthcov.modelTimes))
    .map((m) => m - keyDownAt).filter((dt) => dt > -1000 && dt < 1000).map((dt) => `${dt.toFixed(0)} ms`);
  console.log(`latency detail: /state t=${lastBefore?.t.toFixed(2)} (${(lastBefore?.recv - keyDownAt).toFixed(0)} ms) ` +
    `→ key down → /state t=${moved.t.toFixed(2)} x=${moved.x.toFixed(3)} (+${(moved.recv - keyDownAt).toFixed(0)} ms); ` +
    `/model within 1 s of the key: ${models.join(', ') || 'none'}`);
  console.log(`fps=${fps.toFixed(1)}`);
  console.log(`latency_ms=${(moved.recv - keyDownAt).toFixed(0)}`);
});
