// Command latency of a running `stealthcov serve`: takes control, sends single commands
// v = (±0.3, 0, 0) about gap-ms apart, and times each from its sending to the first /state frame whose
// virtual drone moved that way. Prints every latency and their median, min and max (ms).
//   node --experimental-websocket bench/live/command_latency.mjs [--url ws://127.0.0.1:8080/ws] [--count 30] [--gap-ms 800]
import { CONTROL_CHANNEL, COMMAND_CHANNEL, FoxgloveClient } from '../../web/js/protocol.js';

const options = { url: 'ws://127.0.0.1:8080/ws', count: '30', 'gap-ms': '800' };
const argv = process.argv.slice(2);
for (let i = 0; i + 1 < argv.length; i += 2) options[argv[i].replace(/^--/, '')] = argv[i + 1];
const count = Number(options.count), gapMs = Number(options['gap-ms']);
const clientId = `latency-${process.pid}`;
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

let latest = null;       // the last /state payload
let waiting = null;      // {from, sign, sentAt, resolve} while a command's effect is awaited
const client = new FoxgloveClient(options.url, {
  handlers: {
    '/state': (state) => {
      latest = state;
      if (!waiting) return;
      const moved = state.virtual.position[0] - waiting.from;
      if (waiting.sign * moved > 1e-9) waiting.resolve(performance.now() - waiting.sentAt);
    },
  },
  events: { status: (message) => { if (message.level >= 2) console.error(`server: ${message.message}`); } },
});
client.connect();
for (let tries = 0; !latest; ++tries) {
  if (tries > 100) throw new Error(`no /state from ${options.url}: is \`stealthcov serve\` running there?`);
  await sleep(100);
}
client.publish(CONTROL_CHANNEL, { action: 'take', client: clientId });
await sleep(300);

const latencies = [];
for (let k = 0; k < count; ++k) {
  // Longer than the deadman timeout, so each command starts from rest; the extra (17k mod 50) ms
  // spreads the commands evenly over the phase of the 50 ms paced steps.
  await sleep(gapMs + (17 * k) % 50);
  const sign = k % 2 === 0 ? 1 : -1;
  const effect = new Promise((resolve) => {
    waiting = { from: latest.virtual.position[0], sign, sentAt: performance.now(), resolve };
  });
  client.publish(COMMAND_CHANNEL, { seq: k + 1, client: clientId, v: [0.3 * sign, 0, 0], w: [0, 0] });
  const latency = await Promise.race([effect, sleep(2000).then(() => null)]);
  waiting = null;
  if (latency === null) console.error(`command ${k + 1}: no motion within 2 s`);
  else latencies.push(latency);
}
client.publish(CONTROL_CHANNEL, { action: 'release', client: clientId });
client.close();

latencies.sort((a, b) => a - b);
if (latencies.length === 0) throw new Error('no command moved the virtual drone');
const median = latencies[Math.floor((latencies.length - 1) / 2)];
console.log(`latencies_ms=${latencies.map((x) => x.toFixed(0)).join(',')}`);
console.log(`commands=${count} moved=${latencies.length} median_ms=${median.toFixed(0)} ` +
            `min_ms=${latencies[0].toFixed(0)} max_ms=${latencies[latencies.length - 1].toFixed(0)}`);
