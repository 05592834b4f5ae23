# Sec. 3.3: PD digital computed torque, eq. 7, sample period T = 20 ms (held in between, no
# computation delay), the same gains on every axis.
# Case IV, q_d = [0.005 t^2, 0.005 t^2 + 0.008 t, 0.001 sin t] (all constants from the paper).
# kp raised to 100 (kv = 1). Reported: unstable, very high errors. kp = 100 = 2 kv / T is exactly
# the edge of stability of the sampled loop (docs/reproduction.md).
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference).
name: pd_digital_case4_kp100
description: "PD digital CT, T = 20 ms, kp = 100, kv = 1, quadratic c1 = 0.005, c2 = 0.008, c3 = 0.001, 10 s, start at rest at the origin"
notes: "text: unstable, errors very high"
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 100.0, d: 1.0}
    y: {p: 100.0, d: 1.0}
    theta: {p: 100.0, d: 1.0}
  sample_period: 0.02
trajectory:
  type: quadratic
  c1: 0.005
  c2: 0.008
  c3: 0.001
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.0, theta: 0.0, v: 0.0, omega: 0.0}
