# Sec. 3.1.1, second set (gains per axis, (x, y, theta)): PD computed torque, eq. 5,
# q_d = [c sin t, c cos t, c sin t].
# kp = (2, 20, 2), kv = (1, 1000, 1). Reported: errors increase to 0.00-0.08.
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference) -- the digital
# Case I report (y error between 0 and -0.025, actual y above the desired) is what a robot that
# starts at y = c and cannot move sideways shows: e_y = c (cos t - 1).
# c = 0.01: this set reports 0.00-0.04 with e_y ~ 0.02 ~ 2c, and 0.01 is the paper's own
# value in Sec. 3.3 (docs/reproduction.md shows the same gains at c = 0.1 and 1).
name: pd_ct_axis_kv1000
description: "PD CT, kp = (2, 20, 2), kv = (1, 1000, 1); sinusoid c = 0.01, 10 s, start at rest on q_d(0) = [0, 0.01, 0]"
notes: "text: errors 0.00 to 0.08"
robot: bearcat_iii.yaml
controller:
  type: pd_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 2.0, d: 1.0}
    y: {p: 20.0, d: 1000.0}
    theta: {p: 2.0, d: 1.0}
trajectory:
  type: sinusoid
  c: 0.01
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 0.01, theta: 0.0, v: 0.0, omega: 0.0}
