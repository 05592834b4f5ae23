# Source this (bash) to use the PyPI-wheel ROS 2 Jazzy in .venv and the colcon install:
#   source scripts/env.sh      # then: experiment pd_digital_case1, tune ..., ct_controller --help
# It puts the executables (install/wmr_controller/lib/wmr_controller, where `ros2 run` looks)
# and the venv first on PATH, and the venv and the install on AMENT_PREFIX_PATH and
# PYTHONPATH, whatever was sourced before (install/setup.bash, .venv/bin/activate, this file):
# each entry once, ours in front. Safe to source again; paths with spaces are fine.
_wmr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_wmr_root/.venv"
_wmr_exe="$_wmr_root/install/wmr_controller/lib/wmr_controller"
_wmr_site="$_wmr_root/install/wmr_controller/lib/python3.11/site-packages"
# the nav2_msgs interfaces scripts/setup.sh built from interfaces/nav2_msgs (FollowPath,
# SpeedLimit): their libraries, Python modules and share/ (what its colcon setup would add)
_wmr_nav2="$_wmr_root/install/nav2_msgs"
_wmr_front() {  # _wmr_front VAR DIR...: the DIRs first in the colon list VAR, each once
  local var="$1" list dir entries=()
  shift
  list=":${!var:-}:"
  for dir in "$@"; do
    while [[ $list == *":$dir:"* ]]; do list="${list//":$dir:"/:}"; done
  done
  list="${list#:}"; list="${list%:}"
  for dir in "$@"; do entries+=("$dir"); done
  local IFS=:
  export "$var=${entries[*]}${list:+:$list}"
}
_wmr_front PATH "$_wmr_exe" "$VIRTUAL_ENV/bin"
# ament_index finds our package in install/ and the interface packages (share/<pkg>/msg) in
# the venv: both are needed, install/setup.bash alone names only the first
_wmr_front AMENT_PREFIX_PATH "$_wmr_nav2" "$_wmr_root/install/wmr_controller" "$VIRTUAL_ENV"
_wmr_front LD_LIBRARY_PATH "$_wmr_nav2/lib"
# what `source install/setup.bash` adds for this package (colcon's ament_python layout)
_wmr_front PYTHONPATH "$_wmr_nav2/lib/python3.11/site-packages" "$_wmr_site"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND=Agg
# Every participant started from here (nodes, tests, tools) announces itself every 0.25 s, not
# Fast DDS's 3 s: a new or restarted node is discovered at once (config/fastdds_profile.xml).
if [[ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_wmr_root/config/fastdds_profile.xml"
fi
if [[ ! -d "$_wmr_exe" && -z "${WMR_ENV_QUIET:-}" ]]; then
  echo "env.sh: no build at $_wmr_exe yet: run bash \"$_wmr_root/scripts/setup.sh\"" >&2
fi
unset _wmr_root _wmr_exe _wmr_site _wmr_nav2
unset -f _wmr_front
