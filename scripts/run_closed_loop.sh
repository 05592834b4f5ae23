#!/usr/bin/env bash
# Run path_publisher, ct_controller and plant_sim (and the recorder) closed-loop as separate
# processes, each as `ros2 run wmr_controller <exe> --ros-args --params-file ...` (or, with no
# ros2 CLI, the very same executables from the colcon install prefix); stop them cleanly at the
# end or on Ctrl-C, then print the tracking metrics.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  cat <<USAGE
Usage: scripts/run_closed_loop.sh [options]
  --scenario FILE   scenario YAML (default config/paper/pd_digital_case1.yaml)
  --duration S      seconds of robot time (default: the scenario's)
  --clock MODE      realtime | fast | lockstep (default lockstep)
  --output DIR      where params, logs, metrics (and the bag) go (default runs/closed_loop)
  --no-record       do not record a bag
  -h, --help        this text
USAGE
}

scenario="$ROOT/config/paper/pd_digital_case1.yaml"; duration=""; clock=lockstep
output="$ROOT/runs/closed_loop"; record=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) scenario="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --clock) clock="$2"; shift 2 ;;
    --output) output="$2"; shift 2 ;;
    --no-record) record=0; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_closed_loop: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
case "$clock" in realtime|fast|lockstep) ;; *)
  echo "run_closed_loop: --clock must be realtime, fast or lockstep, got '$clock'" >&2; exit 2 ;;
esac

if [[ -z "${ROS_DISTRO:-}" || ! -x "$(command -v ros2 2>/dev/null)" ]]; then
  # shellcheck source=scripts/env.sh
  source "$ROOT/scripts/env.sh"
fi
prefix="$ROOT/install/wmr_controller/lib/wmr_controller"
if command -v ros2 >/dev/null 2>&1; then
  launch() { exec ros2 run wmr_controller "$@"; }
else
  [[ -x "$prefix/plant_sim" ]] || { echo "run_closed_loop: no install at $prefix; run scripts/setup.sh" >&2; exit 2; }
  launch() { local exe="$1"; shift; exec "$prefix/$exe" "$@"; }
fi

mkdir -p "$output/logs" || { echo "run_closed_loop: cannot create $output" >&2; exit 2; }
[[ -x "$prefix/recorder" ]] && python -c "import wmr_controller.nodes.recorder_node" 2>/dev/null || record=0
params="$output/params.yaml"
extra=(); [[ -n "$duration" ]] && extra+=(--duration "$duration")
[[ $record -eq 1 ]] && extra+=(--recording)
python -m wmr_controller.tools.scenario_params "$scenario" --clock "$clock" --output "$params" "${extra[@]}" || exit 2

pids=()
cleanup() {
  trap - INT TERM EXIT
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null; done
  for _ in $(seq 50); do
    alive=0; for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [[ $alive -eq 0 ]] && break; sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null; done
  wait 2>/dev/null
}
trap 'cleanup; exit 130' INT TERM
trap cleanup EXIT

start() {  # start NAME ARGS...: a node in the background, its log in logs/NAME.log
  local name="$1"; shift
  launch "$name" --ros-args --params-file "$params" "$@" >"$output/logs/$name.log" 2>&1 &
  pids+=($!)
}
sim_time=(); [[ $clock != realtime ]] && sim_time=(-p use_sim_time:=true)
if [[ $record -eq 1 ]]; then
  rm -rf "$output/bag"
  start recorder -p output:="$output/bag" "${sim_time[@]}"
fi
start path_publisher
start ct_controller -p metrics_file:="$output/controller_metrics.json"
start plant_sim
plant_pid=${pids[-1]}
echo "run_closed_loop: $clock run of $(basename "$scenario"), logs in $output/logs"
wait "$plant_pid"; rc=$?
if [[ $rc -ne 0 ]]; then
  echo "run_closed_loop: plant_sim exited with $rc; its log:" >&2; tail -5 "$output/logs/plant_sim.log" >&2
fi
cleanup
for name in path_publisher ct_controller recorder; do
  if grep -q "Traceback" "$output/logs/$name.log" 2>/dev/null; then
    echo "run_closed_loop: $name failed; see $output/logs/$name.log" >&2; rc=1
  fi
done
python - "$output/controller_metrics.json" <<'PY' || rc=1
import json, sys
from wmr_controller.tools.report import metrics_table
data = json.load(open(sys.argv[1]))
print(f"controller: {data['samples']} samples, {data['zero_torque_samples']} with zero torque")
print(metrics_table(data["metrics"]))
PY
if [[ $record -eq 1 && -x "$prefix/bag_report" ]]; then
  "$prefix/bag_report" "$output/bag" --output "$output/report" || rc=1
fi
exit $rc
