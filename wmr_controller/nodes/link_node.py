"""``link``: a lossy, late relay from ``input_topic`` to ``output_topic`` for fault tests.

    link --ros-args -r __node:=odom_link -p input_topic:=/odom_raw -p output_topic:=/odom \
        -p message_type:=nav_msgs/msg/Odometry -p drop_rate:=0.2 -p delay:=0.05 -p seed:=1

Messages pass as serialized bytes (never deserialized), each delayed, jittered, dropped,
duplicated or reordered as ``LinkCore`` decides (seeded). Delays are on the steady (wall)
clock, whatever the ROS clock is; due messages are released when they arrive (zero delay) or by
a timer every ``poll_period`` that runs only while messages wait. The rates, delay and jitter
can be changed at runtime (``ros2 param set``, e.g. drop_rate 1.0 to cut the link, 0.0 to
restore it); they apply from the next message. Both sides are reliable, depth ``qos_depth``.
"""

from __future__ import annotations

import importlib
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.ros_params import Param, declare
from wmr_controller.runtime.link import JITTER_DISTRIBUTIONS, RATES, LinkCore, LinkSettings

SETTINGS = ("delay", "jitter", "jitter_distribution", *RATES)


def link_params() -> list[Param]:
    rate = "Probability that a message is {} (0 to 1)."
    return [
        Param("input_topic", "/link_in", "Topic relayed from.", read_only=True),
        Param("output_topic", "/link_out", "Topic relayed to.", read_only=True),
        Param(
            "message_type",
            "std_msgs/msg/Float64MultiArray",
            "Type of both topics, pkg/msg/Type.",
            read_only=True,
        ),
        Param("delay", 0.0, "Minimum latency added to each message [s].", 0.0, 60.0),
        Param("jitter", 0.0, "Scale of the random extra latency [s].", 0.0, 60.0),
        Param(
            "jitter_distribution",
            "uniform",
            "Extra latency: uniform U(0, jitter) or gaussian |N(0, jitter^2)|.",
            choices=JITTER_DISTRIBUTIONS,
        ),
        Param("drop_rate", 0.0, rate.format("dropped"), 0.0, 1.0),
        Param("duplicate_rate", 0.0, rate.format("sent twice"), 0.0, 1.0),
        Param("reorder_rate", 0.0, rate.format("held until after the next one"), 0.0, 1.0),
        Param("seed", 0, "Seed of the random decisions.", 0, 2**31 - 1, read_only=True),
        Param("poll_period", 0.001, "Release timer period while messages wait [s].", 1e-4, 1.0),
        Param("qos_depth", 10, "History depth of both sides.", 1, 10000, read_only=True),
    ]


def message_class(type_name: str):
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"message_type: expected pkg/msg/Type, got {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f"message_type: {type_name!r} is not installed") from None


class LinkNode(Node):
    def __init__(self, node_name: str = "link", **kwargs):
        super().__init__(node_name, **kwargs)
        v = declare(self, link_params())
        msg_type = message_class(v["message_type"])
        self.core = LinkCore(LinkSettings(**{k: v[k] for k in SETTINGS}), v["seed"])
        qos = QoSProfile(depth=v["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(msg_type, v["output_topic"], qos)
        self.create_subscription(msg_type, v["input_topic"], self._on_message, qos, raw=True)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.timer = self.create_timer(
            v["poll_period"], self._release, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.timer.cancel()  # runs only while messages wait
        self.get_logger().info(
            f"{v['input_topic']} -> {v['output_topic']} [{v['message_type']}]: "
            + ", ".join(f"{k} {v[k]}" for k in SETTINGS)
        )

    def _on_params_set(self, params):
        changes = {p.name: p.value for p in params if p.name in SETTINGS}
        if changes:
            self.core.configure(**changes)
            self.get_logger().info(f"now {changes}")
        if any(p.name == "poll_period" for p in params):
            was_idle = self.timer.is_canceled()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(
                self.get_parameter("poll_period").value,
                self._release,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
            if was_idle:
                self.timer.cancel()

    def _on_message(self, data: bytes):
        self.core.offer(data, time.monotonic_ns())
        self._release()

    def _release(self):
        for data in self.core.release(time.monotonic_ns()):
            self.pub.publish(data)
        if self.core.pending and self.timer.is_canceled():
            self.timer.reset()
        elif not self.core.pending and not self.timer.is_canceled():
            self.timer.cancel()

    def log_counts(self):
        c = self.core.counts
        self.get_logger().info(
            f"offered {c.offered}, dropped {c.dropped}, duplicated {c.duplicated}, "
            f"held {c.held}, released {c.released}"
        )


def main(args=None):
    return run_node(LinkNode, args, on_exit=lambda node: node.log_counts())


if __name__ == "__main__":
    sys.exit(main())
