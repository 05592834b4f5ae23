"""Imported where chunks will run the compiled loop, to load it before they ask for it
(tuning/engine.py, ``preload``): by the fork server that a local cluster's workers are forked
from, so that every worker starts with numba and the one-thread kernel loaded (on a cold cache,
compiled once for all of them), and by each worker of any other cluster before its first chunk.
It loads nothing under WMR_BATCH_KERNEL=numpy or without numba (sim.batch.load_kernel)."""

from wmr_controller.sim.batch import load_kernel

try:
    load_kernel(robots=1)  # the workers run one thread each: Dask sets OMP_NUM_THREADS=1
except Exception:  # noqa: BLE001 - the first chunk that needs it fails with this error itself
    pass
