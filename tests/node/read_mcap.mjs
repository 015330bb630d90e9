// Read MCAP files with Foxglove's TypeScript reader (@mcap/core), as Foxglove Studio does.
//
//   node tests/node/read_mcap.mjs FILE...   ->  one JSON line per file on stdout
//
// Per file: the streaming reader always (record by record, CRCs validated; a file cut short
// by a crash ends without its footer: "complete": false), and the indexed reader when the
// file has a summary (chunk indexes through the footer). For each: message count per topic,
// schema name per topic, message encoding, and how many JSON payloads failed to parse.
// tests/test_mcap_foxglove.py compares these with the Python side.
import { open } from "node:fs/promises";
import { readFileSync } from "node:fs";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";

const decompressHandlers = {
  zstd: (buffer, size) => decompress(buffer, new Uint8Array(Number(size))),
};
const decoder = new TextDecoder("utf-8", { fatal: true });

function tally(out, channel, schema, data) {
  const t = (out.topics[channel.topic] ??= {
    count: 0, schema: schema ? schema.name : "", encoding: channel.messageEncoding, bad_json: 0,
  });
  t.count += 1;
  if (channel.messageEncoding === "json") {
    try {
      JSON.parse(decoder.decode(data));
    } catch {
      t.bad_json += 1;
      out.bad_json += 1;
    }
  }
}

function streaming(bytes) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  const out = { topics: {}, bad_json: 0, metadata: [], complete: false, error: null };
  const schemas = new Map();
  const channels = new Map();
  try {
    for (let rec; (rec = reader.nextRecord()) !== undefined;) {
      if (rec.type === "Schema") schemas.set(rec.id, rec);
      else if (rec.type === "Channel") channels.set(rec.id, rec);
      else if (rec.type === "Metadata") out.metadata.push(rec.name);
      else if (rec.type === "Message") {
        const ch = channels.get(rec.channelId);
        tally(out, ch, schemas.get(ch.schemaId), rec.data);
      }
    }
    out.complete = reader.done();
  } catch (e) {
    out.error = String(e && e.message ? e.message : e);
  }
  out.bytes_unread = reader.bytesRemaining();
  return out;
}

async function indexed(path) {
  const fh = await open(path, "r");
  try {
    const readable = {
      size: async () => BigInt((await fh.stat()).size),
      read: async (offset, size) => {
        const buf = new Uint8Array(Number(size));
        await fh.read(buf, 0, Number(size), Number(offset));
        return buf;
      },
    };
    let reader;
    try {
      reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    } catch (e) {
      return { available: false, reason: String(e && e.message ? e.message : e) };
    }
    const out = { available: true, topics: {}, bad_json: 0, chunks: reader.chunkIndexes.length,
                  statistics_messages: reader.statistics ? Number(reader.statistics.messageCount) : null };
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      const ch = reader.channelsById.get(msg.channelId);
      tally(out, ch, reader.schemasById.get(ch.schemaId), msg.data);
    }
    return out;
  } finally {
    await fh.close();
  }
}

for (const path of process.argv.slice(2)) {
  const bytes = new Uint8Array(readFileSync(path));
  const result = { path, size: bytes.length, streaming: streaming(bytes), indexed: await indexed(path) };
  process.stdout.write(JSON.stringify(result) + "\n");
}
