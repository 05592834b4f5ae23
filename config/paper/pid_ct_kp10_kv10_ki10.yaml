# Sec. 3.2, Case I: PID computed torque, eq. 6, q_d = [c sin t, c cos t, c sin t], the same gains
# on x, y, theta (no integral limit).
# kp = 10, kv = ki = 10. Reported: errors 0.00-3.15; theta and x improve, y a little worse
# but oscillating less.
# Unstated in the paper, chosen here (the same for every scenario of config/paper/): a 10 s run;
# the robot at rest on q_d(0) (motors off, placed at the start of the reference) -- the digital
# Case I report (y error between 0 and -0.025, actual y above the desired) is what a robot that
# starts at y = c and cannot move sideways shows: e_y = c (cos t - 1).
# c = 1.0: the errors this set reports are metres (2.75, 3.15, -17.00), and in the
# linear regime max|e_y| is ~2c whatever the gains (docs/reproduction.md, sweep of c), so c ~ 1.
name: pid_ct_kp10_kv10_ki10
description: "PID CT, kp = 10, kv = 10, ki = 10; sinusoid c = 1.0, 10 s, start at rest on q_d(0) = [0, 1.0, 0]"
notes: "text: errors 0.00 to 3.15; theta and x better, y slightly worse"
robot: bearcat_iii.yaml
controller:
  type: pid_ct
  gains:  # ros2_control's pid vocabulary: p = Kp, d = Kv, i = Ki
    x: {p: 10.0, d: 10.0, i: 10.0}
    y: {p: 10.0, d: 10.0, i: 10.0}
    theta: {p: 10.0, d: 10.0, i: 10.0}
trajectory:
  type: sinusoid
  c: 1.0
duration: 10.0
integration_step: 0.001
initial_state: {x: 0.0, y: 1.0, theta: 0.0, v: 0.0, omega: 0.0}
