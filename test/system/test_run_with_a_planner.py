"""scripts/run_closed_loop.sh --planner nav_client: the example client takes part in the
lockstep run (docs/nodes.md, "Lockstep handshake"), so each of its 1 Hz plans is answered at
the sample it was sent at, and the run ends 0."""

import os
import re
import subprocess
from pathlib import Path

import pytest
from conftest import fresh_domain_id

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "run_closed_loop.sh"
INSTALL = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"

pytestmark = pytest.mark.skipif(
    not (INSTALL / "plant_sim").exists(), reason="no colcon install: run scripts/setup.sh"
)
# the robot at rest on the grid plan's start (its axle point 5 cm from the CG), held there
# until the first plan comes
PARAMS = """
plant_sim:
  ros__parameters: {initial_state.x: 1.6, initial_state.y: 1.5, initial_state.theta: 0.0}
path_publisher:
  ros__parameters: {trajectory.type: hold, trajectory.pose: [1.6, 1.5, 0.0]}
nav_client:
  ros__parameters: {source: grid_50cm, mode: replan, replanner: shifting, period: 1.0}
"""


def test_nav_client_takes_part_and_every_plan_of_it_is_accepted(tmp_path):
    params = tmp_path / "nav.yaml"
    params.write_text(PARAMS)
    out = tmp_path / "run"
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    command = ["bash", str(SCRIPT), "--scenario", "controllers/figure_eight_backstepping_ct",
               "--duration", "6", "--planner", "nav_client", "--params-file", str(params),
               "--no-record", "--output", str(out)]  # fmt: skip
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = (out / "logs" / "path_publisher.log").read_text()
    assert "nav_client" in (out / "params.yaml").read_text()
    plans = re.findall(r"/plan: \d+ poses", log)
    assert len(plans) == 7, log[-2000:]  # t = 0, 1, ..., 6 s: each answered, none refused
    assert "refused" not in log and "without taking part" not in log
