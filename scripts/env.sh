# Source this (bash) to use the PyPI-wheel ROS 2 Jazzy in .venv and the colcon install:
#   source scripts/env.sh      # then: experiment pd_digital_case1, tune ..., ct_controller --help
# It puts the executables (install/wmr_controller/lib/wmr_controller, where `ros2 run` looks)
# and the venv on PATH and sets what `source install/setup.bash` would set for this package.
# Safe to source again; paths with spaces are fine.
_wmr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_wmr_root/.venv"
_wmr_exe="$_wmr_root/install/wmr_controller/lib/wmr_controller"
# prepend each once: sourcing twice does not grow PATH
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
case ":$PATH:" in *":$_wmr_exe:"*) ;; *) export PATH="$_wmr_exe:$PATH" ;; esac
# ament_index finds the interface packages (share/<pkg>/msg) in the venv and ours in install/.
case ":${AMENT_PREFIX_PATH:-}:" in *":$_wmr_root/install/wmr_controller:"*) ;; *)
  export AMENT_PREFIX_PATH="$_wmr_root/install/wmr_controller:$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND=Agg
# What `source install/setup.bash` would add for this package (colcon's ament_python layout).
_wmr_site="$_wmr_root/install/wmr_controller/lib/python3.11/site-packages"
case ":${PYTHONPATH:-}:" in *":$_wmr_site:"*) ;; *)
  export PYTHONPATH="$_wmr_site${PYTHONPATH:+:$PYTHONPATH}" ;;
esac
# The nav2_msgs interfaces scripts/setup.sh built from interfaces/nav2_msgs (FollowPath,
# SpeedLimit): their libraries, Python modules and share/ (what its colcon setup would add).
_wmr_nav2="$_wmr_root/install/nav2_msgs"
case ":$AMENT_PREFIX_PATH:" in *":$_wmr_nav2:"*) ;; *)
  export AMENT_PREFIX_PATH="$_wmr_nav2:$AMENT_PREFIX_PATH" ;;
esac
case ":${LD_LIBRARY_PATH:-}:" in *":$_wmr_nav2/lib:"*) ;; *)
  export LD_LIBRARY_PATH="$_wmr_nav2/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;;
esac
case ":$PYTHONPATH:" in *":$_wmr_nav2/lib/python3.11/site-packages:"*) ;; *)
  export PYTHONPATH="$_wmr_nav2/lib/python3.11/site-packages:$PYTHONPATH" ;;
esac
# Every participant started from here (nodes, tests, tools) announces itself every 0.25 s, not
# Fast DDS's 3 s: a new or restarted node is discovered at once (config/fastdds_profile.xml).
if [[ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_wmr_root/config/fastdds_profile.xml"
fi
if [[ ! -d "$_wmr_exe" && -z "${WMR_ENV_QUIET:-}" ]]; then
  echo "env.sh: no build at $_wmr_exe yet: run bash \"$_wmr_root/scripts/setup.sh\"" >&2
fi
unset _wmr_root _wmr_exe _wmr_site _wmr_nav2
