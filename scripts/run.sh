#!/usr/bin/env bash
# The main job: set up (idempotent), then run the paper's digital PD case I through the three
# ROS 2 nodes closed-loop (lockstep), recorded to an MCAP bag, ending with the run's verdict,
# its metrics table and the bag report (metrics.json, PNG plots) in a new folder
# runs/closed_loop/<date-time> (linked from runs/closed_loop/latest). Options go to
# scripts/run_closed_loop.sh, e.g. scripts/run.sh --clock realtime --duration 10
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
for arg in "$@"; do
  if [[ $arg == -h || $arg == --help ]]; then  # help without setting anything up
    echo "Usage: scripts/run.sh [run_closed_loop options]: sets up (scripts/setup.sh), then runs"
    echo "scripts/run_closed_loop.sh with these options."
    echo
    exec bash scripts/run_closed_loop.sh --help
  fi
done
bash scripts/setup.sh
exec bash scripts/run_closed_loop.sh "$@"
