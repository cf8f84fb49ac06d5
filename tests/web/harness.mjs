// Shared pieces of the browser tests: prerequisites, the server under test, headless Chromium,
// the server's recorded time series, and the screenshot check.
//   node TEST.mjs --stealthcov BIN --config CONFIG.yaml --web WEB_DIR [--speed X] [--artifacts DIR] [--keep]
// --artifacts: where screenshots go (default: the server's run directory); --keep: keep that
// run directory when the test passes (it is always kept when it fails).
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, readdirSync, readFileSync, rmSync, statSync, createWriteStream } from 'node:fs';
import { createServer } from 'node:net';
import { request } from 'node:http';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';

export const CHROMIUM = process.env.STEALTHCOV_CHROMIUM ?? '/usr/bin/chromium';
export const CHROMIUM_ARGS = [
  '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--no-first-run', '--disable-quic',
];

export class TestFailure extends Error {}

export function fail(message) {
  throw new TestFailure(message);
}

export function check(condition, message) {
  if (!condition) fail(message);
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

export function parseArgs(argv = process.argv.slice(2)) {
  const options = { speed: '1', keep: false };
  for (let i = 0; i < argv.length; ++i) {
    const key = argv[i];
    if (key === '--keep') options.keep = true;
    else if (key.startsWith('--') && i + 1 < argv.length) options[key.slice(2)] = argv[++i];
    else fail(`unknown argument ${key}`);
  }
  for (const key of ['stealthcov', 'config', 'web']) check(options[key], `missing --${key}`);
  options.web = resolve(options.web);
  check(Number(options.speed) > 0, `--speed ${options.speed} is not a positive number`);
  return options;
}

// Everything the tests need that CI installs with scripts/install_deps.sh; names what is missing.
export async function requirePrerequisites(options) {
  const missing = [];
  const [major] = process.versions.node.split('.').map(Number);
  if (major < 20) missing.push(`Node >= 20, as playwright-core needs (this is ${process.version})`);
  if (!existsSync(CHROMIUM)) missing.push(`Chromium at ${CHROMIUM} (Debian package chromium)`);
  const playwright = join(options.web, 'node_modules', 'playwright-core', 'index.mjs');
  if (!existsSync(playwright)) missing.push(`${playwright} (run npm ci in ${options.web})`);
  const iwer = join(options.web, 'node_modules', 'iwer', 'build', 'iwer.js');
  if (!existsSync(iwer)) missing.push(`${iwer} (run npm ci in ${options.web})`);
  const three = join(options.web, 'vendor', 'three', 'three.module.js');
  if (!existsSync(three)) missing.push(`${three} (run npm run vendor in ${options.web})`);
  if (!existsSync(options.stealthcov)) missing.push(`the stealthcov binary ${options.stealthcov}`);
  if (!existsSync(options.config)) missing.push(`the config ${options.config}`);
  if (missing.length) fail(`missing prerequisites (scripts/install_deps.sh installs Node, Chromium and web/'s packages):\n  ${missing.join('\n  ')}`);
  const { chromium } = await import(pathToFileURL(playwright).href);
  return { chromium, iwerBundle: iwer };
}

function freePort() {
  return new Promise((resolvePort, reject) => {
    const server = createServer();
    server.unref();
    server.on('error', reject);
    server.listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      server.close(() => resolvePort(port));
    });
  });
}

function httpStatus(port) {
  return new Promise((resolveStatus) => {
    const req = request({ host: '127.0.0.1', port, path: '/', timeout: 1000 }, (res) => {
      res.resume();
      resolveStatus(res.statusCode);
    });
    req.on('error', () => resolveStatus(0));
    req.on('timeout', () => { req.destroy(); resolveStatus(0); });
    req.end();
  });
}

// `stealthcov serve CONFIG --listen 127.0.0.1:PORT --speed X --out DIR --web-root WEB [extraArgs]`,
// ready when GET / answers.
export async function startServer(options, name, extraArgs = []) {
  return spawnServer(options, name, (port, out) => [
    'serve', options.config, '--listen', `127.0.0.1:${port}`, '--speed', options.speed, '--out', out,
    '--web-root', options.web, ...extraArgs,
  ]);
}

// `stealthcov replay RECORDING --listen 127.0.0.1:PORT --web-root WEB [extraArgs]`, ready when GET / answers.
export async function startReplay(options, recording, name, extraArgs = []) {
  return spawnServer(options, name, (port) => [
    'replay', recording, '--listen', `127.0.0.1:${port}`, '--web-root', options.web, ...extraArgs,
  ]);
}

// `argsFor(port, out)`: the program's arguments; its output goes to out/server.log.
async function spawnServer(options, name, argsFor) {
  const port = await freePort();
  const out = mkdtempSync(join(tmpdir(), `stealthcov-${name}-`));
  const args = argsFor(port, out);
  console.log(`server: ${options.stealthcov} ${args.join(' ')}`);
  const log = join(out, 'server.log');
  const logStream = createWriteStream(log);
  const child = spawn(options.stealthcov, args, { stdio: ['ignore', 'pipe', 'pipe'] });
  child.stdout.pipe(logStream);
  child.stderr.pipe(logStream);
  let exited = null;
  child.on('exit', (code, signal) => { exited = { code, signal }; });
  const server = {
    port, out, log, child, url: `http://127.0.0.1:${port}/`,
    get exited() { return exited; },
    logTail: () => (existsSync(log) ? readFileSync(log, 'utf8').split('\n').slice(-30).join('\n') : ''),
    // SIGINT, then wait for the exit (the server writes its run directory on the way out: with the
    // reconstruction, the final model, its scoring and pictures, which take 15 s on the shared
    // 2-core machine at load 20).
    async stop(timeoutMs = 90000) {
      if (exited === null) child.kill('SIGINT');
      const deadline = Date.now() + timeoutMs;
      while (exited === null && Date.now() < deadline) await sleep(100);
      if (exited === null) {
        child.kill('SIGKILL');
        fail(`server did not exit within ${timeoutMs / 1000} s of SIGINT; log:\n${server.logTail()}`);
      }
      logStream.end();
      return exited;
    },
  };
  const deadline = Date.now() + 60000;
  for (;;) {
    if (exited !== null) fail(`server exited (${JSON.stringify(exited)}) before it listened; log:\n${server.logTail()}`);
    if (await httpStatus(port) === 200) break;
    if (Date.now() > deadline) { await server.stop(); fail(`server did not answer GET / within 60 s; log:\n${server.logTail()}`); }
    await sleep(200);
  }
  return server;
}

// Headless Chromium with a fresh profile; every request beyond 127.0.0.1 is refused.
export async function launchBrowser(chromium) {
  const profile = mkdtempSync(join(tmpdir(), 'stealthcov-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1280, height: 720 },
  });
  await context.route('**/*', (route) => {
    const { hostname } = new URL(route.request().url());
    return hostname === '127.0.0.1' || hostname === 'localhost' ? route.continue() : route.abort();
  });
  const page = context.pages()[0] ?? await context.newPage();
  const consoleLines = [];
  page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') consoleLines.push(`${m.type()}: ${m.text()}`); });
  page.on('pageerror', (e) => consoleLines.push(`pageerror: ${e.message}`));
  return {
    context, page, consoleLines,
    async close() { await context.close(); rmSync(profile, { recursive: true, force: true }); },
  };
}

export async function waitFor(page, predicate, what, timeoutMs = 30000, arg = undefined) {
  try {
    await page.waitForFunction(predicate, arg, { timeout: timeoutMs, polling: 50 });
  } catch {
    const app = await page.evaluate(() => JSON.stringify({
      connected: window.stealthcov?.connected, holder: window.stealthcov?.holder,
      clientId: window.stealthcov?.clientId, xr: window.stealthcov?.xr, lastStatus: window.stealthcov?.lastStatus,
      errors: window.stealthcov?.errors, counts: window.stealthcov?.counts,
    })).catch((e) => `(page unreadable: ${e.message})`);
    fail(`timed out after ${timeoutMs / 1000} s waiting for ${what}; page: ${app}`);
  }
}

// Loads the page and waits for the connection and the first /state.
export async function openPage(page, server) {
  await page.goto(server.url);
  await waitFor(page, () => window.stealthcov?.connected && window.stealthcov.state !== null, 'the connection and a first /state');
}

// Loads the page, waits for the first /state, takes control.
export async function openAndTakeControl(page, server) {
  await openPage(page, server);
  await page.click('#control-button');
  await waitFor(page, () => window.stealthcov.holder === window.stealthcov.clientId, '/state naming this page as the holder');
}

// No uncaught exception on the page and no protocol or rendering error counted by it.
export async function checkPageHealthy(page, browser) {
  const uncaught = browser.consoleLines.filter((line) => line.startsWith('pageerror'));
  check(uncaught.length === 0, `uncaught exceptions on the page:\n  ${uncaught.join('\n  ')}`);
  const errors = await page.evaluate(() => window.stealthcov.errors);
  check(errors.length === 0, `the page counted ${errors.length} errors:\n  ${errors.join('\n  ')}`);
}

// SIGINT; the server must exit with status 0 (it writes its run directory on the way out).
export async function stopServer(server) {
  const exit = await server.stop();
  check(exit.code === 0, `the server exited with ${JSON.stringify(exit)} on SIGINT; log:\n${server.logTail()}`);
}

// The page's log of /state frames (server data, stamped with the page's receipt time).
export function stateLog(page) {
  return page.evaluate(() => window.stealthcov.stateLog.slice());
}

// Frames per second over `ms` of the page's own render loop.
export async function measureFps(page, ms = 3000) {
  const f0 = await page.evaluate(() => [window.stealthcov.frames, performance.now()]);
  await sleep(ms);
  const f1 = await page.evaluate(() => [window.stealthcov.frames, performance.now()]);
  return (1000 * (f1[0] - f0[0])) / (f1[1] - f0[1]);
}

// Counts distinct colours and the share of pixels unlike the most common one in a PNG, decoded by
// the browser itself on a blank page.
export async function imageStats(context, png) {
  const page = await context.newPage();
  try {
    return await page.evaluate(async (base64) => {
      const image = new Image();
      image.src = `data:image/png;base64,${base64}`;
      await image.decode();
      const canvas = new OffscreenCanvas(image.width, image.height);
      const g = canvas.getContext('2d');
      g.drawImage(image, 0, 0);
      const { data } = g.getImageData(0, 0, image.width, image.height);
      const counts = new Map();
      for (let i = 0; i < data.length; i += 4) {
        const key = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
        counts.set(key, (counts.get(key) ?? 0) + 1);
      }
      const pixels = data.length / 4;
      const top = Math.max(...counts.values());
      return { width: image.width, height: image.height, colours: counts.size, foreground: 1 - top / pixels };
    }, png.toString('base64'));
  } finally {
    await page.close();
  }
}

// The server's recorded time series: the first timeseries.csv under its run directory, as
// {file, rows: [{column: value}]} with numbers parsed; rows of the first variant only.
export function readTimeseries(dir) {
  const found = [];
  const walk = (d) => {
    for (const name of readdirSync(d)) {
      const p = join(d, name);
      if (statSync(p).isDirectory()) walk(p);
      else if (name === 'timeseries.csv') found.push(p);
    }
  };
  walk(dir);
  check(found.length > 0, `the server wrote no timeseries.csv under ${dir} (files: ${readdirSync(dir).join(', ')})`);
  const file = found.sort()[0];
  const [header, ...lines] = readFileSync(file, 'utf8').trim().split('\n');
  const columns = header.split(',');
  const commands = ['vx', 'vy', 'vz', 'wh', 'wv'];
  for (const column of ['t', 'pv_x', 'pv_y', 'pv_z', ...commands.map((c) => `uh_${c}`), ...commands.map((c) => `uha_${c}`),
    'human_clipped']) {
    check(columns.includes(column), `${file} has no column ${column} (columns: ${header})`);
  }
  let rows = lines.map((line) => {
    const cells = line.split(',');
    const row = {};
    columns.forEach((c, i) => { const x = Number(cells[i]); row[c] = cells[i] !== '' && Number.isFinite(x) ? x : cells[i]; });
    return row;
  });
  if (columns.includes('variant') && rows.length) rows = rows.filter((r) => r.variant === rows[0].variant);
  return { file, rows };
}

// What the time series says about one push of the virtual drone along +x: where it was before the
// command, where it ended, and whether it stood still (u_h = 0, p̄v constant) after the release.
export function analysePush(rows, { minTravel, settleS = 0.5, stillS = 1.0 }) {
  check(rows.length > 2, `the time series has ${rows.length} rows`);
  const moving = rows.filter((r) => Math.abs(r.uh_vx) > 1e-9 || Math.abs(r.uh_vy) > 1e-9 || Math.abs(r.uh_vz) > 1e-9);
  check(moving.length > 0, 'the recorded u_h is zero throughout: the command never reached the mission');
  const first = moving[0], last = moving[moving.length - 1];
  const before = rows[rows.indexOf(first)];
  const end = rows[rows.length - 1];
  const travel = { x: end.pv_x - before.pv_x, y: end.pv_y - before.pv_y, z: end.pv_z - before.pv_z };
  const commanded = moving.map((r) => r.uh_vx);
  const after = rows.filter((r) => r.t >= last.t + settleS);
  const span = after.length ? after[after.length - 1].t - after[0].t : 0;
  const drift = after.length ? Math.max(...after.map((r) => Math.abs(r.pv_x - after[0].pv_x))) : NaN;
  const uhAfter = after.length ? Math.max(...after.flatMap((r) => [r.uh_vx, r.uh_vy, r.uh_vz, r.uh_wh, r.uh_wv].map(Math.abs))) : NaN;
  const summary = {
    commandStart: first.t, commandEnd: last.t, travel, maxUhVx: Math.max(...commanded),
    minUhVx: Math.min(...commanded), stillSpan: span, stillDrift: drift, uhAfter,
  };
  console.log(`time series: ${JSON.stringify(summary)}`);
  check(summary.minUhVx > 0, `u_h.vx was not positive throughout the push (min ${summary.minUhVx})`);
  check(travel.x > minTravel, `the virtual drone moved ${travel.x.toFixed(3)} m in x, expected more than ${minTravel} m in +x`);
  check(Math.abs(travel.y) < 0.2 * travel.x && Math.abs(travel.z) < 0.2 * travel.x,
    `the virtual drone moved off the x axis: ${JSON.stringify(travel)}`);
  check(span >= stillS, `only ${span.toFixed(2)} s recorded after the release (need ${stillS} s to see it stop)`);
  check(uhAfter === 0, `u_h after the release is not zero (max |component| ${uhAfter})`);
  check(drift < 1e-6, `the virtual drone kept moving after the release: pv_x drifted ${drift} m`);
  return summary;
}

// Runs a test body with a server (given serverArgs beyond the harness's own) and a browser,
// cleaning up both; exits 1 with the reason on failure.
export async function runTest(name, body, { serverArgs = [] } = {}) {
  let options = null, server = null, browser = null;
  try {
    options = parseArgs();
    const { chromium, iwerBundle } = await requirePrerequisites(options);
    server = await startServer(options, name, serverArgs);
    browser = await launchBrowser(chromium);
    await body({ options, server, browser, iwerBundle });
    await browser.close();
    browser = null;
    console.log(`${name}: passed`);
    if (!options.keep) rmSync(server.out, { recursive: true, force: true });
  } catch (error) {
    console.error(`${name}: FAILED: ${error instanceof TestFailure ? error.message : error.stack}`);
    if (browser?.consoleLines.length) console.error(`page console:\n  ${browser.consoleLines.slice(-20).join('\n  ')}`);
    if (server) console.error(`server output in ${server.out}`);
    process.exitCode = 1;
  } finally {
    await browser?.close().catch(() => {});
    if (server && server.exited === null) await server.stop().catch(() => {});
  }
}
