#!/usr/bin/env bash
# Run path_publisher, ct_controller and plant_sim (and the recorder, and with --live the
# Foxglove bridge) closed-loop as separate processes, each as
# `ros2 run wmr_controller <exe> --ros-args --params-file ...` (or, with no ros2 CLI, the very
# same executables from the colcon install prefix). The run ends when the plant reaches the
# duration, when a node fails (one line names it and the robot time, with the tail of its
# log), or on Ctrl-C, SIGTERM or SIGHUP (the terminal closed); then the bag is closed (and
# repaired if the recorder did not close it) and the tracking metrics of what ran are printed.
# A second signal while it stops still stops the nodes in order (the bag closed), then prints
# one line instead of the report. Exit 0 only when the run completed.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  cat <<USAGE
Usage: scripts/run_closed_loop.sh [options]
  --scenario FILE      scenario: a path, or one under config/ (default paper/pd_digital_case1.yaml)
  --duration S         seconds of robot time, > 0 (default: the scenario's)
  --clock MODE         realtime | fast | lockstep (default lockstep)
  --params-file FILE   ROS parameter file applied after the scenario's (repeatable), e.g. the
                       output of tune
  --output DIR         folder of this run (params, logs, metrics, bag, report); it must not
                       exist or be empty (default: a new runs/closed_loop/<date-time>; the last
                       one that recorded a bag is linked from runs/closed_loop/latest)
  --force              reuse a non-empty --output DIR (its content is replaced)
  --no-record          do not record a bag
  --live               also serve the topics to Foxglove (ws://localhost:8765)
  --planner NODE       a planner takes part: nav_client (started here, with its parameters
                       and any --params-file) or the node name of one you start yourself that
                       follows the lockstep handshake of docs/nodes.md
  --follow-path CASE   drive the loop through the follow_path action: the robot at rest at the
                       start of the plan CASE (grid_50cm, grid_5cm, noisy_polyline, zigzag,
                       smooth_spline, reverse_cusp), nav_client sending it as goals re-planned
                       every second, as Nav2's bt_navigator (default scenario
                       controllers/figure_eight_backstepping_ct.yaml: its law and robot); exit 1
                       unless the last goal succeeded
  --follow-path-goals G  replan (the default: a goal re-planned from the robot every second,
                       each preempting the last) or once (the plan as one goal)
  -h, --help           this text
In lockstep on two CPUs or more, the plant and the controller share one CPU and the other nodes
run on the rest (their cpu_affinity, docs/performance.md; config/cpu_affinity_off.yaml
undoes it).
Ctrl-C, SIGTERM or SIGHUP (the terminal closed) stop the run: the nodes in order, the bag closed,
the verdict and the report, exit 130; a second one while it stops skips the report for one line.
Example: scripts/run_closed_loop.sh --scenario controllers/figure_eight_backstepping_ct.yaml --duration 20
USAGE
}

fail() { echo "run_closed_loop: $*" >&2; exit 2; }
need_value() { [[ $# -ge 2 && -n "$2" && "$2" != --* ]] || fail "$1 needs a value (see --help)"; }

scenario=""; duration=""; clock=lockstep; output=""; force=0
record=1; live=0; overrides=(); planner=""; follow_path=""; follow_path_goals=replan
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) need_value "$@"; scenario="$2"; shift 2 ;;
    --duration) need_value "$@"; duration="$2"; shift 2 ;;
    --clock) need_value "$@"; clock="$2"; shift 2 ;;
    --params-file) need_value "$@"; overrides+=(--params-file "$2"); shift 2 ;;
    --output) need_value "$@"; output="$2"; shift 2 ;;
    --force) force=1; shift ;;
    --no-record) record=0; shift ;;
    --live) live=1; shift ;;
    --planner) need_value "$@"; planner="$2"; shift 2 ;;
    --follow-path) need_value "$@"; follow_path="$2"; shift 2 ;;
    --follow-path-goals) need_value "$@"; follow_path_goals="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) fail "unknown option $1 (see --help)" ;;
  esac
done
[[ -n "$planner" && -n "$follow_path" ]] &&
  fail "--planner and --follow-path: --follow-path has nav_client take part already"
if [[ -z "$scenario" ]]; then
  scenario="paper/pd_digital_case1.yaml"
  [[ -n "$follow_path" ]] && scenario="controllers/figure_eight_backstepping_ct.yaml"
fi
case "$clock" in realtime|fast|lockstep) ;; *)
  fail "--clock must be realtime, fast or lockstep, got '$clock'" ;;
esac

if [[ -z "${ROS_DISTRO:-}" || ! -x "$(command -v ros2 2>/dev/null)" ]]; then
  # shellcheck source=scripts/env.sh
  source "$ROOT/scripts/env.sh"
fi
prefix="$ROOT/install/wmr_controller/lib/wmr_controller"
if command -v ros2 >/dev/null 2>&1; then
  launch() { exec ros2 run wmr_controller "$@"; }
else
  [[ -x "$prefix/plant_sim" ]] || fail "no install at $prefix; run scripts/setup.sh"
  launch() { local exe="$1"; shift; exec "$prefix/$exe" "$@"; }
fi

# ---- validate everything before touching anything --------------------------------------------
staging="$(mktemp -d)" || fail "cannot create a temporary folder"
report_pid=""
trap '[[ -n $report_pid ]] && kill "$report_pid" 2>/dev/null; rm -rf "$staging"' EXIT
# the report's process first: its imports (matplotlib, ~0.7 s of CPU) take the core that
# scenario_params leaves idle rather than the nodes' start (docs/performance.md); it
# waits for the run's status and learns the run's folder from the link $staging/run
# (SIGHUP ignored too: a closed terminal hangs up the whole group, and the report must still
# run; a `trap` in the subshell resets what bash ignores for a background job: named again)
(trap '' INT QUIT HUP; exec nice -n 10 python -m wmr_controller.tools.run_report "$staging/run" \
  --when-ready "$staging/.run_status") &
report_pid=$!
extra=(); [[ -n "$duration" ]] && extra+=(--duration "$duration")
[[ $record -eq 1 ]] && extra+=(--recording)
[[ $live -eq 1 ]] && extra+=(--live)
[[ -n "$planner" ]] && extra+=(--planner "$planner")
python -m wmr_controller.tools.scenario_params "$scenario" --clock "$clock" \
  --output "$staging/params.yaml" "${extra[@]}" "${overrides[@]}" || exit 2
if [[ -n "$follow_path" ]]; then
  python -m wmr_controller.tools.follow_path_run "$staging/params.yaml" "$follow_path" "$clock" \
    --goals "$follow_path_goals" \
    || exit 2
fi
if [[ -z "$output" ]]; then
  output="$ROOT/runs/closed_loop/$(date +%Y%m%d-%H%M%S)"
  while [[ -e "$output" ]]; do output="${output%-[0-9]}-$((RANDOM % 10))"; done
  latest="$ROOT/runs/closed_loop/latest"
elif [[ -e "$output" && ! -d "$output" ]]; then
  fail "--output $output exists and is not a folder"
elif [[ -d "$output" && -n "$(ls -A "$output" 2>/dev/null)" && $force -eq 0 ]]; then
  fail "--output $output is not empty (a previous run?): choose another folder or add --force"
fi
# valid: from here on the run's folder is ours
[[ -d "$output" && $force -eq 1 ]] && rm -rf "${output:?}"/*
mkdir -p "$output/logs" || fail "cannot create $output"
output="$(cd "$output" && pwd)"
mv "$staging/params.yaml" "$output/params.yaml"
params="$output/params.yaml"
ln -s "$output" "$staging/run"

# ---- the nodes -------------------------------------------------------------------------------
names=(); pids=()
start() {  # start NAME ARGS...: a node in the background, its log in logs/NAME.log
  local name="$1"; shift
  RCUTILS_LOGGING_BUFFERED_STREAM=0 launch "$name" --ros-args --params-file "$params" "$@" \
    >"$output/logs/$name.log" 2>&1 &
  names+=("$name"); pids+=($!)
}
stuck=(); stopped=()
stop_all() {  # continue stopped ones, SIGTERM; 5 s later (checked every 20 ms) the ones still
  # running write their threads' stacks into their log (SIGUSR1, common/stop.py), then SIGKILL.
  # Not SIGINT: bash starts its background jobs with SIGINT ignored, and a node still starting
  # Python, before its launcher catches the stop signals, would lose it and run on.
  # The ones found stopped (SIGSTOP, a debugger) are noted first: a stopped process can hold
  # the others up, and the verdict names it
  for i in "${!pids[@]}"; do
    local state; state=$(sed 's/^.*) //' "/proc/${pids[$i]}/stat" 2>/dev/null | cut -c1)
    [[ $state == [Tt] ]] && stopped+=("$i")
  done
  # The recorder and the live view last: they take what the others sent up to their end
  # (the recorder drains what is still arriving), so the bag holds every sample's messages
  local producers=() consumers=()
  for i in "${!pids[@]}"; do
    case ${names[$i]} in recorder | foxglove_bridge) consumers+=("${pids[$i]}") ;;
      *) producers+=("${pids[$i]}") ;; esac
  done
  for group in producers consumers; do
    local -n members=$group
    for pid in "${members[@]}"; do kill -CONT "$pid" 2>/dev/null; kill -TERM "$pid" 2>/dev/null; done
    for _ in $(seq 250); do
      alive=0; for pid in "${members[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
      [[ $alive -eq 0 ]] && break; sleep 0.02
    done
  done
  for i in "${!pids[@]}"; do kill -0 "${pids[$i]}" 2>/dev/null && stuck+=("$i"); done
  [[ ${#stuck[@]} -eq 0 ]] && return
  for i in "${stuck[@]}"; do kill -USR1 "${pids[$i]}" 2>/dev/null; done
  sleep 0.3
  for i in "${stuck[@]}"; do kill -KILL "${pids[$i]}" 2>/dev/null; done
}
codes=(); ended=""; ended_name=""; ended_code=0
collect() {  # exit codes of every node, by name (after stop_all); the first to end, first;
  # NAME=CODE:stopped for one stop_all found stopped
  codes=()
  # (wait -n -p unsets its variable when a signal interrupts it)
  [[ -n "${ended:-}" ]] && codes+=("$ended_name=$ended_code")
  for i in "${!pids[@]}"; do
    [[ ${pids[$i]} == "${ended:-}" ]] && continue
    wait "${pids[$i]}" 2>/dev/null; local code=$?; local item="${names[$i]}=$code"
    [[ " ${stopped[*]} " == *" $i "* ]] && item+=":stopped"
    codes+=("$item")
    if [[ $code -eq 137 && " ${stuck[*]} " == *" $i "* ]]; then  # its reason, for the report
      echo "had not stopped 5 s after SIGTERM: killed (its threads' stacks are above)" \
        >>"$output/logs/${names[$i]}.log"
    fi
  done
}
note_status() {  # how the run went, for the recorder's verdict (its run_status_file): before
  # the recorder is stopped, so that it closes the bag with it
  echo "$1" >"$output/run_status" 2>/dev/null
}
report() {  # the verdict, the metrics of what ran, the bag (repaired if need be) and its report
  # runs/closed_loop/latest: the last run with a bag, what `replay_check .../latest/bag` needs
  [[ -n "${latest:-}" && -d "$output/bag" ]] && ln -sfn "$output" "$latest"
  if [[ -z "$report_pid" ]]; then
    python -m wmr_controller.tools.run_report "$output" --status "$1" "${codes[@]}"; return
  fi
  printf '%s\n' "$1" "${codes[@]}" >"$staging/.run_status.tmp"
  mv "$staging/.run_status.tmp" "$staging/.run_status"
  wait "$report_pid"; local rc=$?
  report_pid=""
  return $rc
}
# ---- the end's signals -----------------------------------------------------------------------
# The first SIGINT, SIGTERM or SIGHUP stops the run: the nodes in order, the verdict, the
# report, exit 130. One more while the run ends (stopping, or reporting): the nodes still stop
# in order (the recorder closes its bag) and the report is cut short for one line saying what
# ran. SIGPIPE is ignored from then on: with the terminal gone a failed write must not end the
# script before the bag is closed.
hurried=0
hurry() {
  hurried=1
  echo "run_closed_loop: already stopping: the nodes stop in order, the bag is closed; no report" >&2
}
finish() {  # finish STATUS: the report, or (hurried) one line; returns the exit code
  local pid=$report_pid rc=130
  [[ $hurried -eq 0 ]] && { report "$1"; rc=$?; }
  [[ $hurried -eq 0 ]] && return $rc
  [[ -n $pid ]] && kill "$pid" 2>/dev/null
  report_pid=""
  local bag="no bag (--no-record)"
  if [[ -d "$output/bag" ]]; then
    bag="the bag $output/bag is closed"
    [[ " ${codes[*]} " != *" recorder=0 "* ]] && bag="the bag $output/bag is not closed (bag_reindex repairs it)"
  fi
  echo "run_closed_loop: $1, report skipped (stopped twice): ${codes[*]}; $bag"
  return 130
}
ending() { trap hurry INT TERM HUP; trap '' PIPE; }
interrupted() {
  ending
  echo "run_closed_loop: interrupted; stopping the nodes" >&2
  note_status interrupted
  stop_all; collect; finish interrupted; exit 130
}
trap interrupted INT TERM HUP

sim_time=(); [[ $clock != realtime ]] && sim_time=(-p use_sim_time:=true)
# the recorder's bag says how its run went (the status, its scenario in custom_data)
[[ $record -eq 1 ]] && start recorder -p output:="$output/bag" "${sim_time[@]}" \
  -p run_status_file:="$output/run_status" -p "custom_data:=['scenario=${scenario//\'/\'\'}']"
[[ $live -eq 1 ]] && start foxglove_bridge "${sim_time[@]}"
start path_publisher
[[ $planner == nav_client ]] && start nav_client
start ct_controller -p metrics_file:="$output/controller_metrics.json"
start plant_sim
[[ -n "$follow_path" ]] && start nav_client
echo "run_closed_loop: $clock run of $scenario${follow_path:+ driven through follow_path ($follow_path)} in $output"

# the first node to end ends the run: the plant at its duration (exit 0), or a failure
wait -n -p ended "${pids[@]}" 2>/dev/null; ended_code=$?
for i in "${!pids[@]}"; do [[ ${pids[$i]} == "$ended" ]] && ended_name=${names[$i]}; done
status=completed
[[ $ended_name != plant_sim || $ended_code -ne 0 ]] && status="failed"
ending
note_status "$status"
stop_all; collect
finish "$status"; rc=$?
if [[ -n "$follow_path" ]]; then  # the goals' results, as bt_navigator would read them
  last=$(grep -o "follow_path: goal [a-z]*.*" "$output/logs/nav_client.log" | tail -n 1)
  echo "run_closed_loop: nav_client: ${last:-no follow_path goal ended within the run}"
  [[ $rc -eq 0 && "$last" != "follow_path: goal succeeded" ]] && rc=1
fi
exit $rc
