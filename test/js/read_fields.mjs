// Decode every message of an .mcap file with Foxglove's own readers (foxglove_messages.mjs) and
// print them all as one JSON line: {topic: [message, ...]}, integers as numbers.
//     node test/js/read_fields.mjs FILE.mcap
import { readMessages } from "./foxglove_messages.mjs";

const out = {};
await readMessages(process.argv[2], (topic, decoded) => {
  (out[topic] ??= []).push(decoded);
});
console.log(JSON.stringify(out, (_, v) => (typeof v === "bigint" ? Number(v) : v)));
