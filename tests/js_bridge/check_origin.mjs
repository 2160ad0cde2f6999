// Opens a WebSocket to `heli bridge` as a browser page of ORIGIN would (its Origin header) and
// checks the bridge's answer: "accept" expects the handshake to succeed, "refuse" expects HTTP 403.
//
//   node check_origin.mjs ws://127.0.0.1:8765 https://evil.example refuse
import WebSocket from "ws";

const [url, origin, expected] = process.argv.slice(2);
const ws = new WebSocket(url, ["foxglove.websocket.v1"], { origin });
const done = (outcome) => {
  const ok = outcome === expected;
  console.log(`${ok ? "ok" : "FAIL"}: Origin ${origin}: ${outcome} (expected ${expected})`);
  ws.terminate();
  process.exit(ok ? 0 : 1);
};
ws.on("open", () => done("accept"));
ws.on("unexpected-response", (_req, res) => done(res.statusCode === 403 ? "refuse" : `HTTP ${res.statusCode}`));
ws.on("error", (e) => done(`error ${e.message}`));
setTimeout(() => done("no answer within 10 s"), 10000);
