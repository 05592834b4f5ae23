"""``bag_reindex``: Make a crashed bag complete, so that any MCAP/rosbag2 tool reads it.

    bag_reindex runs/closed_loop/latest/bag                 # in place
    bag_reindex runs/closed_loop/latest/bag --output fixed  # into a new folder; input untouched

Each MCAP file without summary/footer (recorder killed with SIGKILL, machine crash) or with
damage is rewritten (everything up to the damage: messages unchanged) beside the original,
validated with mcap's own reader, then atomically renamed over it; complete files are kept.
metadata.yaml is written afresh from what the files hold. Run it after the recorder stopped.
Exit 0 when done, 1 (one line on stderr) when the bag cannot be reindexed: the input is then
unchanged. See wmr_controller.recording.reindex.
"""

import sys

from wmr_controller.recording.bag_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE
from wmr_controller.recording.reindex import ReindexError, reindex
from wmr_controller.tools.cli import Parser, option, parse


def _parser() -> Parser:
    parser = Parser(
        "bag_reindex",
        __doc__.split("\n\n")[0].removeprefix("``bag_reindex``: ") + " Run it after the "
        "recorder stopped. Exit 0 when done, 1 (one line) when the bag cannot be reindexed "
        "(the input is then unchanged).",
        notes="Rewritten files are written as <name>.reindex.tmp beside the original, "
        "validated, then renamed over it (os.replace): the input is never lost.",
        examples=(
            "bag_reindex runs/closed_loop/latest/bag",
            "bag_reindex runs/closed_loop/latest/bag --output fixed",
            "bag_reindex bag --compression lz4 --chunk-size 262144",
        ),
    )
    parser.add_argument("bag", help="bag folder (or a single .mcap file)")
    option(parser, "--output", metavar="DIR", default_text="in place",
           help="write the complete bag to this new folder instead of in place")  # fmt: skip
    option(parser, "--compression", choices=sorted(COMPRESSIONS), default="zstd",
           range=", ".join(sorted(COMPRESSIONS)),
           help="chunk compression of rewritten files")  # fmt: skip
    option(parser, "--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, metavar="BYTES",
           unit="B", range="in [1, 2^30]",
           help="uncompressed chunk size of rewritten files")  # fmt: skip
    return parser


def main(argv=None) -> int:
    args = parse(_parser(), argv)
    if args is None:
        return 2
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
