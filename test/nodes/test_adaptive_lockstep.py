"""adaptive_ct through the nodes: the altered Bearcat III (config/identification/) driven from
the nominal model in lockstep, recorded, is the offline simulation bit for bit: the odometry,
the torques, and the estimate on /parameter_estimate, which the recorder takes by default."""

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, make_nodes, overrides, spin_until  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.common.topics import PARAMETER_ESTIMATE, RECORDED_TOPICS  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.identification import THETA_NAMES, reduced_parameters  # noqa: E402
from wmr_controller.nodes.recorder_node import RecorderNode  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402
from wmr_controller.sim.closed_loop import simulate  # noqa: E402
from wmr_controller.sim.scenario import load_scenario  # noqa: E402
from wmr_controller.tools.scenario_params import node_parameters  # noqa: E402
from wmr_controller.wire.cdr import read_joint_state  # noqa: E402

DURATION = 4.0
SAMPLES = round(DURATION / 0.02)
# short windows (8 AD4 updates) and the tracking-error gradient on (AD3 at every sample), so
# the estimate moves at every sample and any difference between the loops would show
CONTROLLER = {
    "type": "adaptive_ct",
    "sample_period": 0.02,
    "window": 0.5,
    "robust": "sigma",
    **{f"gamma_{name}": 0.5 for name in THETA_NAMES},
}


def offline(scenario):
    """The offline run, and theta_hat after each sample (the law's own record)."""
    law, estimates = scenario.law(), []

    def after_output(saturated, original=law.after_output):
        original(saturated)
        estimates.append(tuple(float(v) for v in law.theta))

    law.after_output = after_output
    trajectory = scenario.trajectory()
    result = simulate(
        DiffDriveModel(scenario.plant), law, trajectory, DURATION, scenario.integration_step,
        scenario.start_state(trajectory),
    )  # fmt: skip
    return result, estimates


@pytest.mark.timeout(180)
def test_adaptive_ct_in_lockstep_equals_offline_with_its_estimate_recorded(ros_context, tmp_path):
    assert PARAMETER_ESTIMATE in RECORDED_TOPICS  # the recorder's default topics
    base = load_scenario("config/identification/excitation.yaml")
    scenario = replace(base, controller=dict(CONTROLLER), duration=DURATION)
    params = node_parameters(scenario, "lockstep", DURATION, recording=True)
    params["plant_sim"]["min_odom_subscribers"] += 1  # the listener below sees every sample
    params["recorder"]["output"] = str(tmp_path / "bag")
    nodes = make_nodes(ros_context, params)
    recorder = RecorderNode(context=ros_context, parameter_overrides=overrides(params["recorder"]))
    listener = Node("listener", context=ros_context)
    odom, commands = [], []
    listener.create_subscription(Odometry, "/odom", odom.append, 1000)
    listener.create_subscription(
        Float64MultiArray,
        "/wheel_effort_controller/commands",
        lambda m: commands.append(tuple(m.data)),
        1000,
    )
    executor = executor_with(ros_context, [*nodes.values(), recorder, listener])
    plant = nodes["plant_sim"]
    try:
        assert spin_until(executor, lambda: plant.finished, 150.0), "lockstep run did not finish"
        spin_until(executor, lambda: len(odom) >= plant.samples_published, 2.0)
        assert plant.failure is None, plant.failure
    finally:
        recorder.close()
        executor.shutdown()
    controller = nodes["ct_controller"].core
    assert controller.zero_samples == 0 and controller.law.windows == SAMPLES // 25

    result, estimates = offline(scenario)
    ros = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odom])
    ros_v = np.array([[m.twist.twist.linear.x, m.twist.twist.angular.z] for m in odom])
    # every sample answered (the last odometry too: the plant has ended by then)
    assert len(odom) == SAMPLES + 1 and len(commands) in (SAMPLES, SAMPLES + 1)
    assert np.array_equal(ros, result.state[::20][:, :2])
    assert np.array_equal(ros_v, result.state[::20][:, 3:5])
    assert np.array_equal(np.array(commands[:SAMPLES]), result.tau_wheels[:-1:20])

    recorded = [m for m in BagReader(tmp_path / "bag", on_warning=print)]
    theta = [read_joint_state(m.data) for m in recorded if m.topic == PARAMETER_ESTIMATE]
    assert [stamp for stamp, *_ in theta] == [k * 20_000_000 for k in range(len(commands))]
    assert all(names == list(THETA_NAMES) for _, _, names, *_ in theta)
    assert [tuple(position) for *_, position, _, _ in theta[:SAMPLES]] == estimates[:SAMPLES]
    # and it learnt: nearer the plant's theta than the model it started from, in every entry
    truth = reduced_parameters(scenario.plant)
    start = reduced_parameters(scenario.controller_robot)
    assert np.all(np.abs(np.array(estimates[-1]) - truth) < np.abs(start - truth))
