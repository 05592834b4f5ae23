"""References: the paper's trajectories, sampled references, and navigation plans.

Plans: ``planned.PlanReference`` (a plan in, a joined ``PlannedTrajectory`` out) is the state
machine; ``plan_settings`` (PlanSettings), ``plan_geometry`` and ``plan_direction`` (poses to
a path), ``plan_timing`` (time laws), ``plan_segments`` (drives, turns, the trajectory),
``plan_torque`` (the wheel torques demanded), ``plan_builder`` (a plan from a join state),
``plan_brake`` (to rest on the current path), ``plan_join`` (blends).
"""
