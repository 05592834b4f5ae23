# The loop's critical path on SCHED_FIFO with its memory locked, as ros2_control's controller
# manager does (thread_priority, lock_memory: docs/nodes.md). Use with --params-file, e.g.
#   scripts/run_closed_loop.sh --clock realtime --params-file config/realtime_scheduling.yaml
# Needs CAP_SYS_NICE and CAP_IPC_LOCK (root, or a limits.conf rtprio/memlock entry); refused,
# each node says so in one warning and runs normally scheduled. Measured (docs/performance.md,
# bench/results_nodes_round14.json): realtime tick jitter p99 under a CPU hog on every core
# 1.29 -> 0.11 ms; lockstep across the recorded processes, latency p99 455 -> 345 us.
ct_controller:
  ros__parameters:
    thread_priority: 80
    lock_memory: true
plant_sim:
  ros__parameters:
    thread_priority: 80
    lock_memory: true
