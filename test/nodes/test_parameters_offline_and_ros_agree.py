"""One spec, two checks: every law setting and gain is refused offline (make_law, a scenario)
and on ct_controller (ros2 param set) for the same values, in the same words; and timers change
period in place, none is left behind."""

import pytest

pytest.importorskip("rclpy")

from nodes_harness import overrides  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from wmr_controller.common.errors import ConfigError  # noqa: E402
from wmr_controller.laws.registry import LAW_TYPES, make_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.nodes.controller_node import ControllerNode  # noqa: E402
from wmr_controller.nodes.link_node import LinkNode  # noqa: E402
from wmr_controller.nodes.path_publisher_node import PathPublisherNode  # noqa: E402

MODEL = DiffDriveModel(robot_from_parameter_file())


def beyond(setting) -> list[float]:
    limits = setting.limits()
    out = []
    if "maximum" in limits:
        out.append(limits["maximum"] * 10 + 1)
    if "minimum" in limits:
        out.append(limits["minimum"] - 1)
    return out


CASES = [
    (kind, s.name, value)
    for kind, cls in LAW_TYPES.items()
    for s in cls.settings
    for value in beyond(s)
] + [(kind, "kp", 1e7) for kind in LAW_TYPES if "kp" in LAW_TYPES[kind].gain_terms]


@pytest.mark.parametrize("kind,key,value", CASES)
def test_offline_and_ros_refuse_the_same_values_in_the_same_words(ros_context, kind, key, value):
    with pytest.raises(ConfigError) as offline:
        make_law({"type": kind, key: value}, MODEL)
    offline_reason = str(offline.value).removeprefix("controller.")
    node = ControllerNode(context=ros_context, parameter_overrides=overrides({}))
    if key == "kp":
        name, offline_reason = "gains.x.p", offline_reason.replace("kp.x", "gains.x.p")
        node.set_parameters([Parameter("controller_type", value=kind)])
    else:
        name = f"{kind}.{key}"
    result = node.set_parameters([Parameter(name, value=value)])[0]
    node.destroy_node()
    assert not result.successful
    ros_reason = result.reason.removeprefix(f"{kind}.")
    assert offline_reason == ros_reason, (offline_reason, result.reason)


def test_lookahead_50_and_k_y_1e7_are_refused_offline_too():
    with pytest.raises(ConfigError, match=r"controller.lookahead: must be <= 10"):
        make_law({"type": "point_ct", "lookahead": 50}, MODEL)
    with pytest.raises(ConfigError, match=r"controller.k_y: must be <= 10000"):
        make_law({"type": "backstepping_ct", "k_y": 1e7}, MODEL)


@pytest.mark.parametrize(
    "node_class,name,extra",
    [
        (PathPublisherNode, "publish_period", {}),
        (LinkNode, "poll_period", {}),
    ],
)
def test_a_period_change_resets_the_timer_in_place(ros_context, node_class, name, extra):
    node = node_class(context=ros_context, parameter_overrides=overrides(extra))
    timers = list(node.timers)
    for period in (0.2, 0.05, 0.3, 0.01):
        assert node.set_parameters([Parameter(name, value=period)])[0].successful
        assert node.timer.timer_period_ns == round(period * 1e9)
    assert list(node.timers) == timers  # the same timers: none created, none leaked
    node.destroy_node()
