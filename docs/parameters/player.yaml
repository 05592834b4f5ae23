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
  wait_for_subscribers:
    type: int
    default_value: -1
    description: '-1: wait until somebody subscribes to a played topic and every played
      topic has matched the subscriptions the graph shows on it (a topic nobody subscribes
      to plays at once); N >= 1: until every played topic has matched N; 0: no wait'
    read_only: true
    validation:
      bounds<>:
      - -1
      - 1000
  wait_for_nodes:
    type: string_array
    default_value: []
    description: Also wait until these nodes (name or /ns/name) subscribe to a played
      topic and every compatible subscription on it is matched
    read_only: true
  wait_timeout:
    type: double
    default_value: 5.0
    description: Give up waiting for subscribers (play nothing, exit 1) after this
      [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 3600.0
  ack_timeout:
    type: double
    default_value: 30.0
    description: At the end, wait at most this long for reliable subscribers to acknowledge
      (else exit 3) [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 3600.0
  start_delay:
    type: double
    default_value: 0.0
    description: Extra wait once subscribers matched [s]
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
  strict:
    type: bool
    default_value: false
    description: Unknown names (a typo of a name) are an error, not a warning
    read_only: true
