// Read MCAP files the way the Foxglove / Lichtblick apps do for ROS 2 bags: @mcap/core's indexed
// reader (zstd/lz4 chunk decompression, CRCs checked), then for each `cdr` channel with a `ros2msg`
// schema `parse(schemaText, {ros2: true})` (@foxglove/rosmsg) and `MessageReader`
// (@foxglove/rosmsg2-serialization) -- the app's parseChannel. Every message is decoded.
//
// usage: node read_bag.js FILE.mcap...   prints one JSON document on stdout:
//   {files: [...], topics: {name: {schema, count, stamps_ns: [str], fields: [...], widths: [...]}}}
// stamps_ns: header.stamp (or Clock.clock) of each message in log-time order, as decimal ns strings.
// Exits 1 with a one-line error on the first channel or message that does not decode.
"use strict";
const fs = require("node:fs/promises");
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const fzstd = require("fzstd");
const lz4js = require("lz4js");

const decompressHandlers = {
  zstd: (data, size) => fzstd.decompress(data, new Uint8Array(Number(size))),
  lz4: (data, size) => Uint8Array.from(lz4js.decompress(data, Number(size))),
};

function stampNs(t) {
  return (BigInt(t.sec) * 1000000000n + BigInt(t.nanosec)).toString();
}

async function readFile(path, topics) {
  const handle = await fs.open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle), decompressHandlers,
    });
    const readers = new Map();
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (channel.messageEncoding !== "cdr" || !schema || schema.encoding !== "ros2msg") {
        throw new Error(`${path}: channel ${channel.topic}: not cdr + ros2msg ` +
          `(${channel.messageEncoding} + ${schema && schema.encoding})`);
      }
      const text = new TextDecoder().decode(schema.data);
      let definitions;
      try {
        definitions = parse(text, { ros2: true });
        readers.set(id, new MessageReader(definitions));
      } catch (err) {
        throw new Error(`${path}: channel ${channel.topic} (${schema.name}): ${err.message}`);
      }
      if (!topics[channel.topic]) {
        topics[channel.topic] = { schema: schema.name, count: 0, stamps_ns: [], fields: null, widths: [] };
      }
    }
    for await (const msg of reader.readMessages()) {
      const channel = reader.channelsById.get(msg.channelId);
      const entry = topics[channel.topic];
      let decoded;
      try {
        decoded = readers.get(msg.channelId).readMessage(msg.data);
      } catch (err) {
        throw new Error(`${path}: ${channel.topic} message at ${msg.logTime}: ${err.message}`);
      }
      entry.count += 1;
      if (decoded.header && decoded.header.stamp) entry.stamps_ns.push(stampNs(decoded.header.stamp));
      else if (decoded.clock) entry.stamps_ns.push(stampNs(decoded.clock));
      if (entry.schema === "sensor_msgs/msg/PointCloud2") {
        const fields = decoded.fields.map((f) => [f.name, f.offset, f.datatype, f.count]);
        if (entry.fields === null) entry.fields = fields;
        else if (JSON.stringify(fields) !== JSON.stringify(entry.fields)) {
          throw new Error(`${path}: ${channel.topic}: fields change between messages`);
        }
        if (decoded.data.length !== decoded.row_step * decoded.height) {
          throw new Error(`${path}: ${channel.topic}: data is ${decoded.data.length} bytes, ` +
            `row_step x height = ${decoded.row_step * decoded.height}`);
        }
        entry.widths.push(decoded.width);
      }
    }
  } finally {
    await handle.close();
  }
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) throw new Error("usage: node read_bag.js FILE.mcap...");
  const topics = {};
  for (const path of files) await readFile(path, topics);
  process.stdout.write(JSON.stringify({ files, topics }) + "\n");
}

main().catch((err) => {
  process.stderr.write(`read_bag.js: ${err.message.split("\n")[0]}\n`);
  process.exit(1);
});
