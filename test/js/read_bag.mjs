// Read an .mcap file with Foxglove's own readers, as Foxglove Studio does: @mcap/core's indexed
// reader (it needs the summary and chunk indexes) and @foxglove/rosmsg2-serialization, decoding
// each message with its channel's ros2msg schema parsed by @foxglove/rosmsg.
// Prints one JSON line: messages per topic, the profile, and the first values of the telemetry.
//     node test/js/read_bag.mjs FILE.mcap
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
const counts = {};
const first = {};
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  let decoder = decoders.get(channel.id);
  if (decoder === undefined) {
    const schema = reader.schemasById.get(channel.schemaId);
    const text = new TextDecoder().decode(schema.data);
    decoder = new MessageReader(parse(text, { ros2: true }));
    decoders.set(channel.id, decoder);
  }
  const decoded = decoder.readMessage(message.data);
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
  if (!(channel.topic in first)) {
    const position = decoded.position === undefined ? null : Array.from(decoded.position);
    first[channel.topic] = position ?? decoded.point ?? decoded.status?.length ?? null;
  }
}
await file.close();
console.log(JSON.stringify({ profile: reader.header.profile, counts, first }));
