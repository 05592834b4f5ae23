# Point computed torque (docs/controllers.md, eqs. PC1-PC7) on a feasible figure-eight of the
# axle point (Gerono lemniscate, a = 2 m, peak speed 0.5 m/s, one lap = 35.5 s), T = 20 ms.
# P is 0.2 m ahead of the axle; PD on P's x, y (theta entries are not used by this law).
name: figure_eight_point_ct
description: "point_ct, L = 0.2 m, kp = 49, kv = 14 on P's x, y, T = 20 ms, figure-eight"
robot: bearcat_iii.yaml
controller:
  type: point_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 49.0, d: 14.0}
    y: {p: 49.0, d: 14.0}
    theta: {p: 49.0, d: 14.0}
  lookahead: 0.2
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
