lossy_link:
  input_topic:
    type: string
    default_value: /link_in
    description: Topic relayed from
    read_only: true
  output_topic:
    type: string
    default_value: /link_out
    description: Topic relayed to
    read_only: true
  message_type:
    type: string
    default_value: std_msgs/msg/Float64MultiArray
    description: Type of both topics, pkg/msg/Type
    read_only: true
  delay:
    type: double
    default_value: 0.0
    description: Minimum latency added to each message [s]
    validation:
      bounds<>:
      - 0.0
      - 60.0
  jitter:
    type: double
    default_value: 0.0
    description: Scale of the random extra latency [s]
    validation:
      bounds<>:
      - 0.0
      - 60.0
  jitter_distribution:
    type: string
    default_value: uniform
    description: 'Extra latency: uniform U(0, jitter) or gaussian |N(0, jitter^2)|'
    validation:
      one_of<>:
      - - uniform
        - gaussian
  drop_rate:
    type: double
    default_value: 0.0
    description: Probability that a message is dropped (0 to 1)
    validation:
      bounds<>:
      - 0.0
      - 1.0
  duplicate_rate:
    type: double
    default_value: 0.0
    description: Probability that a message is sent twice (0 to 1)
    validation:
      bounds<>:
      - 0.0
      - 1.0
  reorder_rate:
    type: double
    default_value: 0.0
    description: Probability that a message is held until after the next one (0 to
      1)
    validation:
      bounds<>:
      - 0.0
      - 1.0
  seed:
    type: int
    default_value: 0
    description: Seed of the random decisions
    read_only: true
    validation:
      bounds<>:
      - 0
      - 2147483647
  poll_period:
    type: double
    default_value: 0.001
    description: Release timer period while messages wait [s]
    validation:
      bounds<>:
      - 0.0001
      - 1.0
  qos_depth:
    type: int
    default_value: 10
    description: History depth of both sides
    read_only: true
    validation:
      bounds<>:
      - 1
      - 10000
  strict:
    type: bool
    default_value: false
    description: Unknown names (a typo of a name) are an error, not a warning
    read_only: true
