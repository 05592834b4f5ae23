# Sec. 3.2, Case II (Figs. 9-10): PID computed torque, eq. 6, kp = 2, kv = 1, ki = 1 on every axis,
# q_d = [c1 t^2, c1 t^2 + c2 t, c3 sin t]. Reported: errors -0.25 to 0.00; x and theta very small;
# y starts at zero and grows to about 0.25.
# c1, c2, c3 unstated: the values the paper gives for the same form in Sec. 3.3, Case IV.
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference).
name: pid_ct_case2_quadratic
description: "PID CT, kp = 2, kv = 1, ki = 1; quadratic c1 = 0.005, c2 = 0.008, c3 = 0.001, 10 s, start at rest at the origin"
notes: "Figs. 9-10: errors -0.25 to 0.00; x, theta very small; y grows from 0 to about 0.25"
robot: bearcat_iii.yaml
controller:
  type: pid_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 2.0, d: 1.0, i: 1.0}
    y: {p: 2.0, d: 1.0, i: 1.0}
    theta: {p: 2.0, d: 1.0, i: 1.0}
trajectory:
  type: quadratic
  c1: 0.005
  c2: 0.008
  c3: 0.001
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.0, theta: 0.0, v: 0.0, omega: 0.0}
