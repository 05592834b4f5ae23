"""Hostile parameters: every declared parameter set to wrong-type, NaN and out-of-range
values, in-process; and each executable started with a bad params file, as a subprocess."""

import math
import os
import resource
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from conftest import fresh_domain_id  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from nodes_harness import overrides  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from wmr_controller.nodes.controller_node import ControllerNode  # noqa: E402
from wmr_controller.nodes.path_publisher_node import PathPublisherNode  # noqa: E402
from wmr_controller.nodes.player_node import PlayerNode  # noqa: E402
from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: E402
from wmr_controller.recording.bag_writer import BagWriter  # noqa: E402
from wmr_sim.plant_node import PlantNode  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}  # declared by rclpy itself
NODES = {
    "ct_controller": (ControllerNode, {}),
    "plant_sim": (PlantNode, {}),
    "path_publisher": (PathPublisherNode, {"trajectory.type": "hold"}),
}


def spec_params(cls):
    """The node's parameters as its spec declares them (rclpy's own left out)."""
    return [p for p in cls.spec().params if p.name not in RCLPY_OWN]


def bounds(p):
    limits = p.limits()
    return limits.get("minimum"), limits.get("maximum")


def bad_values(default, minimum=None, maximum=None) -> list:
    """Values of the wrong type, non-finite, or outside [minimum, maximum] (an int is a
    number: a double takes it)."""
    if isinstance(default, bool):
        return ["yes", 1, 1.0]
    if isinstance(default, float):
        out = [math.nan, math.inf, -math.inf, "x", [1.0], True]
    elif isinstance(default, int):
        out = [math.nan, 1.5, "x", True, [1]]
    elif isinstance(default, str):
        return [1.0, 3, ["a"], True]
    else:  # a list
        return ["x", 1.0, ["a", "b"], True]
    if minimum is not None:
        out.append(type(default)(minimum - 1 - abs(minimum)))
    if maximum is not None:
        out.append(type(default)(maximum * 10 + 1))
    return out


def assert_refused(node, name, value, why=""):
    before = node._parameters[name].value
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful, (name, value)
    assert result.reason and why.lower() in result.reason.lower(), (name, value, result.reason)
    after = node._parameters[name].value
    assert after == before or (after != after and before != before), (name, after, before)


@pytest.mark.parametrize("node_name", list(NODES))
def test_every_parameter_refuses_bad_values_with_a_reason(ros_context, node_name):
    cls, extra = NODES[node_name]
    node = cls(context=ros_context, parameter_overrides=overrides(extra))
    declared = {name for name in node._parameters if name not in RCLPY_OWN}
    assert {p.name for p in spec_params(cls)} == declared  # the spec covers every parameter
    tried = 0
    for p in spec_params(cls):
        if p.read_only:
            assert_refused(node, p.name, p.default_value, "read-only")
            tried += 1
        for value in bad_values(p.default_value, *bounds(p)):
            assert_refused(node, p.name, value)
            tried += 1
        if p.choices:
            assert_refused(node, p.name, "bogus", "read-only" if p.read_only else "one of")
            tried += 1
    assert tried > 2 * len(declared)
    print(f"\n{node_name}: {len(declared)} parameters, {tried} bad sets refused")
    node.destroy_node()


@pytest.mark.parametrize("node_name", list(NODES))
def test_a_setting_is_accepted_exactly_when_valid(ros_context, node_name):
    """Random values for every writable number: accepted iff of the declared type, finite
    and in range (the old value kept otherwise); the node keeps running on what it has."""
    cls, extra = NODES[node_name]
    node = cls(context=ros_context, parameter_overrides=overrides(extra))
    writable = [
        p
        for p in spec_params(cls)
        if not p.read_only and p.type in ("double", "int") and not isinstance(p.default_value, bool)
    ]
    assert writable
    counts = {"accepted": 0, "refused": 0}

    @settings(max_examples=150, deadline=None, database=None)
    @given(
        st.sampled_from(writable),
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(-10.0, 100.0),
            st.integers(-(2**63), 2**63 - 1),
            st.integers(-5, 200),
            st.text(max_size=3),
        ),
    )
    def run(p, value):
        lo, hi = bounds(p)
        number = isinstance(value, int) if p.type == "int" else isinstance(value, int | float)
        valid = (
            number
            and math.isfinite(value)
            and (lo is None or value >= lo)
            and (hi is None or value <= hi)
        )
        if p.name in ("horizon", "publish_period") and node_name == "path_publisher":
            # at most 10000 points per reference window, republished before it runs out
            get = lambda name: value if name == p.name else node.get_parameter(name).value  # noqa: E731
            horizon, spacing = get("horizon"), get("sample_period")
            valid = valid and round(horizon * 1e9) // round(spacing * 1e9) + 2 <= 10_000
            valid = valid and get("publish_period") < horizon - spacing
        before = node.get_parameter(p.name).value
        result = node.set_parameters([Parameter(p.name, value=value)])[0]
        assert result.successful == valid, (p.name, value, result.reason)
        assert node.get_parameter(p.name).value == (value if valid else before)
        assert valid or result.reason
        counts["accepted" if valid else "refused"] += 1

    run()
    assert counts["accepted"] > 5 and counts["refused"] > 20, counts
    print(f"\n{node_name}: random sets {counts}")
    node.destroy_node()


def test_a_law_that_cannot_be_built_is_refused_and_the_old_one_kept(ros_context):
    node = ControllerNode(
        context=ros_context, parameter_overrides=overrides({"robot.cg_offset": -0.1})
    )
    law = node.core.law
    assert_refused(node, "controller_type", "point_ct", "cg_offset")
    assert node.core.law is law and node.get_parameter("controller_type").value == "pd_digital"
    node.destroy_node()


def test_a_reference_window_of_too_many_points_is_refused(ros_context):
    node = PathPublisherNode(
        context=ros_context, parameter_overrides=overrides({"trajectory.type": "hold"})
    )
    assert_refused(node, "horizon", 3600.0, "points per window")  # 180002 points at 20 ms
    assert node.set_parameters([Parameter("horizon", value=199.0)])[0].successful  # 9952
    node.destroy_node()


def _small_bag(folder):
    with BagWriter(folder) as writer:
        writer.write(
            "/chatter", "std_msgs/msg/String", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1, 1
        )
    return folder


@pytest.mark.parametrize("which", ["recorder", "player"])
def test_recorder_and_player_parameters_are_read_only(ros_context, tmp_path, which):
    """They are read once at start: every later set is refused, whatever its value."""
    if which == "recorder":
        node = RecorderNode(
            context=ros_context,
            parameter_overrides=overrides({"output": str(tmp_path / "bag"), "topics": ["/odom"]}),
        )
    else:
        bag = _small_bag(tmp_path / "in")
        node = PlayerNode(
            context=ros_context,
            parameter_overrides=overrides({"bag": str(bag), "start_delay": 0.0}),
        )
    names = sorted(n for n in node._parameters if n not in RCLPY_OWN)
    assert len(names) >= 4
    typed_bad = {
        ParameterType.PARAMETER_DOUBLE: [math.nan, "x", -1.0],
        ParameterType.PARAMETER_INTEGER: [1.5, "x", -1],
        ParameterType.PARAMETER_BOOL: ["yes", 1],
        ParameterType.PARAMETER_STRING: [1.0, ["a"], "bogus"],
        ParameterType.PARAMETER_STRING_ARRAY: ["x", [1.0], ["a"]],
        ParameterType.PARAMETER_INTEGER_ARRAY: ["x", [1.5], [0]],
    }
    for name, descriptor in zip(names, node.describe_parameters(names), strict=True):
        assert descriptor.read_only, name
        current = node._parameters[name].value  # None when declared by type only
        for value in [current, *typed_bad[descriptor.type]]:
            if value is not None:
                assert_refused(node, name, value, "read-only")
    if which == "recorder":
        node.close()
    node.destroy_node()


# ---- params files given on the command line ---------------------------------------------------
BOMB = 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + "".join(
    f"{n}: &{n} [{','.join(['*' + p] * 9)}]\n" for p, n in zip("abcdefgh", "bcdefghi", strict=True)
)
CONTROLLER = "wmr_controller.nodes.controller_node"


def params(node: str, **values) -> str:
    lines = [f"{node}:", "  ros__parameters:"] + [f"    {k}: {v}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


# (id, module, params file text (bytes: raw), extra ROS args, words the error line names)
CASES = [
    ("ctl-range", CONTROLLER, params("ct_controller", **{"gains.x.p": -3.0}), [], ["gains.x.p"]),
    ("ctl-type", CONTROLLER, params("ct_controller", **{"gains.x.p": "high"}), [], ["gains.x.p"]),
    ("ctl-nan", CONTROLLER, params("ct_controller", **{"gains.y.d": ".nan"}), [], ["gains.y.d"]),
    ("ctl-inf", CONTROLLER, params("ct_controller", input_timeout=".inf"), [], ["input_timeout"]),
    ("ctl-choice", CONTROLLER, params("ct_controller", controller_type="lqr"), [], ["lqr"]),
    (
        "ctl-law",
        CONTROLLER,
        params("ct_controller", controller_type="point_ct", **{"robot.cg_offset": -0.1}),
        [],
        ["cg_offset"],
    ),
    (
        "ctl-syntax",
        CONTROLLER,
        "ct_controller:\n  ros__parameters:\n    a: [1, 2\n",
        [],
        ["params file"],
    ),
    ("ctl-bytes", CONTROLLER, bytes(range(256)) * 8, [], ["params file"]),
    ("ctl-bomb", CONTROLLER, BOMB, [], ["params file"]),
    ("ctl-deep", CONTROLLER, "a: " + "[" * 5000 + "]" * 5000 + "\n", [], ["params file"]),
    ("ctl-missing", CONTROLLER, None, [], ["params file"]),
    (
        "plant-range",
        "wmr_sim.plant_node",
        params("plant_sim", integration_step=5.0),
        [],
        ["integration_step"],
    ),
    ("plant-choice", "wmr_sim.plant_node", params("plant_sim", clock_mode="warp"), [], ["warp"]),
    (
        "path-window",
        "wmr_controller.nodes.path_publisher_node",
        params("path_publisher", horizon=3600.0, sample_period=0.0001),
        [],
        ["horizon"],
    ),
    (
        "path-trajectory",
        "wmr_controller.nodes.path_publisher_node",
        params("path_publisher", **{"trajectory.type": "circle", "trajectory.radius": -1.0}),
        [],
        ["trajectory.radius"],
    ),
    (
        "recorder-chunk",
        "wmr_controller.nodes.recorder_node",
        params("recorder", chunk_size=-5),
        ["-p", "output:={tmp}/rec"],
        ["chunk_size"],
    ),
    (
        "recorder-compression",
        "wmr_controller.nodes.recorder_node",
        params("recorder", compression="bogus"),
        ["-p", "output:={tmp}/rec"],
        ["compression"],
    ),
    (
        "player-rate",
        "wmr_controller.nodes.player_node",
        params("player", rate=".nan"),
        ["-p", "bag:={tmp}/bag"],
        ["rate"],
    ),
    (
        "player-delay",
        "wmr_controller.nodes.player_node",
        params("player", start_delay=1e300),
        ["-p", "bag:={tmp}/bag"],
        ["start_delay"],
    ),
]


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))  # 2 GiB of address space


def run_module(module, args, cwd, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(fresh_domain_id()))
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory,
    )


@pytest.fixture(scope="module")
def params_file_runs(tmp_path_factory):
    """Every case run once, four at a time: {id: CompletedProcess}."""
    tmp = tmp_path_factory.mktemp("params_files")
    _small_bag(tmp / "bag")

    def run(case):
        name, module, text, extra, _ = case
        path = tmp / f"{name}.yaml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        elif text is not None:
            path.write_text(text)
        args = ["--ros-args", "--params-file", str(path)] + [a.format(tmp=tmp) for a in extra]
        return name, run_module(module, args, tmp)

    start = time.monotonic()
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = dict(pool.map(run, CASES))
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"\n{len(CASES)} runs in {time.monotonic() - start:.1f} s, peak RSS {peak_mb:.0f} MB")
    return results


@pytest.mark.process("starts each executable with a bad params file")
@pytest.mark.timeout(180)
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_a_bad_params_file_gives_one_line_and_a_nonzero_exit(params_file_runs, case):
    result = params_file_runs[case[0]]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode != 0, result.stderr
    assert "Traceback" not in result.stderr
    assert len(lines) == 1, result.stderr
    assert all(word in lines[0] for word in case[4]), lines[0]
