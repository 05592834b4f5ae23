#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite: ruff lint + format check, then pytest.
set -euo pipefail
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
  cat <<'USAGE'
Usage: scripts/test.sh [PYTEST ARGS...]
  Sets up (scripts/setup.sh), then runs ruff check, ruff format --check and pytest on test/;
  arguments go to pytest. WMR_TEST_DOMAINS=lo-hi confines the DDS domains the tests use;
  the property-based tests draw the same examples every run, WMR_HYPOTHESIS=explore new ones.
Examples:
  scripts/test.sh
  scripts/test.sh -x -q -k replay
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
