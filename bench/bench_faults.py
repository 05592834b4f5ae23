"""The figures of docs/reliability.md: the fault, load and hostile-input tests run once, each
test's outcome, time and printed figures written as JSON. Not a timed test: the tests assert
the bounds; this keeps what they measured, with the machine's load beside it.

    python bench/bench_faults.py [--output bench/results_faults.json] [-k EXPR] [TEST ...]

Runs pytest on the given test files (default: FAULT_TESTS) with the run's own DDS domains
(WMR_TEST_DOMAINS, as the suite), and writes {command, date, load, tests: {nodeid: {outcome,
seconds, printed}}}. Needs the set-up tree (scripts/setup.sh) and `source scripts/env.sh`.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shlex
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FAULT_TESTS = [
    "test/system/test_faults_links.py",
    "test/system/test_faults_crash.py",
    "test/system/test_faults_load.py",
    "test/system/test_faults_netns.py",
    "test/system/test_lockstep_liveness.py",
    "test/nodes/test_hostile_messages.py",
    "test/nodes/test_hostile_params.py",
    "test/tools/test_hostile_files.py",
]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tests", nargs="*", default=FAULT_TESTS)
    parser.add_argument("--output", type=Path, default=REPO / "bench" / "results_faults.json")
    parser.add_argument("-k", dest="keyword", help="pytest -k: only the tests it selects")
    args = parser.parse_args(argv)
    if args.output.is_dir() or not args.output.parent.is_dir():
        print(f"bench_faults: --output {args.output}: not a file in a folder", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        junit = Path(tmp) / "junit.xml"
        command = [sys.executable, "-m", "pytest", *args.tests, "-p", "no:cacheprovider", "-q"]
        command += ["--junitxml", str(junit), "-o", "junit_logging=system-out"]
        command += ["-k", args.keyword] if args.keyword else []
        load_start = os.getloadavg()
        start = datetime.datetime.now().astimezone()
        proc = subprocess.run(command, cwd=REPO)
        if not junit.is_file():
            print(f"bench_faults: pytest wrote no report (exit {proc.returncode})", file=sys.stderr)
            return 1
        tests = {}
        for case in ET.parse(junit).iter("testcase"):
            nodeid = f"{case.get('classname').replace('.', '/')}.py::{case.get('name')}"
            outcome = "passed"
            for kind in ("failure", "error", "skipped"):
                if case.find(kind) is not None:
                    outcome = {"failure": "failed"}.get(kind, kind)
            out = case.find("system-out")
            printed = [line for line in (out.text or "").splitlines() if line.strip()]
            printed = [line for line in printed if not line.startswith("---")]
            tests[nodeid] = {
                "outcome": outcome,
                "seconds": round(float(case.get("time", 0)), 1),
                "printed": printed if out is not None else [],
            }
    result = {
        "command": shlex.join(["python", "bench/bench_faults.py", *(argv or sys.argv[1:])]),
        "date": start.isoformat(timespec="minutes"),
        "machine_cpus": os.cpu_count(),
        "load_average_at_start": [round(v, 2) for v in load_start],
        "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
        "pytest_exit": proc.returncode,
        "tests": tests,
    }
    args.output.write_text(json.dumps(result, indent=1) + "\n")
    print(f"bench_faults: {len(tests)} tests, pytest exit {proc.returncode}: wrote {args.output}")
    return 0 if proc.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
