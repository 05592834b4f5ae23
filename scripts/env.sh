# Source this to use the PyPI-wheel ROS 2 Jazzy in .venv and the colcon install.
_wmr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_wmr_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# ament_index finds the interface packages (share/<pkg>/msg) in the venv and ours in install/.
export AMENT_PREFIX_PATH="$_wmr_root/install/wmr_controller:$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND=Agg
unset _wmr_root
# What `source install/setup.bash` would add for this package (colcon's ament_python layout).
_wmr_site="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/install/wmr_controller/lib/python3.11/site-packages"
export PYTHONPATH="$_wmr_site${PYTHONPATH:+:$PYTHONPATH}"
unset _wmr_site
# Every participant started from here (nodes, tests, tools) announces itself every 0.25 s, not
# Fast DDS's 3 s: a new or restarted node is discovered at once (config/fastdds_profile.xml).
if [[ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/config/fastdds_profile.xml"
fi
