"""The wire: the CDR codec of the contract's messages, written and read without rclpy (tools,
recordings and the nodes' per-sample path share it)."""
