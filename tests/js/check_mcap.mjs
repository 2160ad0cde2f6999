// Reads a heli MCAP recording with third-party readers and checks it.
//
//   node check_mcap.mjs FILE.mcap [CSV_DIR] [--stream] [--min-chunks N] [--min-messages N] [--covers T]
//
// Default (a complete file): @mcap/core's McapIndexedReader (footer, summary, statistics, chunk
// indexes, summary CRC) and, over the same bytes, McapStreamReader to the closing magic.
// --stream (a file whose writer may have been killed): McapStreamReader only; every complete chunk
// in the file (found by walking the top-level records) must be read, and at least --min-chunks.
// Either way every channel must have an omgidl schema and cdr messages, and every message is
// decoded with @foxglove/omgidl-serialization's MessageReader from its channel's schema; types with
// a `stamp` must have log_time = stamp in ns when the file's "heli" Metadata record says
// log_time "sim"; with "wall" (the default) log and publish times are wall-clock ns since 1970 of
// this decade, the publish time (the writer's send) at most 1 s after the log time (reception).
// The file must hold a config.yaml attachment, and each --attachment NAME; an attachment whose name
// is a file of CSV_DIR (config.yaml, scenario.yaml of heli sim) must hold that file's text when
// the MCAP file is in CSV_DIR (the same recording). With CSV_DIR (the CSV files of the same run), each
// channel's messages are compared with <topic without heli/>.csv: row counts equal (for a
// truncated file: no more messages than rows) and every column equal to 1e-12.
// --covers T (a recorder killed at T + 1 s): every loop topic in the file holds every sample k from
// its first up to one stamped at T s or later, each once.
// Prints a summary; exits 1 on any mismatch.
import fs from "node:fs";
import path from "node:path";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { parseIDL } from "@foxglove/omgidl-parser";
import { MessageReader } from "@foxglove/omgidl-serialization";

const args = process.argv.slice(2);
const flags = { stream: false, minChunks: 1, minMessages: 1, covers: undefined, attachments: ["config.yaml"] };
const positional = [];
for (let i = 0; i < args.length; ++i) {
  if (args[i] === "--stream") flags.stream = true;
  else if (args[i] === "--min-chunks") flags.minChunks = Number(args[++i]);
  else if (args[i] === "--min-messages") flags.minMessages = Number(args[++i]);
  else if (args[i] === "--covers") flags.covers = Number(args[++i]);
  else if (args[i] === "--attachment") flags.attachments.push(args[++i]);
  else positional.push(args[i]);
}
if (positional.length < 1) {
  console.error("usage: node check_mcap.mjs FILE.mcap [CSV_DIR] [--stream] [--min-chunks N] [--min-messages N]");
  process.exit(2);
}
const [file, csvDir] = positional;
const failures = [];
const fail = (msg) => failures.push(msg);

// The CSV files the recorder writes, one per topic.
const CSV_TOPICS = [
  "measurement", "state_estimate", "actuator_command", "controller_status", "plant_truth",
  "setpoint", "board_telemetry", "link_status",
];

const bytes = new Uint8Array(fs.readFileSync(file));

// Top-level records of the file, walked by hand: how many complete chunks it holds.
function completeChunks(b) {
  const view = new DataView(b.buffer, b.byteOffset, b.byteLength);
  let at = 8, chunks = 0;
  while (at + 9 <= b.length) {
    const op = b[at];
    const len = view.getBigUint64(at + 1, true);
    if (BigInt(at + 9) + len > BigInt(b.length)) break;
    if (op === 0x06) ++chunks;
    if (op === 0x02) break; // footer
    at += 9 + Number(len);
  }
  return chunks;
}

// A message reader per channel, from the channel's schema.
const readers = new Map();
function checkChannel(channel, schema) {
  if (!schema) return fail(`channel ${channel.id} (${channel.topic}): no schema`);
  if (schema.encoding !== "omgidl") fail(`channel ${channel.topic}: schema encoding ${schema.encoding}, expected omgidl`);
  if (channel.messageEncoding !== "cdr") fail(`channel ${channel.topic}: message encoding ${channel.messageEncoding}, expected cdr`);
  if (!channel.topic.startsWith("heli/")) fail(`channel ${channel.topic}: not a heli topic`);
  try {
    const defs = parseIDL(new TextDecoder().decode(schema.data));
    if (!defs.some((d) => d.name === schema.name)) fail(`channel ${channel.topic}: schema ${schema.name} not defined in its IDL`);
    readers.set(channel.id, new MessageReader(schema.name, defs));
  } catch (e) {
    fail(`channel ${channel.topic}: schema ${schema.name} does not parse: ${e.message}`);
  }
}

// How the file says its times are to be read, and what it has attached (written before any chunk,
// so a truncated file has them too).
let logTimeMode;
const attachmentNames = [];
function describeRecording(records) {
  for (const r of records) {
    if (r.type === "Metadata" && r.name === "heli") logTimeMode = r.metadata.get("log_time");
    if (r.type === "Attachment") {
      attachmentNames.push(r.name);
      const text = new TextDecoder().decode(r.data);
      if (r.name.endsWith(".yaml") && text.trim().length === 0) fail(`attachment ${r.name} is empty`);
      // The copy in the run folder the file was recorded in (heli sim writes config.yaml and
      // scenario.yaml there): the same text.
      const own = csvDir && path.resolve(path.dirname(file)) === path.resolve(csvDir);
      const copy = own ? path.join(csvDir, r.name) : "";
      if (copy && fs.existsSync(copy) && fs.readFileSync(copy, "utf8") !== text) fail(`attachment ${r.name} differs from ${copy}`);
    }
  }
  if (logTimeMode !== "sim" && logTimeMode !== "wall") fail(`no "heli" Metadata record with log_time sim or wall (${logTimeMode})`);
  for (const name of flags.attachments) if (!attachmentNames.includes(name)) fail(`no attachment ${name} (has: ${attachmentNames})`);
}
const WALL_MIN = 1577836800n * 1000000000n, WALL_MAX = 4102444800n * 1000000000n;  // 2020 .. 2100

// Decoded messages per channel id: [{sequence, logTime, value}].
const decoded = new Map();
function takeMessage(m, channelsById) {
  const channel = channelsById.get(m.channelId);
  if (!channel) return fail(`message on unknown channel ${m.channelId}`);
  const reader = readers.get(m.channelId);
  if (!reader) return;
  let value;
  try {
    value = reader.readMessage(m.data);
  } catch (e) {
    return fail(`${channel.topic}: message ${m.sequence} does not decode: ${e.message}`);
  }
  if (logTimeMode === "wall") {
    if (m.logTime < WALL_MIN || m.logTime > WALL_MAX) fail(`${channel.topic}: message ${m.sequence} log_time ${m.logTime} is no wall time`);
    if (m.publishTime < WALL_MIN || m.publishTime > m.logTime + 1000000000n)
      fail(`${channel.topic}: message ${m.sequence} publish_time ${m.publishTime} is not the writer's send time`);
  } else {
    if (typeof value.stamp === "number") {
      const ns = BigInt(Math.round(Math.max(0, value.stamp) * 1e9));
      const d = m.logTime > ns ? m.logTime - ns : ns - m.logTime;
      if (d > 1n) fail(`${channel.topic}: message ${m.sequence} log_time ${m.logTime} != stamp ${value.stamp} s`);
    }
    if (m.publishTime !== m.logTime) fail(`${channel.topic}: message ${m.sequence} publish_time != log_time`);
  }
  if (!decoded.has(m.channelId)) decoded.set(m.channelId, []);
  decoded.get(m.channelId).push({ sequence: m.sequence, logTime: m.logTime, value });
}

let channelsById;
let complete = false;
let chunkCount = 0;
let statistics;

// Stream reader over the whole file (both modes).
function streamRead() {
  const reader = new McapStreamReader({ includeChunks: true, validateCrcs: true });
  reader.append(bytes);
  const channels = new Map();
  const schemas = new Map();
  let chunks = 0;
  const records = [];
  try {
    for (let r; (r = reader.nextRecord()); ) {
      if (r.type === "Chunk") ++chunks;
      else if (r.type === "Schema") schemas.set(r.id, r);
      else if (r.type === "Channel") channels.set(r.id, r);
      records.push(r);
    }
  } catch (e) {
    fail(`McapStreamReader: ${e.message}`);
  }
  return { reader, channels, schemas, chunks, records, done: reader.done() };
}

describeRecording(streamRead().records);
if (flags.stream) {
  const s = streamRead();
  channelsById = s.channels;
  chunkCount = s.chunks;
  complete = s.done;
  for (const c of s.channels.values()) checkChannel(c, s.schemas.get(c.schemaId));
  for (const r of s.records) if (r.type === "Message") takeMessage(r, channelsById);
  const expected = completeChunks(bytes);
  if (s.chunks !== expected) fail(`stream reader read ${s.chunks} chunks; the file holds ${expected} complete chunks`);
  if (!complete && s.reader.bytesRemaining() === 0 && bytes.length > 8)
    console.log("note: the file ends on a record boundary but has no footer");
} else {
  const fh = await fs.promises.open(file, "r");
  const readable = {
    size: async () => BigInt((await fh.stat()).size),
    read: async (offset, size) => {
      const buf = new Uint8Array(Number(size));
      const { bytesRead } = await fh.read(buf, 0, Number(size), Number(offset));
      if (bytesRead !== Number(size)) throw new Error(`short read at ${offset}`);
      return buf;
    },
  };
  try {
    const reader = await McapIndexedReader.Initialize({ readable });
    channelsById = reader.channelsById;
    statistics = reader.statistics;
    chunkCount = reader.chunkIndexes.length;
    complete = true;
    if (!statistics) fail("no Statistics record");
    const indexed = reader.attachmentIndexes.map((a) => a.name).sort().join(",");
    if (indexed !== [...attachmentNames].sort().join(",")) fail(`attachment indexes list ${indexed}, the file holds ${attachmentNames}`);
    if (!reader.metadataIndexes.some((m) => m.name === "heli")) fail("no Metadata Index for the heli metadata");
    if (statistics && statistics.attachmentCount !== attachmentNames.length) fail(`statistics: ${statistics.attachmentCount} attachments`);
    for (const c of reader.channelsById.values()) checkChannel(c, reader.schemasById.get(c.schemaId));
    for await (const m of reader.readMessages({ validateCrcs: true })) takeMessage(m, channelsById);
    if (statistics) {
      let total = 0n;
      for (const [id, n] of statistics.channelMessageCounts) {
        total += n;
        const got = BigInt(decoded.get(id)?.length ?? 0);
        if (got !== n) fail(`channel ${channelsById.get(id)?.topic}: statistics say ${n} messages, read ${got}`);
      }
      if (total !== statistics.messageCount) fail(`statistics: channel counts sum to ${total}, message_count ${statistics.messageCount}`);
      if (statistics.chunkCount !== chunkCount) fail(`statistics: ${statistics.chunkCount} chunks, ${chunkCount} chunk indexes`);
      if (statistics.channelCount !== channelsById.size) fail(`statistics: ${statistics.channelCount} channels, summary has ${channelsById.size}`);
    }
  } catch (e) {
    fail(`McapIndexedReader: ${e.message}`);
  }
  await fh.close();
  // The same bytes front to back.
  const s = streamRead();
  if (!s.done) fail("McapStreamReader did not reach the footer and closing magic");
  let streamed = 0;
  for (const r of s.records) if (r.type === "Message") ++streamed;
  const indexed = [...decoded.values()].reduce((n, v) => n + v.length, 0);
  if (streamed !== indexed) fail(`McapStreamReader read ${streamed} messages, McapIndexedReader ${indexed}`);
  if (s.chunks !== chunkCount) fail(`McapStreamReader read ${s.chunks} chunks, the index lists ${chunkCount}`);
}

// The decoded messages against the CSV files.
function csvRows(p) {
  const lines = fs.readFileSync(p, "utf8").split("\n").filter((l) => l.length > 0);
  const header = lines[0].split(",");
  return { header, rows: lines.slice(1).map((l) => l.split(",")) };
}
function field(value, name) {
  if (name in value) return value[name];
  const m = /^(.*)_(\d+)$/.exec(name);
  if (m && m[1] in value) return value[m[1]][Number(m[2])];
  return undefined;
}
function equal(csv, v) {
  if (typeof v === "bigint") return BigInt(csv) === v;
  const x = typeof v === "boolean" ? (v ? 1 : 0) : Number(v);
  const y = Number(csv);
  if (Number.isNaN(x) || Number.isNaN(y)) return Number.isNaN(x) && Number.isNaN(y);
  return Math.abs(x - y) <= 1e-12 * Math.max(1, Math.abs(y));
}

const summary = [];
let total = 0;
for (const [id, channel] of [...channelsById.entries()].sort((a, b) => a[0] - b[0])) {
  const messages = (decoded.get(id) ?? []).sort((a, b) => a.sequence - b.sequence);
  total += messages.length;
  messages.forEach((m, i) => {
    if (m.sequence !== i + 1) fail(`${channel.topic}: message ${i + 1} has sequence ${m.sequence} (one missing?)`);
  });
  let note = "";
  const base = channel.topic.replace(/^heli\//, "");
  if (csvDir && CSV_TOPICS.includes(base)) {
    const p = path.join(csvDir, `${base}.csv`);
    if (!fs.existsSync(p)) {
      fail(`${channel.topic}: ${messages.length} messages but no ${p}`);
    } else {
      const { header, rows } = csvRows(p);
      if (complete ? rows.length !== messages.length : rows.length < messages.length)
        fail(`${channel.topic}: ${messages.length} messages, ${rows.length} CSV rows`);
      let compared = 0;
      const n = Math.min(rows.length, messages.length);
      for (let i = 0; i < n; ++i) {
        for (let c = 0; c < header.length; ++c) {
          const v = field(messages[i].value, header[c]);
          if (v === undefined) {
            if (i === 0) fail(`${channel.topic}: CSV column ${header[c]} is not a field of the message`);
            continue;
          }
          if (!equal(rows[i][c], v)) {
            fail(`${channel.topic}: row ${i + 1} ${header[c]}: CSV ${rows[i][c]}, MCAP ${v}`);
            break;
          }
          ++compared;
        }
      }
      note = `  = ${rows.length} CSV rows, ${compared} values equal`;
    }
  }
  summary.push(`  ${channel.topic.padEnd(24)} ${readers.has(id) ? "" : "(no reader) "}${String(messages.length).padStart(6)} messages${note}`);
}
if (csvDir) {
  for (const base of CSV_TOPICS) {
    const p = path.join(csvDir, `${base}.csv`);
    if (fs.existsSync(p) && ![...channelsById.values()].some((c) => c.topic === `heli/${base}`))
      fail(`${p} exists but the MCAP file has no channel heli/${base}`);
  }
}
if (flags.covers !== undefined) {
  const LOOP = ["heli/measurement", "heli/state_estimate", "heli/actuator_command", "heli/controller_status", "heli/plant_truth"];
  for (const [id, channel] of channelsById) {
    if (!LOOP.includes(channel.topic)) continue;
    const ks = (decoded.get(id) ?? []).map((m) => [Number(m.value.k), m.value.stamp]).sort((a, b) => a[0] - b[0]);
    const first = ks.length ? ks[0][0] : 0;
    const gaps = ks.filter(([k], i) => k !== first + i).length;
    if (gaps > 0) fail(`${channel.topic}: samples are not k = ${first}, ${first + 1}, ... each once (${gaps} out of place)`);
    const last = ks.length ? ks[ks.length - 1][1] : -1;
    if (last < flags.covers) fail(`${channel.topic}: the last sample is stamped ${last} s, expected at least ${flags.covers} s`);
    summary.push(`  ${channel.topic.padEnd(24)} k ${first}..${first + ks.length - 1} without a gap, up to t = ${last} s`);
  }
}
if (chunkCount < flags.minChunks) fail(`only ${chunkCount} chunks (expected at least ${flags.minChunks})`);
if (total < flags.minMessages) fail(`only ${total} messages (expected at least ${flags.minMessages})`);

console.log(`${file}: ${complete ? "complete" : "truncated"}, ${chunkCount} chunks, ${channelsById.size} channels, ${total} messages` +
  (flags.stream ? " (McapStreamReader)" : " (McapIndexedReader + McapStreamReader)"));
console.log(`  log_time ${logTimeMode}; attachments: ${attachmentNames.join(", ")}`);
for (const line of summary) console.log(line);
if (failures.length > 0) {
  console.log(`FAILED: ${failures.length} problem(s)`);
  for (const f of failures.slice(0, 30)) console.log(`  ${f}`);
  process.exit(1);
}
console.log("OK");
