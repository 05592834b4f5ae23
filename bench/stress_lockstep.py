"""Lockstep under load: N recorded runs of a scenario through the separate node processes
(scripts/run_closed_loop.sh) while a CPU hog occupies every core; every /odom of every run must
hold exactly the offline simulator's values (bit for bit), and every run must record the first
run's bytes on every topic (windows, commands, diagnostics, /clock). Prints JSON.

    python bench/stress_lockstep.py [--runs 10] [--duration 60] [--hogs N] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))

import lockstep_check  # noqa: E402

DEFAULT_SCENARIO = REPO / "config" / "controllers" / "figure_eight_backstepping_ct.yaml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--duration", type=float, default=60.0, help="robot time per run [s]")
    parser.add_argument("--hogs", type=int, default=os.cpu_count(), help="busy loops (0: none)")
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    parser.add_argument(
        "--domains",
        default=os.environ.get("WMR_TEST_DOMAINS", "1-200"),
        help="ROS_DOMAIN_IDs to draw from, lo-hi (keep other runs on this machine out of them)",
    )
    args = parser.parse_args(argv)
    lo, hi = (int(v) for v in args.domains.split("-"))
    expected = lockstep_check.expected_odometry(args.scenario, args.duration)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    results, first_bytes = [], None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.runs):
                start = time.monotonic()
                domain = random.Random(os.getpid() + k).randint(lo, hi)
                proc = lockstep_check.run_lockstep(
                    args.scenario, args.duration, Path(tmp) / f"run{k}", domain
                )
                wall = time.monotonic() - start
                row = {"run": k, "exit": proc.returncode, "wall_s": round(wall, 2)}
                if proc.returncode == 0:
                    recorded = lockstep_check.recorded_topics(Path(tmp) / f"run{k}" / "bag")
                    first_bytes = first_bytes or recorded
                    odom = recorded.get("/odom", [])
                    row["odom"] = len(odom)
                    row["vs_offline"] = lockstep_check.compare(
                        expected, lockstep_check.decoded(odom)
                    )
                    # every topic: the windows, the commands, the diagnostics, /clock
                    row["vs_run0_bytes"] = lockstep_check.compare_runs(first_bytes, recorded)
                else:
                    row["stderr"] = proc.stderr.strip().splitlines()[-3:]
                row["identical"] = (
                    proc.returncode == 0
                    and row["vs_offline"] is None
                    and row["vs_run0_bytes"] is None
                )
                results.append(row)
                print(json.dumps(row), file=sys.stderr)
    finally:
        for hog in hogs:
            hog.kill()
    report = {
        "scenario": args.scenario.name,
        "duration_s": args.duration,
        "hogs": args.hogs,
        "cores": os.cpu_count(),
        "runs": args.runs,
        "identical_runs": sum(r["identical"] for r in results),
        "odom_per_run": len(expected),
        "wall_s": [r["wall_s"] for r in results],
        "real_time_factor_mean": round(
            args.duration * len(results) / max(1e-9, sum(r["wall_s"] for r in results)), 1
        ),
        "failures": [r for r in results if not r["identical"]],
    }
    print(json.dumps(report, indent=1))
    return 0 if report["identical_runs"] == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
