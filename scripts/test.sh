#!/usr/bin/env bash
# Set up (idempotent) and run the test suite: ruff lint + format check, then pytest (the full
# suite, or the fast tier with --fast, which pytest takes: test/tiers.py).
set -euo pipefail
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
  cat <<'USAGE'
Usage: scripts/test.sh [--fast] [PYTEST ARGS...]
  Sets up (scripts/setup.sh), then runs ruff check, ruff format --check and pytest on test/;
  arguments go to pytest.
Tiers (test/tiers.py):
  full (the default; .ci/run runs exactly this): every test, some 20 minutes here.
  --fast: for the loop of development: the pure cores and the nodes spun in-process, over
    half of the tests in under 3 minutes here. It leaves out test/system/, the tests that
    start processes (node processes, executables, Dask workers, builds, the documented
    commands) and the few marked slow.
  Every run ends with what it left out and skipped, and why. With rclpy importable, a test
  skipped for lack of ROS fails the run.
Environment: WMR_TEST_DOMAINS=lo-hi confines the DDS domains the tests use; the
  property-based tests draw the same examples every run, WMR_HYPOTHESIS=explore new ones.
Examples:
  scripts/test.sh
  scripts/test.sh --fast
  scripts/test.sh --fast -x -q -k controller
USAGE
  exit 0
fi
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh
echo "== ruff check"; ruff check .
echo "== ruff format --check"; ruff format --check .
echo "== pytest"
exec python -m pytest test "$@"
