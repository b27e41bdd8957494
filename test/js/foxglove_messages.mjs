// Every message of an .mcap file decoded with Foxglove's own readers, as Foxglove Studio does:
// @mcap/core's indexed reader (it needs the summary and chunk indexes) and
// @foxglove/rosmsg2-serialization, each message decoded with its channel's ros2msg schema parsed
// by @foxglove/rosmsg. Shared by read_bag.mjs and read_fields.mjs.
import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";

// Calls onMessage(topic, decoded) for every message in log order; returns the file's header.
export async function readMessages(path, onMessage) {
  const file = await open(path, "r");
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
  for await (const message of reader.readMessages()) {
    const channel = reader.channelsById.get(message.channelId);
    let decoder = decoders.get(channel.id);
    if (decoder === undefined) {
      const schema = reader.schemasById.get(channel.schemaId);
      decoder = new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true }));
      decoders.set(channel.id, decoder);
    }
    onMessage(channel.topic, decoder.readMessage(message.data));
  }
  await file.close();
  return reader.header;
}
