"""``identify`` as a user meets it, on a bag written here from an offline run of the excitation
scenario (the altered Bearcat III): --help, the plant recovered, a bag without the topics it
needs or an output already taken refused in one line with exit 2 and nothing lost, --force."""

import json

import numpy as np
import pytest

from wmr_controller.common.constants import NS
from wmr_controller.model import identification as ident
from wmr_controller.recording.bag_writer import BagWriter
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.study.identification_study import recorded
from wmr_controller.tools import identify
from wmr_controller.wire.cdr import JointStateWriter, OdometryWriter

SCENARIO = load_scenario("config/identification/excitation.yaml")
WHEELS = ("left_wheel_joint", "right_wheel_joint")


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """{name: bag folder}: 'full' (/joint_states and /odom, 30 s), 'odom_only'."""
    samples = recorded(run_scenario(SCENARIO, 30.0))
    root = tmp_path_factory.mktemp("bags")
    joints, odom = JointStateWriter("", WHEELS), OdometryWriter("odom", "base_link")
    out = {}
    for name, topics in (("full", ("/joint_states", "/odom")), ("odom_only", ("/odom",))):
        with BagWriter(root / name) as writer:
            for k, t in enumerate(samples.t):
                stamp = 10**18 + round(t * NS)
                if "/joint_states" in topics:
                    effort = (samples.tau_left[k], samples.tau_right[k])
                    data = joints.encode(stamp, (0.0, 0.0), (0.0, 0.0), effort)
                    writer.write("/joint_states", "sensor_msgs/msg/JointState", data, stamp, stamp)
                twist = ((samples.v[k], 0.0, 0.0), (0.0, 0.0, samples.omega[k]))
                data = odom.encode(stamp, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), *twist)
                writer.write("/odom", "nav_msgs/msg/Odometry", data, stamp, stamp)
        out[name] = root / name
    return out


def one_line(capsys) -> str:
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("identify: "), lines
    assert "Traceback" not in lines[0]
    return lines[0]


def test_help_says_what_it_reads_and_writes(capsys):
    with pytest.raises(SystemExit) as exit_:
        identify.main(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    for word in ("--joint-states", "--odom", "--fix", "--force", "--output", "example"):
        assert word in text.lower() or word in text


def test_the_plant_is_recovered_and_written(bags, tmp_path, capsys):
    out = tmp_path / "id"
    assert identify.main([str(bags["full"]), "--output", str(out), "--no-plots"]) == 0
    report = json.loads((out / "identification.json").read_text())
    theta = np.array([report["theta"][n] for n in ident.THETA_NAMES])
    truth = ident.reduced_parameters(SCENARIO.plant)
    assert np.all(np.abs(theta / truth - 1.0) < 0.005), theta / truth - 1.0
    assert (out / "robot.yaml").read_text().count("ros__parameters") == 1
    assert "wrote" in capsys.readouterr().out


def test_a_bag_without_the_joint_states_is_one_line_and_exit_2(bags, tmp_path, capsys):
    out = tmp_path / "id"
    assert identify.main([str(bags["odom_only"]), "--output", str(out)]) == 2
    assert "/joint_states" in one_line(capsys)
    assert not out.exists()  # nothing written


def test_wrong_joint_names_or_a_missing_bag_are_one_line(bags, tmp_path, capsys):
    argv = [str(bags["full"]), "--left-joint", "wl", "--output", str(tmp_path / "a")]
    assert identify.main(argv) == 2
    assert "'wl'" in one_line(capsys)
    assert identify.main([str(tmp_path / "no_bag"), "--output", str(tmp_path / "b")]) == 2
    assert "no_bag" in one_line(capsys)


def test_an_output_already_taken_is_refused_unless_force(bags, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "identification.json").write_text("an earlier result")
    argv = [str(bags["full"]), "--output", str(taken), "--no-plots"]
    assert identify.main(argv) == 2
    assert "--force" in one_line(capsys)
    assert (taken / "identification.json").read_text() == "an earlier result"  # nothing lost
    a_file = tmp_path / "a_file"
    a_file.write_text("mine")
    assert identify.main([str(bags["full"]), "--output", str(a_file)]) == 2
    assert "not a folder" in one_line(capsys) and a_file.read_text() == "mine"
    assert identify.main([*argv, "--force"]) == 0
    assert "theta" in json.loads((taken / "identification.json").read_text())
