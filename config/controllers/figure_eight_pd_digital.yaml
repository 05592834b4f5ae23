# The paper's PD digital computed torque (eq. 7) on the same figure-eight, for comparison with
# point_ct and backstepping_ct. kp = kv = 4 on every axis is the best of the gains tried in
# docs/controllers.md (the paper's published kp = 2, kv = 1 does worse here).
name: figure_eight_pd_digital
description: "pd_digital, kp = kv = 4, T = 20 ms, figure-eight"
robot: bearcat_iii.yaml
controller:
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
