"""nav_client's core without ROS (runtime/nav_client.py): when it sends which plan, path
files, bad input; and the executable: --help, a bad file in one line, exit code 2."""

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import fresh_domain_id

from wmr_controller.common.errors import ConfigError
from wmr_controller.model.integrator import RobotState
from wmr_controller.reference.plan_examples import example_case
from wmr_controller.runtime.nav_client import NavClientCore, load_path_file, nav_client_spec

NS = 1_000_000_000
EXE = Path(__file__).resolve().parents[2] / "install/wmr_controller/lib/wmr_controller/nav_client"


def core(**values):
    return NavClientCore(nav_client_spec().validate(values))


def robot_with_axle_at(xy, theta=0.0, v=0.0, d=0.1):
    return RobotState(xy[0] + d * math.cos(theta), xy[1] + d * math.sin(theta), theta, v, 0.0)


def drive(c, times, where):
    """The plans sent at robot times (s), the robot's axle point where(t)."""
    return [(t, c.sample(int(round(t * NS)), robot_with_axle_at(where(t), v=0.3))) for t in times]


def test_modes_send_once_the_same_again_or_from_the_robot():
    plan = example_case("zigzag")[0]
    times = np.arange(0.0, 5.0, 0.02)
    along = lambda t: plan[0, :2] + [0.2 * t, -0.06 * t]  # noqa: E731 (near the route)
    once = [s for _, s in drive(core(source="zigzag", mode="once"), times, along) if s]
    assert len(once) == 1 and np.array_equal(once[0].poses, plan)
    resent = drive(core(source="zigzag", mode="resend", period=1.0), times, along)
    sent = [(t, s) for t, s in resent if s]
    assert [round(t, 2) for t, _ in sent] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert all(np.array_equal(s.poses, plan) for _, s in sent)
    replans = [(t, s) for t, s in drive(core(source="zigzag", period=0.5), times, along) if s]
    assert len(replans) == 10
    for t, s in replans[1:]:  # from the robot's axle point, then the rest of the route
        assert s.poses[0, :2] == pytest.approx(along(t), abs=1e-9)
        assert np.array_equal(s.poses[-1], plan[-1]) and len(s.poses) <= len(plan) + 1


def test_no_plan_after_the_goal_and_a_late_start():
    c = core(source="zigzag", mode="resend", start_time=2.0)
    goal = c.goal
    assert c.sample(int(1.9 * NS), robot_with_axle_at(goal[:2] - 1.0)) is None
    assert c.sample(2 * NS, robot_with_axle_at(goal[:2] - 1.0)) is not None
    assert c.sample(3 * NS, robot_with_axle_at(goal[:2] + 0.005)) is None  # at rest there
    assert c.goal_reached


def test_the_grid_planner_replans_from_the_robot_cell():
    c = core(source="grid_50cm", replanner="planner")
    first = c.sample(0, robot_with_axle_at(c.poses[0, :2]))
    again = c.sample(NS, robot_with_axle_at([3.3, 3.1]))
    assert first.index == 0 and again.index == 1
    assert again.poses[0, :2] == pytest.approx([3.3, 3.1]) and np.array_equal(
        again.poses[-1], c.goal
    )
    with pytest.raises(ConfigError, match="replanner"):
        nav_client_spec().validate({"source": "zigzag", "replanner": "planner"})


def test_path_files_yaml_and_csv(tmp_path):
    poses = example_case("reverse_cusp")[0]
    rows = poses.tolist()  # floats (their repr reads back exactly)
    yml = tmp_path / "plan.yaml"
    yml.write_text("poses:\n" + "".join(f"  - [{x!r}, {y!r}, {z!r}]\n" for x, y, z in rows))
    csv = tmp_path / "plan.csv"
    csv.write_text("# x, y, yaw\n" + "".join(f"{x!r}, {y!r}, {z!r}\n" for x, y, z in rows))
    assert np.array_equal(load_path_file(str(yml)), poses)
    assert np.array_equal(load_path_file(str(csv)), poses)
    c = core(source="file", file=str(csv))
    assert np.array_equal(c.sample(0, robot_with_axle_at(poses[0, :2])).poses, poses)


@pytest.mark.parametrize(
    "name, text, words",
    [
        ("missing.yaml", None, "cannot read"),
        ("bad.yaml", "poses: [[0, 0, 0], [1, 2", "not YAML"),
        ("nokey.yaml", "path: []", "poses:"),
        ("nan.yaml", "poses: [[0, 0, 0], [.nan, 0, 0]]", "poses[1]"),
        ("words.csv", "0, 0, 0\n1, two, 0\n", "numbers"),
        ("short.csv", "0, 0\n", "shape"),
    ],
)
def test_bad_path_files_are_one_line_naming_the_file(tmp_path, name, text, words):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_path_file(str(path))
    assert words in str(err.value) and name in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ConfigError):
        nav_client_spec().validate({"source": "file"})  # no file given


def _run(*args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))  # never another run's domain
    return subprocess.run([str(EXE), *args], env=env, capture_output=True, text=True, timeout=60)


def test_the_executable_answers_help_and_refuses_a_bad_file_in_one_line(tmp_path):
    helped = _run("--help")
    assert helped.returncode == 0 and "source" in helped.stdout and "replanner" in helped.stdout
    bad = tmp_path / "bad.csv"
    bad.write_text("x\n")
    refused = _run("--ros-args", "-p", "source:=file", "-p", f"file:={bad}")
    assert refused.returncode == 2
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nav_client: ") and "bad.csv" in lines[0]
