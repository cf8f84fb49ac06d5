// web.unit: the page's protocol and command modules under Node's test runner (no browser, no server).
//   node --test tests/web/unit.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import {
  COMMAND_CHANNEL, FoxgloveClient, decodeGridField, decodeMesh, encodeClientMessage, encodePlaybackControl,
  parseServerBinary,
} from '../../web/js/protocol.js';
import {
  CommandSender, LIMITS, ZERO, compareCommands, deadzone, gamepadCommand, keyboardCommand, saturate,
  setLimitsFromServer, staleInputMs, xrCommand,
} from '../../web/js/command.js';
import { XrInput } from '../../web/js/xr.js';
import { heatColor, setColormapFromServer } from '../../web/js/colormap.js';

function serverFrame(subscriptionId, timestampNs, payload) {
  const json = new TextEncoder().encode(JSON.stringify(payload));
  const bytes = new Uint8Array(13 + json.length);
  const view = new DataView(bytes.buffer);
  view.setUint8(0, 1);
  view.setUint32(1, subscriptionId, true);
  view.setBigUint64(5, timestampNs, true);
  bytes.set(json, 13);
  return bytes.buffer;
}

test('server message data: little-endian header, JSON after 13 bytes', () => {
  const m = parseServerBinary(serverFrame(0x01020304, 1234567890123n, { t: 1.5, holder: null }));
  assert.equal(m.subscriptionId, 0x01020304);
  assert.equal(m.timestampNs, 1234567890123n);
  assert.deepEqual(m.payload, { t: 1.5, holder: null });
});

test('server binary: other opcodes are skipped, short or broken frames throw', () => {
  assert.equal(parseServerBinary(new Uint8Array([4, 0, 0, 0, 0, 0, 0, 0, 0]).buffer), null);
  assert.throws(() => parseServerBinary(new Uint8Array([1, 0, 0]).buffer), /shorter than its header/);
  assert.throws(() => parseServerBinary(new Uint8Array(0).buffer), /empty/);
  const broken = new Uint8Array(serverFrame(1, 0n, {}));
  broken[13] = 0x7b; broken[14] = 0x7b;
  assert.throws(() => parseServerBinary(broken.buffer), SyntaxError);
});

test('client message data: 0x01, uint32 LE channel id, JSON', () => {
  const bytes = encodeClientMessage(0x0a0b0c0d, { action: 'take', client: 'c' });
  assert.deepEqual([...bytes.subarray(0, 5)], [1, 0x0d, 0x0c, 0x0b, 0x0a]);
  assert.deepEqual(JSON.parse(new TextDecoder().decode(bytes.subarray(5))), { action: 'take', client: 'c' });
});

test('grid: base64 float32 field, row-major with strides and offset', () => {
  // 3 columns × 2 rows, each cell 8 bytes: [pad float32, phi float32]
  const columns = 3, rows = 2, cellStride = 8, rowStride = 24;
  const buffer = new ArrayBuffer(rows * rowStride);
  const view = new DataView(buffer);
  for (let r = 0; r < rows; ++r) for (let c = 0; c < columns; ++c) view.setFloat32(r * rowStride + c * cellStride + 4, 10 * r + c, true);
  const grid = {
    column_count: columns, cell_stride: cellStride, row_stride: rowStride,
    fields: [{ name: 'pad', offset: 0, type: 7 }, { name: 'phi', offset: 4, type: 7 }],
    data: Buffer.from(buffer).toString('base64'),
  };
  const { values } = decodeGridField(grid, 'phi');
  assert.deepEqual([...values], [0, 1, 2, 10, 11, 12]);
  assert.equal(decodeGridField({ ...grid, fields: [{ name: 'phi', offset: 4, type: 'FLOAT32' }] }, 'phi').rows, 2);
  assert.throws(() => decodeGridField(grid, 'missing'), /no field "missing"/);
  assert.throws(() => decodeGridField({ ...grid, row_stride: 25 }, 'phi'), /whole rows/);
});

// The /model frame the server's encoder writes for this mesh (tests/serve/test_protocol.cpp checks
// that side against the same file).
const MODEL_FIXTURE = JSON.parse(readFileSync(new URL('./fixtures/model_frame.json', import.meta.url), 'utf8'));

test('mesh: the server\'s /model frame decodes to its mesh (float32 positions, uint8 colours, uint32 indices)', () => {
  const { mesh, frame } = MODEL_FIXTURE;
  const { positions, colors, indices } = decodeMesh(frame);
  assert.deepEqual([...positions], mesh.vertices.flat().map(Math.fround));
  assert.deepEqual([...colors], mesh.vertex_colors.flat().map((c) => Math.round(255 * c)));
  assert.deepEqual([...indices], mesh.triangles.flat());
  assert.equal(decodeMesh({ ...frame, colors: '' }).colors, null);
});

test('mesh: arrays that do not match the counts, or a missing vertex, throw', () => {
  const { frame } = MODEL_FIXTURE;
  assert.throws(() => decodeMesh({ ...frame, vertex_count: 5 }), /positions: 48 bytes, expected 15 × 4/);
  assert.throws(() => decodeMesh({ ...frame, triangle_count: 1 }), /indices: 24 bytes, expected 3 × 4/);
  assert.throws(() => decodeMesh({ ...frame, vertex_count: -1 }), /not counts/);
  assert.throws(() => decodeMesh({ ...frame, colors: 'AAAA' }), /colors: 3 bytes, expected 3 per vertex of 4/);
  const outside = Buffer.alloc(24);
  outside.writeUInt32LE(4, 20);
  assert.throws(() => decodeMesh({ ...frame, indices: outside.toString('base64') }), /index 4 is outside the 4 vertices/);
  const nan = Buffer.from(frame.positions, 'base64');
  nan.writeFloatLE(NaN, 4);
  assert.throws(() => decodeMesh({ ...frame, positions: nan.toString('base64') }), /not finite/);
});

// recon::heat_color's stops as the server sends them and its colours at sample points
// (tests/serve/test_protocol.cpp checks both against heat_color itself).
const HEAT_FIXTURE = JSON.parse(readFileSync(new URL('./fixtures/heat_colormap.json', import.meta.url), 'utf8'));

test('colormap: from the served stops, the page gives heat_color\'s colours at the sample points', () => {
  assert.throws(() => heatColor(0.5), /no colormap yet/);
  setColormapFromServer({ colormap: JSON.stringify(HEAT_FIXTURE.stops) });
  for (const [fraction, ...rgb] of HEAT_FIXTURE.samples) {
    const got = heatColor(fraction ?? NaN);
    assert.ok(got.every((c, i) => Math.abs(c - rgb[i]) < 1e-6), `heatColor(${fraction}) = ${got}, heat_color gives ${rgb}`);
  }
});

test('colormap: served metadata that is not a list of rising stops is refused, naming it', () => {
  const good = [[0, 0, 0, 0.5], [1, 0.5, 0, 0]];
  setColormapFromServer({ colormap: JSON.stringify(good) });
  assert.deepEqual(heatColor(0.5), [0.25, 0, 0.25]);
  for (const bad of [undefined, '', 'red', '[]', '[[0,0,0,0]]', '[[0,0,0,0],[0.5,1,1,1]]', '[[0,0,0,0],[1,2,0,0]]',
    '[[0,0,0,0],[0.5,0,0,0],[0.5,0,0,0],[1,0,0,0]]', '[[0,0,0],[1,0,0,0]]', '[[0,0,0,null],[1,0,0,0]]']) {
    assert.throws(() => setColormapFromServer({ colormap: bad }), /serverInfo metadata colormap = .* is not a list/, String(bad));
  }
  assert.throws(() => setColormapFromServer(null), /colormap = undefined/);
  assert.deepEqual(heatColor(0.5), [0.25, 0, 0.25], 'a refused map changes nothing');
});

// A fake socket that records what the client sends.
class FakeSocket {
  constructor(url, protocols) {
    this.url = url; this.protocols = protocols; this.sent = []; this.readyState = 1; this.protocol = protocols[0];
    FakeSocket.last = this;
  }
  send(data) { this.sent.push(data); }
  close() {}
}

test('client: offers both subprotocols, advertises its channels, subscribes to known topics only', () => {
  const got = [];
  const statuses = [];
  const errors = [];
  const client = new FoxgloveClient('ws://h/ws', {
    WebSocketImpl: FakeSocket,
    handlers: { '/state': (p) => got.push(p) },
    events: { status: (m) => statuses.push(m), error: (e) => errors.push(e) },
  });
  client.connect();
  const socket = FakeSocket.last;
  assert.deepEqual(socket.protocols, ['foxglove.sdk.v1', 'foxglove.websocket.v1']);
  socket.onopen();
  assert.equal(socket.sent.length, 0, 'nothing before serverInfo');
  socket.onmessage({ data: JSON.stringify({ op: 'serverInfo', name: 'x', capabilities: ['clientPublish'] }) });
  const advertise = JSON.parse(socket.sent[0]);
  assert.equal(advertise.op, 'advertise');
  assert.deepEqual(advertise.channels.map((c) => c.topic), ['/operator/command', '/operator/control']);
  socket.onmessage({ data: JSON.stringify({ op: 'advertise', channels: [
    { id: 7, topic: '/state', encoding: 'json', schemaName: 'stealthcov.State' },
    { id: 8, topic: '/unknown', encoding: 'json', schemaName: 'x' },
    { id: 9, topic: '/scene', encoding: 'json', schemaName: 'foxglove.SceneUpdate' },
  ] }) });
  const subscribe = JSON.parse(socket.sent[1]);
  assert.equal(subscribe.op, 'subscribe');
  assert.deepEqual(subscribe.subscriptions.map((s) => s.channelId), [7, 9]);
  const stateSub = subscribe.subscriptions.find((s) => s.channelId === 7).id;
  socket.onmessage({ data: serverFrame(stateSub, 5n, { t: 2 }) });
  socket.onmessage({ data: serverFrame(999, 5n, { t: 3 }) });         // not ours: ignored
  socket.onmessage({ data: new Uint8Array([1, 2]).buffer });          // broken: reported, not thrown
  socket.onmessage({ data: JSON.stringify({ op: 'status', level: 2, message: 'refused: not the holder' }) });
  socket.onmessage({ data: JSON.stringify({ op: 'somethingNew' }) }); // unknown op: ignored
  assert.deepEqual(got, [{ t: 2 }]);
  assert.equal(statuses[0].message, 'refused: not the holder');
  assert.equal(errors.length, 1);
  assert.ok(client.publish(COMMAND_CHANNEL, { seq: 1 }));
  assert.equal(new Uint8Array(socket.sent.at(-1))[1], COMMAND_CHANNEL.id);
  client.close();
});

// The bytes of foxglove-sdk's own encodings (commit ca8a1ced, rust/foxglove/src/protocol/v1/snapshots).
test('playback: Time, PlaybackState and PlaybackControlRequest as foxglove-sdk encodes them', () => {
  assert.deepEqual(parseServerBinary(new Uint8Array([0x02, 0xd2, 0x02, 0x96, 0x49, 0, 0, 0, 0]).buffer),
    { timeNs: 1234567890n });
  const id = [...new TextEncoder().encode('i-am-a-request')];
  const state = new Uint8Array([0x05, 0x00, 0x39, 0x30, 0, 0, 0, 0, 0, 0, 0x00, 0x00, 0x80, 0x3f, 0x00, 0x0e, 0, 0, 0, ...id]);
  assert.deepEqual(parseServerBinary(state.buffer).playbackState,
    { status: 'playing', currentTimeNs: 12345n, speed: 1, didSeek: false, requestId: 'i-am-a-request' });
  assert.throws(() => parseServerBinary(state.subarray(0, state.length - 1).slice().buffer), /does not match its layout/);
  const badStatus = state.slice();
  badStatus[1] = 9;
  assert.throws(() => parseServerBinary(badStatus.buffer), /unknown status 9/);
  assert.deepEqual([...encodePlaybackControl({ play: true, speed: 1, seekNs: 123456789n, requestId: 'some-id' })],
    [0x03, 0x00, 0x00, 0x00, 0x80, 0x3f, 0x01, 0x15, 0xcd, 0x5b, 0x07, 0, 0, 0, 0, 0x07, 0, 0, 0,
      ...new TextEncoder().encode('some-id')]);
  const pause = encodePlaybackControl({ play: false, speed: 2, requestId: 'p' });
  assert.equal(pause[1], 1);
  assert.equal(pause[6], 0, 'no seek');
});

test('client of a replay: advertises nothing, reports no error, hands on playback states and times', () => {
  const states = [];
  const times = [];
  const errors = [];
  const client = new FoxgloveClient('ws://h/ws', {
    WebSocketImpl: FakeSocket,
    events: { playbackState: (s) => states.push(s), time: (t) => times.push(t), error: (e) => errors.push(e) },
  });
  client.connect();
  const socket = FakeSocket.last;
  socket.onopen();
  assert.equal(client.controlPlayback({ play: true, speed: 1 }), false, 'not before serverInfo');
  socket.onmessage({ data: JSON.stringify({ op: 'serverInfo', name: 'r', capabilities: ['time', 'playbackControl'] }) });
  assert.equal(socket.sent.length, 0);
  assert.equal(errors.length, 0);
  assert.ok(client.playback);
  socket.onmessage({ data: new Uint8Array([0x02, 1, 0, 0, 0, 0, 0, 0, 0]).buffer });
  socket.onmessage({ data: new Uint8Array([0x05, 3, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x80, 0x3f, 1, 0, 0, 0, 0]).buffer });
  assert.deepEqual(times, [1n]);
  assert.deepEqual(states, [{ status: 'ended', currentTimeNs: 1n, speed: 1, didSeek: true, requestId: '' }]);
  assert.ok(client.controlPlayback({ play: false, speed: 4, seekNs: 5n }));
  const request = new DataView(socket.sent[0].buffer);
  assert.equal(request.getUint8(0), 0x03);
  assert.equal(request.getUint8(1), 1);
  assert.equal(request.getFloat32(2, true), 4);
  assert.equal(request.getBigUint64(7, true), 5n);
  client.close();
});

test('saturate: limits per component, non-finite becomes 0', () => {
  assert.deepEqual(saturate([1, -1, 0.2, 1, -1]), [0.5, -0.5, 0.2, 0.15, -0.15]);
  assert.deepEqual(saturate([NaN, Infinity, -Infinity, undefined, 'x']), [0, 0, 0, 0, 0]);
  assert.deepEqual(saturate(null), [0, 0, 0, 0, 0]);
});

test('keyboard: W is +x at the limit, opposite keys cancel, unbound keys are inactive', () => {
  assert.deepEqual(keyboardCommand(new Set(['KeyW'])), [LIMITS.linear, 0, 0, 0, 0]);
  assert.deepEqual(keyboardCommand(new Set(['KeyA', 'ArrowLeft', 'ArrowDown'])), [0, 0.5, 0, 0.15, 0.15]);
  assert.deepEqual(keyboardCommand(new Set(['KeyW', 'KeyS'])), [0, 0, 0, 0, 0]);
  assert.equal(keyboardCommand(new Set(['KeyQ'])), null);
});

test('gamepad: standard mapping with a deadzone; resting sticks are inactive', () => {
  const pad = (axes, lt = 0, rt = 0) => ({
    mapping: 'standard', connected: true, axes,
    buttons: Array.from({ length: 17 }, (_, i) => ({ value: i === 6 ? lt : i === 7 ? rt : 0 })),
  });
  assert.equal(gamepadCommand(pad([0.1, -0.1, 0.05, 0])), null);
  const u = saturate(gamepadCommand(pad([0, -1, 0, 0], 0, 1)));  // left stick full up, right trigger
  assert.deepEqual(u, [0.5, 0, 0.5, 0, 0]);
  const turn = gamepadCommand(pad([0, 0, -1, 1]));     // right stick left and down
  assert.ok(turn[3] > 0 && turn[4] > 0 && turn[3] <= 0.15 && turn[4] <= 0.15);
  assert.equal(gamepadCommand({ ...pad([0, -1, 0, 0]), mapping: '' }), null);
  assert.deepEqual(deadzone(NaN, 0.5), [0, (0.5 - 0.15) / 0.85]);
});

test('xr: displacement × gain, saturated by the sender; thumbstick turns', () => {
  assert.deepEqual(saturate(xrCommand([0.3, 0, 0], [0, 0])), [0.3, 0, 0, 0, 0]);
  assert.deepEqual(saturate(xrCommand([2, -2, NaN], [0, 0])), [0.5, -0.5, 0, 0, 0]);
  const u = xrCommand([0, 0, 0], [-1, 0]);
  assert.ok(Math.abs(u[3] - 0.15) < 1e-12);
});

test('limits: taken from serverInfo metadata, used by every input and the saturation', () => {
  const defaults = { ...LIMITS };
  const served = { max_linear: '0.300000', max_angular: '0.1', deadman_timeout: '0.6' };
  try {
    assert.deepEqual(setLimitsFromServer(served), { linear: 0.3, angular: 0.1, deadman: 0.6 });
    assert.deepEqual(saturate([1, -1, 0, 1, -1]), [0.3, -0.3, 0, 0.1, -0.1]);
    assert.deepEqual(keyboardCommand(new Set(['KeyW', 'ArrowLeft'])), [0.3, 0, 0, 0.1, 0]);
    assert.equal(staleInputMs(), 550);
    for (const bad of [{ max_angular: '0.1', deadman_timeout: '0.3' }, { ...served, max_linear: '-1' },
      { ...served, max_linear: 'fast' }, { ...served, max_angular: '' }, { ...served, deadman_timeout: '0' },
      { max_linear: '0.2', max_angular: '0.1' }, null]) {
      assert.throws(() => setLimitsFromServer(bad),
        /serverInfo metadata (max_linear|max_angular|deadman_timeout) = .* is not a positive number/);
    }
    assert.throws(() => setLimitsFromServer({ ...served, max_linear: 'inf' }), /max_linear = "inf"/);
    assert.throws(() => setLimitsFromServer({ ...served, deadman_timeout: undefined }),
      /deadman_timeout = undefined .* keeps deadman_timeout = 0.6/);
    assert.deepEqual({ ...LIMITS }, { linear: 0.3, angular: 0.1, deadman: 0.6 }, 'a refused metadata changes nothing');
  } finally {
    Object.assign(LIMITS, defaults);
  }
});

test('stale input: the deadman less one send period, at least half the deadman', () => {
  assert.equal(staleInputMs(0.3, 20), 250);
  assert.equal(staleInputMs(1, 10), 900);
  assert.equal(staleInputMs(0.06, 20), 30);
  assert.equal(staleInputMs(), 250, 'the default deadman of 0.3 s at 20 Hz');
});

test('applied command: each component beside the command, flagged where they differ', () => {
  const rows = compareCommands([0.5, 0, 0, 0.15, 0], [0.21, 0, 0, 0.15, -0.01]);
  assert.deepEqual(rows.map((r) => r.differs), [true, false, false, false, true]);
  assert.deepEqual(rows[0], { command: 0.5, applied: 0.21, differs: true });
  assert.ok(compareCommands([0.5, 0, 0, 0, 0], [0.5, 0, 0, 0, 0]).every((r) => !r.differs));
  // A frame without the applied command (an older server) flags nothing.
  assert.ok(compareCommands([0.5, 0, 0, 0, 0], undefined).every((r) => !r.differs && Number.isNaN(r.applied)));
});

test('sender: increasing seq while active, one zero on release, nothing while idle or suspended', () => {
  const sent = [];
  let input = null;
  let holding = true;
  const sender = new CommandSender({
    clientId: 'me', sources: [() => input], allowed: () => holding, publish: (p) => { sent.push(p); return true; },
  });
  sender.tick();
  assert.equal(sent.length, 0);
  input = [0.5, 0, 0, 0, 0];
  sender.tick(); sender.tick();
  input = [NaN, 9, 0, 0, 0];
  sender.tick();
  input = null;
  sender.tick(); sender.tick();
  assert.deepEqual(sent.map((p) => p.seq), [1, 2, 3, 4]);
  assert.deepEqual(sent[0], { seq: 1, client: 'me', v: [0.5, 0, 0], w: [0, 0] });
  assert.deepEqual(sent[2].v, [0, 0.5, 0]);
  assert.deepEqual([...sent[3].v, ...sent[3].w], ZERO);
  input = [0, 0, 0.5, 0, 0];
  sender.tick();
  sender.suspend();           // blur: one zero, then silence
  sender.tick();
  assert.deepEqual(sent.slice(4).map((p) => p.v[2]), [0.5, 0]);
  sender.resume();
  holding = false;            // not the holder: nothing goes out
  sender.tick();
  assert.equal(sent.length, 6);
  for (const p of sent) for (const x of [...p.v, ...p.w]) assert.ok(Number.isFinite(x));
});

// An XR session stand-in: one controller whose grip and tracked pose the test sets, frames on demand.
function xrRig() {
  const rig = { clock: 0, sent: [], pose: { x: 0, y: 1, z: 0 }, squeezed: false };
  const space = {};
  const controller = {
    gripSpace: {},
    gamepad: { buttons: [{ pressed: false }, { get pressed() { return rig.squeezed; } }], axes: [0, 0, 0, 0] },
  };
  const view = { renderer: { xr: { getReferenceSpace: () => space } } };
  let sender = null;
  rig.xr = new XrInput(view, { onInput: () => sender.tick(), now: () => rig.clock });
  rig.xr.session = { inputSources: [controller] };
  sender = new CommandSender({
    clientId: 'me', sources: [() => rig.xr.command()], allowed: () => true,
    publish: (p) => { rig.sent.push([...p.v, ...p.w]); return true; },
  });
  rig.sender = sender;
  rig.frame = (ms = 10) => {
    rig.clock += ms;
    rig.xr.update({ getPose: () => (rig.pose ? { transform: { position: { ...rig.pose } } } : null) });
  };
  return rig;
}

test('xr: lost tracking sends one zero at once and stops re-sending the stale command', () => {
  const rig = xrRig();
  rig.squeezed = true;
  rig.frame();                      // grip pressed: the anchor
  rig.pose = { x: 0.3, y: 1, z: 0 };
  rig.frame();
  rig.sender.tick();
  assert.deepEqual(rig.sent.at(-1), [0.3, 0, 0, 0, 0]);
  const before = rig.sent.length;
  rig.pose = null;                  // tracking lost, grip still held
  rig.frame();
  assert.equal(rig.sent.length, before + 1, 'a zero command at once, from the frame itself');
  assert.deepEqual(rig.sent.at(-1), ZERO);
  assert.equal(rig.xr.command(), null);
  for (let k = 0; k < 5; ++k) { rig.frame(); rig.sender.tick(); }
  assert.equal(rig.sent.length, before + 1, 'nothing more while tracking is lost');
  rig.pose = { x: 0.2, y: 1, z: 0 };  // tracking back, grip still held: the drag goes on
  rig.frame();
  rig.sender.tick();
  assert.ok(Math.abs(rig.sent.at(-1)[0] - 0.2) < 1e-12);
});

test('xr: a released grip sends one zero at once', () => {
  const rig = xrRig();
  rig.squeezed = true;
  rig.frame();
  rig.pose = { x: 0.1, y: 1, z: -0.1 };
  rig.frame();
  rig.sender.tick();
  assert.deepEqual(rig.sent.at(-1), [0.1, 0.1, 0, 0, 0]);
  const before = rig.sent.length;
  rig.squeezed = false;
  rig.frame();
  assert.equal(rig.sent.length, before + 1);
  assert.deepEqual(rig.sent.at(-1), ZERO);
  rig.frame();
  rig.sender.tick();
  assert.equal(rig.sent.length, before + 1);
});

test('xr: when XR frames stop coming the command goes stale and the sender releases', () => {
  const defaults = { ...LIMITS };
  try {
    for (const deadman of [0.3, 1.0]) {  // the stale age follows the server's deadman
      LIMITS.deadman = deadman;
      const rig = xrRig();
      rig.squeezed = true;
      rig.frame();
      rig.pose = { x: 0.3, y: 1, z: 0 };
      rig.frame();
      rig.sender.tick();
      rig.clock += 1000 * deadman - 50 - 1;
      assert.deepEqual(saturate(rig.xr.command()), [0.3, 0, 0, 0, 0], `deadman ${deadman} s`);
      rig.clock += 2;                   // no frame for longer than the deadman less a send period
      assert.equal(rig.xr.command(), null, `deadman ${deadman} s`);
      const before = rig.sent.length;
      rig.sender.tick();
      rig.sender.tick();
      assert.equal(rig.sent.length, before + 1);
      assert.deepEqual(rig.sent.at(-1), ZERO);
    }
  } finally {
    Object.assign(LIMITS, defaults);
  }
});
