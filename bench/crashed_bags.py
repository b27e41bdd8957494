"""Crashed bags, repeated: the recorder SIGKILLed at a random moment, or stopped by a full disk
(a random file-size limit, RLIMIT_FSIZE, with SIGXFSZ ignored as the recorder does), then
``aeroelastic-ros bag reindex``.

    python -m bench.crashed_bags [--runs 10] [--out bench/results/crashed_bags.json]

Each run starts the real simulator (config/default.yaml, 1 kHz) and recorder as processes on
loopback, in a private ROS domain (``--domain``; by default one of the tests' 1-101 chosen by
process id, as test/conftest.py does; RTPS allows at most 232). After the crash, the messages of
the file's complete chunks are counted by mcap's own linear reader (``StreamReader`` +
``breakup_chunk``, CRCs checked); a run counts as repaired when, after the reindex, the indexed
``mcap`` reader (summary statistics and messages), ``rosbags`` (the folder, every message
deserialized by its Jazzy type store) and ``rerun mcap check --full`` (exit 0) all agree with
that count, and /wing/joint_states is gap-free on the 1 ms grid. Not a test: prints a table and
writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
JS = "/wing/joint_states"


def complete_chunk_messages(path: str) -> list[tuple[str, bytes]]:
    """(topic, bytes) of every message in the file's complete chunks (mcap's own readers)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    topics, out = {}, []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
                for r in breakup_chunk(record, True) if isinstance(record, Chunk) else ():
                    if isinstance(r, Channel):
                        topics[r.id] = r.topic
                    elif isinstance(r, Message):
                        out.append((topics[r.channel_id], r.data))
        except (McapError, struct.error):
            pass  # the cut tail
    return out


def start(cmd: list[str], env: dict, log: Path, preexec_fn=None) -> subprocess.Popen:
    with open(log, "w") as err:
        return subprocess.Popen(
            cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=preexec_fn
        )


def crash(tmp: Path, env: dict, kind: str, rng: random.Random) -> tuple[Path, dict]:
    """One recording ended by ``kind`` ('kill' or 'fsize'); the bag folder and what was done."""
    bag = tmp / "bag"
    sim = start(
        [str(BIN / "simulator"), "--ros-args", "--params-file", str(ROOT / "config/default.yaml")],
        env,
        tmp / "sim.err",
    )
    limit = rng.randint(256 * 1024, 4 * 1024 * 1024)

    def full_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    rec = start(
        [str(BIN / "recorder"), "--ros-args", "-p", f"output:={bag}"],
        env,
        tmp / "rec.err",
        full_disk if kind == "fsize" else None,
    )
    info = {"kind": kind}
    try:
        deadline = time.monotonic() + 60
        while f"recording {JS}" not in (tmp / "rec.err").read_text():
            if time.monotonic() > deadline or rec.poll() is not None:
                raise RuntimeError("recorder did not start: " + (tmp / "rec.err").read_text())
            time.sleep(0.05)
        if kind == "kill":
            info["after_s"] = round(rng.uniform(0.3, 4.0), 2)
            time.sleep(info["after_s"])
            rec.send_signal(signal.SIGKILL)
        else:
            info["limit_bytes"] = limit
            mcap = bag / "bag_0.mcap"
            while not (mcap.exists() and mcap.stat().st_size >= limit):
                if time.monotonic() > deadline + 60:
                    raise RuntimeError("the bag never reached its size limit")
                time.sleep(0.05)
            time.sleep(0.6)  # a flush or two fails against the limit
            rec.send_signal(signal.SIGINT)
        info["recorder_rc"] = rec.wait(timeout=30)
    finally:
        for p in (rec, sim):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    return bag, info


def check(bag: Path) -> dict:
    """Reindex, then count what every reader sees."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    mcap = str(bag / "bag_0.mcap")
    expected = complete_chunk_messages(mcap)
    done = subprocess.run(
        [str(BIN / "aeroelastic-ros"), "bag", "reindex", str(bag)], capture_output=True, text=True
    )
    out = {"complete_chunk_messages": len(expected), "reindex_rc": done.returncode}
    if done.returncode != 0:
        return {**out, "why": done.stderr.strip()}
    with open(mcap, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        out["mcap_summary_count"] = reader.get_summary().statistics.message_count
        indexed = [(ch.topic, m.data) for _, ch, m in reader.iter_messages(log_time_order=False)]
    out["reindex_says"] = done.stdout.splitlines()[0] if done.stdout else ""
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag], default_typestore=store) as r:
        theirs = [(c.topic, bytes(raw)) for c, _, raw in r.messages()]
        for c, _, raw in r.messages():
            store.deserialize_cdr(raw, c.msgtype)
    rerun = subprocess.run(
        [str(BIN / "rerun"), "mcap", "check", "--full", mcap], capture_output=True
    )
    js = [store.deserialize_cdr(d, "sensor_msgs/msg/JointState") for t, d in expected if t == JS]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in js]
    gaps = sum(b - a != 1_000_000 for a, b in zip(stamps, stamps[1:], strict=False))

    def key(pairs):  # per topic, in order
        return {t: [d for tt, d in pairs if tt == t] for t in {t for t, _ in pairs}}

    out.update(
        rosbags_count=len(theirs),
        rerun_check_rc=rerun.returncode,
        joint_states=len(js),
        joint_state_gaps=gaps,
        repaired=(
            key(indexed) == key(expected) == key(theirs)
            and out["mcap_summary_count"] == len(expected)
            and rerun.returncode == 0
            and gaps == 0
            and len(js) > 0
        ),
    )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="runs of each kind")
    ap.add_argument("--domain", type=int, default=1 + os.getpid() % 101)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    env = {**os.environ, "ROS_DOMAIN_ID": str(args.domain)}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    rng = random.Random(args.seed)
    runs = []
    for i in range(2 * args.runs):
        kind = "kill" if i % 2 == 0 else "fsize"
        with tempfile.TemporaryDirectory(prefix="crashed_bags_") as d:
            bag, info = crash(Path(d), env, kind, rng)
            info.update(check(bag))
        runs.append(info)
        print(json.dumps(info), flush=True)
    for kind in ("kill", "fsize"):
        mine = [r for r in runs if r["kind"] == kind]
        ok = sum(bool(r.get("repaired")) for r in mine)
        counts = sorted(r["complete_chunk_messages"] for r in mine)
        print(f"{kind}: {len(mine)} runs, {ok} repaired; messages kept {counts[0]}..{counts[-1]}")
    if args.out:
        Path(args.out).write_text(json.dumps(runs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
