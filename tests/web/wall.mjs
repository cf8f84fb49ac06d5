// web.wall: the operator holds W (+x) until the swarm's leading drone nears the wall of P, with the
// server's operator.max_linear at 0.4 m/s. The page must take that limit from serverInfo and send
// 0.4, not its default 0.5; once the swarm cannot follow, the server applies less (u_h' < u_h) and
// the page shows both and flags the difference, and the server's time series records both.
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
  check, checkPageHealthy, openAndTakeControl, readTimeseries, runTest, stopServer, waitFor,
} from './harness.mjs';

const MAX_LINEAR = 0.4;

// What the page shows of the command and the applied command, read in the page in one go (so that
// no /state arrives between the pieces); kept in window.shown.
function showCommands() {
  window.shown = {
    state: window.stealthcov.state,
    marker: window.stealthcov.marker,
    command: document.querySelector('#uh').textContent,
    applied: document.querySelector('#applied').textContent,
    flagged: [...document.querySelectorAll('#applied .differs')].map((node) => node.textContent),
    rowClass: document.querySelector('#applied-row').className,
  };
  return window.shown;
}

await runTest('web.wall', async ({ options, server, browser }) => {
  const { page } = browser;
  await openAndTakeControl(page, server);
  const limits = await page.evaluate(() => window.stealthcov.limits);
  check(limits.linear === MAX_LINEAR, `the page's linear limit is ${limits.linear}, the server's ${MAX_LINEAR}`);
  const help = await page.locator('#help .max-linear').first().textContent();
  check(help === String(MAX_LINEAR), `the help text says ${help} m/s, the server's limit is ${MAX_LINEAR}`);
  await page.evaluate(`window.showCommands = ${showCommands}`);
  const idle = await page.evaluate(() => window.showCommands());
  check(idle.flagged.length === 0 && idle.rowClass === '', `flagged before any command: ${JSON.stringify(idle)}`);

  await page.keyboard.down('KeyW');
  await waitFor(page, () => window.showCommands().state?.human_clipped === true && window.shown.flagged.length > 0,
    'a /state with u_h′ ≠ u_h, flagged on the page', 30000);
  const wall = await page.evaluate(() => window.shown);
  const png = await page.screenshot();
  await page.keyboard.up('KeyW');
  writeFileSync(join(options.artifacts ?? server.out, 'web_wall.png'), png);
  console.log(`at the wall: ${JSON.stringify({ ...wall, state: undefined, command_uh: wall.state.command, applied_uh: wall.state.applied_command })}`);

  const { command, applied_command: applied } = wall.state;
  check(command[0] === MAX_LINEAR, `the server's u_h.vx is ${command[0]}, the key at the server's limit is ${MAX_LINEAR}`);
  check(applied[0] < command[0], `u_h′.vx = ${applied[0]} is not below u_h.vx = ${command[0]}`);
  check(wall.command.includes(MAX_LINEAR.toFixed(2)), `the command row "${wall.command}" does not show ${MAX_LINEAR.toFixed(2)}`);
  check(wall.flagged[0] === applied[0].toFixed(2), `the flagged components ${JSON.stringify(wall.flagged)} do not start with u_h′.vx ${applied[0].toFixed(2)}`);
  check(wall.rowClass === 'warn' && /held back/.test(wall.applied), `the applied row does not say it is held back: ${wall.applied} (${wall.rowClass})`);
  check(wall.marker.command > wall.marker.applied && wall.marker.applied >= 0,
    `the command's arrow (${wall.marker.command} m) does not reach past the applied one (${wall.marker.applied} m)`);

  // After the release u_h = u_h' = 0: nothing flagged any more.
  await waitFor(page, () => window.stealthcov.state?.command.every((x) => x === 0) &&
    window.stealthcov.state.human_clipped === false && document.querySelector('#applied .differs') === null,
  'a /state after the release with nothing flagged', 10000);

  await checkPageHealthy(page, browser);
  await stopServer(server);
  const { file, rows } = readTimeseries(server.out);
  const pushed = rows.filter((r) => r.uh_vx > 0);
  const clipped = rows.filter((r) => r.human_clipped === 1);
  const firstClipped = rows.indexOf(clipped[0]);
  const followed = rows.slice(0, Math.max(firstClipped, 0)).filter((r) => r.uh_vx > 0);
  console.log(`time series: ${file}, ${rows.length} rows, ${pushed.length} with u_h.vx > 0, ${clipped.length} with u_h′ ≠ u_h`);
  check(pushed.length > 0 && Math.max(...pushed.map((r) => r.uh_vx)) === MAX_LINEAR,
    `the recorded u_h.vx does not peak at the server's limit ${MAX_LINEAR}`);
  check(clipped.length > 0, 'the time series has no step with human_clipped = 1');
  check(clipped.every((r) => r.uha_vx < r.uh_vx), 'a step flagged human_clipped has u_h′.vx ≥ u_h.vx');
  check(followed.length > 0, 'no step of the push before the wall: the swarm was held back from the start');
  // The frame the page flagged is the recorded step: /state's t is the time after the step, a
  // row's t its start, so it is the last row before that t.
  const step = rows.filter((r) => r.t < wall.state.t - 1e-9).at(-1);
  check(step, `no recorded step ends at the flagged frame's t = ${wall.state.t}`);
  check(step.uha_vx === applied[0] && step.uh_vx === command[0] && step.human_clipped === 1,
    `the recorded step at t = ${step.t} (u_h.vx ${step.uh_vx}, u_h′.vx ${step.uha_vx}, human_clipped ${step.human_clipped}) ` +
    `is not what the page showed (${command[0]}, ${applied[0]})`);
  const components = ['vx', 'vy', 'vz', 'wh', 'wv'];
  check(followed.every((r) => components.every((c) => r[`uha_${c}`] === r[`uh_${c}`])),
    'before the wall a step has u_h′ ≠ u_h although it was not flagged');
}, { serverArgs: ['--set', `operator.max_linear=${MAX_LINEAR}`] });
