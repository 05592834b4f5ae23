player:
  bag:
    type: string
    default_value: ''
    description: Bag folder or .mcap file (required)
    read_only: true
  rate:
    type: double
    default_value: 1.0
    description: Speed factor; 0 = as fast as possible
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 1000.0
  fast:
    type: bool
    default_value: false
    description: Play as fast as possible (rate 0)
    read_only: true
  publish_clock:
    type: bool
    default_value: false
    description: Publish /clock from the bag's log times
    read_only: true
  clock_frequency:
    type: double
    default_value: 100.0
    description: /clock rate [Hz]
    read_only: true
    validation:
      bounds<>:
      - 0.001
      - 1000000.0
  topics:
    type: string_array
    default_value: []
    description: 'Topics to play (empty: all)'
    read_only: true
  remap:
    type: string_array
    default_value: []
    description: Renames 'from:=to'
    read_only: true
  start_delay:
    type: double
    default_value: 0.5
    description: Wait this long for subscribers [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 3600.0
  realtime_priority:
    type: int
    default_value: 0
    description: SCHED_FIFO priority (1-99) while playing, for sub-ms timing; 0 =
      off
    read_only: true
    validation:
      bounds<>:
      - 0
      - 99
