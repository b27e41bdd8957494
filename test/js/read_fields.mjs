// Decode every message of an .mcap file with Foxglove's own readers (as read_bag.mjs does) and
// print them all as one JSON line: {topic: [message, ...]}, integers as numbers.
//     node test/js/read_fields.mjs FILE.mcap
import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";

const file = await open(process.argv[2], "r");
const readable = {
  size: async () => BigInt((await file.stat()).size),
  read: async (offset, size) => {
    const buffer = new Uint8Array(Number(size));
    await file.read(buffer, 0, Number(size), Number(offset));
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
const decoders = new Map();
const out = {};
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  let decoder = decoders.get(channel.id);
  if (decoder === undefined) {
    const schema = reader.schemasById.get(channel.schemaId);
    decoder = new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true }));
    decoders.set(channel.id, decoder);
  }
  (out[channel.topic] ??= []).push(decoder.readMessage(message.data));
}
await file.close();
console.log(JSON.stringify(out, (_, v) => (typeof v === "bigint" ? Number(v) : v)));
