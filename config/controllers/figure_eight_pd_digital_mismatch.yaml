# As figure_eight_pd_digital.yaml, with the controller's model 20 % off the plant in mass and
# yaw inertia (the plant is bearcat_iii.yaml): model mismatch.
name: figure_eight_pd_digital_mismatch
description: "pd_digital, kp = kv = 4, T = 20 ms, figure-eight, model x1.2"
robot: bearcat_iii.yaml
controller:
  robot: {scale: {mass: 1.2, inertia_z: 1.2}}
  type: pd_digital
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 4.0, d: 4.0}
    y: {p: 4.0, d: 4.0}
    theta: {p: 4.0, d: 4.0}
  sample_period: 0.02
trajectory:
  type: figure_eight
  size: 2.0
  peak_speed: 0.5
duration: 36.0
integration_step: 0.001
# At rest on the reference pose q_d(0) while the reference already moves at 0.5 m/s: the first
# seconds are a transient; the metrics (targets: after 3 s) start at metrics_from.
initial_state: {x: 0.07071068, y: 0.07071068, theta: 0.78539816, v: 0.0, omega: 0.0}
metrics_from: 3.0
