"""The project's topic contract: default topic name -> ROS 2 message type."""

CONTRACT_TOPICS: dict[str, str] = {
    "/desired_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/desired_path": "nav_msgs/msg/Path",
    "/plan": "nav_msgs/msg/Path",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/wheel_effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/tracking_error": "sensor_msgs/msg/JointState",
    "/clock": "rosgraph_msgs/msg/Clock",
}

# Topics whose publishers are latched (transient local durability) by contract.
TRANSIENT_LOCAL_TOPICS: frozenset[str] = frozenset({"/desired_path", "/desired_trajectory"})
# Topics that may come from best-effort publishers elsewhere (a simulator's /clock).
BEST_EFFORT_TOPICS: frozenset[str] = frozenset({"/clock"})
