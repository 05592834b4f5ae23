"""MCAP recording and playback in the rosbag2 layout.

The writer/reader core (``bag_writer``, ``bag_reader``, ``schemas``, ``playback``,
``player_wait``, ``reindex``) is plain Python; ``recorder_node`` and ``player_node`` are the
thin rclpy nodes around it, ``wmr_controller.tools.bag_reindex`` the CLI of ``reindex``.
"""
