# Lockstep runs without the CPU layout scenario_params gives them (on two CPUs or more: the plant
# and the controller on one CPU, which they take in turn, the other nodes on the rest; their
# cpu_affinity, docs/nodes.md). Use with --params-file, e.g.
#   scripts/run_closed_loop.sh --params-file config/cpu_affinity_off.yaml
# Measured (docs/performance.md, Round 14): across the recorded processes 54.8x real time
# unpinned against 71.2x laid out, and 12-15x against 21-28x beside a CPU hog on every core.
plant_sim:
  ros__parameters:
    cpu_affinity: []
ct_controller:
  ros__parameters:
    cpu_affinity: []
path_publisher:
  ros__parameters:
    cpu_affinity: []
recorder:
  ros__parameters:
    cpu_affinity: []
foxglove_bridge:
  ros__parameters:
    cpu_affinity: []
