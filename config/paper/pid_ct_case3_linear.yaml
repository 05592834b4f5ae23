# Sec. 3.2, Case III (Figs. 11-12): PID computed torque, eq. 6, kp = 2, kv = 1, ki = 1 on every axis,
# q_d = [c1 t, c2 t, c3 sin t]. Reported: errors -0.01 to 0.35; theta zero; x about 0;
# y starts at zero and grows to 0.35.
# c1, c2, c3 unstated: c3 = 0.001 as in Case IV; c2 = 0.035 m/s so that the lateral drift a robot
# held at heading ~0 cannot follow, c2 t, reaches the reported 0.35 m at the end of the run;
# c1 = c2 (a 45-degree line).
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference).
name: pid_ct_case3_linear
description: "PID CT, kp = 2, kv = 1, ki = 1; linear c1 = c2 = 0.035, c3 = 0.001, 10 s, start at rest at the origin"
notes: "Figs. 11-12: errors -0.01 to 0.35; theta zero; x about 0; y grows from 0 to 0.35"
robot: bearcat_iii.yaml
controller:
  type: pid_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 2.0, d: 1.0, i: 1.0}
    y: {p: 2.0, d: 1.0, i: 1.0}
    theta: {p: 2.0, d: 1.0, i: 1.0}
trajectory:
  type: linear
  c1: 0.035
  c2: 0.035
  c3: 0.001
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.0, theta: 0.0, v: 0.0, omega: 0.0}
