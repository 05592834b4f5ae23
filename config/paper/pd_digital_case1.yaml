# Sec. 3.3, Case I (Figs. 13-14): PD digital computed torque, T = 20 ms, kp = 2, kv = 1 on
# every axis, q_d = [0.01 sin t, 0.01 cos t, 0.01 sin t].
# Reported: x and theta errors almost zero; y error oscillating between 0.000 and -0.025.
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run,
# the robot at rest on q_d(0) = [0, 0.01, 0].
name: pd_digital_case1
description: "PD digital CT, T = 20 ms, kp = 2, kv = 1, sinusoid c = 0.01, 10 s, start at rest on q_d(0)"
notes: "Figs. 13-14: x, theta almost 0; y error 0.000 to -0.025; actual y above the desired"
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 2.0, d: 1.0}
    y: {p: 2.0, d: 1.0}
    theta: {p: 2.0, d: 1.0}
  sample_period: 0.02
trajectory:
  type: sinusoid
  c: 0.01
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.01, theta: 0.0, v: 0.0, omega: 0.0}
