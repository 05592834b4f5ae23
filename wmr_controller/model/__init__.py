"""The robot: Bearcat III's dynamics (eq. 1 and its reduced form), the RK4 integrator and the
robot parameter file. The controller's laws cancel this model; the simulator (wmr_sim) takes
it as its truth."""

from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters
from wmr_controller.model.integrator import Plant, RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file

__all__ = ["DiffDriveModel", "Plant", "RobotParameters", "RobotState", "robot_from_parameter_file"]
