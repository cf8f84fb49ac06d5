// The page: connects to the server, draws what it publishes, and sends the operator's commands; from
// a replay (`stealthcov replay`), it shows the playback bar instead of the controls.
// window.stealthcov exposes the live state for the browser tests.
import { CONTROL_CHANNEL, COMMAND_CHANNEL, FoxgloveClient, decodeMesh } from './protocol.js';
import { CommandSender, LIMITS, compareCommands, setLimitsFromServer } from './command.js';
import { Keyboard, gamepadInput } from './input.js';
import { SceneView } from './scene.js';
import { StripChart } from './chart.js';
import { heatColor, setColormapFromServer } from './colormap.js';
import { XrInput } from './xr.js';

const STATE_LOG_LENGTH = 3000;  // 5 min of /state at 10 Hz

const $ = (id) => document.getElementById(id);

function randomClientId() {
  const bytes = crypto.getRandomValues(new Uint8Array(6));  // works without a secure context
  return 'web-' + Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}

function webSocketUrl() {
  const url = new URL('/ws', location.href);
  url.protocol = location.protocol === 'https:' ? 'wss:' : 'ws:';
  url.search = '';
  const token = new URLSearchParams(location.search).get('token');
  if (token) url.searchParams.set('token', token);
  return url.href;
}

const number = (x) => (Number.isFinite(x) ? x.toFixed(2) : '–');
const format = (u) => `[${u.map(number).join(', ')}]`;

const app = {
  fps: 0,
  frames: 0,
  connected: false,
  protocol: null,
  state: null,
  stateLog: [],      // {recv: performance.now() ms, t, x, y, z} per /state message
  modelTimes: [],    // performance.now() ms of each /model message
  holder: null,
  clientId: randomClientId(),
  lastStatus: null,  // the last status message from the server
  errors: [],        // protocol and rendering errors (messages)
  xr: 'unsupported',
  marker: { command: 0, applied: 0 },  // lengths (m) of the command arrows on the virtual drone
  counts: { '/state': 0, '/scene': 0, '/model': 0, '/importance': 0 },
  // A replay's: {startNs, endNs, status, speed, timeNs (the server's latest Time)}; null when live.
  playback: null,
};
window.stealthcov = app;

const view = new SceneView($('view'));
const chart = new StripChart($('chart'));
const xr = new XrInput(view, {
  onInput: () => sender.tick(),
  onSession: () => { updateVrButton(); onFocusChange(); },
});
const keyboard = new Keyboard(() => sender.tick());

const client = new FoxgloveClient(webSocketUrl(), {
  handlers: {
    '/state': onState,
    '/scene': (update) => { app.counts['/scene'] += 1; view.applySceneUpdate(update); },
    '/model': (mesh) => {
      app.counts['/model'] += 1;
      app.modelTimes.push(performance.now());
      view.setModel(decodeMesh(mesh));
    },
    '/importance': (grid) => {
      app.counts['/importance'] += 1;
      const { min, max } = view.setImportance(grid);
      $('phi-range').textContent = `φ: 0 blue … ${max.toPrecision(2)} red (largest seen); now ≥ ${min.toPrecision(2)}`;
    },
  },
  events: {
    connection: (up, detail) => {
      app.connected = up;
      app.protocol = up ? detail : null;
      if (!up) app.holder = null;
      showStatus();
    },
    serverInfo: (info) => {
      setPlayback(info);
      for (const take of client.playback ? [setColormapFromServer] : [setLimitsFromServer, setColormapFromServer]) {
        try {
          take(info.metadata);
        } catch (error) {
          reportError(error);
        }
      }
      showLimits();
    },
    status: (message) => { app.lastStatus = { ...message, at: new Date() }; showStatus(); },
    error: reportError,
    playbackState: (state) => {
      if (!app.playback) return;
      Object.assign(app.playback, { status: state.status, speed: state.speed, timeNs: state.currentTimeNs });
      showPlayback();
    },
    time: (timeNs) => {
      if (!app.playback) return;
      app.playback.timeNs = timeNs;
      showPlayback();
    },
  },
});

// serverInfo's data range, in ns, from {sec, nsec}.
const nanoseconds = (time) => BigInt(time?.sec ?? 0) * 1000000000n + BigInt(time?.nsec ?? 0);
const seconds = (ns) => Number(ns) / 1e9;

function setPlayback(info) {
  const replay = client.playback;
  document.body.classList.toggle('replay', replay);
  document.querySelector('h1').textContent = replay ? 'stealthcov replay' : 'stealthcov live';
  $('playback').hidden = !replay;
  if (!replay) {
    app.playback = null;
    return;
  }
  const startNs = nanoseconds(info.dataStartTime), endNs = nanoseconds(info.dataEndTime);
  app.playback = { startNs, endNs, status: 'paused', speed: 1, timeNs: startNs };
  $('seek').min = String(seconds(startNs));
  $('seek').max = String(seconds(endNs));
  showPlayback();
}

let seeking = false;  // the slider is being dragged: the server's time does not move it
function showPlayback() {
  const p = app.playback;
  if (!p) return;
  $('play-button').textContent = p.status === 'playing' ? 'Pause' : 'Play';
  if (!seeking) $('seek').value = String(seconds(p.timeNs));
  const speed = Number.isFinite(p.speed) ? ` ×${p.speed.toFixed(2)}` : '';
  $('playback-time').textContent = `${seconds(p.timeNs).toFixed(1)} / ${seconds(p.endNs).toFixed(1)} s${speed}${p.status === 'ended' ? ', ended' : ''}`;
}

// Play from the start once the replay ended (the protocol wants a seek first).
function playOrPause() {
  const p = app.playback;
  if (!p) return;
  if (p.status === 'playing') client.controlPlayback({ play: false, speed: p.speed });
  else client.controlPlayback({ play: true, speed: p.speed, seekNs: p.status === 'ended' ? p.startNs : null });
}

function seekTo(secondsValue) {
  const p = app.playback;
  if (!p) return;
  const seekNs = BigInt(Math.round(secondsValue * 1e9));
  client.controlPlayback({ play: p.status === 'playing', speed: p.speed, seekNs });
}

function reportError(error) {
  app.errors.push(String(error?.message ?? error));
  if (app.errors.length > 50) app.errors.shift();
  console.error('stealthcov:', error);
  showStatus();
}

const sender = new CommandSender({
  clientId: app.clientId,
  sources: [() => keyboard.command(), gamepadInput, () => xr.command()],
  allowed: () => app.connected && app.holder === app.clientId,
  publish: (payload) => client.publish(COMMAND_CHANNEL, payload),
});
Object.defineProperties(app, {
  sentCommands: { get: () => sender.sent, enumerable: true },
  lastCommand: { get: () => sender.last, enumerable: true },
  limits: { get: () => ({ ...LIMITS }), enumerable: true },
  census: { value: () => view.census() },
  heatColor: { value: heatColor },
});

function onState(state) {
  app.counts['/state'] += 1;
  app.state = state;
  app.holder = state.holder ?? null;
  const p = state.virtual?.position;
  if (Array.isArray(p)) {
    app.stateLog.push({ recv: performance.now(), t: state.t, x: p[0], y: p[1], z: p[2] });
    if (app.stateLog.length > STATE_LOG_LENGTH) app.stateLog.shift();
  }
  chart.push(state.t, state.J);
  app.marker = view.setCommandMarker(p, state.command, state.applied_command);
  showStatus();
}

function takeOrRelease() {
  const holding = app.holder === app.clientId;
  if (holding) sender.release();
  client.publish(CONTROL_CHANNEL, { action: holding ? 'release' : 'take', client: app.clientId });
}

// Page hidden or unfocused: send zero and stop. In VR the page may lose focus and visibility to
// the headset's compositor, so there the session's own visibility decides.
function onFocusChange(event) {
  let usable;
  if (xr.state === 'active') usable = xr.visible();
  else if (event?.type === 'blur') usable = false;
  else usable = document.visibilityState === 'visible' && (event?.type === 'focus' || document.hasFocus());
  if (usable) {
    sender.resume();
  } else {
    keyboard.clear();
    sender.suspend();
  }
  showStatus();
}

function showStatus() {
  const s = app.state;
  const connection = $('connection');
  connection.textContent = app.connected ? `connected (${app.protocol})` : 'disconnected';
  connection.className = app.connected ? 'ok' : 'bad';
  const holding = app.holder === app.clientId;
  $('holder').textContent = holding ? `you (${app.clientId})` : app.holder ? `${app.holder} (another client)` : 'nobody';
  $('control-button').textContent = holding ? 'Release' : 'Take control';
  $('control-button').disabled = !app.connected;
  $('deadman').textContent = s ? (s.deadman ? 'on (u_h = 0)' : 'off') : '–';
  $('deadman').className = s?.deadman ? 'warn' : '';
  $('command').textContent = `${format(sender.current)}${sender.suspended ? ' (paused: page not focused)' : ''}`;
  $('sent').textContent = `${sender.sent} sent, seq ${sender.seq}, last ${format(sender.last)}`;
  if (s) {
    const p = s.virtual?.position ?? [];
    const speed = Number.isFinite(s.speed) ? `×${s.speed.toFixed(2)}` : '';
    $('mission').textContent = `t = ${Number(s.t).toFixed(1)} s ${speed}, ${s.stealth_mode ?? '?'}, ${s.outcome ?? '?'}${s.finished ? ', finished' : ''}`;
    $('virtual').textContent = `p̄v = [${p.map((x) => Number(x).toFixed(2)).join(', ')}], yaw ${Number(s.virtual?.yaw).toFixed(2)}, pitch ${Number(s.virtual?.pitch).toFixed(2)}`;
    showCommands(s);
    $('fscore').textContent = s.f_score_5cm == null ? '–' : Number(s.f_score_5cm).toFixed(3);
  }
  const status = app.lastStatus;
  const line = $('server-status');
  line.textContent = status ? `${['info', 'warning', 'error'][status.level] ?? status.level}: ${status.message}` : '';
  line.className = status?.level === 2 ? 'bad' : status?.level === 1 ? 'warn' : '';
  $('errors').textContent = app.errors.length ? `${app.errors.length} protocol errors, last: ${app.errors[app.errors.length - 1]}` : '';
}

// u_h and u_h' one above the other, component by component; the components where u_h' differs are
// marked, and the applied row says so when the server counts the step as held back (human_clipped).
function showCommands(s) {
  $('uh').textContent = Array.isArray(s.command) ? format(s.command) : '–';
  const applied = $('applied');
  if (!Array.isArray(s.applied_command)) {
    applied.textContent = '–';
    return;
  }
  const parts = ['['];
  compareCommands(s.command, s.applied_command).forEach((c, k) => {
    if (k > 0) parts.push(', ');
    const span = document.createElement('span');
    span.textContent = number(c.applied);
    if (c.differs) span.className = 'differs';
    parts.push(span);
  });
  parts.push(']');
  if (s.human_clipped) parts.push(s.stealth_mode === 'off' ? ' held back: a drone is at its limit' : ' held back: the swarm cannot follow (a wall of P or a gimbal limit)');
  applied.replaceChildren(...parts);
  $('applied-row').className = s.human_clipped ? 'warn' : '';
}

// The limits in the help text are the server's.
function showLimits() {
  for (const node of document.querySelectorAll('.max-linear')) node.textContent = String(LIMITS.linear);
  for (const node of document.querySelectorAll('.max-angular')) node.textContent = String(LIMITS.angular);
}

// One loop for the desktop (requestAnimationFrame) and VR (the session's frames). On the desktop a
// frame that took d ms to draw is followed by at least d ms without drawing, so that a slow
// (software) renderer cannot starve the 20 Hz command timer and the socket.
let fpsWindowStart = performance.now(), fpsWindowFrames = 0, nextDrawAt = 0;
view.renderer.setAnimationLoop((time, frame) => {
  if (frame) xr.update(frame);
  const start = performance.now();
  if (!frame && start < nextDrawAt) return;
  chart.draw();
  view.render();
  const end = performance.now();
  nextDrawAt = end + (end - start);
  app.frames += 1;
  fpsWindowFrames += 1;
  if (end - fpsWindowStart >= 1000) {
    app.fps = (1000 * fpsWindowFrames) / (end - fpsWindowStart);
    fpsWindowStart = end;
    fpsWindowFrames = 0;
    $('fps').textContent = app.fps.toFixed(0);
  }
});

$('control-button').addEventListener('click', takeOrRelease);
$('play-button').addEventListener('click', playOrPause);
$('seek').addEventListener('input', () => { seeking = true; });
$('seek').addEventListener('change', (event) => { seeking = false; seekTo(Number(event.target.value)); });
for (const layer of ['model', 'phi']) {
  $(`show-${layer}`).addEventListener('change', (event) => view.show(layer, event.target.checked));
}
$('vr-button').addEventListener('click', () => {
  if (xr.state === 'active') { xr.exit(); return; }
  xr.enter().catch((error) => { app.errors.push(`VR: ${error.message}`); showStatus(); });
});
function updateVrButton() {
  app.xr = xr.state;
  $('vr-button').hidden = xr.state === 'unsupported';
  $('vr-button').textContent = xr.state === 'active' ? 'Exit VR' : 'Enter VR';
}
window.addEventListener('resize', () => view.resize());
window.addEventListener('blur', onFocusChange);
window.addEventListener('focus', onFocusChange);
document.addEventListener('visibilitychange', onFocusChange);

xr.probe().then(updateVrButton);
client.connect();
sender.start();
showStatus();
