// web.playback: the playback bar is a replay's. Against `serve` (the harness's server) the page
// shows the controls and no playback bar; against `stealthcov replay` of a recording a short run
// wrote (the config without reconstruction, 20 s), it shows the bar over the recording's time range
// and hides the controls; Pause stops the /state messages, the slider seeks (the page then shows
// the recording's /state at that time, while paused) and Play goes on from there.
import { execFileSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { check, checkPageHealthy, openPage, runTest, sleep, startReplay, stopServer, waitFor } from './harness.mjs';

const DURATION = 20;  // s of the recording
const SEEK = 5;       // s

const layout = (page) => page.evaluate(() => {
  const shown = (id) => document.getElementById(id).checkVisibility();
  const p = window.stealthcov.playback;
  return {
    bar: shown('playback'), control: shown('control-button'), help: shown('help'), holder: shown('holder'),
    playback: p && { startS: Number(p.startNs) / 1e9, endS: Number(p.endNs) / 1e9, status: p.status },
    label: document.getElementById('playback-time').textContent,
  };
});
const state = (page) => page.evaluate(() => ({ t: window.stealthcov.state?.t, count: window.stealthcov.counts['/state'] }));

await runTest('web.playback', async ({ options, server, browser }) => {
  const { page } = browser;
  await openPage(page, server);
  const live = await layout(page);
  check(!live.bar && live.control && live.help && live.holder && live.playback === null,
    `serve: expected the controls and no playback bar, the page shows ${JSON.stringify(live)}`);
  await stopServer(server);

  const run = mkdtempSync(join(tmpdir(), 'stealthcov-web-playback-run-'));
  execFileSync(options.stealthcov, ['run', options.config, '--out', run, '--set', `scenario.duration=${DURATION}`,
    '--set', 'reconstruction.enabled=false'], { stdio: ['ignore', 'ignore', 'inherit'] });
  const replay = await startReplay(options, join(run, 'recording.mcap'), 'web-playback');
  try {
    await openPage(page, replay);
    await waitFor(page, () => window.stealthcov.playback?.status === 'playing', 'the replay playing');
    const shown = await layout(page);
    console.log(`replay: ${JSON.stringify(shown)}`);
    check(shown.bar && !shown.control && !shown.help && !shown.holder,
      `replay: expected the playback bar and no controls, the page shows ${JSON.stringify(shown)}`);
    check(shown.playback.startS === 0 && shown.playback.endS === DURATION,
      `the bar spans ${shown.playback.startS}..${shown.playback.endS} s, the recording 0..${DURATION} s`);
    check(shown.label.includes(`/ ${DURATION.toFixed(1)} s`), `the time reads "${shown.label}"`);

    await page.click('#play-button');
    await waitFor(page, () => window.stealthcov.playback.status === 'paused', 'the replay paused');
    await sleep(300);  // what the server sent before the pause has come
    const paused = await state(page);
    await sleep(1500);
    const still = await state(page);
    check(still.count === paused.count && still.t === paused.t,
      `paused, /state went on: ${JSON.stringify(paused)} → ${JSON.stringify(still)}`);
    check(await page.textContent('#play-button') === 'Play', 'the button does not read Play while paused');

    await page.evaluate((seconds) => {
      const slider = document.getElementById('seek');
      slider.value = String(seconds);
      slider.dispatchEvent(new Event('change'));
    }, SEEK);
    await waitFor(page, (seconds) => Math.abs(window.stealthcov.state.t - seconds) < 0.051 &&
      Number(window.stealthcov.playback.timeNs) === seconds * 1e9, `the /state of ${SEEK} s after the seek`, 30000, SEEK);
    const seeked = await state(page);
    check(seeked.t <= SEEK + 1e-9, `after the seek to ${SEEK} s the page shows /state at ${seeked.t} s, past it`);
    check(await page.evaluate(() => window.stealthcov.playback.status) === 'paused', 'the seek did not keep the replay paused');

    await page.click('#play-button');
    await waitFor(page, (seconds) => window.stealthcov.playback.status === 'playing' && window.stealthcov.state.t > seconds + 0.5,
      'the replay playing on from the seek', 30000, SEEK);
    await checkPageHealthy(page, browser);
  } finally {
    await replay.stop();
    rmSync(run, { recursive: true, force: true });
  }
});
