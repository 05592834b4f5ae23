#!/usr/bin/env bash
# Idempotent setup: .venv with the pinned dependencies, then a colcon build of this
# ament_python package into install/ (executables in install/wmr_controller/lib/wmr_controller/,
# where `ros2 run` looks). Safe to run again: it only does what is missing or changed.
set -euo pipefail
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
  cat <<'USAGE'
Usage: bash scripts/setup.sh
  Creates .venv (python3.11; PYTHON=... to choose) with the pinned requirements.txt, then
  builds the package with colcon into install/. Idempotent: a second run only rebuilds.
  Each phase that does work prints one line as it starts; a run with nothing to do, one line.
  WMR_USE_SYSTEM_ROS=1 with a sourced ROS 2 Jazzy: colcon build only, no venv.
  Then: source scripts/env.sh   (executables on PATH: experiment --help, ct_controller --help)
Example:
  bash scripts/setup.sh && source scripts/env.sh && experiment pd_digital_case1
USAGE
  exit 0
fi
[[ $# -eq 0 ]] || { echo "setup: unknown argument $1 (see --help)" >&2; exit 2; }
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3

# ---- nav2_msgs: the system's when one is installed, else ours (interfaces/nav2_msgs) ------
# A nav2_msgs package on AMENT_PREFIX_PATH outside this repository's install/ (a system ROS 2
# with Nav2): its path, else nothing.
system_nav2_msgs() {
  local prefix
  local IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-}; do
    [[ $prefix == "$ROOT/install/"* ]] && continue
    if [[ -f $prefix/share/nav2_msgs/package.xml ]]; then
      echo "$prefix"
      return 0
    fi
  done
  return 1
}
# The wheels' CMake export files name the include dirs of the machine that built them
# (/opt/python/cp311-cp311/...): point them at this venv's Python and numpy. Idempotent.
repoint_wheel_includes() {
  local py_inc np_inc
  py_inc="$(python -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$(python -c 'import numpy; print(numpy.get_include())')"
  if [[ ! -f $py_inc/Python.h ]]; then
    echo "setup: building nav2_msgs needs the Python 3.11 headers, no Python.h in $py_inc" \
      "(Debian/Ubuntu: apt-get install python3.11-dev)" >&2
    exit 1
  fi
  { grep -rlZF --include='*.cmake' /opt/python/cp311-cp311/ "$VIRTUAL_ENV/share" || true; } |
    xargs -0 -r sed -i -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g"
}
# colcon builds interfaces/nav2_msgs into install/nav2_msgs (~30 s) when one of its files or
# the pinned requirements changed (stamp: names, sizes, mtimes), else nothing (~10 ms).
# "system": a system ROS 2 is sourced, and its own nav2_msgs (Nav2) is used when it has one;
# "venv": the wheels' ROS 2 (Python 3.11), for which only a build against them can do.
build_nav2_msgs() {
  local found stamp want
  if [[ $1 == system ]] && found="$(system_nav2_msgs)"; then
    echo "setup: nav2_msgs from $found (not building interfaces/nav2_msgs)"
    return 0
  fi
  stamp=install/.nav2_msgs_sources.sha
  want="$(find interfaces/nav2_msgs -type f -printf '%p %s %T@\n' | sort | cat - requirements.txt |
    sha256sum)"
  if [[ -f $stamp && "$(cat "$stamp")" == "$want" && -f install/nav2_msgs/share/nav2_msgs/package.xml ]]; then
    [[ $1 == venv ]] && venv_finds_nav2_msgs
    return 0
  fi
  rm -f "$stamp"
  [[ $1 == venv ]] && repoint_wheel_includes
  echo "setup: building the nav2_msgs interfaces (interfaces/nav2_msgs, about 30 s)"
  colcon build --packages-select nav2_msgs --base-paths interfaces >/dev/null 2>build_nav2_msgs.log ||
    { cat build_nav2_msgs.log >&2; echo "setup: colcon build of nav2_msgs failed (see build_nav2_msgs.log)" >&2; exit 1; }
  [[ $1 == venv ]] && venv_finds_nav2_msgs
  echo "$want" >"$stamp"
}
# The venv's Python finds the built nav2_msgs module whatever PYTHONPATH says (a .pth file:
# a test or tool that sets its own PYTHONPATH still imports it). Idempotent.
venv_finds_nav2_msgs() {
  local pth site
  site="$ROOT/install/nav2_msgs/lib/python3.11/site-packages"
  pth="$VIRTUAL_ENV/lib/python3.11/site-packages/wmr_nav2_msgs.pth"
  [[ -f $pth && "$(cat "$pth")" == "$site" ]] || echo "$site" >"$pth"
}

if [[ -n "${ROS_DISTRO:-}" && "${WMR_USE_SYSTEM_ROS:-0}" == "1" ]]; then
  # A system ROS 2 Jazzy is sourced: build with its colcon, no venv.
  build_nav2_msgs system
  echo "setup: building wmr_controller with the system ROS's colcon"
  colcon build --packages-select wmr_controller
  exit 0
fi

# Each phase that does work says so as it starts (a cold run takes a minute or more); a run
# with nothing to do prints only its last line.
phase() { echo "setup: $*"; }
if [[ ! -x .venv/bin/python ]]; then
  phase "creating .venv ($("$PYTHON" --version 2>&1))"
  "$PYTHON" -m venv .venv
fi
touch .venv/COLCON_IGNORE  # colcon must not crawl the interface packages in the venv
stamp=.venv/.requirements.sha
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [[ ! -f $stamp || "$(cat "$stamp")" != "$want" ]]; then
  pinned="$(grep -cvE '^[[:space:]]*(#|$)' requirements.txt)"
  phase "installing the pinned requirements ($pinned packages and what they need, pip)"
  # pip's own notes about unused local indexes are noise; real errors still fail the script
  .venv/bin/python -m pip install --quiet -r requirements.txt 2> >(grep -v '^WARNING: Location' >&2)
  echo "$want" >"$stamp"
fi

# shellcheck source=scripts/env.sh
WMR_ENV_QUIET=1 source scripts/env.sh
build_nav2_msgs venv
# colcon's generated local_setup scripts expand the interpreter's path unquoted: quote it, so
# that `source install/setup.bash` works in a path with spaces too (colcon-core template bug)
quote_local_setup() {
  for f in install/local_setup.sh install/local_setup.bash install/local_setup.zsh; do
    [[ -f $f ]] && sed -i 's/"\$(\$_colcon_python_executable /"$("$_colcon_python_executable" /' "$f"
  done
  return 0
}
# Rebuild only when a file the build installs changed (name, size or mtime): a no-op run of
# this script then takes ~0.1 s instead of colcon's ~2 s (scripts/run.sh runs it each time).
# The " bytecode" suffix marks a stamp written after compileall below: an install built by an
# older setup.sh, without bytecode, is rebuilt once.
sources="$(find wmr_controller wmr_sim config resource setup.py setup.cfg package.xml \
  -type f ! -path '*/__pycache__/*' -printf '%p %s %T@\n' 2>/dev/null | sort | sha256sum) bytecode"
built=install/.wmr_sources.sha
if [[ -f $built && "$(cat "$built")" == "$sources" && -x install/wmr_controller/lib/wmr_controller/plant_sim ]]; then
  quote_local_setup
  echo "setup: ready (.venv, install/wmr_controller; nothing changed since the last build); now: source scripts/env.sh"
  exit 0
fi
rm -f "$built"
phase "building wmr_controller with colcon (into install/)"
colcon build --packages-select wmr_controller --base-paths . >/dev/null 2>build.log ||
  { cat build.log >&2; echo "setup: colcon build failed (see build.log)" >&2; exit 1; }
# the bytecode of the modules the nodes (install/) and run_closed_loop.sh's tools (the source
# tree, `python -m` from here) import, written once here: with PYTHONDONTWRITEBYTECODE set (as
# on the development machine) neither colcon nor the imports write it, and each start compiled
# its modules again
phase "compiling bytecode"
python -m compileall -q -j 0 install/wmr_controller/lib/python3.11/site-packages \
  wmr_controller wmr_sim >/dev/null
quote_local_setup
echo "$sources" >"$built"
echo "setup: ready (.venv, install/wmr_controller) in ${SECONDS} s; now: source scripts/env.sh"
