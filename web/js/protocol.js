// The Foxglove WebSocket protocol (v1) as docs/live_protocol.md narrows it: a client that subscribes
// to the server's topics and publishes on two client channels. No DOM and no three.js here, so the
// parsing runs under Node's test runner too.

export const SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1'];
export const TOPICS = ['/state', '/scene', '/model', '/importance'];

// Our client channels (ids are ours to choose).
export const COMMAND_CHANNEL = {
  id: 1, topic: '/operator/command', encoding: 'json', schemaName: 'stealthcov.OperatorCommand',
};
export const CONTROL_CHANNEL = {
  id: 2, topic: '/operator/control', encoding: 'json', schemaName: 'stealthcov.ControlRequest',
};

const OP_MESSAGE_DATA = 0x01;
// Playback (foxglove-sdk's ws protocol; docs/live_protocol.md, "Replay").
const OP_TIME = 0x02;
const OP_PLAYBACK_STATE = 0x05;
const OP_PLAYBACK_CONTROL = 0x03;
const SERVER_HEADER_BYTES = 1 + 4 + 8;
const CLIENT_HEADER_BYTES = 1 + 4;
const PLAYBACK_STATE_BYTES = 1 + 1 + 8 + 4 + 1 + 4;  // without the request id
export const PLAYBACK_STATUS = ['playing', 'paused', 'buffering', 'ended'];

const decoder = new TextDecoder();
const encoder = new TextEncoder();

// A binary server frame: {subscriptionId, timestampNs, payload} for message data, {timeNs} for a
// Time, {playbackState: {status, currentTimeNs, speed, didSeek, requestId}} for a PlaybackState
// (status one of PLAYBACK_STATUS), or null for an opcode this client does not use (service
// responses, ...). Throws on a malformed frame.
export function parseServerBinary(buffer) {
  const bytes = buffer instanceof ArrayBuffer ? new Uint8Array(buffer) : buffer;
  if (bytes.byteLength < 1) throw new Error('empty binary frame');
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const opcode = view.getUint8(0);
  if (opcode === OP_TIME) {
    if (bytes.byteLength !== 9) throw new Error(`time frame of ${bytes.byteLength} bytes, not 9`);
    return { timeNs: view.getBigUint64(1, true) };
  }
  if (opcode === OP_PLAYBACK_STATE) return { playbackState: parsePlaybackState(bytes, view) };
  if (opcode !== OP_MESSAGE_DATA) return null;
  if (bytes.byteLength < SERVER_HEADER_BYTES) {
    throw new Error(`message data frame of ${bytes.byteLength} bytes, shorter than its header`);
  }
  const subscriptionId = view.getUint32(1, true);
  const timestampNs = view.getBigUint64(5, true);
  const text = decoder.decode(bytes.subarray(SERVER_HEADER_BYTES));
  return { subscriptionId, timestampNs, payload: JSON.parse(text) };
}

function parsePlaybackState(bytes, view) {
  const length = bytes.byteLength >= PLAYBACK_STATE_BYTES ? view.getUint32(15, true) : -1;
  if (bytes.byteLength !== PLAYBACK_STATE_BYTES + length) {
    throw new Error(`playback state frame of ${bytes.byteLength} bytes does not match its layout`);
  }
  const status = PLAYBACK_STATUS[view.getUint8(1)];
  if (status === undefined) throw new Error(`playback state with unknown status ${view.getUint8(1)}`);
  return {
    status,
    currentTimeNs: view.getBigUint64(2, true),
    speed: view.getFloat32(10, true),
    didSeek: view.getUint8(14) !== 0,
    requestId: decoder.decode(bytes.subarray(PLAYBACK_STATE_BYTES)),
  };
}

// A PlaybackControlRequest: 0x03, command (0 play, 1 pause), speed (float32 LE), had_seek,
// seek time (uint64 LE ns), request id (uint32 LE length, UTF-8).
export function encodePlaybackControl({ play, speed, seekNs = null, requestId }) {
  const id = encoder.encode(requestId);
  const bytes = new Uint8Array(1 + 1 + 4 + 1 + 8 + 4 + id.byteLength);
  const view = new DataView(bytes.buffer);
  view.setUint8(0, OP_PLAYBACK_CONTROL);
  view.setUint8(1, play ? 0 : 1);
  view.setFloat32(2, speed, true);
  view.setUint8(6, seekNs === null ? 0 : 1);
  view.setBigUint64(7, seekNs ?? 0n, true);
  view.setUint32(15, id.byteLength, true);
  bytes.set(id, 19);
  return bytes;
}

// A binary client frame: 0x01, uint32 LE channel id, the JSON payload.
export function encodeClientMessage(channelId, payload) {
  const json = encoder.encode(JSON.stringify(payload));
  const bytes = new Uint8Array(CLIENT_HEADER_BYTES + json.byteLength);
  const view = new DataView(bytes.buffer);
  view.setUint8(0, OP_MESSAGE_DATA);
  view.setUint32(1, channelId, true);
  bytes.set(json, CLIENT_HEADER_BYTES);
  return bytes;
}

// foxglove.NumericType → [byte size, DataView getter]
const NUMERIC_TYPES = {
  1: [1, 'getUint8'], 2: [1, 'getInt8'], 3: [2, 'getUint16'], 4: [2, 'getInt16'],
  5: [4, 'getUint32'], 6: [4, 'getInt32'], 7: [4, 'getFloat32'], 8: [8, 'getFloat64'],
};
const NUMERIC_TYPE_NAMES = {
  UINT8: 1, INT8: 2, UINT16: 3, INT16: 4, UINT32: 5, INT32: 6, FLOAT32: 7, FLOAT64: 8,
};

function base64Bytes(text) {
  if (Uint8Array.fromBase64) return Uint8Array.fromBase64(text);  // Chromium 140, Firefox 133
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; ++i) bytes[i] = binary.charCodeAt(i);
  return bytes;
}

// A little-endian typed array (Float32Array or Uint32Array) of `count` elements from base64 text,
// viewed in place: typed arrays use the host's byte order, and every browser's is little-endian
// (checked once). Throws, naming `what`, when the length does not match.
const LITTLE_ENDIAN_HOST = new Uint8Array(Uint16Array.of(1).buffer)[0] === 1;
function littleEndianArray(text, ArrayType, count, what) {
  if (!LITTLE_ENDIAN_HOST) throw new Error(`${what}: this page reads little-endian typed arrays on a big-endian host`);
  const bytes = base64Bytes(text ?? '');
  const size = ArrayType.BYTES_PER_ELEMENT;
  if (bytes.byteLength !== size * count) {
    throw new Error(`${what}: ${bytes.byteLength} bytes, expected ${count} × ${size}`);
  }
  return new ArrayType(bytes.buffer, bytes.byteOffset, count);  // base64Bytes' arrays start at offset 0
}

// A stealthcov.Mesh (/model): {positions: Float32Array (x y z per vertex), colors: Uint8Array
// (r g b per vertex, sRGB) or null, indices: Uint32Array (three per triangle)}. Throws when the
// arrays do not match the counts, a position is not finite or an index names a missing vertex.
export function decodeMesh(message) {
  const vertices = message.vertex_count, triangles = message.triangle_count;
  if (!(Number.isInteger(vertices) && vertices >= 0 && Number.isInteger(triangles) && triangles >= 0)) {
    throw new Error(`mesh vertex_count=${vertices} triangle_count=${triangles} are not counts`);
  }
  const positions = littleEndianArray(message.positions, Float32Array, 3 * vertices, 'mesh positions');
  if (!positions.every(Number.isFinite)) throw new Error('mesh positions hold a value that is not finite');
  const indices = littleEndianArray(message.indices, Uint32Array, 3 * triangles, 'mesh indices');
  const outside = indices.find((i) => i >= vertices);
  if (outside !== undefined) throw new Error(`mesh index ${outside} is outside the ${vertices} vertices`);
  const colors = message.colors ? base64Bytes(message.colors) : null;
  if (colors && colors.byteLength !== 3 * vertices) {
    throw new Error(`mesh colors: ${colors.byteLength} bytes, expected 3 per vertex of ${vertices}`);
  }
  return { positions, colors, indices };
}

// One field of a foxglove.Grid: {columns, rows, values: Float32Array (row-major, row 0 at the
// grid's origin)}. Throws when the field is missing or the grid is inconsistent.
export function decodeGridField(grid, name) {
  const field = (grid.fields ?? []).find((f) => f.name === name);
  if (!field) throw new Error(`grid has no field "${name}"`);
  const typeId = typeof field.type === 'string' ? NUMERIC_TYPE_NAMES[field.type] : field.type;
  const type = NUMERIC_TYPES[typeId];
  if (!type) throw new Error(`grid field "${name}" has unsupported type ${field.type}`);
  const [size, getter] = type;
  const bytes = typeof grid.data === 'string' ? base64Bytes(grid.data) : Uint8Array.from(grid.data ?? []);
  const columns = grid.column_count;
  const cellStride = grid.cell_stride;
  const rowStride = grid.row_stride;
  if (!(columns > 0 && cellStride > 0 && rowStride >= columns * cellStride)) {
    throw new Error(`grid layout column_count=${columns} cell_stride=${cellStride} row_stride=${rowStride}`);
  }
  const rows = Math.floor(bytes.byteLength / rowStride);
  if (rows * rowStride !== bytes.byteLength) {
    throw new Error(`grid data of ${bytes.byteLength} bytes is not whole rows of ${rowStride}`);
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const values = new Float32Array(rows * columns);
  for (let r = 0; r < rows; ++r) {
    for (let c = 0; c < columns; ++c) {
      values[r * columns + c] = view[getter](r * rowStride + c * cellStride + field.offset, true);
    }
  }
  return { columns, rows, values };
}

// The connection: opens the socket, subscribes to TOPICS as the server advertises them, advertises
// our client channels (to a server with clientPublish: a live mission), and hands each message to
// `handlers[topic](payload, timestampNs)`. `events` receives connection changes, serverInfo,
// status messages, protocol errors and, from a replay (playbackControl), playback states and times.
export class FoxgloveClient {
  constructor(url, { handlers = {}, events = {}, WebSocketImpl = globalThis.WebSocket } = {}) {
    this.url = url;
    this.handlers = handlers;
    this.events = events;
    this.WebSocketImpl = WebSocketImpl;
    this.socket = null;
    this.connected = false;
    this.serverInfo = null;
    this.channelsByTopic = new Map();   // topic → advertised channel
    this.subscriptions = new Map();     // subscription id → topic
    this.nextSubscriptionId = 1;
    this.errors = 0;
    this.retryMs = 500;
    this.closedByUs = false;
    this.nextRequestId = 1;
  }

  // The server plays a recording back (a replay) rather than a live mission.
  get playback() {
    return (this.serverInfo?.capabilities ?? []).includes('playbackControl');
  }

  connect() {
    this.closedByUs = false;
    const socket = new this.WebSocketImpl(this.url, SUBPROTOCOLS);
    socket.binaryType = 'arraybuffer';
    socket.onopen = () => {
      this.retryMs = 500;
      this.connected = true;
      this.events.connection?.(true, socket.protocol);
    };
    socket.onclose = (event) => {
      const wasConnected = this.connected;
      this.connected = false;
      this.channelsByTopic.clear();
      this.subscriptions.clear();
      this.events.connection?.(false, wasConnected ? `closed (${event.code})` : 'no connection');
      if (!this.closedByUs) {
        setTimeout(() => this.connect(), this.retryMs);
        this.retryMs = Math.min(this.retryMs * 2, 5000);
      }
    };
    socket.onmessage = (event) => {
      try {
        if (typeof event.data === 'string') this.onText(JSON.parse(event.data));
        else this.onBinary(event.data);
      } catch (error) {
        this.reportError(error);
      }
    };
    this.socket = socket;
  }

  close() {
    this.closedByUs = true;
    this.socket?.close();
  }

  // Publishes a JSON payload on one of our client channels; false when not connected.
  publish(channel, payload) {
    if (!this.connected || this.socket.readyState !== 1) return false;
    this.socket.send(encodeClientMessage(channel.id, payload));
    return true;
  }

  // Asks a replay to play or pause at `speed`, after a seek to `seekNs` (BigInt ns) when given;
  // false when not connected to one.
  controlPlayback({ play, speed, seekNs = null }) {
    if (!this.connected || this.socket.readyState !== 1 || !this.playback) return false;
    this.socket.send(encodePlaybackControl({ play, speed, seekNs, requestId: `web-${this.nextRequestId++}` }));
    return true;
  }

  onText(message) {
    switch (message.op) {
      case 'serverInfo': {
        this.serverInfo = message;
        const capabilities = message.capabilities ?? [];
        if (capabilities.includes('clientPublish')) {
          this.socket.send(JSON.stringify({ op: 'advertise', channels: [COMMAND_CHANNEL, CONTROL_CHANNEL] }));
        } else if (!this.playback) {
          this.reportError(new Error(`server ${message.name} does not accept client messages (no clientPublish)`));
        }
        this.events.serverInfo?.(message);
        break;
      }
      case 'advertise':
        this.onAdvertise(message.channels ?? []);
        break;
      case 'unadvertise':
        this.onUnadvertise(message.channelIds ?? []);
        break;
      case 'status':
        this.events.status?.(message);
        break;
      default:
        break;  // removeStatus, time, parameter and service messages: not used here
    }
  }

  onAdvertise(channels) {
    const subscriptions = [];
    for (const channel of channels) {
      if (!TOPICS.includes(channel.topic)) continue;
      if (channel.encoding !== undefined && channel.encoding !== 'json') {
        this.reportError(new Error(`topic ${channel.topic} has encoding ${channel.encoding}, not json`));
        continue;
      }
      const previous = this.channelsByTopic.get(channel.topic);
      if (previous?.id === channel.id) continue;
      this.channelsByTopic.set(channel.topic, channel);
      const id = this.nextSubscriptionId++;
      this.subscriptions.set(id, channel.topic);
      subscriptions.push({ id, channelId: channel.id });
    }
    if (subscriptions.length > 0) this.socket.send(JSON.stringify({ op: 'subscribe', subscriptions }));
  }

  onUnadvertise(channelIds) {
    for (const [topic, channel] of this.channelsByTopic) {
      if (!channelIds.includes(channel.id)) continue;
      this.channelsByTopic.delete(topic);
      for (const [id, subscribed] of this.subscriptions) if (subscribed === topic) this.subscriptions.delete(id);
    }
  }

  onBinary(data) {
    const message = parseServerBinary(data);
    if (message === null) return;
    if (message.timeNs !== undefined) {
      this.events.time?.(message.timeNs);
      return;
    }
    if (message.playbackState) {
      this.events.playbackState?.(message.playbackState);
      return;
    }
    const topic = this.subscriptions.get(message.subscriptionId);
    if (topic === undefined) return;  // unsubscribed meanwhile, or not ours
    this.handlers[topic]?.(message.payload, message.timestampNs);
  }

  reportError(error) {
    this.errors += 1;
    this.events.error?.(error);
  }
}
