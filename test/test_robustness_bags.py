"""Corrupt bags as input (issue 19, reliability round 3, item 4): a flipped byte in a finished
bag's chunk, header-only files, a zstd bomb, metadata.yaml as a FIFO or a link to /dev/zero, a
bad footer. ``bag reindex`` checks every chunk (CRC, decompression) and keeps what reads, as
``mcap recover`` does; ``view``, ``replay`` and ``bag reindex`` refuse what is not a bag in one
line with exit 2 and never hang. The good bag is written by ``aeroelastic-ros fly`` (no DDS);
the repaired one is read back by mcap's own reader, CRCs checked.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import zstandard
from mcap.reader import make_reader
from test_robustness_support import CONFIG

from aeroelastic_ros import cli
from aeroelastic_ros.bag import command
from aeroelastic_ros.bag.layout import MAGIC
from aeroelastic_ros.bag.reader import MAX_CHUNK_BYTES

BIN = Path(sys.executable).parent
HANG_S = 60.0
BAD = {  # label -> the words of the one-line refusal
    "head -c 8 (the magic only)": "no complete MCAP header record",
    "head -c 9": "no complete MCAP header record",
    "head -c 17": "no complete MCAP header record",
    "the magic, then text": "no complete MCAP header record",
    "a zstd bomb: one chunk of 1.5 GiB of zeros in 48 KB": "would decompress to 1610612736",
    "metadata.yaml a FIFO": "is a FIFO, not a regular file",
    "metadata.yaml a link to /dev/zero": "character device, not a regular file",
    "a footer pointing off the file": "damaged footer or summary",
}
ATTACKS = [  # docs/robustness.md (test_robustness_table.py): attack, count tried, before, now
    ("`bag reindex` of a finished bag with a flipped byte in a chunk (CRC; zstd), with and "
     "without metadata.yaml", 2,
     "'complete; nothing changed' (8 cases) though mcap, rosbags and rerun cannot read it; a "
     "metadata.yaml written for the corrupt file",
     "every chunk read (CRC, decompression): the damaged one dropped and counted, what reads "
     "kept (mcap reads every message, CRCs checked), metadata.yaml counts match, the original "
     "kept as .crashed; a second run: 'complete'", "test_robustness_bags"),
    ("header-only bags and a zstd bomb, metadata.yaml a FIFO or /dev/zero, a bad footer: "
     "each to `view`, `replay` and `bag reindex`", len(BAD) * 3,
     "tracebacks (RecordLengthLimitExceeded, EndOfFile); the bomb past 45 s at 1.6 GB RSS; the "
     "FIFO hung all three, /dev/zero past 3 GB; '[Errno 22] Invalid argument' without the "
     "file; `view`/`replay` exit 1",
     f"one line naming the file, exit 2 (a chunk over {MAX_CHUNK_BYTES >> 20} MiB uncompressed "
     "refused before it is decompressed; metadata.yaml read as a regular file of at most 4 "
     "MiB)", "test_robustness_bags"),
]  # fmt: skip


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("bags")
    sched = tmp / "schedule.yaml"
    sched.write_text((CONFIG / "default.yaml").read_text().replace("/**/pulse_injector:",
                                                                    "pulse_injector:"))  # fmt: skip
    rc = cli.main(["fly", str(CONFIG / "default.yaml"), "--schedule", str(sched),
                   "--duration", "3", "--bag", str(tmp / "good")])  # fmt: skip
    assert rc == 0
    return tmp / "good"


def _chunks(path: Path) -> list[tuple[int, int]]:
    """(start, end) byte ranges of the chunks' compressed data."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    out = []
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True).records:
            if isinstance(r, Chunk):
                end = f.tell()
                out.append((end - len(r.data), end))
    return out


def _flipped(good: Path, tmp: Path, name: str, where: str, metadata: bool) -> Path:
    """A copy of the good bag with one byte flipped in its first chunk's compressed data."""
    folder = tmp / name
    folder.mkdir()
    data = bytearray((good / "good_0.mcap").read_bytes())
    start, end = _chunks(good / "good_0.mcap")[0]
    data[start + 16 if where == "zstd" else end - 8] ^= 0xFF
    (folder / f"{name}_0.mcap").write_bytes(bytes(data))
    if metadata:
        meta = (good / "metadata.yaml").read_text().replace("good_0.mcap", f"{name}_0.mcap")
        (folder / "metadata.yaml").write_text(meta)
    return folder


def _count(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())


@pytest.mark.parametrize(("where", "metadata"), [("zstd", True), ("end", False)])
def test_reindex_drops_a_damaged_chunk_of_a_finished_bag(good, tmp_path, capsys, where, metadata):
    folder = _flipped(good, tmp_path, "flip", where, metadata)
    mcap = folder / "flip_0.mcap"
    with pytest.raises(Exception):  # noqa: B017 - what mcap's own reader says of the damage
        _count(mcap)
    assert command.main(["reindex", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "1 damaged chunk(s) dropped" in out and "nothing changed" not in out, out
    kept = _count(mcap)
    total = _count(good / "good_0.mcap")
    assert 0 < kept < total
    import yaml

    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == kept
    assert (folder / "flip_0.mcap.crashed").exists()
    assert command.main(["reindex", str(folder)]) == 0
    assert "complete; nothing changed" in capsys.readouterr().out


def _make_bad(good: Path, tmp: Path, label: str) -> Path:
    raw = (good / "good_0.mcap").read_bytes()
    path = tmp / ("".join(c if c.isalnum() else "_" for c in label)[:40] + ".mcap")
    if label.startswith("head -c"):
        path.write_bytes(raw[: int(label.split()[2])])
    elif label == "the magic, then text":
        path.write_bytes(MAGIC + b"this is just some text, not records\n" * 3)
    elif label.startswith("a zstd bomb"):
        header = raw[8 : 8 + 9 + struct.unpack_from("<Q", raw, 9)[0]]
        comp = zstandard.ZstdCompressor(level=1).compressobj()
        zeros, parts = bytes(1 << 20), []
        for _ in range(1536):
            parts.append(comp.compress(zeros))
        data = b"".join(parts) + comp.flush()
        body = struct.pack("<QQQI", 0, 0, 1536 << 20, 0) + struct.pack("<I", 4) + b"zstd"
        body += struct.pack("<Q", len(data)) + data
        path.write_bytes(MAGIC + header + b"\x06" + struct.pack("<Q", len(body)) + body)
    elif label.startswith("metadata.yaml"):
        path = tmp / label.split()[-1].replace("/", "_")
        shutil.copytree(good, path)
        os.unlink(path / "metadata.yaml")
        if "FIFO" in label:
            os.mkfifo(path / "metadata.yaml")
        else:
            os.symlink("/dev/zero", path / "metadata.yaml")
    else:  # the footer's summary start far beyond the file
        data = bytearray(raw)
        struct.pack_into("<Q", data, len(raw) - 8 - 29 + 9, 2**62)
        path.write_bytes(bytes(data))
    return path


@pytest.fixture(scope="module")
def bad_runs(good, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"))
    out = {}
    for label in BAD:
        path = _make_bad(good, tmp, label)
        for verb in (["view", "-o", str(tmp / "v.rrd")], ["replay", "--rate", "100"],
                     ["bag", "reindex"]):  # fmt: skip
            cmd = [str(BIN / "aeroelastic-ros"), *verb, str(path)]
            try:
                r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=HANG_S,
                                   stdin=subprocess.DEVNULL)  # fmt: skip
                out[(verb[0], label)] = (r.returncode, r.stderr, path)
            except subprocess.TimeoutExpired as e:
                out[(verb[0], label)] = ("hung", str(e.stderr), path)
    return out


@pytest.mark.parametrize("label", list(BAD))
@pytest.mark.parametrize("verb", ["view", "replay", "bag"])
def test_a_bag_that_is_not_one_is_refused_in_one_line(verb, label, bad_runs):
    rc, err, path = bad_runs[(verb, label)]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (rc, err[-2000:])
    assert "Traceback" not in err and len(lines) == 1, err[-2000:]
    assert BAD[label] in lines[0] and str(path.name) in lines[0], lines[0]
