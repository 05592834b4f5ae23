"""The reference for navigation plans: pure geometry, timing, joining and direction handling.

Entry point: ``planned.PlanReference`` (a plan in, a joined ``PlannedTrajectory`` out).
"""
