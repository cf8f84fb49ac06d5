// WebXR immersive-vr: the session, and the grip-drag input. While a controller's grip (squeeze) is
// held, its displacement from where the grip was pressed, times GAIN, is the velocity; its
// thumbstick turns (ωh) and tilts (ωv). Releasing the grip stops at once; so does losing the
// controller's tracking, or XR frames that stop coming: a stale hand pose never steers.
import { staleInputMs, xrCommand } from './command.js';

export const GAIN = 1;  // (m/s) per m of hand displacement
const SQUEEZE = 1;      // xr-standard gamepad: buttons[1] is the squeeze, axes[2], axes[3] the thumbstick

// WebXR's local-floor space is y up, −z forward; the world is z up. World (x, y, z) is shown at
// WebXR (x, z, −y) (SceneView.setImmersive), so a WebXR displacement d is world (dx, −dz, dy).
export function xrToWorld(d) {
  return [d.x, -d.z, d.y];
}

export class XrInput {
  // onInput: the grip was pressed or released; onSession: the session started, ended or was
  // hidden or shown.
  // now: the clock, in ms (performance.now by default).
  constructor(sceneView, { onInput = () => {}, onSession = () => {}, now = () => performance.now() } = {}) {
    this.view = sceneView;
    this.onInput = onInput;
    this.onSession = onSession;
    this.now = now;
    this.session = null;
    this.state = 'unsupported';  // 'unsupported' | 'available' | 'starting' | 'active'
    this.hand = null;            // the input source whose grip is held
    this.anchor = null;          // where its grip was when pressed (local-floor)
    this.output = null;          // the command, or null when no grip is held or its pose is lost
    this.posedAt = -Infinity;    // when `output` was computed from a tracked pose
  }

  async probe() {
    try {
      if (navigator.xr && await navigator.xr.isSessionSupported('immersive-vr')) this.state = 'available';
    } catch {
      this.state = 'unsupported';
    }
    return this.state;
  }

  async enter() {
    if (this.session || this.state !== 'available') return;
    this.state = 'starting';
    this.onSession();
    try {
      const session = await navigator.xr.requestSession('immersive-vr', { optionalFeatures: ['local-floor'] });
      const renderer = this.view.renderer;
      renderer.xr.setReferenceSpaceType(session.enabledFeatures?.includes('local-floor') === false ? 'local' : 'local-floor');
      await renderer.xr.setSession(session);
      session.addEventListener('end', () => this.onEnd());
      session.addEventListener('visibilitychange', () => this.onSession());
      this.session = session;
      this.view.setImmersive(true);
      this.state = 'active';
    } catch (error) {
      this.state = 'available';
      throw error;
    } finally {
      this.onSession();
    }
  }

  exit() {
    this.session?.end();
  }

  onEnd() {
    this.session = null;
    this.view.setImmersive(false);
    this.state = 'available';
    this.releaseGrip();
    this.view.resize();
    this.onSession();
  }

  // Whether the session shows our frames (a headset's system menu hides them).
  visible() {
    return !this.session || (this.session.visibilityState ?? 'visible') === 'visible';
  }

  // Called on every XR frame with the XRFrame: follows the grip and updates the command.
  update(frame) {
    const space = this.view.renderer.xr.getReferenceSpace();
    if (!this.session || !frame || !space) return;
    let held = null;
    for (const source of this.session.inputSources) {
      if (!source.gripSpace || !source.gamepad?.buttons[SQUEEZE]?.pressed) continue;
      if (held === null || source === this.hand) held = source;
    }
    if (held === null) {
      this.releaseGrip();
      return;
    }
    const pose = frame.getPose(held.gripSpace, space);
    if (!pose) {
      // Tracking lost: no command (the sender sends one zero now) until the pose is back; the
      // grip and its anchor stay, so the drag goes on from where it was pressed.
      this.stopOutput();
      return;
    }
    const p = pose.transform.position;
    this.posedAt = this.now();
    if (held !== this.hand) {
      this.hand = held;
      this.anchor = { x: p.x, y: p.y, z: p.z };
      this.output = [0, 0, 0, 0, 0];
      this.onInput();
      return;
    }
    const d = xrToWorld({ x: p.x - this.anchor.x, y: p.y - this.anchor.y, z: p.z - this.anchor.z });
    const axes = held.gamepad.axes;
    this.output = xrCommand(d, [axes[2] ?? 0, axes[3] ?? 0], GAIN);
  }

  stopOutput() {
    if (this.output === null) return;
    this.output = null;
    this.onInput();
  }

  releaseGrip() {
    const was = this.hand !== null;
    this.hand = null;
    this.anchor = null;
    this.output = null;
    if (was) this.onInput();
  }

  // The command, or null: no grip held, tracking lost, or no XR frame for staleInputMs() (from the
  // server's deadman).
  command() {
    return this.now() - this.posedAt <= staleInputMs() ? this.output : null;
  }
}
