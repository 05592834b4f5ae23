# Lockstep runs without the CPU layout scenario_params gives them (on two CPUs or more: the plant
# and the controller on one CPU, which they take in turn, the other nodes on the rest; their
# cpu_affinity, docs/nodes.md). Use with --params-file, e.g.
#   scripts/run_closed_loop.sh --params-file config/cpu_affinity_off.yaml
# Measured (docs/performance.md, bench/results_nodes_round14_affinity.json): across the
# recorded processes 54.8x real time unpinned against 71.2x laid out.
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
