# Sec. 3.1.1, first set (the same kp, kv on x, y, theta): PD computed torque, eq. 5,
# q_d = [c sin t, c cos t, c sin t].
# kp = 100, kv = 10. Reported: 'does not make the solution any better' (than kp = 10, kv = 1).
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference) -- the digital
# Case I report (y error between 0 and -0.025, actual y above the desired) is what a robot that
# starts at y = c and cannot move sideways shows: e_y = c (cos t - 1).
# c = 1.0: the errors this set reports are metres (6.20, 4.25, 2.00), and in the
# linear regime max|e_y| is ~2c whatever the gains (docs/reproduction.md, sweep of c), so c ~ 1.
name: pd_ct_same_kp100_kv10
description: "PD CT, kp = 100, kv = 10; sinusoid c = 1.0, 10 s, start at rest on q_d(0) = [0, 1.0, 0]"
notes: "text: no better than kp = 10, kv = 1"
robot: bearcat_iii.yaml
controller:
  type: pd_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 100.0, d: 10.0}
    y: {p: 100.0, d: 10.0}
    theta: {p: 100.0, d: 10.0}
trajectory:
  type: sinusoid
  c: 1.0
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 1.0, theta: 0.0, v: 0.0, omega: 0.0}
