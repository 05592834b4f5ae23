foxglove_bridge:
  address:
    type: string
    default_value: 127.0.0.1
    description: 'Address to listen on: 127.0.0.1 is this machine only; 0.0.0.0 every
      interface'
    read_only: true
  port:
    type: int
    default_value: 8765
    description: 'WebSocket port (0: any free port, logged)'
    read_only: true
    validation:
      bounds<>:
      - 0
      - 65535
  topics:
    type: string_array
    default_value:
    - /desired_trajectory
    - /desired_path
    - /plan
    - /plan_status
    - /odom
    - /joint_states
    - /wheel_effort_controller/commands
    - /tracking_error
    - /parameter_estimate
    - /clock
    description: Topics to serve (subscribed once they have a publisher)
    read_only: true
  client_publish:
    type: bool
    default_value: false
    description: 'Let clients publish on client_topics (false: read-only)'
    read_only: true
  client_topics:
    type: string_array
    default_value:
    - /plan
    - /wheel_effort_controller/commands
    description: Topics clients may publish on when client_publish is true
    read_only: true
  plant_clock_mode:
    type: string
    default_value: unknown
    description: The plant's clock mode; only realtime opens command_topic to clients
      (and only while no /clock is seen)
    read_only: true
    validation:
      one_of<>:
      - - unknown
        - realtime
        - fast
        - lockstep
  command_topic:
    type: string
    default_value: /wheel_effort_controller/commands
    description: Wheel command topic, closed to clients unless the plant runs in realtime
    read_only: true
  message_backlog:
    type: int
    default_value: 1024
    description: Messages queued per client; a slow client loses the oldest
    read_only: true
    validation:
      bounds<>:
      - 1
      - 1000000
  use_sim_time:
    type: bool
    default_value: false
    description: Stamp with /clock (fast and lockstep runs)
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
