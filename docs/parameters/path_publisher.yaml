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
          - excitation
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
    modulation:
      type: double
      default_value: 0.6
      description: 'Trajectory: excitation: speed swing eps, speed x (1 +- eps)'
      read_only: true
    modulation_period:
      type: double
      default_value: 7.3
      description: 'Trajectory: excitation: period of the speed swing [s]'
      read_only: true
  sample_period:
    type: double
    default_value: 0.02
    description: 'Sample period T: the time between reference points (the controller''s
      T) [s]'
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
    description: 'Window republish period (lockstep: of robot time, at the /odom of
      that time) [s]'
    validation:
      bounds<>:
      - 0.001
      - 60.0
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
  use_sim_time:
    type: bool
    default_value: false
    description: Run on /clock (fast and lockstep runs)
  start_on_odometry:
    type: bool
    default_value: true
    description: 'On the wall clock, the analytic reference starts with the robot,
      at the first /odom stamp, and no window is published before it (false: at this
      node''s start); on sim time both start at 0'
    read_only: true
  lockstep:
    participate:
      type: bool
      default_value: false
      description: Take part in the lockstep handshake (plant_sim's lockstep.participants
        lists us)
      read_only: true
    readers:
      type: string_array
      default_value: []
      description: 'Nodes that must be matched readers of what we publish before we
        say ready for t = 0, in every clock mode (each subscribes to one of our topics,
        and every compatible subscription there is matched): a writer sends to matched
        readers only. run_closed_loop names the recorder, so the bag holds everything
        from t = 0'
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
    lag:
      type: double
      default_value: 0.0
      description: 'Lockstep, while no plan has come: robot time may run this far
        ahead of the last /odom handled, as far as the windows cover (0: it waits
        for this node at every sample). At most 998 samples (the /odom history then
        keeps 1000); 0 when a planner takes part in the handshake (a plan ends the
        lag, with a warning) [s]'
      read_only: true
      validation:
        bounds<>:
        - 0.0
        - 3600.0
  nice:
    type: int
    default_value: 0
    description: 'Raise the nice value of all the node''s threads by this at start
      (any user may): a lockstep participant robot time does not wait for at every
      sample then yields the CPU to the plant and the controller (faster on an idle
      machine, slower beside other jobs: docs/performance.md); 0: unchanged'
    read_only: true
    validation:
      bounds<>:
      - 0
      - 19
  cpu_affinity:
    type: int_array
    default_value: []
    description: 'The CPUs all the node''s threads may run on (the DDS threads too),
      set at start (any user may): run_closed_loop puts the plant and the controller
      of a lockstep run on one CPU, which they take in turn, and the other nodes on
      the rest (docs/performance.md); []: unchanged. A CPU not available to the process:
      one warning, unchanged'
    read_only: true
    validation:
      gt_eq<>:
      - 0
  plan:
    max_speed:
      type: double
      default_value: 0.5
      description: 'Plans: speed limit [m/s]'
      validation:
        bounds<>:
        - 0.001
        - 10.0
    max_acceleration:
      type: double
      default_value: 0.5
      description: 'Plans: tangential acceleration limit [m/s^2]'
      validation:
        bounds<>:
        - 0.001
        - 20.0
    max_lateral_acceleration:
      type: double
      default_value: 1.0
      description: 'Plans: lateral acceleration limit (v^2 kappa) [m/s^2]'
      validation:
        bounds<>:
        - 0.001
        - 20.0
    max_yaw_rate:
      type: double
      default_value: 1.5
      description: 'Plans: yaw rate limit [rad/s]'
      validation:
        gt_eq<>:
        - 0.001
    max_yaw_acceleration:
      type: double
      default_value: 3.0
      description: 'Plans: yaw acceleration limit [rad/s^2]'
      validation:
        gt_eq<>:
        - 0.001
    smoothing_time:
      type: double
      default_value: 0.5
      description: 'Plans: width of the time law''s two moving averages (continuous
        jerk) [s]'
      validation:
        bounds<>:
        - 0.001
        - 10.0
    torque_fraction:
      type: double
      default_value: 0.5
      description: 'Plans: share of robot.max_wheel_torque the reference may demand
        (the rest is left to feedback); accelerations are scaled down until it holds'
      validation:
        bounds<>:
        - 0.001
        - 1.0
    corridor:
      type: double
      default_value: 0.04
      description: 'Plans: the reference''s axle path stays within 0.9 corridor of
        the plan''s polyline [m]'
      validation:
        bounds<>:
        - 0.001
        - 100.0
    min_spacing:
      type: double
      default_value: 0.001
      description: 'Plans: poses closer than this to the previous one are dropped
        [m]'
      validation:
        bounds<>:
        - 1.0e-06
        - 100.0
    pivot_angle:
      type: double
      default_value: 2.0
      description: 'Plans: corners sharper than this are a stop and an in-place turn
        [rad]'
      validation:
        bounds<>:
        - 0.001
        - 3.141592653589793
    goal_yaw_tolerance:
      type: double
      default_value: 0.05
      description: 'Plans: a goal yaw farther than this from the arrival heading:
        turn in place [rad]'
      validation:
        bounds<>:
        - 0.001
        - 3.141592653589793
    cusps:
      type: string
      default_value: stop
      description: 'Plans: at a change of driving direction stop and reverse, or refuse
        the plan'
      validation:
        one_of<>:
        - - stop
          - refuse
    same_tolerance:
      type: double
      default_value: 0.001
      description: 'Plans: a plan this close to the current one (m and rad) changes
        nothing [m]'
      validation:
        gt_eq<>:
        - 1.0e-06
    max_join_distance:
      type: double
      default_value: 1.0
      description: 'Plans: a plan farther than this from the robot (and from its reference,
        where the robot is on it) is refused [m]'
      validation:
        gt_eq<>:
        - 0.001
    rejoin_distance:
      type: double
      default_value: 0.25
      description: 'Plans: a robot farther than this from the reference is joined
        from its own state (/odom), at a plan and at once (the governor of a large
        error) [m]'
      validation:
        gt_eq<>:
        - 0.001
    blend_time:
      type: double
      default_value: 2.0
      description: 'Plans: a join from a reference that is not a plan''s drive (an
        analytic one, the robot''s state) is blended in over this time (or 1/2, 1/4
        of it) [s]'
      validation:
        bounds<>:
        - 0.001
        - 60.0
    blend_min_speed:
      type: double
      default_value: 0.05
      description: 'Plans: slower than this during a join: defer the plan (then stop
        and start) [m/s]'
      validation:
        gt_eq<>:
        - 0.001
    blend_max_heading:
      type: double
      default_value: 0.5
      description: 'Plans: a start from rest within this of the heading curves onto
        the plan (no in-place turn); a larger heading change at a blend: stop, turn,
        start [rad]'
      validation:
        bounds<>:
        - 0.001
        - 3.141592653589793
    max_defer:
      type: double
      default_value: 1.0
      description: 'Plans: a plan that cannot be blended in yet is retried for this
        long [s]'
      validation:
        gt_eq<>:
        - 0.001
    retry_period:
      type: double
      default_value: 0.2
      description: 'Plans: a deferred plan is retried this often (robot time); the
        robot''s distance from its reference is checked at each /odom [s]'
      validation:
        bounds<>:
        - 0.001
        - 60.0
    max_poses:
      type: int
      default_value: 1000000
      description: 'Plans: a plan with more poses is refused'
      validation:
        bounds<>:
        - 1
        - 10000000
    identity_yaws:
      type: string
      default_value: auto
      description: 'Plans whose poses but the last all have the identity orientation:
        auto (no direction where yaw 0 cannot be the heading: a segment off the x
        axis, or a goal yaw not 0), none (never a direction: driven forwards), orientation
        (yaw 0 is a heading like any other)'
      validation:
        one_of<>:
        - - auto
          - orientation
          - none
    goal_yaw:
      type: bool
      default_value: true
      description: 'Plans: the last pose''s orientation is the goal yaw, whatever
        its value (false: the goal is a position only)'
    on_refusal:
      type: string
      default_value: stop
      description: 'Plans: a refused plan either stops the robot on the path it has
        (brake to rest within the limits and stay: never carry on to the old goal)
        or holds the current reference (carries on to its end); a warning either way'
      validation:
        one_of<>:
        - - stop
          - hold
    warn_distance:
      type: double
      default_value: 0.3
      description: 'Plans: warn (once per plan) when a plan starts farther than this
        from the robot [m]'
      validation:
        gt_eq<>:
        - 0.001
    max_duration:
      type: double
      default_value: 600.0
      description: 'Plans: warn when a plan''s reference lasts longer than this [s]'
      validation:
        gt_eq<>:
        - 0.001
  follow_path:
    enabled:
      type: bool
      default_value: true
      description: Serve the follow_path action
      read_only: true
    controller_ids:
      type: string_array
      default_value:
      - FollowPath
      description: 'follow_path: the controller ids a goal may name (an empty id:
        the first), as Nav2''s controller_plugins'
      read_only: true
    controller_laws:
      type: string_array
      default_value:
      - ct_controller
      description: 'follow_path: the law each controller id names (one per id): the
        law ct_controller runs (''ct_controller'': whichever it is configured with)'
      read_only: true
    goal_checker_id:
      type: string
      default_value: general_goal_checker
      description: 'follow_path: the goal checker id a goal may name (an empty id:
        this one)'
      read_only: true
    progress_checker_id:
      type: string
      default_value: progress_checker
      description: 'follow_path: the progress checker id a goal may name (an empty
        id: this one)'
      read_only: true
    xy_goal_tolerance:
      type: double
      default_value: 0.25
      description: 'Goal checker: the goal is reached within this distance of its
        position [m]'
      validation:
        gt_eq<>:
        - 0.001
    yaw_goal_tolerance:
      type: double
      default_value: 0.25
      description: 'Goal checker: ... and this far from its yaw [rad]'
      validation:
        bounds<>:
        - 0.001
        - 3.141592653589793
    stateful:
      type: bool
      default_value: true
      description: 'Goal checker: once within xy_goal_tolerance, only the yaw is checked
        (until the next path)'
    required_movement_radius:
      type: double
      default_value: 0.5
      description: 'Progress checker: the robot must move this far ... [m]'
      validation:
        gt_eq<>:
        - 0.001
    movement_time_allowance:
      type: double
      default_value: 10.0
      description: 'Progress checker: ... within this time (robot time), else FAILED_TO_MAKE_PROGRESS
        [s]'
      validation:
        gt_eq<>:
        - 0.001
    feedback_period:
      type: double
      default_value: 0.1
      description: 'follow_path: feedback every this much robot time (at the /odom
        of that time) [s]'
      validation:
        gt_eq<>:
        - 0.001
    odometry_timeout:
      type: double
      default_value: 0.5
      description: 'follow_path: odometry older than this aborts the goal (TF_ERROR:
        no robot pose) [s]'
      validation:
        gt_eq<>:
        - 0.001
  lifecycle:
    type: bool
    default_value: false
    description: 'A managed node (Nav2''s lifecycle_manager): unconfigured at start,
      follow_path goals only while active; false: configured and active from the start'
    read_only: true
  robot:
    mass:
      type: double
      default_value: 150.0
      description: 'Robot model: mass of the whole robot [kg]'
      read_only: true
      validation:
        gt<>:
        - 0.0
    inertia_z:
      type: double
      default_value: 23.0
      description: 'Robot model: yaw inertia about the CG [kg m^2]'
      read_only: true
      validation:
        gt<>:
        - 0.0
    wheel_radius:
      type: double
      default_value: 0.203
      description: 'Robot model: driven wheel radius r [m]'
      read_only: true
      validation:
        gt<>:
        - 0.0
    wheel_separation:
      type: double
      default_value: 0.7
      description: 'Robot model: distance 2b between the driven wheels'' contact points
        [m]'
      read_only: true
      validation:
        gt<>:
        - 0.0
    cg_offset:
      type: double
      default_value: 0.1
      description: 'Robot model: CG ahead of the axle midpoint, d (0: on the axle)
        [m]'
      read_only: true
    wheel_inertia:
      type: double
      default_value: 0.18
      description: 'Robot model: per wheel: wheel + rotor reflected through the gearbox
        [kg m^2]'
      read_only: true
      validation:
        gt_eq<>:
        - 0.0
    wheel_viscous_friction:
      type: double
      default_value: 0.5
      description: 'Robot model: per wheel, viscous friction c [N m s/rad]'
      read_only: true
      validation:
        gt_eq<>:
        - 0.0
    max_wheel_torque:
      type: double
      default_value: 60.0
      description: 'Robot model: per wheel motor torque limit [N m]'
      read_only: true
      validation:
        gt<>:
        - 0.0
  strict:
    type: bool
    default_value: false
    description: Unknown names (a typo of a name) are an error, not a warning
    read_only: true
