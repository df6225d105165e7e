// Reads a `reflex run --record FILE.mcap` recording as Foxglove does and checks that Foxglove can
// use every message without configuration:
// - the file is read by Foxglove's own MCAP library (@mcap/core): the stream reader walks every
//   record (magic, CRCs, chunk layout), the indexed reader reads the summary and the messages
//   through the chunk and message indexes;
// - every channel is JSON under a `jsonschema` schema, and every message validates against
//   Foxglove's published JSON schema of its type (@foxglove/schemas) and against the schema the
//   file itself carries;
// - what Foxglove's panels then need: point and image buffers whose sizes match their layout,
//   frame ids that /tf connects to the world, log times that never go back on a channel.
//
// Usage: node check_mcap.mjs FILE.mcap [--min-messages N]
// Prints one line per topic and "ok"; exits 1 with the first problems otherwise.
import { readFileSync } from "node:fs";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { createRequire } from "node:module";
// The package is CommonJS without an exports map: required by its file name.
const foxglove = createRequire(import.meta.url)("@foxglove/schemas/jsonschema.js");
import Ajv from "ajv";

const args = process.argv.slice(2);
if (args.length < 1) {
  console.error("usage: node check_mcap.mjs FILE.mcap [--min-messages N]");
  process.exit(2);
}
const path = args[0];
const minIdx = args.indexOf("--min-messages");
const minMessages = minIdx >= 0 ? Number(args[minIdx + 1]) : 1;

const problems = [];
const problem = (what) => {
  if (problems.length < 20) problems.push(what);
};

const bytes = readFileSync(path);

// 1. Every record, in file order, through the stream reader (it checks CRCs as it goes).
const stream = new McapStreamReader({ validateCrcs: true });
stream.append(bytes);
const streamCounts = {};
try {
  for (let record; (record = stream.nextRecord()); ) {
    streamCounts[record.type] = (streamCounts[record.type] ?? 0) + 1;
  }
} catch (e) {
  console.error(`problem: ${path}: Foxglove's stream reader refuses the file: ${e.message}`);
  process.exit(1);
}
if (!stream.done()) problem("the stream reader did not reach the footer: the file is truncated");

// 2. The summary and the messages, through the indexes, as Foxglove opens a local file.
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
};
const reader = await McapIndexedReader.Initialize({ readable });

const ajv = new Ajv({ strict: false, allErrors: false });
const officialBySchema = new Map();
const embeddedBySchema = new Map();
for (const [id, schema] of reader.schemasById) {
  if (schema.encoding !== "jsonschema") {
    problem(`schema ${schema.name}: encoding ${schema.encoding}, not jsonschema`);
    continue;
  }
  const text = new TextDecoder().decode(schema.data);
  try {
    embeddedBySchema.set(id, ajv.compile(JSON.parse(text)));
  } catch (e) {
    problem(`schema ${schema.name}: the schema in the file does not compile: ${e.message}`);
  }
  if (schema.name.startsWith("foxglove.")) {
    const official = foxglove[schema.name.slice("foxglove.".length)];
    if (!official) problem(`schema ${schema.name}: not one of Foxglove's schemas`);
    else officialBySchema.set(id, ajv.compile(official));
  }
}

const decode64 = (s) => Buffer.from(s, "base64");
const frames = new Set(["world"]);
const framesUsed = new Map();
const perTopic = new Map();
const lastTime = new Map();
let total = 0;
for await (const message of reader.readMessages()) {
  total += 1;
  const channel = reader.channelsById.get(message.channelId);
  const topic = channel.topic;
  const schema = reader.schemasById.get(channel.schemaId);
  perTopic.set(topic, (perTopic.get(topic) ?? 0) + 1);
  if (channel.messageEncoding !== "json") {
    problem(`${topic}: message encoding ${channel.messageEncoding}, not json`);
    continue;
  }
  const previous = lastTime.get(topic);
  if (previous !== undefined && message.logTime < previous) {
    problem(`${topic}: log time ${message.logTime} before ${previous}`);
  }
  lastTime.set(topic, message.logTime);
  let value;
  try {
    value = JSON.parse(new TextDecoder().decode(message.data));
  } catch (e) {
    problem(`${topic} at ${message.logTime}: not JSON: ${e.message}`);
    continue;
  }
  for (const [which, validators] of [
    ["Foxglove's schema", officialBySchema],
    ["the file's schema", embeddedBySchema],
  ]) {
    const validate = validators.get(channel.schemaId);
    if (validate && !validate(value)) {
      const e = validate.errors[0];
      problem(`${topic} at ${message.logTime}: ${which} ${schema.name}: ${e.instancePath} ${e.message}`);
    }
  }
  switch (schema.name) {
    case "foxglove.FrameTransforms":
      for (const t of value.transforms ?? []) frames.add(t.child_frame_id);
      break;
    case "foxglove.SceneUpdate":
      for (const e of value.entities ?? []) framesUsed.set(e.frame_id, topic);
      break;
    case "foxglove.PointCloud": {
      framesUsed.set(value.frame_id, topic);
      const data = decode64(value.data);
      const size = { 1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 8: 8 };
      for (const f of value.fields) {
        if (f.offset + (size[f.type] ?? 0) > value.point_stride) {
          problem(`${topic}: field ${f.name} ends past the point stride ${value.point_stride}`);
        }
      }
      if (value.point_stride === 0 || data.length % value.point_stride !== 0) {
        problem(`${topic}: ${data.length} bytes is not a whole number of ${value.point_stride}-byte points`);
      }
      for (const axis of ["x", "y", "z"]) {
        if (!value.fields.some((f) => f.name === axis)) problem(`${topic}: no ${axis} field`);
      }
      break;
    }
    case "foxglove.RawImage": {
      framesUsed.set(value.frame_id, topic);
      const data = decode64(value.data);
      const bpp = { "16UC1": 2, "32FC1": 4, mono8: 1, rgb8: 3, rgba8: 4 }[value.encoding];
      if (!bpp) problem(`${topic}: image encoding ${value.encoding} is not one Foxglove draws`);
      else if (value.step < value.width * bpp || data.length !== value.step * value.height) {
        problem(`${topic}: ${data.length} bytes for ${value.width} x ${value.height} ${value.encoding}, step ${value.step}`);
      }
      break;
    }
  }
}
for (const [frame, topic] of framesUsed) {
  if (!frames.has(frame)) problem(`${topic}: frame ${frame} is not connected to the world by /tf`);
}
const stats = reader.statistics;
if (!stats) problem("no statistics record in the summary");
else if (Number(stats.messageCount) !== total) {
  problem(`the summary counts ${stats.messageCount} messages, the indexes give ${total}`);
}
if (total < minMessages) problem(`${total} messages, fewer than ${minMessages}`);
if (streamCounts.Message !== total) {
  problem(`the stream holds ${streamCounts.Message} messages, the indexes ${total}`);
}

for (const [topic, n] of [...perTopic].sort()) console.log(`${topic}\t${n}`);
if (problems.length > 0) {
  for (const p of problems) console.error(`problem: ${p}`);
  process.exit(1);
}
console.log(`ok: ${total} messages on ${perTopic.size} topics, ${reader.schemasById.size} schemas, ${frames.size} frames`);
