"""rclpy QoS profiles of the topic contract (wmr_controller.common.topics)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from wmr_controller.common.topics import CONTRACT


def contract_qos(topic: str) -> QoSProfile:
    """The QoS the contract gives ``topic`` (its default name)."""
    t = CONTRACT[topic]
    return QoSProfile(
        depth=t.depth,
        reliability=ReliabilityPolicy.RELIABLE if t.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if t.latched else DurabilityPolicy.VOLATILE,
    )
