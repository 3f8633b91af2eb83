// A Foxglove WebSocket client for tests/view.rs: @foxglove/ws-protocol's FoxgloveClient, the
// one Lichtblick uses, over the `ws` package (Node 20 has no WebSocket of its own).
//
//   node client.mjs watch URL    subscribes to the camera and the ControlTicks, checks every
//                                image's size, reports what it sees as JSON lines
//   node client.mjs stall URL    subscribes to the camera, then stops reading its socket for
//                                STALL_S seconds; once it reads again, reports the status the
//                                view sent it
//   node client.mjs estop URL    calls the view's /hitl/estop service (--allow-estop) once it
//                                is advertised, reports the answer
//
// Every line on stdout is one JSON object with an "event"; the test waits on them.
import wsProtocol from "@foxglove/ws-protocol"; // CommonJS: no named exports
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [mode, url] = process.argv.slice(2);
const STALL_S = Number(process.env.STALL_S ?? "4");
const subprotocol = mode === "stall" ? "foxglove.sdk.v1" : FoxgloveClient.SUPPORTED_SUBPROTOCOL;
const say = (event, fields = {}) => console.log(JSON.stringify({ event, ...fields }));
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const decoder = new TextDecoder();
const channels = new Map(); // subscription id → channel
const counts = { images: 0, badImages: 0, ticks: 0 };
let window = { start: Date.now(), images: 0, ticks: 0, latencies: [] };

ws.on("upgrade", (response) => say("connected", { subprotocol: response.headers["sec-websocket-protocol"] }));
client.on("error", (error) => say("error", { message: String(error?.message ?? error) }));
client.on("close", () => { say("closed"); process.exit(0); });
client.on("serverInfo", (info) => say("server_info", { name: info.name, capabilities: info.capabilities }));
client.on("status", (status) => say("status", { level: status.level, message: status.message, id: status.id }));
client.on("advertiseServices", (services) => {
  say("services", { names: services.map((s) => s.name) });
  const estop = services.find((s) => s.name === "/hitl/estop");
  if (mode === "estop" && estop !== undefined) {
    const data = new TextEncoder().encode("{}");
    client.sendServiceCallRequest({ serviceId: estop.id, callId: 7, encoding: "json", data: new DataView(data.buffer) });
    say("called", { service: estop.name });
  }
});
client.on("serviceCallResponse", (response) => {
  say("service_response", { callId: response.callId, encoding: response.encoding, answer: JSON.parse(decoder.decode(response.data)) });
});
client.on("serviceCallFailure", (failure) => say("service_failure", { callId: failure.callId, message: failure.message }));
client.on("advertise", (advertised) => {
  say("advertise", {
    channels: advertised.map((c) => ({ id: c.id, topic: c.topic, encoding: c.encoding, schemaName: c.schemaName, schemaEncoding: c.schemaEncoding })),
  });
  for (const channel of advertised) {
    const camera = channel.schemaName === "foxglove.RawImage";
    const tick = channel.schemaName === "hitl.ControlTick";
    if (camera || (tick && mode === "watch")) {
      channels.set(client.subscribe(channel.id), channel);
      say("subscribed", { topic: channel.topic });
      if (camera && mode === "stall") stall();
    }
  }
});

function stall() {
  // Let the subscription go out, then read nothing: the view's frames pile up in the sockets.
  setTimeout(() => {
    ws._socket.pause();
    say("stalled");
    setTimeout(() => { ws._socket.resume(); say("resumed"); }, STALL_S * 1000);
  }, 100);
}

client.on("message", ({ subscriptionId, data }) => {
  const channel = channels.get(subscriptionId);
  if (channel === undefined) return;
  const message = JSON.parse(decoder.decode(data));
  if (channel.schemaName === "foxglove.RawImage") {
    const perPixel = { rgb8: 3, mono8: 1 }[message.encoding] ?? 0;
    const bytes = Buffer.from(message.data, "base64").length;
    const ok = perPixel > 0 && bytes === message.width * message.height * perPixel && message.step === message.width * perPixel;
    counts.images += 1;
    window.images += 1;
    // From the camera's stamp (wall clock in the default flow) to here, decoded.
    window.latencies.push(Date.now() - Number(BigInt(message.header.stamp_ns) / 1000000n));
    if (!ok) counts.badImages += 1;
    if (counts.images <= 25 || !ok) {
      say("image", { n: counts.images, ok, width: message.width, height: message.height, encoding: message.encoding, bytes, frame_id: message.frame_id });
    }
  } else {
    counts.ticks += 1;
    window.ticks += 1;
  }
});

// Rates every second, for the test to compare before and during a stalled client.
setInterval(() => {
  const now = Date.now();
  const seconds = (now - window.start) / 1000;
  const latencies = window.latencies.sort((a, b) => a - b);
  const latency = latencies.length ? { image_latency_ms_p50: latencies[Math.floor(latencies.length / 2)], image_latency_ms_max: latencies[latencies.length - 1] } : {};
  say("rate", { ticks: counts.ticks, images: counts.images, bad_images: counts.badImages, ticks_hz: window.ticks / seconds, images_hz: window.images / seconds, ...latency });
  window = { start: now, images: 0, ticks: 0, latencies: [] };
}, 1000);
