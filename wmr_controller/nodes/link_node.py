"""``lossy_link``: a lossy, late relay from ``input_topic`` to ``output_topic`` for fault tests.

    lossy_link --ros-args -r __node:=odom_link -p input_topic:=/odom_raw -p output_topic:=/odom \
        -p message_type:=nav_msgs/msg/Odometry -p drop_rate:=0.2 -p delay:=0.05 -p seed:=1

Messages pass as serialized bytes (never deserialized), each delayed, jittered, dropped,
duplicated or reordered as ``LinkCore`` decides (seeded). Delays are on the steady (wall)
clock, whatever the ROS clock is; due messages are released when they arrive (zero delay) or by
a timer every ``poll_period`` that runs only while messages wait. The rates, delay and jitter
can be changed at runtime (``ros2 param set``, e.g. drop_rate 1.0 to cut the link, 0.0 to
restore it); they apply from the next message. Both sides are reliable, depth ``qos_depth``.
"""

from __future__ import annotations

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from wmr_controller.common.constants import NS
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording.schemas import UnknownMessageTypeError
from wmr_controller.runtime.link import SETTINGS, LinkCore, LinkSettings, link_spec


class LinkNode(Node):
    spec = staticmethod(link_spec)

    def __init__(self, node_name: str = "lossy_link", **kwargs):
        super().__init__(node_name, **kwargs)
        self.params = DeclaredParameters(self, link_spec())
        v = self.params.values
        try:
            msg_type = message_class(v["message_type"])
        except UnknownMessageTypeError as exc:
            raise ValueError(f"message_type: {exc}") from None
        if msg_type is None:
            raise ValueError(f"message_type: {v['message_type']!r} is not installed")
        self.core = LinkCore(LinkSettings(**{k: v[k] for k in SETTINGS}), v["seed"])
        qos = QoSProfile(depth=v["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(msg_type, v["output_topic"], qos)
        self.create_subscription(msg_type, v["input_topic"], self._on_message, qos, raw=True)
        self.params.on_change(self._on_params_set)
        self.timer = self.create_timer(
            v["poll_period"], self._release, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.timer.cancel()  # runs only while messages wait
        self.get_logger().info(
            f"{v['input_topic']} -> {v['output_topic']} [{v['message_type']}]: "
            + ", ".join(f"{k} {v[k]}" for k in SETTINGS)
        )

    def _on_params_set(self, names: set[str]):
        v = self.params.values
        changes = {k: v[k] for k in names if k in SETTINGS}
        if changes:
            self.core.configure(**changes)
            self.get_logger().info(f"now {changes}")
        if "poll_period" in names:  # the period changes in place; an idle timer stays idle
            self.timer.timer_period_ns = int(round(v["poll_period"] * NS))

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
