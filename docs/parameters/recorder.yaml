recorder:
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
    description: 'Topics to record (empty: all contract topics)'
    read_only: true
  output:
    type: string
    default_value: ''
    description: 'Bag folder to create (must not exist or be empty); empty: bag_<date-time>
      here'
    read_only: true
  compression:
    type: string
    default_value: zstd
    description: MCAP chunk compression
    read_only: true
    validation:
      one_of<>:
      - - zstd
        - lz4
        - none
  compression_mode:
    type: string
    default_value: none
    description: 'rosbag2''s compression_mode: file compresses the closed MCAP file
      whole (<name>.mcap.zstd, metadata.yaml compression_mode FILE), besides its chunks'
    read_only: true
    validation:
      one_of<>:
      - - none
        - file
  compression_format:
    type: string
    default_value: zstd
    description: rosbag2's compression_format of compression_mode file
    read_only: true
    validation:
      one_of<>:
      - - zstd
  chunk_size:
    type: int
    default_value: 1048576
    description: Uncompressed MCAP chunk size; bounds what a crash can lose [B]
    read_only: true
    validation:
      bounds<>:
      - 1
      - 1073741824
  custom_data:
    type: string_array
    default_value: []
    description: 'KEY=VALUE entries for metadata.yaml custom_data, as ros2 bag record
      --custom-data (run_closed_loop: scenario=...)'
    read_only: true
  use_sim_time:
    type: bool
    default_value: false
    description: Log times from /clock (fast and lockstep runs)
  run_status_file:
    type: string
    default_value: ''
    description: 'A file whose first word (completed, failed, interrupted) says how
      the run went when the recorder stops: its bag''s verdict (run_closed_loop writes
      it); empty or absent: complete'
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
    ack_period:
      type: double
      default_value: 0.01
      description: 'Lockstep: at most one acknowledgement per this wall time (0: one
        per /clock written). Robot time runs ahead of the recorder by plant_sim''s
        lockstep.recorder_lag samples, so a sample waits for this only past that lag
        (and the last one, once) [s]'
      read_only: true
      validation:
        bounds<>:
        - 0.0
        - 1.0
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
  strict:
    type: bool
    default_value: false
    description: Unknown names (a typo of a name) are an error, not a warning
    read_only: true
