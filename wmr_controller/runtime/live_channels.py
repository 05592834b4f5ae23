"""The live view's channels: a topic and its ROS 2 type -> a Foxglove channel that carries the
raw CDR bytes (message encoding ``cdr``) with the ``ros2msg`` schema text the recorder writes
into MCAP (no foxglove or rclpy import here)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from wmr_controller.recording import schemas

MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"


def normalize_type(type_name: str) -> str:
    """``'nav_msgs/Odometry'`` or ``'nav_msgs/msg/Odometry'`` -> ``'nav_msgs/msg/Odometry'``."""
    package, base = schemas.split_type_name(type_name)
    return f"{package}/msg/{base}"


@dataclass(frozen=True)
class ChannelSpec:
    """One served topic: raw CDR messages of ``type_name`` described by ``schema_text``."""

    topic: str
    type_name: str
    schema_text: str
    latched: bool = False  # transient local: re-sent to each client that subscribes

    @property
    def schema_name(self) -> str:
        return self.type_name


def channel_spec(topic: str, type_name: str, latched: bool = False) -> ChannelSpec:
    """The channel of one topic; raises schemas.UnknownMessageTypeError for a type whose
    definition is not installed."""
    name = normalize_type(type_name)
    return ChannelSpec(topic, name, schemas.build_schema_text(name), latched)


def channel_table(
    topic_types: dict[str, str], latched: Iterable[str] = ()
) -> tuple[list[ChannelSpec], dict[str, str]]:
    """Channels for every topic whose type definition is installed, and for the others the
    reason each is not served."""
    latched = frozenset(latched)
    specs, refused = [], {}
    for topic, type_name in topic_types.items():
        try:
            specs.append(channel_spec(topic, type_name, topic in latched))
        except schemas.UnknownMessageTypeError as exc:
            refused[topic] = str(exc)
    return specs, refused
