"""Message field conversions shared by the nodes: stamps, planar orientations."""

from __future__ import annotations

import importlib

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion

from wmr_controller.common.angles import quaternion_yaw, yaw_quaternion
from wmr_controller.common.constants import NS
from wmr_controller.recording.schemas import python_class_path


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * NS + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    sec, nanosec = divmod(int(ns), NS)
    return TimeMsg(sec=sec, nanosec=nanosec)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    x, y, z, w = yaw_quaternion(yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(q) -> float | None:
    """Yaw of a geometry_msgs Quaternion, or None if it is not a unit quaternion."""
    return quaternion_yaw(q.x, q.y, q.z, q.w)


def message_class(type_name: str):
    """The Python class of 'pkg/msg/Type' (or 'pkg/Type') or of a service event
    'pkg/srv/Name_Event'; None when its package is not installed; UnknownMessageTypeError
    when the name is not of such a form."""
    module, class_name = python_class_path(type_name)
    try:
        return getattr(importlib.import_module(module), class_name)
    except (ImportError, AttributeError):
        return None
