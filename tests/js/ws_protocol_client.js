// The real @foxglove/ws-protocol client with its documented defaults: connect (it offers only
// foxglove.websocket.v1), subscribe to every advertised channel, decode one message of each
// with @foxglove/rosmsg2-serialization. Prints one JSON line; exit 0 once every channel decoded.
//   node ws_protocol_client.js ws://127.0.0.1:PORT SECONDS
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const { parse } = require("@foxglove/rosmsg");
const WebSocket = require("ws");

const [url, seconds] = [process.argv[2], Number(process.argv[3] || 30)];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const readers = new Map(); // subscription id -> { topic, reader }
const decoded = {}; // topic -> a summary of its first decoded message
const failed = {};
let advertised = [];

function finish(code) {
  console.log(JSON.stringify({ subprotocol: ws.protocol, advertised, decoded, failed }));
  process.exit(code);
}

client.on("advertise", (channels) => {
  for (const channel of channels) {
    advertised.push(channel.topic);
    if (channel.encoding !== "cdr" || channel.schemaEncoding !== "ros2msg") {
      failed[channel.topic] = `encoding ${channel.encoding}/${channel.schemaEncoding}`;
      continue;
    }
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    readers.set(client.subscribe(channel.id), { topic: channel.topic, reader });
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const entry = readers.get(subscriptionId);
  if (!entry || entry.topic in decoded) return;
  try {
    const message = entry.reader.readMessage(data);
    decoded[entry.topic] = Object.keys(message).join(",");
  } catch (error) {
    failed[entry.topic] = String(error);
  }
  if (advertised.length && Object.keys(decoded).length + Object.keys(failed).length
      === advertised.length) {
    finish(Object.keys(failed).length ? 1 : 0);
  }
});
client.on("error", (error) => { failed["(connection)"] = String(error); finish(1); });
setTimeout(() => finish(1), seconds * 1000);
