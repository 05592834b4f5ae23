ct_controller:
  controller_type:
    type: string
    default_value: pd_digital
    description: Control law
    validation:
      one_of<>:
      - - pd_ct
        - pid_ct
        - pd_digital
        - point_ct
        - backstepping_ct
        - adaptive_ct
  sample_period:
    type: double
    default_value: 0.02
    description: Sample period T of the law [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 10.0
  input_timeout:
    type: double
    default_value: 0.5
    description: Odometry or reference older than this gives zero torque [s]
    validation:
      bounds<>:
      - 0.001
      - 60.0
  prediction:
    enabled:
      type: bool
      default_value: true
      description: 'Run the law on the odometry predicted, by the controller''s model
        under the commands sent, to the instant its command acts (timer trigger only:
        lockstep has no latency)'
    actuation_latency:
      type: double
      default_value: 0.0
      description: From the sample instant to when its command acts on the wheels
        (transport, the drive's cycle); the odometry's age is measured from its stamp
        [s]
      validation:
        bounds<>:
        - 0.0
        - 1.0
  integral_limit:
    type: double
    default_value: 0.0
    description: Bound on each axis' error integral, 0 for none [m s | rad s]
    validation:
      bounds<>:
      - 0.0
      - 1000000.0
  trigger:
    type: string
    default_value: timer
    description: 'What starts a sample: the timer, or (lockstep) each new odometry
      sample'
    read_only: true
    validation:
      one_of<>:
      - - timer
        - odom
  metrics_file:
    type: string
    default_value: ''
    description: Write the tracking metrics as JSON here at shutdown
  metrics_from:
    type: double
    default_value: 0.0
    description: Tracking metrics from this long after the first controlled sample
      (a scenario's metrics_from) [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 10000000.0
  use_sim_time:
    type: bool
    default_value: false
    description: Run on /clock (fast and lockstep runs)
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
  thread_priority:
    type: int
    default_value: 0
    description: 'SCHED_FIFO priority (1-99) of all the node''s threads, against tick
      jitter under load; 0: the normal scheduler. Needs CAP_SYS_NICE (else one warning)'
    read_only: true
    validation:
      bounds<>:
      - 0
      - 99
  lock_memory:
    type: bool
    default_value: false
    description: Lock the process's memory (mlockall), so no page fault delays a tick.
      Needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK (else one warning)
    read_only: true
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
  gains:
    x:
      p:
        type: double
        default_value: 2.0
        description: proportional gain Kp (kp) of axis x [1/s^2]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      d:
        type: double
        default_value: 1.0
        description: derivative gain Kv (kv) of axis x [1/s]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      i:
        type: double
        default_value: 0.0
        description: integral gain Ki (ki) of axis x [1/s^3]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
    y:
      p:
        type: double
        default_value: 2.0
        description: proportional gain Kp (kp) of axis y [1/s^2]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      d:
        type: double
        default_value: 1.0
        description: derivative gain Kv (kv) of axis y [1/s]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      i:
        type: double
        default_value: 0.0
        description: integral gain Ki (ki) of axis y [1/s^3]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
    theta:
      p:
        type: double
        default_value: 2.0
        description: proportional gain Kp (kp) of axis theta [1/s^2]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      d:
        type: double
        default_value: 1.0
        description: derivative gain Kv (kv) of axis theta [1/s]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
      i:
        type: double
        default_value: 0.0
        description: integral gain Ki (ki) of axis theta [1/s^3]
        validation:
          bounds<>:
          - 0.0
          - 1000000.0
  point_ct:
    lookahead:
      type: double
      default_value: 0.2
      description: Distance of P ahead of the axle midpoint [m]
      validation:
        bounds<>:
        - 0.001
        - 10.0
    feasibility_tol:
      type: double
      default_value: 0.001
      description: Lateral axle speed |A(q_d) dq_d| above which the reference is projected
        [m/s]
      validation:
        bounds<>:
        - 1.0e-09
        - 10.0
    hold_speed:
      type: double
      default_value: 0.001
      description: 'CG on the axle: below this reference speed the projected heading
        is held [m/s]'
      validation:
        bounds<>:
        - 0.0
        - 10.0
  backstepping_ct:
    k_x:
      type: double
      default_value: 4.0
      description: Along-track gain of the kinematic law [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_y:
      type: double
      default_value: 49.0
      description: Cross-track gain of the kinematic law [1/m^2]
      validation:
        bounds<>:
        - 0.0
        - 10000.0
    k_theta:
      type: double
      default_value: 14.0
      description: Heading gain of the kinematic law [1/m]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_v:
      type: double
      default_value: 15.0
      description: Forward-speed loop gain [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_omega:
      type: double
      default_value: 15.0
      description: Yaw-rate loop gain [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    feasibility_tol:
      type: double
      default_value: 0.001
      description: Lateral axle speed |A(q_d) dq_d| above which the reference is projected
        [m/s]
      validation:
        bounds<>:
        - 1.0e-09
        - 10.0
    hold_speed:
      type: double
      default_value: 0.001
      description: 'CG on the axle: below this reference speed the projected heading
        is held [m/s]'
      validation:
        bounds<>:
        - 0.0
        - 10.0
  adaptive_ct:
    k_x:
      type: double
      default_value: 4.0
      description: Along-track gain of the kinematic law [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_y:
      type: double
      default_value: 49.0
      description: Cross-track gain of the kinematic law [1/m^2]
      validation:
        bounds<>:
        - 0.0
        - 10000.0
    k_theta:
      type: double
      default_value: 14.0
      description: Heading gain of the kinematic law [1/m]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_v:
      type: double
      default_value: 15.0
      description: Forward-speed loop gain [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    k_omega:
      type: double
      default_value: 15.0
      description: Yaw-rate loop gain [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    gamma_reduced_mass:
      type: double
      default_value: 0.0
      description: Gradient adaptation gain of m_v (relative to its model value) [1/s]
      validation:
        bounds<>:
        - 0
        - 1000000.0
    gamma_mass_cg_offset:
      type: double
      default_value: 0.0
      description: Gradient adaptation gain of m d (relative to m_v) [1/s]
      validation:
        bounds<>:
        - 0
        - 1000000.0
    gamma_wheel_viscous_friction:
      type: double
      default_value: 0.0
      description: Gradient adaptation gain of c (relative to its model value) [1/s]
      validation:
        bounds<>:
        - 0
        - 1000000.0
    gamma_reduced_inertia:
      type: double
      default_value: 0.0
      description: Gradient adaptation gain of I_w (relative to its model value) [1/s]
      validation:
        bounds<>:
        - 0
        - 1000000.0
    window:
      type: double
      default_value: 1.0
      description: Window of the prediction-error term (AD4) [s]
      validation:
        bounds<>:
        - 0.05
        - 60.0
    covariance:
      type: double
      default_value: 100.0
      description: 'Initial standard deviation of AD4''s estimate, relative to each
        parameter''s scale (large: the model''s theta_0 is a weak prior)'
      validation:
        bounds<>:
        - 0.0
        - 1000000.0
    forgetting:
      type: double
      default_value: 1.0
      description: 'Forgetting factor of AD4 per window (1: none)'
      validation:
        bounds<>:
        - 0.5
        - 1.0
    robust:
      type: string
      default_value: none
      description: 'Robustness of AD3: none, sigma, dead_zone'
      validation:
        one_of<>:
        - - none
          - sigma
          - dead_zone
    sigma:
      type: double
      default_value: 0.01
      description: sigma-modification leak towards theta_0 [1/s]
      validation:
        bounds<>:
        - 0.0
        - 1000.0
    dead_zone:
      type: double
      default_value: 0.001
      description: No AD3 step while hypot(s_v, s_omega) is below
      validation:
        bounds<>:
        - 0
        - 10
    min_factor:
      type: double
      default_value: 0.25
      description: m_v, I_w at least this times the model's
      validation:
        bounds<>:
        - 0.001
        - 1.0
    max_factor:
      type: double
      default_value: 4.0
      description: m_v, I_w, c at most this times the model's
      validation:
        bounds<>:
        - 1.0
        - 1000.0
    max_cg_offset:
      type: double
      default_value: 0.5
      description: '|m d| at most this times the largest m_v [m]'
      validation:
        bounds<>:
        - 0.0
        - 10.0
    freeze:
      type: bool
      default_value: false
      description: Hold the estimate (no adaptation)
    keep_estimate:
      type: bool
      default_value: true
      description: 'On ct_controller, new law parameters continue from the estimate
        learnt so far (false: from the model''s; setting it false resets the estimate)'
    feasibility_tol:
      type: double
      default_value: 0.001
      description: Lateral axle speed |A(q_d) dq_d| above which the reference is projected
        [m/s]
      validation:
        bounds<>:
        - 1.0e-09
        - 10.0
    hold_speed:
      type: double
      default_value: 0.001
      description: 'CG on the axle: below this reference speed the projected heading
        is held [m/s]'
      validation:
        bounds<>:
        - 0.0
        - 10.0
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
