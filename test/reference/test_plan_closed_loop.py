"""Plans from plan_examples driven offline in closed loop (simulate + laws), sent once, re-sent
unchanged and re-planned at 1 Hz from the robot's position (plan_closed_loop.run_plan).

Bounds from the brief: goal reached; cross-track from the plan in force <= 5 cm
(backstepping_ct) / 10 cm (pd_digital); clearance >= the plan's minus the corridor; 1 Hz
re-planning within 20 % of the plan sent once (time to goal, RMS cross-track); no torque step
larger than without re-planning; wheel torque at its limit on < 1 % of samples.
"""

import numpy as np
import pytest

from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.plan_examples import example_cases
from wmr_controller.reference.plan_settings import PlanSettings
from wmr_controller.sim.plan_closed_loop import run_plan

MODEL = DiffDriveModel(robot_from_parameter_file())
CASES = example_cases()
LAWS = {
    "backstepping_ct": ({"type": "backstepping_ct"}, 0.05),
    "pd_digital": ({"type": "pd_digital", "kp": 4.0, "kv": 4.0, "sample_period": 0.02}, 0.10),
}
SETTINGS = PlanSettings()
_RUNS = {}


def run(case, law, mode):
    key = (case, law, mode)
    if key not in _RUNS:
        plan, replanner, _ = CASES[case]
        informative = np.any(plan[:-1, 2] != 0.0) or plan[-1, 2] != 0.0
        _RUNS[key] = run_plan(
            MODEL,
            make_law(LAWS[law][0], MODEL),
            plan,
            replanner(),
            mode,
            SETTINGS,
            goal_yaw=plan[-1, 2] if informative else None,
            max_time=300.0,
        )
    return _RUNS[key]


def plan_clearance(plan, world):
    xy = plan[:, :2]
    t = np.linspace(0.0, 1.0, 21)[:, None, None]
    dense = (xy[:-1] + t * np.diff(xy, axis=0)).reshape(-1, 2)
    return float(world.clearance(dense).min())


def cases_modes():
    for case in sorted(CASES):
        for law in LAWS:
            for mode in ("once", "resend", "replan"):
                yield pytest.param(case, law, mode, id=f"{case}-{law}-{mode}")


@pytest.mark.slow("every plan case and law driven offline: a minute")
@pytest.mark.parametrize("case, law, mode", list(cases_modes()))
def test_plan_is_driven_to_the_goal_within_its_corridor(case, law, mode):
    plan, _, world = CASES[case]
    r = run(case, law, mode)
    assert np.isfinite(r.time_to_goal), "goal not reached"
    assert r.cross_track.max() <= LAWS[law][1]
    assert world.clearance(r.axle).min() >= plan_clearance(plan, world) - SETTINGS.corridor
    saturated = np.abs(r.tau).max(1) >= MODEL.max_wheel_torque - 1e-9
    assert saturated.mean() < 0.01
    assert all(status != "refused" for _, status, _ in r.outcomes)
    if mode != "once":
        once = run(case, law, "once")
        assert r.time_to_goal <= 1.2 * once.time_to_goal
        rms = np.sqrt(np.mean(r.cross_track**2))
        assert rms <= 1.2 * np.sqrt(np.mean(once.cross_track**2))
        step = np.abs(np.diff(r.tau, axis=0)).max()
        assert step <= np.abs(np.diff(once.tau, axis=0)).max() + 1e-9
