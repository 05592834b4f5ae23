nav_client:
  source:
    type: string
    default_value: grid_50cm
    description: 'The plan: an example of plan_examples, or file'
    validation:
      one_of<>:
      - - grid_50cm
        - grid_5cm
        - noisy_polyline
        - zigzag
        - smooth_spline
        - reverse_cusp
        - file
  file:
    type: string
    default_value: ''
    description: 'source file: YAML (poses: [[x, y, yaw], ...]) or CSV x, y, yaw'
  mode:
    type: string
    default_value: replan
    description: 'After the first plan: nothing, the same again, re-plan'
    validation:
      one_of<>:
      - - once
        - resend
        - replan
  interface:
    type: string
    default_value: plan
    description: 'How plans are sent: /plan messages, or follow_path goals as Nav2''s
      bt_navigator sends them (each re-plan preempts the goal; the results are reported)'
    validation:
      one_of<>:
      - - plan
        - follow_path
  replanner:
    type: string
    default_value: route
    description: 'replan: keep the route from the robot''s position, re-run the grid
      planner, a different random route each time, or the grid planner on a shifting
      grid'
    validation:
      one_of<>:
      - - route
        - planner
        - random
        - shifting
  period:
    type: double
    default_value: 1.0
    description: Time between plans after the first (robot time) [s]
    validation:
      gt<>:
      - 0.0
  start_time:
    type: double
    default_value: 0.0
    description: Robot time of the first plan [s]
    validation:
      bounds<>:
      - 0.0
      - 10000000.0
  goal_tolerance:
    type: double
    default_value: 0.02
    description: No more plans once the robot's axle point is this close to the goal,
      at rest [m]
    validation:
      gt<>:
      - 0.0
  seed:
    type: int
    default_value: 0
    description: Seed of the re-planning noise (noisy_polyline)
    validation:
      gt_eq<>:
      - 0
  exit_at_goal:
    type: bool
    default_value: false
    description: End (exit code 0) once the goal is reached
  frame_id:
    type: string
    default_value: odom
    description: Frame of the plans
  use_sim_time:
    type: bool
    default_value: false
    description: Run on /clock (fast and lockstep runs)
  robot:
    cg_offset:
      type: double
      default_value: 0.1
      description: CG ahead of the axle point (the pose /odom gives is the CG's) [m]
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
  strict:
    type: bool
    default_value: false
    description: Unknown names (a typo of a name) are an error, not a warning
    read_only: true
