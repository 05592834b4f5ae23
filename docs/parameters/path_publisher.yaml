path_publisher:
  trajectory:
    type:
      type: string
      default_value: figure_eight
      description: Analytic reference
      read_only: true
      validation:
        one_of<>:
        - - sinusoid
          - quadratic
          - linear
          - line
          - circle
          - figure_eight
          - waypoints
          - hold
    c:
      type: double
      default_value: 0.5
      description: 'Trajectory: sinusoid amplitude: q = [c sin t, c cos t, c sin t]
        [m | rad]'
      read_only: true
    c1:
      type: double
      default_value: 0.1
      description: 'Trajectory: quadratic/linear coefficient of x and y [m/s^2 | m/s]'
      read_only: true
    c2:
      type: double
      default_value: 0.1
      description: 'Trajectory: quadratic/linear coefficient of y [m/s]'
      read_only: true
    c3:
      type: double
      default_value: 0.1
      description: 'Trajectory: quadratic/linear heading amplitude: theta = c3 sin
        t [rad]'
      read_only: true
    speed:
      type: double
      default_value: 0.3
      description: 'Trajectory: line/circle speed of the axle point [m/s]'
      read_only: true
    heading:
      type: double
      default_value: 0.0
      description: 'Trajectory: line direction [rad]'
      read_only: true
    start:
      type: double_array
      default_value:
      - 0.0
      - 0.0
      description: 'Trajectory: line start of the axle point [m]'
      read_only: true
      validation:
        fixed_size<>:
        - 2
    radius:
      type: double
      default_value: 1.0
      description: 'Trajectory: circle radius [m]'
      read_only: true
    center:
      type: double_array
      default_value:
      - 0.0
      - 0.0
      description: 'Trajectory: circle center [m]'
      read_only: true
      validation:
        fixed_size<>:
        - 2
    size:
      type: double
      default_value: 2.0
      description: 'Trajectory: figure-eight half width a [m]'
      read_only: true
    peak_speed:
      type: double
      default_value: 0.5
      description: 'Trajectory: figure-eight peak speed of the axle point [m/s]'
      read_only: true
    points:
      type: double_array
      default_value:
      - 0.0
      - 0.0
      - 2.0
      - 0.0
      - 2.0
      - 2.0
      description: 'Trajectory: waypoints of the axle point, flat: [x0, y0, x1, y1,
        ...] [m]'
      read_only: true
      validation:
        size_gt<>:
        - 3
    max_speed:
      type: double
      default_value: 0.5
      description: 'Trajectory: waypoints speed limit [m/s]'
      read_only: true
    max_acceleration:
      type: double
      default_value: 0.5
      description: 'Trajectory: waypoints acceleration limit [m/s^2]'
      read_only: true
    pose:
      type: double_array
      default_value:
      - 0.0
      - 0.0
      - 0.0
      description: 'Trajectory: hold: the pose held at rest [m, m, rad]'
      read_only: true
      validation:
        fixed_size<>:
        - 3
  point_spacing:
    type: double
    default_value: 0.02
    description: Time between reference points; the controller's T [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 10.0
  horizon:
    type: double
    default_value: 2.0
    description: Look-ahead of each window [s]
    validation:
      bounds<>:
      - 0.01
      - 3600.0
  publish_period:
    type: double
    default_value: 0.5
    description: Window republish period [s]
    validation:
      bounds<>:
      - 0.001
      - 60.0
  plan:
    max_speed:
      type: double
      default_value: 0.5
      description: Speed limit for /plan paths [m/s]
      validation:
        bounds<>:
        - 0.001
        - 10.0
    max_acceleration:
      type: double
      default_value: 0.5
      description: Acceleration limit for /plan paths [m/s^2]
      validation:
        bounds<>:
        - 0.001
        - 20.0
  frame_id:
    type: string
    default_value: odom
    description: Frame of the reference
  display_duration:
    type: double
    default_value: 60.0
    description: Length of /desired_path for unbounded references [s]
    validation:
      bounds<>:
      - 0.1
      - 3600.0
  robot:
    cg_offset:
      type: double
      default_value: 0.1
      description: CG ahead of the axle, for the feasible families [m]
      read_only: true
  use_sim_time:
    type: bool
    default_value: false
    description: Run on /clock (fast and lockstep runs)
  start_on_odometry:
    type: bool
    default_value: true
    description: 'On the wall clock, the analytic reference starts with the robot,
      at the first /odom stamp (false: at this node''s start); on sim time both start
      at 0'
    read_only: true
  lockstep:
    participate:
      type: bool
      default_value: false
      description: Take part in the lockstep handshake (plant_sim's lockstep.participants
        lists us)
      read_only: true
    silence_timeout:
      type: double
      default_value: 6.0
      description: 'Lockstep: with nothing left to do, no new sample for this long
        ends the run with an error (the plant is stopped or dead) [s]'
      read_only: true
      validation:
        bounds<>:
        - 0.1
        - 3600.0
