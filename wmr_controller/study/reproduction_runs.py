"""The experiments of docs/reproduction.md and their runs.

``GROUPS`` lists the scenario files of config/paper/ in the paper's order; ``Runs`` runs each
one (through ``sim.closed_loop.run_scenario``, as the ``experiment`` command does) or a variant of
it (another CG offset, amplitude, start, kp, trajectory or a wrapped law), each only once.
"""

from __future__ import annotations

import dataclasses

from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.sim.closed_loop import run_scenario, simulate
from wmr_controller.sim.scenario import Scenario, load_scenario, parse_scenario

PAPER_DIR = CONFIG_DIR / "paper"
GROUPS = (  # (title, scenario file stems), in the paper's order
    (
        "PD CT, the same gains on x, y, theta (Sec. 3.1.1)",
        (
            "pd_ct_same_kp0_kv0",
            "pd_ct_same_kp4_kv10",
            "pd_ct_same_kp10_kv1",
            "pd_ct_same_kp100_kv10",
        ),
    ),
    ("PD CT, gains per axis (Sec. 3.1.1)", ("pd_ct_axis_best", "pd_ct_axis_kv1000")),
    (
        "PID CT, Case I, sinusoid (Sec. 3.2)",
        ("pid_ct_kp0_kv10_ki10", "pid_ct_kp10_kv10_ki10", "pid_ct_kp100_kv10_ki0"),
    ),
    ("PID CT, Cases II and III (Sec. 3.2)", ("pid_ct_case2_quadratic", "pid_ct_case3_linear")),
    (
        "PD digital CT, T = 20 ms (Sec. 3.3 and conclusions)",
        (
            "pd_digital_case1",
            "pd_digital_case1_kv100",
            "pd_digital_case1_c0001",
            "pd_digital_case4",
            "pd_digital_case4_kp100",
            "pd_digital_case4_kp50",
        ),
    ),
)


def rest_on_reference(trajectory) -> RobotState:
    q, _, _ = trajectory.evaluate(0.0)
    return RobotState(float(q[0]), float(q[1]), float(q[2]))


class Runs:
    """Scenario runs, each computed once: the file as it is, or with a few things changed."""

    def __init__(self):
        self._cache = {}
        self.scenarios = {}

    def scenario(self, stem: str) -> Scenario:
        if stem not in self.scenarios:
            self.scenarios[stem] = load_scenario(PAPER_DIR / f"{stem}.yaml")
        return self.scenarios[stem]

    def variant(self, stem, cg_offset=None, c=None, start=None, kp=None) -> Scenario:
        """The scenario with the CG offset (plant and controller), the sinusoid amplitude, the
        start ('reference': on q_d(0) with its velocity) or the gain kp replaced."""
        base = self.scenario(stem)
        raw = {k: v for k, v in base.raw.items()}
        raw["controller"] = dict(raw["controller"])
        raw["trajectory"] = dict(raw["trajectory"])
        if cg_offset is not None:
            raw["robot"] = dataclasses.asdict(dataclasses.replace(base.plant, cg_offset=cg_offset))
        if kp is not None:
            raw["controller"]["gains"] = {
                a: {**g, "p": kp} for a, g in raw["controller"]["gains"].items()
            }
        if c is not None:
            raw["trajectory"]["c"] = c
            raw["initial_state"] = {"x": 0.0, "y": c, "theta": 0.0, "v": 0.0, "omega": 0.0}
        if start == "reference":
            raw["initial_state"] = "reference"
        return parse_scenario(raw, PAPER_DIR, base.source)

    def run(self, stem, **changes):
        key = (stem, tuple(sorted(changes.items())))
        if key not in self._cache:
            wrap = changes.pop("wrap", None)
            trajectory = changes.pop("trajectory", None)
            scenario = self.variant(stem, **changes) if changes else self.scenario(stem)
            if wrap is None and trajectory is None:
                self._cache[key] = run_scenario(scenario)
            else:
                law = scenario.law()
                trajectory = trajectory or scenario.trajectory()
                start = rest_on_reference(trajectory)
                self._cache[key] = simulate(
                    DiffDriveModel(scenario.plant),
                    wrap(law) if wrap else law,
                    trajectory,
                    scenario.duration,
                    scenario.integration_step,
                    start,
                )
        return self._cache[key]
