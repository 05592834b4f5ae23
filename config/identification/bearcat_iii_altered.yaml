# A Bearcat III that is not the nominal one (config/bearcat_iii.yaml): mass +30 %, yaw inertia
# -25 %, CG 0.15 m ahead of the axle instead of 0.10, viscous wheel friction x2. The plant of
# config/identification/excitation.yaml, whose controller keeps the nominal model: what
# `identify` must recover from a recording (docs/controllers.md, "Know the robot").
/**:
  ros__parameters:
    robot:
      mass: 195.0
      inertia_z: 17.25
      wheel_radius: 0.203
      wheel_separation: 0.70
      cg_offset: 0.15
      wheel_inertia: 0.18
      wheel_viscous_friction: 1.0
      max_wheel_torque: 60.0
