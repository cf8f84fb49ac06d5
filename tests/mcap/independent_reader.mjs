// Reads the files of mcap_write_sample with Foxglove's own MCAP library (@mcap/core): the indexed
// reader (footer, summary, chunk and message indexes) and the stream reader (every record, CRCs).
// Usage: node --test independent_reader.mjs, with MCAP_WRITE_SAMPLE=path/to/mcap_write_sample.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { McapIndexedReader, McapStreamReader } from '@mcap/core';
import { loadDecompressHandlers } from '@mcap/support';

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
  rmSync(dir, { recursive: true, force: true });
});
