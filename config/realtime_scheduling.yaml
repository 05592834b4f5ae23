# The loop's critical path on SCHED_FIFO with its memory locked, as ros2_control's controller
# manager does (thread_priority, lock_memory: docs/nodes.md). Use with --params-file, e.g.
#   scripts/run_closed_loop.sh --clock realtime --params-file config/realtime_scheduling.yaml
# Needs CAP_SYS_NICE and CAP_IPC_LOCK (root, or a limits.conf rtprio/memlock entry); refused,
# each node says so in one warning and runs normally scheduled. Measured (docs/performance.md):
# realtime tick jitter p99 under a CPU hog on every core 3.08 -> 0.41 ms; lockstep across the
# recorded processes, odometry-to-command latency p99 1,447 -> 322 us (Round 6).
ct_controller:
  ros__parameters:
    thread_priority: 80
    lock_memory: true
plant_sim:
  ros__parameters:
    thread_priority: 80
    lock_memory: true
