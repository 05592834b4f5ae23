"""A scenario file turned into ROS 2 parameters for the three nodes (one params YAML).

    python -m wmr_controller.scenario_params config/paper/pd_digital_case1.yaml \
        --clock lockstep --output /tmp/params.yaml

The nodes only know flat ROS parameters; this is what lets ``run_closed_loop.sh`` run the very
scenario ``experiment`` runs offline. Every law is sampled at the scenario's sample period
(``controller.sample_period``, default 0.02 s).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

import yaml

from wmr_controller.controller_node import GAIN_TERMS
from wmr_controller.laws import AXES, per_axis
from wmr_controller.path_publisher_node import ARRAY_KEYS
from wmr_controller.scenario import LAW_TYPES, Scenario, load_scenario
from wmr_sim.errors import ConfigError
from wmr_sim.model import RobotParameters

DEFAULT_SAMPLE_PERIOD = 0.02


def _robot(params: RobotParameters) -> dict:
    return {f"robot.{f.name}": float(getattr(params, f.name)) for f in fields(params)}


def node_parameters(
    scenario: Scenario,
    clock_mode: str = "lockstep",
    duration: float | None = None,
    recording: bool = False,
) -> dict:
    """{node name: {parameter: value}} for plant_sim, ct_controller and path_publisher."""
    for key in ("measurement_noise", "actuation_delay"):  # offline-only loop effects
        if getattr(scenario, key, None) is not None:
            raise ConfigError(f"{key}: the ROS nodes do not simulate it (offline: experiment)")
    ctrl = scenario.controller
    period = float(ctrl.get("sample_period") or DEFAULT_SAMPLE_PERIOD)
    sim_time = clock_mode != "realtime"
    trajectory = scenario.trajectory()
    state = scenario.start_state(trajectory)
    plant = {
        "clock_mode": clock_mode,
        "integration_step": scenario.integration_step,
        "publish_period": period,
        "duration": float(duration if duration is not None else scenario.duration),
        "min_odom_subscribers": 2 if recording else 1,
        **{
            f"initial_state.{k}": float(getattr(state, k))
            for k in ("x", "y", "theta", "v", "omega")
        },
        **_robot(scenario.plant),
    }
    controller = {
        "use_sim_time": sim_time,
        "controller_type": ctrl["type"],
        "sample_period": period,
        "trigger": "odom" if clock_mode == "lockstep" else "timer",
        **_robot(scenario.controller_robot),
    }
    if ctrl.get("integral_limit"):
        controller["integral_limit"] = float(ctrl["integral_limit"])
    for term, key in GAIN_TERMS.items():
        values = per_axis(ctrl.get(key, 0.0), f"controller.{key}")
        for axis, value in zip(AXES, values, strict=True):
            controller[f"gains.{axis}.{term}"] = value
    for setting in LAW_TYPES[ctrl["type"]].settings:
        if setting.key in ctrl:
            controller[f"{ctrl['type']}.{setting.key}"] = float(ctrl[setting.key])
    spec = scenario.trajectory_spec
    path = {
        "use_sim_time": sim_time,
        "point_spacing": period,
        "trajectory.type": spec["type"],
        "robot.cg_offset": scenario.plant.cg_offset,
    }
    for key, value in spec.items():
        if key == "type":
            continue
        if key == "points":
            value = [float(c) for p in value for c in p]
        elif key in ARRAY_KEYS:
            value = [float(c) for c in value]
        else:
            value = float(value)
        path[f"trajectory.{key}"] = value
    return {"plant_sim": plant, "ct_controller": controller, "path_publisher": path}


def params_file_text(params: dict) -> str:
    return yaml.safe_dump(
        {node: {"ros__parameters": values} for node, values in params.items()}, sort_keys=True
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="scenario_params", description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--clock", choices=("realtime", "fast", "lockstep"), default="lockstep")
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--recording", action="store_true")
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        params = node_parameters(scenario, args.clock, args.duration, args.recording)
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(params_file_text(params))
    except (ConfigError, OSError) as exc:
        print(f"scenario_params: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
