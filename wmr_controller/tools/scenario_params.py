"""A scenario file turned into ROS 2 parameters for the three nodes (one params YAML).

    python -m wmr_controller.tools.scenario_params config/paper/pd_digital_case1.yaml \
        --clock lockstep --output /tmp/params.yaml

The nodes only know flat ROS parameters; this is what lets ``run_closed_loop.sh`` run the very
scenario ``experiment`` runs offline. Every law is sampled at the scenario's sample period
(``controller.sample_period``, default 0.02 s). In lockstep every node of the loop takes part in
the handshake (plant_sim's ``lockstep.participants``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.parameters import parameters_of_law
from wmr_controller.runtime.path_params import parameters_of_trajectory
from wmr_controller.sim.scenario import Scenario, load_scenario
from wmr_sim.model import RobotParameters
from wmr_sim.plant_params import STATE_UNITS


def _robot(params: RobotParameters) -> dict:
    return {f"robot.{f.name}": float(getattr(params, f.name)) for f in fields(params)}


def node_parameters(
    scenario: Scenario,
    clock_mode: str = "lockstep",
    duration: float | None = None,
    recording: bool = False,
) -> dict:
    """{node name: {parameter: value}} for plant_sim, ct_controller and path_publisher (and
    the recorder's lockstep part when ``recording``)."""
    for key in ("measurement_noise", "actuation_delay"):  # offline-only loop effects
        if getattr(scenario, key, None) is not None:
            raise ConfigError(f"{key}: the ROS nodes do not simulate it (offline: experiment)")
    controller = parameters_of_law(scenario.controller)
    period = controller["sample_period"]
    sim_time = clock_mode != "realtime"
    lockstep = clock_mode == "lockstep"
    trajectory = scenario.trajectory()
    state = scenario.start_state(trajectory)
    participants = ["ct_controller", "path_publisher"] + (["recorder"] if recording else [])
    plant = {
        "clock_mode": clock_mode,
        "integration_step": scenario.integration_step,
        "publish_period": period,
        "duration": float(duration if duration is not None else scenario.duration),
        # ct_controller and path_publisher (its joins and checks; lockstep: its acks), recorder
        "min_odom_subscribers": 3 if recording else 2,
        **{f"initial_state.{k}": float(getattr(state, k)) for k in STATE_UNITS},
        **_robot(scenario.plant),
    }
    if lockstep:
        plant["lockstep.participants"] = participants
    controller.update(
        use_sim_time=sim_time,
        trigger="odom" if lockstep else "timer",
        **{"lockstep.participate": lockstep},
        **_robot(scenario.controller_robot),
    )
    path = {
        "use_sim_time": sim_time,
        "point_spacing": period,
        **_robot(scenario.controller_robot),  # the model plans are timed with (torque check)
        "robot.cg_offset": scenario.plant.cg_offset,
        "lockstep.participate": lockstep,
        **parameters_of_trajectory(scenario.trajectory_spec),
    }
    out = {"plant_sim": plant, "ct_controller": controller, "path_publisher": path}
    if recording:
        out["recorder"] = {"use_sim_time": sim_time, "lockstep.participate": lockstep}
    return out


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
