// Read an .mcap file with Foxglove's own readers (foxglove_messages.mjs), as Foxglove Studio does.
// Prints one JSON line: messages per topic, the profile, and the first values of the telemetry.
//     node test/js/read_bag.mjs FILE.mcap
import { readMessages } from "./foxglove_messages.mjs";

const counts = {};
const first = {};
const header = await readMessages(process.argv[2], (topic, decoded) => {
  counts[topic] = (counts[topic] ?? 0) + 1;
  if (!(topic in first)) {
    const position = decoded.position === undefined ? null : Array.from(decoded.position);
    first[topic] = position ?? decoded.point ?? decoded.status?.length ?? null;
  }
});
console.log(JSON.stringify({ profile: header.profile, counts, first }));
