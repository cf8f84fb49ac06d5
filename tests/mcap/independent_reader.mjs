// Reads the files of mcap_write_sample, and the recording.mcap of a real `stealthcov run`, with
// Foxglove's own MCAP library (@mcap/core): the indexed reader (footer, summary, chunk and message
// indexes) and the stream reader (every record, CRCs).
// Usage: node --test independent_reader.mjs, with MCAP_WRITE_SAMPLE=path/to/mcap_write_sample,
// STEALTHCOV_BINARY=path/to/stealthcov and STEALTHCOV_SOURCE_DIR=the source tree.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { McapIndexedReader, McapStreamReader } from '@mcap/core';
import { loadDecompressHandlers } from '@mcap/support';
import validator from 'gltf-validator';

const writer = process.env.MCAP_WRITE_SAMPLE;
assert.ok(writer, 'set MCAP_WRITE_SAMPLE to the mcap_write_sample program');
const dir = mkdtempSync(join(tmpdir(), 'stealthcov-mcap-'));
const written = JSON.parse(execFileSync(writer, [dir]).toString());
const decompressHandlers = await loadDecompressHandlers();

function readable(bytes) {
  return {
    size: async () => BigInt(bytes.byteLength),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
}

async function readIndexed(name) {
  const bytes = new Uint8Array(readFileSync(join(dir, name)));
  return readIndexedBytes(bytes);
}

async function readIndexedBytes(bytes) {
  const reader = await McapIndexedReader.Initialize({ readable: readable(bytes), decompressHandlers });
  const messages = [];
  for await (const message of reader.readMessages({ validateCrcs: true })) messages.push(message);
  return { reader, messages };
}

function expectSampleMessage(message, topicOf) {
  const body = JSON.parse(new TextDecoder().decode(message.data));
  const k = body.k;
  assert.equal(body.channel, k % 3);
  assert.equal(topicOf(message.channelId), ['/state', '/scene', '/operator/command'][k % 3]);
  assert.equal(message.logTime, BigInt(k) * 1000000n);
  assert.equal(message.publishTime, message.logTime);
  return k;
}

test('the indexed reader finds every message through the summary, in time order', async () => {
  const { reader, messages } = await readIndexed('sample.mcap');
  assert.equal(reader.header.library, 'stealthcov');
  assert.equal(reader.statistics.messageCount, BigInt(written.sample_messages));
  assert.equal(reader.statistics.channelCount, 3);
  assert.equal(reader.statistics.chunkCount, reader.chunkIndexes.length);
  assert.ok(reader.chunkIndexes.length > 5);
  assert.equal(reader.schemasById.get(1).name, 'stealthcov.State');
  assert.equal(reader.channelsById.get(1).metadata.get('rate'), '20');
  assert.equal(messages.length, written.sample_messages);
  const topicOf = (id) => reader.channelsById.get(id).topic;
  messages.forEach((message, i) => assert.equal(expectSampleMessage(message, topicOf), i));
  const scene = [];
  for await (const m of reader.readMessages({ topics: ['/scene'], startTime: 100000000n, endTime: 200000000n })) {
    scene.push(m);
  }
  assert.deepEqual(scene.map((m) => Number(m.logTime / 1000000n)), Array.from({ length: 101 }, (_, i) => 100 + i).filter((k) => k % 3 === 1));
});

test('the stream reader parses every record with CRCs checked and reaches the end', () => {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(new Uint8Array(readFileSync(join(dir, 'sample.mcap'))));
  const counts = {};
  for (let record; (record = reader.nextRecord()); ) counts[record.type] = (counts[record.type] ?? 0) + 1;
  assert.ok(reader.done());
  assert.equal(counts.Message, written.sample_messages);
  assert.equal(counts.DataEnd, 1);
  assert.equal(counts.Footer, 1);
});

test('a cut file, recovered, is a finished file with the messages of its complete chunks', async () => {
  assert.ok(written.recovered_messages > 0 && written.recovered_messages < written.sample_messages);
  const { reader, messages } = await readIndexed('recovered.mcap');
  assert.equal(messages.length, written.recovered_messages);
  const topicOf = (id) => reader.channelsById.get(id).topic;
  messages.forEach((message, i) => assert.equal(expectSampleMessage(message, topicOf), i));
});

test('the recording of a real run holds a /state per step of timeseries.csv, in time order', async () => {
  const binary = process.env.STEALTHCOV_BINARY;
  const source = process.env.STEALTHCOV_SOURCE_DIR;
  assert.ok(binary && source, 'set STEALTHCOV_BINARY and STEALTHCOV_SOURCE_DIR');
  const out = join(dir, 'run');
  // 4 s of E-circle at dt 0.05, one variant: 80 steps, every second one in the time series.
  execFileSync(binary, ['run', join(source, 'configs/paper_circle.yaml'), '--out', out,
    '--set', 'scenario.duration=4', '--set', 'scenario.variants=[paper]', '--set', 'output.record_every=2']);
  const rows = readFileSync(join(out, 'timeseries.csv'), 'utf8').trim().split('\n').slice(1);
  assert.equal(rows.length, 40);
  const { reader, messages } = await readIndexedBytes(new Uint8Array(readFileSync(join(out, 'recording.mcap'))));
  const topics = [...reader.channelsById.values()].map((c) => c.topic).sort();
  assert.deepEqual(topics, ['/importance', '/model', '/model/scene', '/scene', '/state']);
  for (const channel of reader.channelsById.values()) {
    assert.equal(channel.messageEncoding, 'json');
    const schema = reader.schemasById.get(channel.schemaId);
    assert.equal(schema.encoding, 'jsonschema');
    JSON.parse(new TextDecoder().decode(schema.data));
  }
  assert.equal(reader.schemasById.get(1).name, 'stealthcov.State');
  const byTopic = {};
  for (const message of messages) {
    const topic = reader.channelsById.get(message.channelId).topic;
    (byTopic[topic] ??= []).push({ logTime: message.logTime, body: JSON.parse(new TextDecoder().decode(message.data)) });
    assert.equal(message.publishTime, message.logTime);
  }
  for (const [topic, list] of Object.entries(byTopic)) {
    for (let k = 1; k < list.length; ++k) assert.ok(list[k].logTime >= list[k - 1].logTime, `${topic} goes back in time`);
  }
  assert.equal(byTopic['/state'].length, rows.length * 2);
  assert.equal(reader.statistics.channelMessageCounts.get(1), BigInt(rows.length * 2));
  byTopic['/state'].forEach(({ logTime, body }, k) => {
    assert.equal(logTime, BigInt(Math.round((k + 1) * 0.05 * 1e9)));
    assert.equal(body.stealth_mode, 'paper');
  });
  // The recording's state after step 2k is the time series' row 2k's J.
  const header = readFileSync(join(out, 'timeseries.csv'), 'utf8').split('\n')[0].split(',');
  const J = header.indexOf('J');
  rows.forEach((row, k) => {
    const expected = Number(row.split(',')[J]);
    assert.ok(Math.abs(byTopic['/state'][2 * k].body.J - expected) <= 1e-6 * Math.abs(expected), `row ${k}`);
  });
  assert.equal(byTopic['/scene'].length, 1 + 80 / 2);
  assert.equal(byTopic['/importance'].length, 1 + 4);
  assert.equal(byTopic['/model'], undefined);
});

test('the recording of a room run holds its models, each /model/scene a valid glTF binary', async () => {
  const out = join(dir, 'room');
  // live_small evaluates its reconstruction every 10 s.
  execFileSync(process.env.STEALTHCOV_BINARY, ['run', join(process.env.STEALTHCOV_SOURCE_DIR, 'configs/live_small.yaml'),
    '--out', out, '--set', 'scenario.duration=10']);
  const { reader, messages } = await readIndexedBytes(new Uint8Array(readFileSync(join(out, 'recording.mcap'))));
  const decoded = (topic) => messages
    .filter((m) => reader.channelsById.get(m.channelId).topic === topic)
    .map((m) => ({ logTime: m.logTime, body: JSON.parse(new TextDecoder().decode(m.data)) }));
  const models = decoded('/model');
  const scenes = decoded('/model/scene');
  assert.ok(models.length >= 1);
  assert.equal(scenes.length, models.length);
  for (let k = 0; k < models.length; ++k) {
    assert.equal(scenes[k].logTime, models[k].logTime);
    const primitive = scenes[k].body.entities[0].models[0];
    assert.equal(primitive.media_type, 'model/gltf-binary');
    const glb = new Uint8Array(Buffer.from(primitive.data, 'base64'));
    // Khronos' own glTF validator: no errors, and the counts of the mesh it carries.
    const report = await validator.validateBytes(glb);
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
    assert.equal(report.info.totalVertexCount, models[k].body.vertex_count);
    assert.equal(report.info.totalTriangleCount, models[k].body.triangle_count);
  }
  rmSync(dir, { recursive: true, force: true });
});
