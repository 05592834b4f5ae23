"""The params file of a run driven through ``follow_path`` (scripts/run_closed_loop.sh
--follow-path CASE): the three nodes' parameters (tools/scenario_params.py) turned into a
loop that starts at rest at the start of the plan ``CASE`` (path_publisher holds that pose,
the plant starts there), and a ``nav_client`` that sends the plan as follow_path goals, a
re-planned goal every second from the robot's pose, as Nav2's bt_navigator does. In lockstep
nav_client takes part (each goal is answered at the sample it is sent: the run is
deterministic) and path_publisher's checks are waited for at every sample (lockstep.lag 0).
"""

from __future__ import annotations

import sys

import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.reference.plan_examples import CASE_NAMES, example_case
from wmr_controller.runtime.path_params import parameters_of_trajectory
from wmr_controller.sim.plan_closed_loop import start_pose
from wmr_controller.tools import cli
from wmr_controller.tools.scenario_params import params_file_text


def follow_path_params(params: dict, case: str, clock: str, goals: str = "replan") -> dict:
    """``params`` (node -> values, as scenario_params writes them) for a follow_path run:
    ``goals`` replan (a goal every second from the robot's pose) or once (one goal)."""
    if case not in CASE_NAMES:
        raise ConfigError(f"--follow-path: unknown plan {case!r} (one of {', '.join(CASE_NAMES)})")
    path, plant = params["path_publisher"], params["plant_sim"]
    d = path["robot.cg_offset"]
    pose = [float(c) for c in start_pose(example_case(case)[0], d)]
    for key in [k for k in path if k.startswith("trajectory.")]:
        del path[key]
    path.update(parameters_of_trajectory({"type": "hold", "pose": pose}))
    path["lockstep.lag"] = 0.0  # a planner: every sample waits for its checks
    plant.update({f"initial_state.{k}": v for k, v in zip("x y theta".split(), pose, strict=True)})
    plant.update({"initial_state.v": 0.0, "initial_state.omega": 0.0})
    plant["min_odom_subscribers"] += 1
    lockstep = clock == "lockstep"
    if lockstep:
        plant["lockstep.participants"] = [*plant["lockstep.participants"], "nav_client"]
    params["nav_client"] = {
        "use_sim_time": clock != "realtime",
        "lockstep.participate": lockstep,
        "source": case,
        "mode": goals,
        "period": 1.0,
        "interface": "follow_path",
        "robot.cg_offset": d,
    }
    return params


def _parser() -> cli.Parser:
    parser = cli.Parser(
        "follow_path_run",
        "Turn a run's params file (as scenario_params writes it) into a run driven through "
        "follow_path goals of the plan CASE, in place: what scripts/run_closed_loop.sh "
        "--follow-path CASE does.",
        examples=["python -m wmr_controller.tools.follow_path_run run/params.yaml zigzag lockstep"],
    )
    parser.add_argument("params_file", help="the run's params.yaml, edited in place")
    parser.add_argument("case", help=f"the plan, one of: {', '.join(CASE_NAMES)}")
    parser.add_argument("clock", choices=("realtime", "fast", "lockstep"), help="the clock")
    parser.add_argument(
        "--goals", choices=("replan", "once"), default="replan",
        help="replan: a goal re-planned from the robot's pose every second, each preempting the "
        "last, as bt_navigator does; once: the plan as one goal (default replan)",
    )  # fmt: skip
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = cli.parse(parser, argv)
    if args is None:
        return 2
    file, case, clock = args.params_file, args.case, args.clock
    with open(file) as f:
        params = {n: v["ros__parameters"] for n, v in yaml.safe_load(f).items()}
    try:
        params = follow_path_params(params, case, clock, args.goals)
    except ConfigError as exc:
        print(f"run_closed_loop: {exc}", file=sys.stderr)
        return 2
    with open(file, "w") as f:
        f.write(params_file_text(params))
    return 0


if __name__ == "__main__":
    sys.exit(main())
