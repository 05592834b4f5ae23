"""Two hosts: the plant (and a recorder) in one network namespace, the controller and the path
publisher in another, joined only by a veth pair with addresses in 10.213.77.0/30, which
exists inside those two namespaces and nowhere else. The link is cut mid-run and restored.

FastDDS is given a profile per namespace: UDPv4 only on that namespace's veth address (no
shared-memory transport, which would bypass the veth since both namespaces share /dev/shm) and
unicast initial peers at the two addresses (there is no multicast route in the namespaces).
Needs root (CAP_NET_ADMIN); skipped with the kernel's reason where namespaces are refused.
"""

import os
import shutil
import signal
import subprocess
import time

import pytest
from conftest import fresh_domain_id

pytest.importorskip("rclpy")

from process_harness import CMD, NS, PID_CIRCLE, Processes, T, max_gap, write_params  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from wmr_controller.recording.bag_reader import BagReader  # noqa: E402

ADDRESSES = ("10.213.77.1", "10.213.77.2")  # plant side, controller side; a private /30
TIMEOUT = 0.25
OVERRIDING = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY")
SLACK = 0.06  # DDS latency and clock reads between two processes [s]
IN_FLIGHT = 0.5  # how late the recorder may log a message received before the cut [s]
PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>veth_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>{own}</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="veth_only" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>veth_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <initialPeersList>
          <locator><udpv4><address>{a}</address></udpv4></locator>
          <locator><udpv4><address>{b}</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""


def ip(*args, check=True):
    result = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if check and result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")
    return result


def wait_operstate(ns, dev, state, timeout=5.0):
    deadline = time.monotonic() + timeout
    while ip("-n", ns, "-br", "link", "show", "dev", dev).stdout.split()[1] != state:
        assert time.monotonic() < deadline, f"{dev} in {ns} never {state}"
        time.sleep(0.05)


@pytest.fixture
def two_hosts():
    """(namespace, veth device) for the plant side and the controller side."""
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2)")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_NET_ADMIN)")
    tag = f"wmr{os.getpid() % 100000}"
    hosts = [(f"{tag}p", f"{tag}p0"), (f"{tag}c", f"{tag}c0")]
    created = []
    try:
        for ns, _ in hosts:
            ip("netns", "del", ns, check=False)  # left by a killed run with this pid
            result = ip("netns", "add", ns, check=False)
            if result.returncode != 0:
                pytest.skip(f"the kernel refuses network namespaces: {result.stderr.strip()}")
            created.append(ns)
        (ns_p, dev_p), (ns_c, dev_c) = hosts
        ip("link", "add", dev_p, "netns", ns_p, "type", "veth", "peer", dev_c, "netns", ns_c)
        for (ns, dev), address in zip(hosts, ADDRESSES, strict=True):
            ip("-n", ns, "addr", "add", f"{address}/30", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
        for ns, dev in hosts:  # DDS lists only running interfaces: wait for the carrier
            wait_operstate(ns, dev, "UP")
        yield hosts
    finally:
        for ns in created:  # deleting a namespace deletes its end of the veth, and the pair
            ip("netns", "del", ns, check=False)


def read_bag(folder):
    try:
        return list(BagReader(folder, on_warning=lambda text: None))
    except Exception:  # noqa: BLE001 - not created yet
        return []


@pytest.mark.timeout(90)
def test_cut_veth_between_plant_and_controller_stops_safely_and_resumes(two_hosts, tmp_path):
    (ns_p, dev_p), (ns_c, _) = two_hosts
    params_path, _ = write_params(
        tmp_path,
        PID_CIRCLE,
        ct_controller={"input_timeout": TIMEOUT},
        plant_sim={"command_timeout": TIMEOUT},
        # the recorder here takes none of its topics: it has no reader to wait for
        path_publisher={"lockstep.readers": []},
    )
    env, domain = {}, fresh_domain_id()  # one domain for both hosts
    for ns, own in zip((ns_p, ns_c), ADDRESSES, strict=True):
        profile = tmp_path / f"{ns}.xml"
        profile.write_text(PROFILE.format(own=own, a=ADDRESSES[0], b=ADDRESSES[1]))
        # the profile alone decides: rmw_fastrtps's own discovery-range setup would override it
        env[ns] = {k: v for k, v in os.environ.items() if k not in OVERRIDING}
        env[ns].update(ROS_DOMAIN_ID=str(domain), FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    procs = Processes(tmp_path, env[ns_p])
    bag = tmp_path / "bag"
    topics = ["/odom", "/joint_states", CMD, "/tracking_error"]
    params = ["--params-file", str(params_path)]
    try:
        on_plant = {"prefix": ("ip", "netns", "exec", ns_p), "env": env[ns_p]}
        on_ctrl = {"prefix": ("ip", "netns", "exec", ns_c), "env": env[ns_c]}
        rec = ["-p", f"output:={bag}", "-p", "chunk_size:=4096", "-p"]
        procs.start("recorder", *rec, f"topics:={topics}".replace("'", '"'), **on_plant)
        procs.start("plant_sim", *params, **on_plant)
        procs.start("ct_controller", *params, **on_ctrl)
        procs.start("path_publisher", *params, **on_ctrl)
        deadline = time.monotonic() + 40.0
        while sum(m.topic == "/tracking_error" for m in read_bag(bag)) < 30:
            assert time.monotonic() < deadline, (
                "no control across the veth: " + procs.log("ct_controller")[-500:]
            )
            time.sleep(0.5)
        time.sleep(1.0)
        cut_start = time.time_ns()
        ip("-n", ns_p, "link", "set", dev_p, "down")
        cut = time.time_ns()  # down by now (starting `ip` alone took 0.5 s on a loaded machine)
        time.sleep(1.5)
        restored = time.time_ns()
        ip("-n", ns_p, "link", "set", dev_p, "up")
        while not any(
            m.topic == "/tracking_error" and m.log_time_ns > restored + NS for m in read_bag(bag)
        ):
            assert time.monotonic() < deadline + 20.0, "control never came back"
            time.sleep(0.5)
        procs.kill("recorder", signal.SIGINT)
    finally:
        procs.stop_all()
    messages = read_bag(bag)
    commands = [m.log_time_ns for m in messages if m.topic == CMD]
    efforts = [
        (m.publish_time_ns, tuple(deserialize_message(m.data, JointState).effort))
        for m in messages
        if m.topic == "/joint_states"
    ]
    last = max(t for t in commands if t < restored)
    # the cut cuts: what the recorder logs after it was in flight or queued in this process
    # (its callbacks run late on a loaded machine), never sent across the downed link
    # a callback runs late by the recorder's backlog: the plant's messages it logged meanwhile
    # (same host, not cut) carry their send stamps, and tell how late
    backlog = max(
        (
            m.log_time_ns - m.publish_time_ns
            for m in messages
            if m.topic == "/joint_states" and cut <= m.log_time_ns <= last
        ),
        default=0,
    )
    assert last <= cut + int(IN_FLIGHT * NS) + backlog, backlog
    # commands were flowing until the cut, at the controller's pace as the recorder saw it
    before = [t for t in commands if cut_start - NS <= t <= cut_start]
    gap = max_gap(before + [cut_start], cut_start - NS, cut_start)
    assert before and cut_start - last <= gap + int(SLACK * NS)
    zero = next(t for t, e in efforts if t > last and e == (0.0, 0.0))
    time_to_safe = (zero - last) / NS
    tick = max_gap([t for t, _ in efforts], last, zero)  # the plant's ticks, as it ran them
    # the plant takes a command when its callback runs, at most as late as its ticks run
    assert time_to_safe <= TIMEOUT + 2 * max(tick, T) + SLACK
    assert all(e == (0.0, 0.0) for t, e in efforts if zero <= t <= restored)
    resumed = min(t for t in commands if t > restored)
    moving = next(t for t, e in efforts if t > restored and e != (0.0, 0.0))
    nonzero = [
        m
        for m in messages
        if m.topic == CMD
        and m.log_time_ns > restored
        and deserialize_message(m.data, Float64MultiArray).data.tolist() != [0.0, 0.0]
    ]
    print(
        f"\nveth cut: zero torque {time_to_safe * 1e3:.0f} ms after the last command; "
        f"restored: first command after {(resumed - restored) / NS:.3f} s, torque after "
        f"{(moving - restored) / NS:.3f} s"
    )
    assert nonzero, "only zero commands after the link came back"
    assert "zero torque: odometry is" in procs.log("ct_controller")
