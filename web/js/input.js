// Browser inputs that become operator commands: the keyboard (hold to move) and gamepads.
import { KEY_BINDINGS, gamepadCommand, keyboardCommand } from './command.js';

const NOT_TYPED = new Set(['checkbox', 'radio', 'button', 'submit', 'range']);
const typingInto = (target) => target instanceof HTMLTextAreaElement || target?.isContentEditable ||
  (target instanceof HTMLInputElement && !NOT_TYPED.has(target.type));

// Held keys, cleared when the window loses focus. `onChange` runs on every press and release.
export class Keyboard {
  constructor(onChange) {
    this.held = new Set();
    this.onChange = onChange;
    window.addEventListener('keydown', (event) => this.onKey(event, true));
    window.addEventListener('keyup', (event) => this.onKey(event, false));
  }

  onKey(event, down) {
    if (!(event.code in KEY_BINDINGS)) return;
    if (down && (event.ctrlKey || event.metaKey || event.altKey)) return;  // browser shortcuts
    if (down && typingInto(event.target)) return;
    event.preventDefault();  // arrows would scroll
    if (down === this.held.has(event.code)) return;  // auto-repeat
    if (down) this.held.add(event.code); else this.held.delete(event.code);
    this.onChange();
  }

  clear() {
    this.held.clear();
  }

  command() {
    return keyboardCommand(this.held);
  }
}

// The first connected standard-mapping gamepad that is being moved.
export function gamepadInput() {
  for (const gamepad of navigator.getGamepads?.() ?? []) {
    const u = gamepadCommand(gamepad);
    if (u !== null) return u;
  }
  return null;
}
