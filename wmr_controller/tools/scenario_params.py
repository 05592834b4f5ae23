"""A scenario file turned into ROS 2 parameters for the three nodes (one params YAML).

    python -m wmr_controller.tools.scenario_params config/paper/pd_digital_case1.yaml \
        --clock lockstep --output /tmp/params.yaml

The nodes only know flat ROS parameters; this is what lets ``run_closed_loop.sh`` run the very
scenario ``experiment`` runs offline. Every law is sampled at the scenario's sample period
(``controller.sample_period``, default 0.02 s). In lockstep every node of the loop takes part in
the handshake (plant_sim's ``lockstep.participants``) and, on two CPUs or more, is laid out on
them (``cpu_affinity``: the plant and the controller on one CPU, the others on the rest).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path

import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import STRICT, flatten, unknown_text
from wmr_controller.common.yaml_io import load_yaml
from wmr_controller.laws.parameters import parameters_of_law
from wmr_controller.model.dynamics import RobotParameters
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.runtime.live_bridge_params import bridge_spec
from wmr_controller.runtime.nav_client import nav_client_spec
from wmr_controller.runtime.path_params import (
    PATH_LAG_SAMPLES,
    parameters_of_trajectory,
    path_spec,
)
from wmr_controller.runtime.recording_params import recorder_spec
from wmr_controller.sim.sampling import steps_per_sample
from wmr_controller.sim.scenario import Scenario, load_scenario
from wmr_controller.tools.cli import (
    SCENARIO_HELP,
    Parser,
    check_new_output,
    flag_of,
    guarded,
    option,
    warner,
)
from wmr_controller.tools.experiment import DURATION_OPTION
from wmr_sim.plant_params import STATE_UNITS, plant_spec

RUN_CHUNK_SIZE = 64 * 1024  # B: a closed-loop run's bag loses at most ~1 s if killed


def _robot(params: RobotParameters) -> dict:
    return {f"robot.{f.name}": float(getattr(params, f.name)) for f in fields(params)}


CRITICAL_PATH = ("plant_sim", "ct_controller")  # lockstep: they take the CPU in turn


def lockstep_cpu_affinity(cpus: Sequence[int], nodes) -> dict:
    """{node: cpu_affinity} of a lockstep run on ``cpus`` (those the run may use): the plant
    and the controller on the last CPU, which they take in turn (one waits while the other
    computes, and a hand-off within a CPU wakes no other), the other ``nodes`` on the rest, so
    that what they do at each sample never delays the loop. Fewer than two CPUs: none."""
    cpus = sorted(cpus)
    if len(cpus) < 2:
        return {}
    return {node: cpus[-1:] if node in CRITICAL_PATH else cpus[:-1] for node in nodes}


def node_parameters(
    scenario: Scenario,
    clock_mode: str = "lockstep",
    duration: float | None = None,
    recording: bool = False,
    live: bool = False,
    cpus: Sequence[int] | None = None,
    planner: str | None = None,
) -> dict:
    """{node name: {parameter: value}} for plant_sim, ct_controller and path_publisher (and
    the recorder when ``recording``, the Foxglove bridge when ``live``). ``cpus``: those the
    run may use (default: this process's), over which a lockstep run's nodes are laid out
    (``lockstep_cpu_affinity``). ``planner``: the node name of a planner that takes part
    (plant_sim waits for it, path_publisher handles every sample's checks: lockstep.lag 0;
    "nav_client" gets its own parameters here; another follows docs/nodes.md, "Lockstep
    handshake")."""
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
        "sample_period": period,
        "duration": float(duration if duration is not None else scenario.duration),
        # robot time starts once all listen: ct_controller, path_publisher (its joins and
        # checks; lockstep: its acks), the recorder, the live view
        "min_odom_subscribers": 2 + recording + live,
        **{f"initial_state.{k}": float(getattr(state, k)) for k in STATE_UNITS},
        **_robot(scenario.plant),
    }
    plant["lockstep.participants"] = participants  # realtime and fast: ready before t = 0
    controller.update(
        use_sim_time=sim_time,
        metrics_from=scenario.metrics_from,
        trigger="odom" if lockstep else "timer",
        **{"lockstep.participate": lockstep},
        **_robot(scenario.controller_robot),
    )
    path = {
        "use_sim_time": sim_time,
        "sample_period": period,
        **_robot(scenario.controller_robot),  # the model plans are timed with (torque check)
        "robot.cg_offset": scenario.plant.cg_offset,
        "lockstep.participate": lockstep,
        # no planner in this loop: no plan can come, so robot time need not wait for its checks
        "lockstep.lag": PATH_LAG_SAMPLES * period if lockstep else 0.0,
        **parameters_of_trajectory(scenario.trajectory_spec),
    }
    if recording:  # they say ready once the recorder reads all they publish (every mode)
        controller["lockstep.readers"], path["lockstep.readers"] = ["recorder"], ["recorder"]
    out = {"plant_sim": plant, "ct_controller": controller, "path_publisher": path}
    if planner:  # a planner takes part: its plans switch at the same sample in every run
        participants.append(planner)
        plant["min_odom_subscribers"] += 1
        path["lockstep.lag"] = 0.0
        if planner == "nav_client":
            out["nav_client"] = {
                "use_sim_time": sim_time,
                "lockstep.participate": lockstep,
                "robot.cg_offset": scenario.plant.cg_offset,
                **({"lockstep.readers": ["recorder"]} if recording else {}),
            }
    if recording:
        out["recorder"] = {
            "use_sim_time": sim_time,
            "lockstep.participate": lockstep,
            "chunk_size": RUN_CHUNK_SIZE,
        }
    if live:
        out["foxglove_bridge"] = {"use_sim_time": sim_time, "plant_clock_mode": clock_mode}
    if lockstep:
        available = os.sched_getaffinity(0) if cpus is None else cpus
        for node, affinity in lockstep_cpu_affinity(available, list(out)).items():
            out[node]["cpu_affinity"] = affinity
    return out


def node_specs() -> dict:
    """The spec of every node a run may start, by node name."""
    return {
        spec.node: spec
        for spec in (
            plant_spec(),
            controller_spec(),
            path_spec(),
            recorder_spec(),
            bridge_spec(),
            nav_client_spec(),  # --planner nav_client
        )
    }


def apply_parameter_files(params: dict, files, warn=None, strict: bool = False) -> dict:
    """``params`` updated with ROS parameter files (``node: ros__parameters: ...``; ``/**``
    for every node), in order; each node's result is checked by its spec, so a bad file is
    refused here, with the file and the parameter named, before any node starts. A section for
    a node this run does not start (the recorder of an unrecorded run) is checked, not used.
    An unknown node or parameter name is one ``warn`` naming the nearest valid one (and left
    out), or an error when ``strict`` (or no ``warn`` is given)."""
    specs = node_specs()
    out = {node: dict(values) for node, values in params.items()}
    for path in files:
        data = load_yaml(path, "--params-file")
        if not isinstance(data, dict):
            raise ConfigError(f"--params-file: {path}: expected node: ros__parameters: ...")
        for node, section in data.items():
            values = section.get("ros__parameters") if isinstance(section, dict) else None
            if not isinstance(values, dict):
                raise ConfigError(f"--params-file: {path}: {node}: no ros__parameters mapping")
            targets = list(out) if node in ("/**", "**") else [node.lstrip("/")]
            for target in targets:
                where = f"--params-file: {path}: {target}"
                if target not in specs:
                    text = unknown_text([target], list(out), "node of this run")
                    if strict or warn is None:
                        raise ConfigError(f"--params-file: {path}: {text}")
                    warn(f"--params-file: {path}: {text}: ignored")
                    continue
                flat = flatten(values)
                try:  # a name the node does not have: the warning, here, before it starts
                    specs[target].check_unknown(
                        flat, _prefixed(warn, where), strict or flat.get(STRICT.name) is True
                    )
                except ConfigError as exc:
                    raise ConfigError(f"{where}: {exc}") from None
                flat = {k: v for k, v in flat.items() if k in specs[target].by_name}
                if target not in out:  # one this run does not start: checked, not used
                    try:
                        specs[target].validate(flat)
                    except ConfigError as exc:
                        raise ConfigError(f"{where}: {exc}") from None
                    continue
                out[target].update(flat)
    for node, values in out.items():
        try:
            specs[node].validate(values)
        except ConfigError as exc:
            raise ConfigError(f"{node}: {exc}") from None
    check_loop_grid(out)
    return out


def _prefixed(warn, where):
    return None if warn is None else (lambda text: warn(f"{where}: {text}"))


def check_loop_grid(params: dict) -> None:
    """ConfigError unless ct_controller's sample period is whole integration steps of
    plant_sim (the offline loop's rule, sim/sampling.py), whatever the files changed."""
    plant, controller = params.get("plant_sim"), params.get("ct_controller")
    if plant is None or controller is None:
        return
    steps_per_sample(controller["sample_period"], plant["integration_step"])


class _NoAliases(yaml.SafeDumper):
    """rcl's parameter file parser refuses YAML aliases ("Will not support aliasing"): a list
    shared by two nodes' parameters is written out twice."""

    def ignore_aliases(self, data) -> bool:  # noqa: ARG002 - PyYAML's signature
        return True


def params_file_text(params: dict) -> str:
    return yaml.dump(
        {node: {"ros__parameters": values} for node, values in params.items()},
        Dumper=_NoAliases,
        sort_keys=True,
    )


def build_parser() -> Parser:
    parser = Parser(
        "scenario_params",
        "A scenario file turned into the ROS 2 parameters of plant_sim, ct_controller and "
        "path_publisher (and the recorder's lockstep part): one params YAML for "
        "--ros-args --params-file, what scripts/run_closed_loop.sh runs the nodes with.",
        examples=(
            "python -m wmr_controller.tools.scenario_params pd_digital_case1 --output /tmp/p.yaml",
            "python -m wmr_controller.tools.scenario_params paper/pd_digital_case4.yaml "
            "--clock realtime --duration 5 --recording --output runs/p.yaml",
        ),
    )
    parser.add_argument("scenario", help=SCENARIO_HELP)
    option(parser, "--clock", choices=("realtime", "fast", "lockstep"), default="lockstep",
           range="realtime, fast or lockstep", help="plant_sim's clock_mode")  # fmt: skip
    option(parser, "--duration", metavar="S", unit="s",
           range=DURATION_OPTION.range_text() + ", whole sample periods",
           default_text="the scenario's",
           help="robot time of the run (plant_sim's duration)")  # fmt: skip
    option(parser, "--recording", action="store_true",
           help="a recorder takes part (lockstep participant, one more odometry "
                "subscriber)")  # fmt: skip
    option(parser, "--live", action="store_true",
           help="a Foxglove bridge takes part (one more odometry subscriber)")  # fmt: skip
    option(parser, "--planner", metavar="NODE", default_text="none",
           help="a planner takes part in the run: nav_client (its parameters written too) or "
                "the node name of a planner of your own that follows the lockstep handshake "
                "of docs/nodes.md")  # fmt: skip
    option(parser, "--params-file", action="append", default=[], type=Path, metavar="FILE",
           default_text="none",
           help="ROS parameter file applied after the scenario's, checked against the node "
                "specs (repeatable)")  # fmt: skip
    option(parser, "--output", type=Path, metavar="FILE", required=True,
           help="the params YAML to write: a new file, or replaced with --force "
           "(required)")  # fmt: skip
    option(parser, "--force", action="store_true", help="replace an existing --output")
    option(parser, "--strict", action="store_true",
           help="an unknown key of the scenario or name of a --params-file is an error, not a "
           "warning")  # fmt: skip
    return parser


@guarded("scenario_params", "nothing written")
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    check_new_output(args.output, args.force)
    warn = warner("scenario_params")
    scenario = load_scenario(args.scenario, warn, args.strict)
    duration = None
    if args.duration is not None:
        try:
            duration = float(args.duration)
        except ValueError:
            raise ConfigError(f"--duration: expected seconds, got {args.duration!r}") from None
        scenario = scenario.with_duration(duration, flag_of("duration"))
    params = node_parameters(
        scenario, args.clock, duration, args.recording, args.live, planner=args.planner
    )
    params = apply_parameter_files(params, args.params_file, warn, args.strict)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(params_file_text(params))
    return 0


if __name__ == "__main__":
    sys.exit(main())
