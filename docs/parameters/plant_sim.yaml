plant_sim:
  clock_mode:
    type: string
    default_value: realtime
    description: 'realtime: wall clock; fast: own /clock at real_time_factor; lockstep:
      advance one period once every participant has answered'
    read_only: true
    validation:
      one_of<>:
      - - realtime
        - fast
        - lockstep
  integration_step:
    type: double
    default_value: 0.001
    description: RK4 step of the plant [s]
    read_only: true
    validation:
      bounds<>:
      - 1.0e-06
      - 0.1
  sample_period:
    type: double
    default_value: 0.02
    description: 'Sample period T: odometry every T (lockstep: robot time advances
      by T per sample); in realtime and fast a command labelled with another sample
      period, or off the plant''s sample instants, is refused [s]'
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 10.0
  real_time_factor:
    type: double
    default_value: 10.0
    description: Sim seconds per wall second in fast mode
    validation:
      bounds<>:
      - 0.001
      - 10000.0
  command_timeout:
    type: double
    default_value: 0.5
    description: Zero torque after this long without a valid command [s]
    validation:
      bounds<>:
      - 0.001
      - 60.0
  command_stamps:
    type: bool
    default_value: true
    description: 'Realtime and fast: a command stamped by its source (ct_controller''s
      label <node>@<t ns>/<T ns>) is refused when older than command_timeout on arrival
      or not newer than that source''s last one (fast: or not at one of the plant''s
      sample instants); false when the controller''s clock is not the plant''s (another
      machine, clocks not synchronized)'
  duration:
    type: double
    default_value: 0.0
    description: Stop after this much robot time, 0 for never [s]
    validation:
      bounds<>:
      - 0.0
      - 10000000.0
  min_odom_subscribers:
    type: int
    default_value: 1
    description: Robot time starts once /odom has this many matched subscribers (2
      with a recorder)
    validation:
      bounds<>:
      - 0
      - 100
  lockstep_settle:
    type: double
    default_value: 0.3
    description: Wall time between everyone ready and t = 0, for discovery to complete
      on the far side [s]
    validation:
      bounds<>:
      - 0.0
      - 60.0
  lockstep:
    controller:
      type: string
      default_value: ct_controller
      description: 'Node name of the loop''s controller: in lockstep only its labelled
        answer to the current sample drives the robot'
      read_only: true
    participants:
      type: string_array
      default_value: []
      description: 'Nodes robot time waits for: before t = 0 until each is ready (realtime,
        fast: on the graph; with lockstep.recorder among them, each other says ready
        once the recorder reads what it writes), and in lockstep at each sample (the
        controller by its answer, path_publisher and recorder by what they allow;
        each runs with lockstep.participate)'
      read_only: true
    recorder:
      type: string
      default_value: recorder
      description: 'Node name of the participant that records the run: it does not
        affect the result, so robot time may run ahead of its acknowledgements by
        lockstep.recorder_lag samples (the last sample waits for it: nothing is lost)'
      read_only: true
    recorder_lag:
      type: int
      default_value: 100
      description: 'Lockstep: samples robot time may run ahead of the recorder''s
        acknowledgement (0: it is waited for at every sample); at most the recorder''s
        history depth - 2'
      read_only: true
      validation:
        bounds<>:
        - 0
        - 998
    timeout:
      type: double
      default_value: 3.0
      description: Wall time without the answers of a sample (or, before t = 0, start_timeout)
        after which the run ends with an error naming who is missing [s]
      validation:
        bounds<>:
        - 0.1
        - 3600.0
    start_timeout:
      type: double
      default_value: 30.0
      description: Wall time to wait for every participant to be ready before giving
        up [s]
      validation:
        bounds<>:
        - 0.1
        - 3600.0
  odom_frame:
    type: string
    default_value: odom
    description: Odometry frame id
  base_frame:
    type: string
    default_value: base_link
    description: Body frame id (at the CG)
  left_wheel_joint:
    type: string
    default_value: left_wheel_joint
    description: Joint name of the left wheel
  right_wheel_joint:
    type: string
    default_value: right_wheel_joint
    description: Joint name of the right wheel
  use_sim_time:
    type: bool
    default_value: false
    description: 'Run on /clock (never for the plant: it publishes it)'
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
  initial_state:
    x:
      type: double
      default_value: 0.0
      description: Initial x of the CG [m]
      read_only: true
    y:
      type: double
      default_value: 0.0
      description: Initial y of the CG [m]
      read_only: true
    theta:
      type: double
      default_value: 0.0
      description: Initial theta of the CG [rad]
      read_only: true
    v:
      type: double
      default_value: 0.0
      description: Initial v of the CG [m/s]
      read_only: true
    omega:
      type: double
      default_value: 0.0
      description: Initial omega of the CG [rad/s]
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
