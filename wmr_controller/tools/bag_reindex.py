"""``bag_reindex``: Make a crashed bag complete, so that any MCAP/rosbag2 tool reads it.

    bag_reindex runs/closed_loop/bag                 # in place
    bag_reindex runs/closed_loop/bag --output fixed  # into a new folder; input untouched

Each MCAP file without summary/footer (recorder killed with SIGKILL, machine crash) or with
damage is rewritten (everything up to the damage: messages unchanged) beside the original,
validated with mcap's own reader, then atomically renamed over it; complete files are kept.
metadata.yaml is written afresh from what the files hold. Run it after the recorder stopped.
Exit 0 when done, 1 (one line on stderr) when the bag cannot be reindexed: the input is then
unchanged. See wmr_controller.recording.reindex.
"""

import argparse
import sys

from wmr_controller.recording.bag_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE
from wmr_controller.recording.reindex import ReindexError, reindex


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bag_reindex",
        description=__doc__.split("\n\n")[0].removeprefix("``bag_reindex``: "),
        epilog="Rewritten files are written as <name>.reindex.tmp beside the original, "
        "validated, then renamed over it (os.replace): the input is never lost.",
    )
    parser.add_argument("bag", help="bag folder (or a single .mcap file)")
    parser.add_argument(
        "--output",
        default=None,
        help="write the complete bag to this new folder instead of in place",
    )
    parser.add_argument(
        "--compression",
        choices=sorted(COMPRESSIONS),
        default="zstd",
        help="chunk compression of rewritten files (default zstd)",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=DEFAULT_CHUNK_SIZE,
        help=f"uncompressed chunk size of rewritten files, bytes (default {DEFAULT_CHUNK_SIZE})",
    )
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        reports = reindex(args.bag, args.output, args.compression, args.chunk_size)
    except ReindexError as exc:
        print(f"bag_reindex: {exc}", file=sys.stderr)
        return 1
    where = args.output or args.bag
    for r in reports:
        why = f" ({r.problem})" if r.problem else ""
        print(f"{r.name}: {r.action}, {r.messages} messages{why}")
    total = sum(r.messages for r in reports)
    print(f"bag {where}: {total} messages in {len(reports)} complete MCAP files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
