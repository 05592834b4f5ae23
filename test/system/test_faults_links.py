"""Lossy, late links between plant and controller (in-process, realtime clock).

plant_sim publishes /odom_raw -> odom link -> /odom -> ct_controller, which publishes /cmd_raw ->
command link -> /wheel_effort_controller/commands -> plant_sim. Realtime, because lockstep
waits for the command answering each odometry sample: one dropped message stalls it forever,
and a delay costs no robot time at all; fast mode runs the robot on the plant's /clock, which
a wall-clock delay cannot be expressed in.

``python -m pytest test/system/test_faults_links.py -s`` prints the measured sweep tables that
docs/reliability.md quotes. The rig itself: test/link_rig.py.
"""

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from link_rig import (  # noqa: E402
    CIRCLE,
    COMMAND_TIMEOUT,
    INPUT_TIMEOUT,
    NEUTRAL,
    NS,
    T,
    closed_loop,
    measure,
    set_link,
    set_params,
    spin_for,
    spin_through,
)
from nodes_harness import executor_with, spin_until  # noqa: E402
from process_harness import max_gap  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.runtime.link import LinkCore, LinkSettings  # noqa: E402

SLACK = 0.05  # executor and DDS latency on a loaded 2-core machine [s]


@pytest.mark.timeout(60)
def test_link_outages_give_zero_torque_in_time_and_control_resumes(ros_context):
    nodes, obs, executor = closed_loop(ros_context)
    plant, ctrl = nodes["plant_sim"], nodes["ct_controller"]
    spin_for(executor, 2.0)
    t0 = obs.now()
    before = obs.position_errors(t0, spin_through(executor, obs, t0 + NS))
    assert len(before) > 30 and before.max() < 0.05, "no good tracking to start from"

    # odometry cut: the controller's watchdog zeroes the command input_timeout after the last
    # odometry it got, and the plant applies those zeros
    set_link(nodes["odom_link"], drop_rate=1.0)
    cut = obs.now()
    spin_for(executor, 0.8)
    last_odom = max(t for t in obs.odom if t <= cut + int(SLACK * NS))
    zero_cmd = next(t for t, c in obs.commands if t > last_odom and c == (0.0, 0.0))
    odom_to_safe = (zero_cmd - last_odom) / NS
    # the nodes act at their ticks; on a loaded machine a tick can be late: its gap is measured
    tick = max_gap([t for t, _ in obs.commands], last_odom, zero_cmd)
    assert odom_to_safe <= INPUT_TIMEOUT + max(tick, T) + SLACK
    assert all(c == (0.0, 0.0) for t, c in obs.commands if t > zero_cmd)
    # the plant applies the zeros from its first tick after it took them
    applied = zero_cmd + int(
        (max(max_gap([t for t, _ in obs.efforts], zero_cmd, obs.now()), T) + SLACK) * NS
    )
    assert all(e == (0.0, 0.0) for t, e in obs.efforts if t > applied)
    assert ctrl.warnings.counts["input"] > 0
    set_link(nodes["odom_link"], drop_rate=0.0)
    restored = obs.now()
    end = spin_through(executor, obs, restored + int(2.5 * NS))
    resumed = next(t for t, c in obs.commands if t > restored and c != (0.0, 0.0))
    tick = max_gap([t for t, _ in obs.commands], restored, resumed)
    assert (resumed - restored) / NS <= 2 * max(tick, T) + SLACK
    after_odom = obs.position_errors(restored + int(1.5 * NS), end)
    dip_odom = obs.position_errors(cut, restored + int(1.5 * NS)).max()

    # command cut: the plant's own timeout zeroes the torque command_timeout after the last
    # command it got, while the controller goes on computing
    set_link(nodes["command_link"], drop_rate=1.0)
    cut = obs.now()
    spin_for(executor, 0.8)
    last_cmd = max(t for t, _ in obs.commands if t <= cut + int(SLACK * NS))
    zero_effort = next(t for t, e in obs.efforts if t > last_cmd and e == (0.0, 0.0))
    command_to_safe = (zero_effort - last_cmd) / NS
    tick = max_gap([t for t, _ in obs.efforts], last_cmd, zero_effort)
    assert command_to_safe <= COMMAND_TIMEOUT + max(tick, T) + SLACK
    assert all(e == (0.0, 0.0) for t, e in obs.efforts if t > zero_effort)
    assert plant.sim.timed_out(plant.sim.time_ns)
    set_link(nodes["command_link"], drop_rate=0.0)
    restored = obs.now()
    end = spin_through(executor, obs, restored + int(2.5 * NS))
    back = next(t for t, e in obs.efforts if t > restored and e != (0.0, 0.0))
    tick = max_gap([t for t, _ in obs.efforts], restored, back)
    assert (back - restored) / NS <= 2 * max(tick, T) + SLACK
    after_cmd = obs.position_errors(restored + int(1.5 * NS), end)
    dip_cmd = obs.position_errors(cut, restored + int(1.5 * NS)).max()
    print(
        f"\nodometry cut: safe torque {odom_to_safe * 1e3:.0f} ms after the last odometry, "
        f"worst error {dip_odom * 1e3:.1f} mm; command cut: safe torque "
        f"{command_to_safe * 1e3:.0f} ms after the last command, worst {dip_cmd * 1e3:.1f} mm; "
        f"before {before.max() * 1e3:.1f} mm, after {after_odom.max() * 1e3:.1f} / "
        f"{after_cmd.max() * 1e3:.1f} mm"
    )
    # graceful: the outage costs what coasting for the outage costs, and tracking comes back
    for after in (after_odom, after_cmd):
        assert len(after) > 30 and after.max() < 2 * max(before.max(), 0.005)
    executor.shutdown()


SWEEP = [  # (label, settings of both links)
    ("ideal link", {}),
    ("drop 20 %", {"drop_rate": 0.2}),
    ("drop 50 %", {"drop_rate": 0.5}),
    ("drop 80 %", {"drop_rate": 0.8}),
    ("delay 20 ms", {"delay": 0.02}),
    ("delay 50 ms", {"delay": 0.05}),
    ("delay 100 ms", {"delay": 0.1}),
    (
        "delay 20 ms + gaussian jitter 20 ms, drop/dup/reorder 10 %",
        {"delay": 0.02, "jitter": 0.02, "jitter_distribution": "gaussian", "drop_rate": 0.1}
        | {"duplicate_rate": 0.1, "reorder_rate": 0.1},
    ),
]
SETTLE, MEASURE = 1.0, 2.0  # s per segment
LATE = 5e3 * T  # ms: a node that did not tick for 5 periods ran late (input_timeout is 10)


ATTEMPTS = 3  # measurements of a segment at most, while a node stalls in it
RECOVERED_MM = 20.0  # back on the path: the law's transient margin of the bound below


def zero_samples_bound(samples: int, drop_rate: float, losses: int, risk: float = 1e-6) -> int:
    """The fewest zero-torque samples k with P(more than k) <= ``risk``, when each of
    ``samples`` odometry messages is lost independently at ``drop_rate`` and the watchdog
    zeroes a sample whose last ``losses`` messages were all lost. Exact, by a walk over the
    run of losses in a row (capped at ``losses``), started from its stationary law: the
    segment starts in the middle of the link's sequence."""
    p, m = drop_rate, losses
    run = [(1 - p) * p**j for j in range(m)] + [p**m]  # P(run = j), j = m: m or more
    law = {(j, 0): w for j, w in enumerate(run)}  # (run, zeros so far) -> probability
    for _ in range(samples):
        step = {}
        for (j, z), w in law.items():
            lost = min(j + 1, m)
            key = (lost, z + (lost == m))
            step[key] = step.get(key, 0.0) + w * p
            step[(0, z)] = step.get((0, z), 0.0) + w * (1 - p)
        law = step
    above = 1.0
    for k in range(samples + 1):
        above -= sum(w for (_, z), w in law.items() if z == k)
        if above <= risk:
            return k
    return samples


def losses_to_trip(stamps_ns, arrival_age_max_ms, timeout=INPUT_TIMEOUT) -> int:
    """The fewest odometry messages lost in a row that can leave a sample's odometry older
    than ``timeout``: the least k with W_k + A > timeout, W_k the longest span of k + 1
    consecutive intervals of ``stamps_ns`` and A the largest age of an odometry when the
    controller took it."""
    s = np.asarray(stamps_ns, dtype=np.int64)
    budget_ns = timeout * NS - arrival_age_max_ms * 1e6
    for k in range(len(s) - 1):
        if (s[k + 1 :] - s[: len(s) - k - 1]).max() > budget_ns:
            return k
    return len(s)  # not even the whole segment lost would


def test_losses_to_trip_counts_the_plants_late_ticks_and_the_arrival_age():
    """Odometry every 20 ms taken 100 ms old: a 200 ms watchdog needs 5 lost in a row
    (6 intervals span 120 ms, 120 + 100 > 200); one tick 20 ms late makes it 4; taken 181 ms
    old, 0 (one interval already exceeds the 19 ms left)."""
    on_time = [20_000_000 * i for i in range(50)]
    late = on_time[:20] + [t + 20_000_000 for t in on_time[20:]]
    assert losses_to_trip(on_time, 100.0) == 5
    assert losses_to_trip(late, 100.0) == 4
    assert losses_to_trip(on_time, 181.0) == 0
    assert losses_to_trip(on_time[:3], 100.0) == 3  # the segment cannot trip at all


def on_time(row) -> bool:
    """No node went without a tick for more than LATE during the segment."""
    return max(row["controller_gap_max_ms"], row["plant_gap_max_ms"]) < LATE


def recover(links, ctrl, obs, executor, timeout_s=30.0) -> bool:
    """Ideal links until the true error stays under RECOVERED_MM for half a second."""
    for link in links:
        set_link(link, **NEUTRAL)
    set_params(ctrl, **{"prediction.actuation_latency": 0.0})
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        start = obs.now()
        spin_for(executor, 0.5)
        errors = obs.position_errors(start, obs.now())
        if len(errors) > 10 and 1e3 * errors.max() < RECOVERED_MM:
            return True
    return False


@pytest.mark.timeout(240)
@pytest.mark.parametrize("prediction", ["off", "on"])
def test_tracking_degrades_gracefully_with_drop_rate_and_delay(ros_context, prediction):
    """One running loop, the links reconfigured segment by segment; each row measured over the
    last MEASURE seconds of its segment. Both directions get the same settings. With the
    prediction on, its actuation latency is set to the command link's delay."""
    nodes, obs, executor = closed_loop(
        ros_context, controller={"prediction.enabled": prediction == "on"}
    )
    ctrl, plant = nodes["ct_controller"], nodes["plant_sim"]
    links = (nodes["odom_link"], nodes["command_link"])
    rows = []
    for label, settings in SWEEP:
        for _attempt in range(ATTEMPTS):  # a segment in which a node stalled is measured again
            for link in links:
                set_link(link, **(NEUTRAL | settings))
            set_params(ctrl, **{"prediction.actuation_latency": settings.get("delay", 0.0)})
            row = {"label": label, **measure(nodes, obs, executor, SETTLE, MEASURE)}
            if on_time(row):
                break
            # the robot drifted off the path during the stall: back on it (ideal links)
            # before the next measurement, which must not start from someone else's fault
            recover(links, ctrl, obs, executor)
        rows.append(row)
        commands = [c for t, c in obs.commands if row["start_ns"] <= t < row["end_ns"]]
        limit = plant.sim.model.max_wheel_torque
        assert all(math.isfinite(v) and abs(v) <= limit for c in commands for v in c)
    executor.shutdown()
    print(
        f"\nprediction {prediction}"
        "\n| link (both directions) | true position error RMS / max [mm] | controller samples "
        "at zero torque | plant ticks at zero effort | odometry refused (older) |"
        "\n|---|---|---|---|---|"
    )
    for r in rows:
        print(
            f"| {r['label']} | {r['rms_mm']:.1f} / {r['max_mm']:.1f} | "
            f"{100 * r['zero_torque_samples']:.1f} % | {100 * r['plant_zero_effort']:.1f} % | "
            f"{r['odometry_refused']} |"
        )
    by = {r["label"]: r for r in rows}
    # What follows assumes the nodes ran on time: a row in which the controller or the plant
    # did not tick for more than LATE (measured) is reported, not checked. A stalled node
    # ages the odometry by its stall, the controller's watchdog then trips without any loss
    # (on a 2-core machine at a load of 10 a stall lasts seconds)
    checked = [r for r in rows if on_time(r)]
    late = [r["label"] for r in rows if r not in checked]
    if late:
        print(f"not checked (a node did not tick for more than {LATE:g} ms): {late}")
    # graceful: no configuration of the sweep loses the path. The controller acts on
    # odometry at most input_timeout old and the plant holds a command at most
    # command_timeout, so the robot leads the reference by at most v times their sum, plus
    # what the 20 ms of the period and the law's transient add (2 cm)
    speed = CIRCLE["trajectory"]["speed"]
    bound_mm = 1e3 * (speed * (INPUT_TIMEOUT + COMMAND_TIMEOUT + T) + 0.02)
    assert all(r["max_mm"] < bound_mm for r in checked), checked
    # the watchdogs trip when the odometry in use is older than input_timeout. A sample at
    # t uses the last odometry taken, s; the next one the plant sent, s', had not been
    # taken: t < s' + (its age when taken, at most the segment's measured maximum A). With
    # the k messages between them lost, s' - s <= W_k, the longest span of k + 1 consecutive
    # plant intervals (measured), so the age t - s < W_k + A: a trip takes at least the
    # fewest losses in a row k for which W_k + A exceeds input_timeout. A and W hold every
    # way the machine ran late (the plant's ticks, the link's release, the controller's
    # callback), measured, not modelled (a model of the nodes' gaps missed the link's
    # lateness: 4 trips at 100 ms delay, no loss). Rows where p^k is under 0.5 % are checked
    # against the count that independent losses exceed once in a million segments
    # (zero_samples_bound: a fixed 2 % failed when 11 odometry messages in a row were lost);
    # the others (a loaded machine, 80 % drop, jitter) are reported above.
    settings_of = dict(SWEEP)
    for r in checked:
        link = settings_of[r["label"]]
        if link.get("jitter") or link.get("reorder_rate"):
            continue  # an age of no fixed bound
        losses = losses_to_trip(r["plant_stamps_ns"], r["odometry_arrival_age_max_ms"])
        if losses >= 1 and link.get("drop_rate", 0.0) ** losses <= 0.005:
            zeros = round(r["zero_torque_samples"] * r["samples"])
            most = zero_samples_bound(r["samples"], link.get("drop_rate", 0.0), losses)
            assert zeros <= most, (r, losses, most)
    # How the error grows with delay and loss (the robot leads the reference by v times the
    # odometry's age at use), and what the prediction removes of it, are asserted on the
    # seeded virtual-time loop (test/plant/test_virtual_loop.py), where the ages are exact:
    # here they include how late each node runs on the machine, which no margin bounds on a
    # loaded one.
    # reordered/duplicated odometry is older than what the controller has: refused, counted
    last = by[SWEEP[-1][0]]  # 10 % of ~100 samples reordered and as many duplicated
    assert last["odometry_refused"] > 0 or not on_time(last)
    assert by["ideal link"]["odometry_refused"] == 0
    if prediction == "on":  # it predicted through the odometry's age at every sample it ran
        assert ctrl.core.predictor.predictions >= ctrl.core.samples - ctrl.core.zero_samples


@pytest.mark.timeout(60)
def test_link_executable_drops_what_its_seeded_core_drops(ros_context, processes):
    settings = {"drop_rate": 0.5, "delay": 0.01, "seed": 4}
    args = ["-r", "__node:=test_link", "-p", "input_topic:=/link_in", "-p"]
    args += ["output_topic:=/link_out", "-p", "message_type:=std_msgs/msg/Float64MultiArray"]
    for key, value in settings.items():
        args += ["-p", f"{key}:={value}"]
    processes.start("lossy_link", *args)
    node = Node("link_client", context=ros_context)
    pub = node.create_publisher(Float64MultiArray, "/link_in", 10)
    got = []
    node.create_subscription(Float64MultiArray, "/link_out", lambda m: got.append(m.data[0]), 1000)
    executor = executor_with(ros_context, [node])
    linked = lambda: pub.get_subscription_count() and node.count_publishers("/link_out")  # noqa: E731
    assert spin_until(executor, linked, 30.0), processes.log("lossy_link")
    spin_until(executor, lambda: False, 0.5)  # both directions of the match
    # The seeded core says which messages pass. After each that passes, wait until it is out:
    # the link then took everything before it, so its reliable depth 10 (and ours) is never
    # overrun however slowly it runs, if no more than 9 in a row are dropped (checked first).
    count = 300
    core = LinkCore(LinkSettings(drop_rate=0.5, delay=0.01), seed=4)
    passes = []
    for i in range(count):
        core.offer(float(i), 0)
        passes.append(bool(core.release(10**18)))
    dropped_runs = "".join("p" if p else "d" for p in passes).split("p")
    assert max(len(run) for run in dropped_runs) <= 9 and passes[-1]  # of seed 4: fixed
    expected = []
    for i in range(count):
        pub.publish(Float64MultiArray(data=[float(i)]))
        if passes[i]:
            expected.append(float(i))
            n = len(expected)
            out = lambda n=n: len(got) >= n  # noqa: E731
            assert spin_until(executor, out, 30.0), f"message {i} never came out; got {got[-3:]}"
    spin_until(executor, lambda: False, 0.1)  # anything more that would come out
    assert got == expected  # the same messages pass, in order
    assert abs(len(got) - count / 2) <= 4.5 * math.sqrt(count / 4)
    executor.shutdown()
