"""``aeroelastic-ros bag reindex BAG``: repair a bag that did not finish (``ros2 bag reindex``).

Exit 0 when repaired (or already complete), 2 when BAG is not a bag or is damaged beyond a cut
tail, 1 when the repaired copy cannot be written (the original is then untouched).
"""

import argparse
import sys

from aeroelastic_ros.bag.layout import BagError
from aeroelastic_ros.bag.reindex import reindex


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="aeroelastic-ros bag", description="Tools for recorded bags.")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    r = sub.add_parser(
        "reindex",
        help="rewrite a crashed bag into a complete one (summary, indexes, metadata.yaml)",
        description="Rewrite a bag that did not finish (recorder killed, disk full) into a "
        "complete one, as 'ros2 bag reindex' does: each file without a summary is copied with "
        "summary and indexes, the original kept as <file>.crashed, then metadata.yaml written.",
    )
    r.add_argument("bag", help="a bag folder or an .mcap file")
    return p


def cmd_reindex(path: str) -> int:
    try:
        done = reindex(path)
    except BagError as exc:
        print(f"bag reindex: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"bag reindex: {path}: cannot write the repaired copy: {exc}", file=sys.stderr)
        return 1
    for r in done.repairs:
        bad = ""
        if r.damaged_chunks:
            at, why = r.damaged_chunks[0]
            bad = f"{len(r.damaged_chunks)} damaged chunk(s) dropped (first at byte {at}: {why}), "
        print(
            f"bag reindex: {r.path}: {r.messages} messages kept, {bad}the cut tail "
            f"({r.dropped_bytes} bytes) dropped; the original is {r.kept_as}"
        )
    if done.metadata:
        print(f"bag reindex: wrote {done.metadata}")
    if not done.repairs and not done.metadata:
        print(f"bag reindex: {path} is complete; nothing changed")
    return 0


def main(argv=None) -> int:
    try:
        args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return cmd_reindex(args.bag)


if __name__ == "__main__":
    sys.exit(main())
