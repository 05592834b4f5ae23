"""Crashes and restarts in a closed loop of separate processes (the installed executables,
realtime clock), watched by an in-process observer on the same DDS domain.
"""

import json
import signal
from collections import Counter

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from nodes_harness import executor_with, spin_until  # noqa: E402
from process_harness import (  # noqa: E402
    CMD,
    LATENCY_BOUND,
    NS,
    PID_CIRCLE,
    SLACK,
    TIMEOUT,
    Observer,
    T,
    max_gap,
    start_loop,
    write_params,
)
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from wmr_controller.common.angles import wrap_angle  # noqa: E402
from wmr_controller.laws.parameters import law_of_section  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel, RobotParameters  # noqa: E402
from wmr_controller.nodes.messages import stamp_to_ns  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402

# ---- controller crash -----------------------------------------------------------------------
GAINS = {key: np.array(law_of_section(PID_CIRCLE["controller"])[key]) for key in ("kp", "kv", "ki")}


def integral_state(model, reference, stamp, msg):
    """(z, saturated): the PID integral a published sample was computed with, from its own
    outputs, and whether its wheel torques saturated.

    Eq. 6: tau3 = M(q) (d2q_d + Kv de + Kp e + Ki z) + N(q, dq) is affine in the bracket, so
    the bracket is solved from tau3 and z from the bracket; q = q_d - e, dq = dq_d - de.
    """
    q_d, dq_d, d2q_d = (np.array(a) for a in reference.evaluate(stamp))
    e, de, tau3 = (np.array(a) for a in (msg.position, msg.velocity, msg.effort))
    q = [q_d[0] - e[0], q_d[1] - e[1], wrap_angle(q_d[2] - e[2])]
    dq = dq_d - de
    n = np.array(model.generalized_force(q, dq, (0.0, 0.0, 0.0)))
    m = np.column_stack([np.array(model.generalized_force(q, dq, u)) - n for u in np.eye(3)])
    bracket = np.linalg.solve(m, tau3 - n)
    wheels = model.wheel_torques(q[2], tau3)
    saturated = model.saturate(*wheels) != tuple(wheels)
    return (bracket - d2q_d - GAINS["kv"] * de - GAINS["kp"] * e) / GAINS["ki"], saturated


def integral_after(z, e, saturated):
    """The integral a sample leaves for the next: conditional integration (PidComputedTorque)
    takes back this sample's step e T on the axes it winds up while the torques saturate."""
    step = e * T
    return np.where(saturated & (step * z > 0.0), z - step, z)


@pytest.mark.timeout(90)
def test_controller_sigkill_then_restart(ros_context, processes, tmp_path):
    params_path, params = write_params(
        tmp_path,
        PID_CIRCLE,
        recording=False,
        ct_controller={"input_timeout": TIMEOUT},
        plant_sim={"command_timeout": TIMEOUT},
    )
    obs = Observer(ros_context)
    start_loop(processes, params_path)
    obs.wait_for(obs.loop_closed, 30.0, "the loop never closed")
    obs.spin(2.0)
    processes.kill("ct_controller")
    killed = obs.now()

    def zero_after_last_command():  # the stamps are the senders' (DDS source timestamps)
        last = max(t for t, _ in obs.commands)
        return next((t for t, e in obs.efforts if t > last and e == (0.0, 0.0)), None)

    # however late this process takes what was sent (no fixed wait: a loaded machine)
    obs.wait_for(lambda: zero_after_last_command() is not None, 30.0, "effort never zero")
    obs.spin(0.2)
    last_cmd = max(t for t, _ in obs.commands)
    assert last_cmd <= killed + int(SLACK * NS)
    zero = zero_after_last_command()
    assert zero is not None
    time_to_safe = (zero - last_cmd) / NS
    # the plant acts at its ticks: zero by the first tick after command_timeout, however late
    # the loaded machine ran that tick (its gap is measured, not assumed)
    tick = max_gap([t for t, _ in obs.efforts], last_cmd, zero + int(T * NS))
    # the plant takes the command when its callback runs, at most as late as its ticks run
    assert time_to_safe <= TIMEOUT + 2 * max(tick, T) + SLACK
    assert all(e == (0.0, 0.0) for t, e in obs.efforts if t > zero)
    old = [(stamp_to_ns(m.header.stamp), m) for t, m in obs.errors if t <= killed]

    restart = obs.now()
    metrics = tmp_path / "restarted_metrics.json"
    processes.start(
        "ct_controller", "--params-file", str(params_path), "-p", f"metrics_file:={metrics}"
    )
    obs.wait_for(
        lambda: sum(t > restart for t, _ in obs.errors) > 150, 30.0, "no control after restart"
    )
    assert processes.kill("ct_controller", signal.SIGINT) == 0
    obs.spin(0.3)
    new = [(stamp_to_ns(m.header.stamp), m) for t, m in obs.errors if t > restart]
    back = new[0][0]
    errors = obs.true_errors(back, back + int(3.0 * NS))
    print(
        f"\ncontroller SIGKILL: zero torque {time_to_safe * 1e3:.0f} ms after its last command; "
        f"down {(back - killed) / NS:.2f} s; error at restart {errors[0] * 1e3:.1f} mm, worst "
        f"{errors.max() * 1e3:.1f} mm, {len(errors) * T:.1f} s later {errors[-1] * 1e3:.1f} mm"
    )
    # tracking resumes: the error the outage left is halved, or already down to what a
    # realtime loop keeps (the robot leads the reference by v times the odometry's age at use,
    # at most a period plus the scheduling delay LATENCY_BOUND)
    lead_bound = PID_CIRCLE["trajectory"]["speed"] * (T + LATENCY_BOUND) + 0.002
    assert errors[-25:].max() < max(0.5 * errors[:5].min(), lead_bound)

    # the restarted controller's integral starts from zero (eq. 6, rectangle rule z += e T)
    ctrl = params["ct_controller"]
    model = DiffDriveModel(
        RobotParameters.from_mapping(
            {k.split(".", 1)[1]: v for k, v in ctrl.items() if k.startswith("robot.")}
        )
    )
    states = [integral_state(model, obs.reference, t, m) for t, m in new[:50]]
    z = np.array([zk for zk, _ in states])
    e = np.array([list(m.position) for _, m in new[:50]])
    # consecutive samples (a tick the loaded machine skipped is no sample: nothing integrates)
    assert all(a < b for (a, _), (b, _) in zip(new, new[1:50], strict=False))

    def faulted_between(a, b):  # a zero command of a tick between two published samples: a
        # sample that refused its input (odometry older than input_timeout on a loaded
        # machine); the law restarts from its reset state at the next good one
        # (runtime/controller.py). A command's label holds its tick's clock read, the stamp
        # of that tick's /tracking_error
        return any(a < t < b and effort == (0.0, 0.0) for t, effort in obs.command_ticks)

    for k in range(len(z) - 1):  # the reconstruction obeys the law's own update
        if faulted_between(new[k][0], new[k + 1][0]):
            expected = T * e[k + 1]  # z = 0, then this sample's step
        else:
            expected = integral_after(z[k], e[k], states[k][1]) + T * e[k + 1]
        assert np.allclose(z[k + 1], expected, rtol=1e-6, atol=1e-9), k
    data = json.loads(metrics.read_text())
    unseen = data["samples"] - data["zero_torque_samples"] - len(new)  # before we matched
    assert 0 <= unseen <= 25
    # from reset, each unseen sample added its e T or nothing (saturated): e from de before
    de = np.array(new[0][1].velocity)
    steps = [T * (e[0] - i * T * de) for i in range(1, unseen + 1)]
    most = np.sum(steps, axis=0) if steps else np.zeros(3)
    low, high = np.minimum(0.0, most), np.maximum(0.0, most)
    tol = 0.05 * np.abs(most) + 1e-7
    assert np.all(low - tol <= z[0] - T * e[0]) and np.all(z[0] - T * e[0] <= high + tol)
    z_old = integral_state(model, obs.reference, *old[-1])[0]
    print(
        f"integral at the first sample seen {np.round(z[0], 5)} m s ({unseen} unseen before);"
        f" the killed controller's last {np.round(z_old, 5)}"
    )


# ---- plant crash ----------------------------------------------------------------------------
@pytest.mark.timeout(120)  # a hang guard: it took 52 s at load 16
def test_plant_sigkill_controller_warns_and_publishes_zero(ros_context, processes, tmp_path):
    params_path, _ = write_params(
        tmp_path, PID_CIRCLE, recording=False, ct_controller={"input_timeout": TIMEOUT}
    )
    obs = Observer(ros_context)
    start_loop(processes, params_path)
    obs.wait_for(obs.loop_closed, 30.0, "the loop never closed")
    assert any(c != (0.0, 0.0) for _, c in obs.commands[-10:])
    processes.kill("plant_sim")
    killed = obs.now()
    # zero commands for at least half a second's worth of the controller's samples (after the
    # kill: what this process had not yet taken of the plant's last odometry is in by then)
    zeros_after = lambda: [c for t, c in obs.commands if t > killed + TIMEOUT * NS]  # noqa: E731
    obs.wait_for(lambda: len(zeros_after()) >= 0.5 / T, 30.0, "the controller went silent")
    last_odom = max(t for t, _ in obs.odom)
    assert last_odom <= killed  # sent before the kill
    zero = next(t for t, c in obs.commands if t > last_odom and c == (0.0, 0.0))
    print(
        f"\nplant SIGKILL: zero commands {(zero - last_odom) / 1e6:.0f} ms after the last odometry"
    )
    assert all(c == (0.0, 0.0) for t, c in obs.commands if t >= zero)
    # The controller's own account, exact whatever the load: each command carries the instant
    # its tick read the clock, and a tick runs the law while the odometry it holds is at most
    # input_timeout old (runtime/controller.py fault()). The odometry it holds is the last one
    # seen here, give or take the one the kill cut (one period either way).
    stamp = max(stamp_to_ns(m.header.stamp) for _, m in obs.odom)
    period = int(T * NS)  # the plant's odometry period (the sample period)
    ticks = sorted((r, c) for r, c in obs.command_ticks if r is not None)
    after = [(r, c) for r, c in ticks if r > stamp]
    assert all(c != (0.0, 0.0) for r, c in after if r <= stamp - period + TIMEOUT * NS)
    assert all(c == (0.0, 0.0) for r, c in after if r > stamp + period + TIMEOUT * NS)
    first_zero = next(r for r, c in after if c == (0.0, 0.0))
    reads = [r for r, _ in ticks if r <= first_zero]
    since = [r for r in reads if r >= max(r for r in reads if r <= stamp)]  # from the tick before
    gap = int(np.diff(since).max())  # the controller's longest tick spacing meanwhile
    assert first_zero - stamp <= TIMEOUT * NS + gap + period  # the first tick past the timeout
    assert processes.kill("ct_controller", signal.SIGINT) == 0
    assert "zero torque: odometry is" in processes.log("ct_controller")


# ---- recorder crash -------------------------------------------------------------------------
RECORDED = ["/odom", "/joint_states", CMD, "/tracking_error", "/desired_trajectory"]
CHUNK = 64 * 1024


@pytest.mark.timeout(60)
def test_recorder_sigkill_in_closed_loop_loses_at_most_a_chunk(ros_context, processes, tmp_path):
    params_path, _ = write_params(tmp_path, PID_CIRCLE)
    bag = tmp_path / "bag"
    raw = rclpy.create_node("raw_observer", context=ros_context)
    seen = {topic: [] for topic in RECORDED}  # (arrival ns, bytes), as the recorder gets them
    types = {
        "/odom": Odometry,
        "/joint_states": JointState,
        CMD: Float64MultiArray,
        "/tracking_error": JointState,
        "/desired_trajectory": JointTrajectory,
    }
    clock = raw.get_clock()
    for topic, msg_type in types.items():
        qos = QoSProfile(depth=1000)
        if topic == "/desired_trajectory":
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL

        def keep(data, topic=topic):
            seen[topic].append((clock.now().nanoseconds, data))

        raw.create_subscription(msg_type, topic, keep, qos, raw=True)
    executor = executor_with(ros_context, [raw])
    recorder_args = ["-p", f"output:={bag}", "-p", f"chunk_size:={CHUNK}"]
    recorder_args += ["-p", f"topics:={RECORDED}".replace("'", '"')]
    start_loop(processes, params_path, recorder_args)
    assert spin_until(executor, lambda: len(seen["/tracking_error"]) > 50, 30.0)
    spin_until(executor, lambda: False, 3.0)
    processes.kill("recorder")
    killed = clock.now().nanoseconds
    spin_until(executor, lambda: False, 0.3)
    recovered = list(BagReader(bag, on_warning=lambda text: None))
    assert recovered, "nothing readable"
    by_topic = {topic: Counter() for topic in RECORDED}
    for m in recovered:
        by_topic[m.topic][m.data] += 1
    lost_bytes, lost_messages = 0, 0
    for topic in RECORDED:
        first_kept = min((m.log_time_ns for m in recovered if m.topic == topic), default=None)
        assert first_kept is not None, f"{topic} never recorded"
        # from when both subscribers surely had matched the publishers (repeated values such
        # as zero commands cannot be told apart before)
        window = [(t, d) for t, d in seen[topic] if first_kept + 0.2 * NS <= t <= killed]
        missing = Counter(d for _, d in window) - by_topic[topic]
        lost_messages += sum(missing.values())
        lost_bytes += sum(len(d) * n for d, n in missing.items())
        # what is lost is the end of the run, not holes in it
        kept = [t for t, d in window if d not in missing]
        lost = [t for t, d in window if d in missing]
        if kept and lost:
            assert min(lost) >= max(kept) - int(0.05 * NS), f"{topic}: a hole in the bag"
    last_kept = max(m.log_time_ns for m in recovered)
    print(
        f"\nrecorder SIGKILL: {len(recovered)} messages readable, lost {lost_messages} "
        f"({lost_bytes} B of CDR, the last {(killed - last_kept) / NS:.2f} s) with "
        f"chunk_size {CHUNK} B"
    )
    assert lost_bytes <= CHUNK + max(len(m.data) for m in recovered)
    # the loop did not notice: controller and plant still run after the recorder's death
    assert all(processes.running[n].poll() is None for n in ("ct_controller", "plant_sim"))
    executor.shutdown()
