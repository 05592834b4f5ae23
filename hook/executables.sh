# the executables of lib/wmr_controller on PATH (listed in colcon.pkg; `ros2 run` needs no PATH)
_colcon_prepend_unique_value PATH "$COLCON_CURRENT_PREFIX/lib/wmr_controller"
