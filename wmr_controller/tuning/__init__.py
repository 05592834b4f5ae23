"""Robust gain search (search) and Monte Carlo robustness sweeps (sweep) on a distributed
engine (engine); docs/tuning.md."""
