"""MCAP recording and playback in the rosbag2 layout.

The core is plain Python: the MCAP records (``mcap_scan``), the writer and the tolerant
reader (``bag_writer``, ``bag_reader``), ``metadata.yaml`` (``bag_metadata``), schemas and QoS
records (``schemas``, ``qos_profiles``), what a bag says happened to it (``bag_state``), the
player's decisions (``player_plan``, ``player_wait``, ``player_args``) and schedule
(``playback``), and the repair of a crashed bag (``reindex``). ``nodes.recorder_node`` and
``nodes.player_node`` are the thin rclpy nodes around it, ``tools.bag_reindex`` the CLI of
``reindex``.
"""
