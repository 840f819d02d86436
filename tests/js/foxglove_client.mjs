// A Foxglove WebSocket client made of Foxglove's own libraries: it connects to an
// ins-health server (the node's live view or `ins-health serve`), subscribes to one
// topic, decodes every message with the ros2msg schema the server advertises and
// prints one JSON line per message: {"logTime": ns, "msg": decoded}.
//
//   node foxglove_client.mjs --url ws://127.0.0.1:8765 --topic /ins_health/state
//        [--count N] [--timeout S] [--seek NS|middle] [--stall S] [--out FILE]
//
// --out FILE: the JSON lines go to FILE instead of stdout.
//
// --seek NS: send a playback control request (seek to NS, play) once subscribed.
// --stall S: connect and subscribe, then read nothing for S seconds (the socket is
// paused), then go on reading: a stuck viewer.
// Exit code 0 when --count messages arrived within --timeout, 1 otherwise.
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";
import fs from "node:fs";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = serialization;

const args = Object.fromEntries(
  process.argv.slice(2).reduce((acc, a, i, all) => {
    if (a.startsWith("--")) acc.push([a.slice(2), all[i + 1]]);
    return acc;
  }, []),
);
const url = args.url ?? "ws://127.0.0.1:8765";
const topic = args.topic ?? "/ins_health/state";
const count = Number(args.count ?? 10);
const timeoutS = Number(args.timeout ?? 30);
// --seek middle: the middle of the server's data range (serverInfo dataStartTime/EndTime).
let seek = args.seek !== undefined && args.seek !== "middle" ? BigInt(args.seek) : undefined;
const stallS = Number(args.stall ?? 0);
const out = args.out ? fs.openSync(args.out, "w") : 1;

// The SDK's server speaks foxglove.sdk.v1 (the v1 protocol with inline schemas).
const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
let reader;
let received = 0;
const done = (code, why) => {
  if (why) console.error(why);
  client.close();
  process.exit(code);
};
setTimeout(() => done(1, `timeout: ${received} of ${count} messages on ${topic}`), timeoutS * 1000);

client.on("error", (e) => {
  // ws-protocol 0.8 predates playback control: the server's PlaybackState (binary
  // opcode 5) is not known to it and arrives as an error; it is not one.
  if (/opcode in binary message: 5/.test(String(e))) return;
  done(1, `error: ${e}`);
});
const ns = (t) => BigInt(t.sec) * 1000000000n + BigInt(t.nsec);
client.on("serverInfo", (info) => {
  if (args.seek === "middle") {
    if (!info.dataStartTime || !info.dataEndTime) done(1, "server gives no data range");
    seek = (ns(info.dataStartTime) + ns(info.dataEndTime)) / 2n;
    console.error(`data range ${ns(info.dataStartTime)}..${ns(info.dataEndTime)}, seeking to ${seek}`);
  }
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    if (ch.topic !== topic || reader) continue;
    if (ch.encoding !== "cdr" || ch.schemaEncoding !== "ros2msg") {
      done(1, `${topic}: ${ch.encoding}/${ch.schemaEncoding}, expected cdr/ros2msg`);
    }
    reader = new MessageReader(parse(ch.schema, { ros2: true }));
    client.subscribe(ch.id);
    console.error(`subscribed ${topic} (${ch.schemaName})`);
    if (seek !== undefined) sendPlayback(seek);
    if (stallS > 0) {
      ws._socket.pause();
      setTimeout(() => ws._socket.resume(), stallS * 1000);
    }
  }
});
client.on("message", ({ timestamp, data }) => {
  const msg = reader.readMessage(data);
  received += 1;
  // After a seek, the first message must be at the seek time (within 1 s of bag time).
  if (received === 1 && seek !== undefined) {
    if (timestamp < seek || timestamp > seek + 1000000000n) {
      done(1, `first message after seeking to ${seek} is at ${timestamp}`);
    }
    console.error(`first message after the seek at ${timestamp} (${Number(timestamp - seek) / 1e6} ms after it)`);
  }
  const line = JSON.stringify({ logTime: timestamp.toString(), msg }, (_, v) =>
    typeof v === "bigint" ? v.toString() : ArrayBuffer.isView(v) ? Array.from(v) : v,
  );
  fs.writeSync(out, line + "\n");
  if (received >= count) done(0);
});

// Playback control request (binary opcode 3): command (0 play), speed f32, had_seek,
// seek time u64 ns, request id.
function sendPlayback(t) {
  const id = Buffer.from("seek-1");
  const b = Buffer.alloc(1 + 1 + 4 + 1 + 8 + 4 + id.length);
  let o = 0;
  o = b.writeUInt8(3, o);
  o = b.writeUInt8(0, o);
  o = b.writeFloatLE(1.0, o);
  o = b.writeUInt8(1, o);
  o = b.writeBigUInt64LE(t, o);
  o = b.writeUInt32LE(id.length, o);
  id.copy(b, o);
  ws.send(b);
}
