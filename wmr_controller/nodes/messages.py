"""Message field conversions shared by the nodes: stamps, planar orientations."""

from __future__ import annotations

import importlib

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion

from wmr_controller.common.angles import quaternion_yaw, yaw_quaternion
from wmr_controller.common.constants import NS
from wmr_controller.recording import schemas
from wmr_controller.recording.schemas import python_class_path
from wmr_controller.wire.cdr import CdrError, read_stamp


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


ENVIRONMENT = "source scripts/env.sh, or the setup.bash of the ROS 2 Jazzy that installs it"


def type_problem(type_name: str) -> str | None:
    """Why messages of ``type_name`` cannot be recorded here (its Python class or its .msg
    files are not found), naming the environment to source; None when they can."""
    if message_class(type_name) is None:
        package = type_name.split("/")[0]
        return f"the Python package {package!r} of {type_name} is not importable ({ENVIRONMENT})"
    try:
        schemas.build_schema_text(type_name)
    except schemas.UnknownMessageTypeError as exc:
        return f"{exc} ({ENVIRONMENT})"
    return None


def stamp_or_none(data: bytes) -> int | None:
    """The header stamp of raw CDR bytes (wire.cdr.read_stamp), or None for bytes too short."""
    try:
        return read_stamp(data)
    except CdrError:
        return None
