// The operator's command u_h = [vx, vy, vz, ωh, ωv] (m/s, rad/s, world frame, z up): how each
// input maps to it, its limits, the 20 Hz sender, and how the applied command u_h' compares with
// it. No DOM and no three.js here.

// The server's operator.max_linear (m/s), max_angular (rad/s) and deadman_timeout (s, wall time)
// from serverInfo metadata once it has sent them; until then the defaults of its configuration.
export const LIMITS = { linear: 0.5, angular: 0.15, deadman: 0.3 };
export const ZERO = Object.freeze([0, 0, 0, 0, 0]);
export const RATE_HZ = 20;

const METADATA_KEYS = { linear: 'max_linear', angular: 'max_angular', deadman: 'deadman_timeout' };

// Takes the limits from serverInfo metadata (strings, as the protocol wants). Throws, naming the
// key and its value, when one is missing or not a positive number; LIMITS is then unchanged.
export function setLimitsFromServer(metadata) {
  const read = (name) => {
    const key = METADATA_KEYS[name];
    const text = metadata?.[key];
    const value = Number(text);
    if (typeof text !== 'string' || text.trim() === '' || !Number.isFinite(value) || value <= 0) {
      throw new Error(`serverInfo metadata ${key} = ${JSON.stringify(text)} is not a positive number; ` +
        `the page keeps ${key} = ${LIMITS[name]}`);
    }
    return value;
  };
  const limits = Object.fromEntries(Object.keys(METADATA_KEYS).map((name) => [name, read(name)]));
  Object.assign(LIMITS, limits);
  return { ...LIMITS };
}

// How old (ms) the input behind a command may be before the page counts it as no command. The
// server holds a command for its deadman and the page re-sends every 1000 / RATE_HZ ms, so an input
// that stops updating (XR frames that stall) steers for at most this age plus one send period:
// no longer than the deadman allows a command to steer once the page stops sending. At least half
// the deadman, for deadmen of a few send periods.
export function staleInputMs(deadmanS = LIMITS.deadman, rateHz = RATE_HZ) {
  const deadmanMs = 1000 * deadmanS;
  return Math.max(deadmanMs - 1000 / rateHz, 0.5 * deadmanMs);
}

// u_h (the server's `command`) beside u_h' (`applied_command`): per component both values and
// whether they differ. The server's `human_clipped` says whether the step counts as held back.
export function compareCommands(command, applied) {
  return Array.from({ length: 5 }, (_, k) => {
    const c = Number(command?.[k]), a = Number(applied?.[k]);
    return { command: c, applied: a, differs: Number.isFinite(c) && Number.isFinite(a) && a !== c };
  });
}

// The one saturation of the page: each component to its limit; anything not a finite number
// becomes 0 (and −0 too). The inputs below give raw commands; the sender saturates their sum.
export function saturate(u) {
  const out = [0, 0, 0, 0, 0];
  for (let i = 0; i < 5; ++i) {
    const limit = i < 3 ? LIMITS.linear : LIMITS.angular;
    const x = Number(u?.[i]);
    out[i] = Number.isFinite(x) ? Math.min(limit, Math.max(-limit, x)) + 0 : 0;
  }
  return out;
}

export function isZero(u) {
  return u.every((x) => x === 0);
}

// Keyboard: hold to move at the full limit. [component, sign]. Yaw ωh is counter-clockwise about
// z (left turns left); pitch ωv is positive downward (SPEC: pitch measured downward).
export const KEY_BINDINGS = {
  KeyW: [0, +1], KeyS: [0, -1],
  KeyA: [1, +1], KeyD: [1, -1],
  KeyR: [2, +1], KeyF: [2, -1],
  ArrowLeft: [3, +1], ArrowRight: [3, -1],
  ArrowDown: [4, +1], ArrowUp: [4, -1],
};

// The command for the set of held key codes, or null when none of them is bound.
export function keyboardCommand(held) {
  const u = [0, 0, 0, 0, 0];
  let active = false;
  for (const code of held) {
    const binding = KEY_BINDINGS[code];
    if (!binding) continue;
    const [i, sign] = binding;
    u[i] += sign * (i < 3 ? LIMITS.linear : LIMITS.angular);
    active = true;
  }
  return active ? u : null;
}

// Radial deadzone with rescaling, so the output starts at 0 at the edge of the deadzone.
export function deadzone(x, y, radius = 0.15) {
  x = Number.isFinite(x) ? x : 0;
  y = Number.isFinite(y) ? y : 0;
  const r = Math.hypot(x, y);
  if (r <= radius) return [0, 0];
  const scale = Math.min(1, (r - radius) / (1 - radius)) / r;
  return [x * scale, y * scale];
}

// A gamepad with the standard mapping: left stick translates in x–y (up = +x, left = +y), right
// trigger rises and left trigger sinks, right stick turns (left = +ωh) and tilts (down = +ωv).
// null when every input rests.
export function gamepadCommand(gamepad, radius = 0.15) {
  if (!gamepad || gamepad.mapping !== 'standard' || !gamepad.connected) return null;
  const axes = gamepad.axes ?? [];
  const button = (i) => {
    const value = gamepad.buttons?.[i]?.value;
    return Number.isFinite(value) && value > 0.05 ? value : 0;
  };
  const [lx, ly] = deadzone(axes[0], axes[1], radius);
  const [rx, ry] = deadzone(axes[2], axes[3], radius);
  const up = button(7) - button(6);
  const u = [
    -ly * LIMITS.linear,
    -lx * LIMITS.linear,
    up * LIMITS.linear,
    -rx * LIMITS.angular,
    ry * LIMITS.angular,
  ];
  return u.some((x) => x !== 0) ? u : null;
}

// VR: the hand's displacement (world frame, m) since the grip was pressed times `gain` (1/s) gives
// the velocity; the thumbstick (x right, y down, as WebXR reports it) turns and tilts.
export function xrCommand(displacement, stick, gain = 1, radius = 0.15) {
  const [sx, sy] = deadzone(stick?.[0], stick?.[1], radius);
  return [
    gain * displacement[0], gain * displacement[1], gain * displacement[2],
    -sx * LIMITS.angular, sy * LIMITS.angular,
  ];
}

// Sends the sum of the active inputs at RATE_HZ while any is active and allowed, then one zero
// when the last one stops. `sources` are functions returning a command or null (inactive);
// `allowed()` says whether we hold control; `publish(payload)` sends one command.
export class CommandSender {
  constructor({ clientId, sources, allowed, publish, rateHz = RATE_HZ }) {
    this.clientId = clientId;
    this.sources = sources;
    this.allowed = allowed;
    this.publish = publish;
    this.periodMs = 1000 / rateHz;
    this.seq = 0;
    this.sent = 0;
    this.last = ZERO;       // last command sent
    this.current = ZERO;    // what the inputs ask for now (sent or not)
    this.active = false;    // whether the last tick sent a non-release command
    this.suspended = false;
    this.timer = null;
  }

  start() {
    this.timer ??= setInterval(() => this.tick(), this.periodMs);
  }

  stop() {
    clearInterval(this.timer);
    this.timer = null;
  }

  // Reads the inputs and sends what they ask for; called by the timer and on every input change.
  tick() {
    if (this.suspended) return;
    let u = null;
    for (const source of this.sources) {
      const v = source();
      if (v === null) continue;
      u = u === null ? [...v] : u.map((x, i) => x + v[i]);
    }
    this.current = u === null ? ZERO : saturate(u);
    if (u !== null && this.allowed()) {
      this.send(this.current);
      this.active = true;
    } else {
      this.release();
    }
  }

  // One zero command if the last one sent was not a release.
  release() {
    if (!this.active) return;
    this.active = false;
    this.send(ZERO);
  }

  // Page hidden or unfocused: send zero now and nothing until resume().
  suspend() {
    this.release();
    this.current = ZERO;
    this.suspended = true;
  }

  resume() {
    this.suspended = false;
  }

  // u: saturated by tick(), or ZERO.
  send(u) {
    const c = [...u];
    const payload = { seq: this.seq + 1, client: this.clientId, v: c.slice(0, 3), w: c.slice(3) };
    if (!this.publish(payload)) return;
    this.seq = payload.seq;
    this.sent += 1;
    this.last = c;
  }
}
