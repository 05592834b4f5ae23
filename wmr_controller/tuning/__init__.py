"""Robust gain search (``search``, with its ``cost``) and Monte Carlo robustness sweeps (the
distribution file ``sweep_file``, the evaluation ``sweep_run``, the statistics
``sweep_report``), over one model of plant variation (``variations``), on a distributed
``engine``; docs/tuning.md."""
