# adaptive_ct (docs/controllers.md, "Know the robot") on the figure-eight of
# controllers/figure_eight_backstepping_ct.yaml: the same kinematic gains, T = 20 ms, starting
# from the nominal model (config/bearcat_iii.yaml) and learning the plant's reduced dynamics.
# A sweep over plant variations sets it beside the fixed laws: sweeps/adaptive_vs_fixed.yaml.
name: figure_eight_adaptive_ct
description: "adaptive_ct, k = (4, 49, 14, 15, 15), T = 20 ms, figure-eight, from the nominal model"
robot: bearcat_iii.yaml
controller:
  type: adaptive_ct
  k_x: 4.0
  k_y: 49.0
  k_theta: 14.0
  k_v: 15.0
  k_omega: 15.0
  sample_period: 0.02
trajectory:
  type: figure_eight
  size: 2.0
  peak_speed: 0.5
duration: 36.0
integration_step: 0.001
# At rest on the reference pose q_d(0) while the reference already moves at 0.5 m/s: the first
# seconds are a transient; the metrics start at metrics_from.
initial_state: {x: 0.07071068, y: 0.07071068, theta: 0.78539816, v: 0.0, omega: 0.0}
metrics_from: 3.0
