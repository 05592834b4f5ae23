"""A parameter a node does not have (issue 33, item 5): one warning naming each with the nearest
valid name, from -p and from a params file alike; with ``strict`` an error naming them (one
line and exit 2 from the executable). rclpy alone drops them without a word."""

import os
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from conftest import fresh_domain_id  # noqa: E402
from nodes_harness import NODE_CLASSES  # noqa: E402

from wmr_controller.common.errors import ConfigError  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PREFIX = REPO / "install" / "wmr_controller" / "lib" / "wmr_controller"
TYPOS = {  # node: (-p typo, the name it means)
    "ct_controller": ("gains.x.kp", "gains.x.p"),
    "plant_sim": ("intergration_step", "integration_step"),
    "path_publisher": ("trajectory.typ", "trajectory.type"),
}


def warnings_of(capfd) -> list[str]:
    return [line for line in capfd.readouterr().err.splitlines() if "unknown parameter" in line]


@pytest.mark.parametrize("node", list(TYPOS))
def test_a_typo_given_with_p_is_one_warning_naming_the_valid_name(node, ros_context, capfd):
    typo, meant = TYPOS[node]
    cli = ["--ros-args", "-p", f"{typo}:=0.5", "-p", "no_such_thing:=1"]
    instance = NODE_CLASSES[node](context=ros_context, cli_args=cli)
    try:
        lines = warnings_of(capfd)
        assert len(lines) == 1, lines
        assert f"{typo}: unknown parameter of {node} (nearest valid name: {meant})" in lines[0]
        assert f"no_such_thing: unknown parameter of {node}" in lines[0]
        assert not instance.has_parameter(typo)  # left out, not declared
        declared = instance.get_parameter(meant).value
        assert declared == instance.spec()[meant].default_value  # the typo set nothing
    finally:
        instance.destroy_node()


def test_a_typo_in_a_params_file_is_the_same_warning(ros_context, capfd, tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("ct_controller:\n  ros__parameters:\n    gains:\n      x: {kp: 50.0, d: 3.0}\n")
    node = NODE_CLASSES["ct_controller"](
        context=ros_context, cli_args=["--ros-args", "--params-file", str(path)]
    )
    try:
        lines = warnings_of(capfd)
        assert len(lines) == 1 and "nearest valid name: gains.x.p" in lines[0], lines
        assert node.get_parameter("gains.x.d").value == 3.0  # the valid ones are taken
    finally:
        node.destroy_node()


def test_with_strict_a_typo_is_an_error_naming_it(ros_context):
    cli = ["--ros-args", "-p", "gains.x.kp:=50.0", "-p", "strict:=true"]
    with pytest.raises(ConfigError) as info:
        NODE_CLASSES["ct_controller"](context=ros_context, cli_args=cli)
    assert str(info.value) == (
        "gains.x.kp: unknown parameter of ct_controller (nearest valid name: gains.x.p)"
    )


def test_the_executable_with_strict_exits_2_with_one_line():
    exe = PREFIX / "ct_controller"
    if not exe.exists():
        pytest.skip(f"{exe} missing: run bash scripts/setup.sh")
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    proc = subprocess.run(
        [str(exe), "--ros-args", "-p", "gains.x.kp:=50.0", "-p", "strict:=true"],
        capture_output=True, text=True, timeout=60, env=env,
    )  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert lines == [
        "ct_controller: gains.x.kp: unknown parameter of ct_controller (nearest valid name: "
        "gains.x.p)"
    ], lines


def test_an_empty_list_in_a_params_file_is_a_value_like_any_other(ros_context, capfd, tmp_path):
    """``[]`` has no type in a params file: the spec's type gives it one, for a parameter the
    node has, and an unknown one is only named (rclpy's declaration of every override would
    end the node's construction with a ValueError)."""
    path = tmp_path / "params.yaml"
    path.write_text(
        "path_publisher:\n  ros__parameters:\n    lockstep: {readers: []}\n    no_such_list: []\n"
    )
    node = NODE_CLASSES["path_publisher"](
        context=ros_context, cli_args=["--ros-args", "--params-file", str(path)]
    )
    try:
        assert node.params.values["lockstep.readers"] == []
        lines = warnings_of(capfd)
        assert len(lines) == 1 and "no_such_list: unknown parameter" in lines[0], lines
    finally:
        node.destroy_node()
