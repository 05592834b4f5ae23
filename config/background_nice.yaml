# On a dedicated (otherwise idle) machine: the lockstep participants robot time does not wait
# for at every sample (the recorder, the path publisher with its lag) yield the CPU to the
# plant and the controller (nice: docs/nodes.md). Use with --params-file, e.g.
#   scripts/run_closed_loop.sh --params-file config/background_nice.yaml
# Any user may raise a nice value. Measured (docs/performance.md): lockstep across the
# recorded processes 69.6x -> 76.5x real time alone, but 9.1x -> 7.5x beside a CPU hog on
# every core (the hogs take what the niced nodes give up), so it is not the default.
recorder:
  ros__parameters:
    nice: 10
path_publisher:
  ros__parameters:
    nice: 10
