# Sec. 3.3: PD digital computed torque, eq. 7, sample period T = 20 ms (held in between, no
# computation delay), the same gains on every axis.
# Case I with kv raised from 1 to 100, q_d = [0.01 sin t, 0.01 cos t, 0.01 sin t].
# Reported: 'does not improve the results'. kv = 100 = 2 / T is the edge of stability of the
# sampled loop (a pole at z = -1; docs/reproduction.md).
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference).
name: pd_digital_case1_kv100
description: "PD digital CT, T = 20 ms, kp = 2, kv = 100, sinusoid c = 0.01, 10 s, start at rest on q_d(0)"
notes: "text: no better than kv = 1"
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 2.0, d: 100.0}
    y: {p: 2.0, d: 100.0}
    theta: {p: 2.0, d: 100.0}
  sample_period: 0.02
trajectory:
  type: sinusoid
  c: 0.01
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.01, theta: 0.0, v: 0.0, omega: 0.0}
