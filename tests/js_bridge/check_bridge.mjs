// Connects to `heli bridge` as Foxglove does (FoxgloveClient, subprotocol foxglove.websocket.v1),
// subscribes to every advertised channel, decodes each message with the omgidl CDR reader from
// the channel's own schema, and checks the values. Exit 0 when all checks pass.
//
//   node check_bridge.mjs [ws://127.0.0.1:8765] [seconds of data, default 3]
//
// The seconds count from the first measurement; the run must start within 30 s of connecting.
import wsProtocol from "@foxglove/ws-protocol";
import { parseIDL } from "@foxglove/omgidl-parser";
import { MessageReader } from "@foxglove/omgidl-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const url = process.argv[2] ?? "ws://127.0.0.1:8765";
const seconds = Number(process.argv[3] ?? 3);
const required = ["heli/measurement", "heli/plant_truth", "heli/actuator_command"];
// Durable topic: the schedule was published before we connected; the bridge still sends it.
const requiredMessages = [...required, "heli/setpoint"];

const failures = [];
const fail = (what) => {
  if (failures.length < 20) console.error(`FAIL ${what}`);
  failures.push(what);
};

// Every leaf of a decoded message: numbers (and bigints) must be finite.
function checkFinite(topic, value, path = "") {
  if (typeof value === "number") {
    if (!Number.isFinite(value)) fail(`${topic}${path} = ${value} is not finite`);
  } else if (typeof value === "bigint" || typeof value === "boolean" || typeof value === "string") {
    // integers of 64 bits, flags, text: nothing to check
  } else if (ArrayBuffer.isView(value) || Array.isArray(value)) {
    Array.from(value).forEach((v, i) => checkFinite(topic, v, `${path}[${i}]`));
  } else if (value && typeof value === "object") {
    for (const [k, v] of Object.entries(value)) checkFinite(topic, v, `${path}.${k}`);
  } else {
    fail(`${topic}${path}: unexpected ${typeof value}`);
  }
}

const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
const channels = new Map();       // channel id -> channel
const subscriptions = new Map();  // subscription id -> { topic, reader }
const counts = new Map();         // topic -> messages
let lastK = -1;
let serverInfo;
let collecting = false;

const giveUp = setTimeout(() => finish("no advertisement of the required channels within 10 s"), 10000);

client.on("error", (e) => finish(`connection error: ${e?.message ?? e}`));
client.on("close", () => { if (collecting) finish("the server closed the connection"); });
client.on("serverInfo", (info) => { serverInfo = info; });
client.on("advertise", (list) => {
  for (const ch of list) {
    channels.set(ch.id, ch);
    if (ch.encoding !== "cdr") fail(`${ch.topic}: encoding ${ch.encoding}, expected cdr`);
    if (ch.schemaEncoding !== "omgidl") fail(`${ch.topic}: schemaEncoding ${ch.schemaEncoding}, expected omgidl`);
    let reader;
    try {
      reader = new MessageReader(ch.schemaName, parseIDL(ch.schema));
    } catch (e) {
      fail(`${ch.topic}: schema ${ch.schemaName} does not parse: ${e.message}`);
      continue;
    }
    subscriptions.set(client.subscribe(ch.id), { topic: ch.topic, reader });
  }
  const topics = [...channels.values()].map((c) => c.topic);
  if (!collecting && required.every((t) => topics.includes(t))) {
    collecting = true;
    clearTimeout(giveUp);
    console.log(`advertised: ${topics.join(", ")}`);
    setTimeout(() => finish("no measurement within 30 s of connecting"), 30000);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = subscriptions.get(subscriptionId);
  if (!sub) return fail(`message for unknown subscription ${subscriptionId}`);
  counts.set(sub.topic, (counts.get(sub.topic) ?? 0) + 1);
  if (typeof timestamp !== "bigint" || timestamp <= 0n) fail(`${sub.topic}: bad receive timestamp ${timestamp}`);
  let msg;
  try {
    msg = sub.reader.readMessage(data);
  } catch (e) {
    return fail(`${sub.topic}: cannot decode: ${e.message}`);
  }
  checkFinite(sub.topic, msg);
  if (sub.topic === "heli/measurement") {
    if (lastK < 0) setTimeout(() => finish(), seconds * 1000);
    const k = Number(msg.k);
    if (!(k > lastK)) fail(`heli/measurement: k went from ${lastK} to ${k}`);
    lastK = k;
  }
});

let finished = false;
function finish(error) {
  if (finished) return;
  finished = true;
  clearTimeout(giveUp);
  if (error) fail(error);
  if (!serverInfo) fail("no serverInfo");
  for (const t of requiredMessages)
    if (!(counts.get(t) > 0)) fail(`no message on ${t}`);
  for (const [t, n] of [...counts].sort()) console.log(`${t.padEnd(24)} ${n} messages`);
  console.log(`heli/measurement last k = ${lastK}`);
  try { client.close(); } catch { /* already closed */ }
  if (failures.length === 0) {
    console.log("bridge check: OK");
    process.exit(0);
  }
  console.error(`bridge check: ${failures.length} failure(s)`);
  process.exit(1);
}
