"""Benchmark bag_reindex on a crashed bag; prints one JSON document.

A BagWriter bag of nav_msgs/Odometry is cut inside its last chunk (as SIGKILL leaves it),
then timed in the same run: the tolerant scan alone (``BagReader``: the baseline, what any
repair must at least do), ``reindex`` into a new folder, and mcap's own reader going through
the result. Run: ``source scripts/env.sh && python bench/bench_reindex.py [--messages N]``
(default 50,000 messages, about 10 s).
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=50_000)
    args = parser.parse_args()
    from mcap.reader import make_reader
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from wmr_controller.recording.bag_reader import BagReader
    from wmr_controller.recording.bag_writer import BagWriter
    from wmr_controller.recording.reindex import reindex

    with tempfile.TemporaryDirectory(prefix="bench_reindex_") as tmp:
        folder = Path(tmp) / "bag"
        message = Odometry()
        with BagWriter(folder) as writer:
            for i in range(args.messages):
                message.pose.pose.position.x = float(i)
                t = 10**18 + i * 1_000_000
                writer.write("/odom", "nav_msgs/msg/Odometry", serialize_message(message), t, t)
        mcap = folder / "bag_0.mcap"
        with open(mcap, "rb") as stream:
            last = make_reader(stream).get_summary().chunk_indexes[-1]
        data = mcap.read_bytes()
        mcap.write_bytes(data[: last.chunk_start_offset + last.chunk_length // 2])
        size = mcap.stat().st_size

        start = time.perf_counter()
        with BagReader(folder, on_warning=lambda text: None) as reader:
            scanned = sum(1 for _ in reader)
        scan_s = time.perf_counter() - start

        start = time.perf_counter()
        (report,) = reindex(folder, Path(tmp) / "fixed")
        reindex_s = time.perf_counter() - start

        start = time.perf_counter()
        with open(Path(tmp) / "fixed/bag_0.mcap", "rb") as stream:
            read_back = sum(1 for _ in make_reader(stream).iter_messages(log_time_order=False))
        mcap_read_s = time.perf_counter() - start

    print(
        json.dumps(
            {
                "messages_written": args.messages,
                "messages_recovered": report.messages,
                "crashed_file_mb": round(size / 2**20, 2),
                "baseline_tolerant_scan_s": round(scan_s, 3),
                "reindex_s": round(reindex_s, 3),
                "reindex_over_scan": round(reindex_s / scan_s, 2),
                "reindex_msg_per_s": round(report.messages / reindex_s),
                "mcap_reader_read_back_s": round(mcap_read_s, 3),
                "consistent": scanned == report.messages == read_back,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
