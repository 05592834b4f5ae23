"""What a Foxglove client may publish into ROS through the live view (no foxglove or rclpy
import here): nothing unless client publishing is enabled; then only listed topics, in CDR,
of the topic's type; the wheel command topic only while the plant is known to run on the wall
clock and no ``/clock`` has been seen (a lockstep or fast plant, or a player, publishes
``/clock``)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from wmr_controller.common.topics import CLOCK, CONTRACT_TOPICS
from wmr_controller.recording import schemas
from wmr_controller.runtime.live_bridge_params import (
    COMMAND_TOPIC,
    DEFAULT_CLIENT_TOPICS,
    PLANT_CLOCK_MODES,
)
from wmr_controller.runtime.live_channels import MESSAGE_ENCODING, normalize_type

COMMAND_TYPE = "std_msgs/msg/Float64MultiArray"
CLOCK_TOPIC = CLOCK


class PublishPolicy:
    """What a Foxglove client may publish into ROS; every method returns the reason for a
    refusal, or None.

    - ``enabled`` false (the default): nothing (client advertise and every message refused).
    - Otherwise only topics of ``client_topics``, in CDR, of the topic's known type
      (the contract type, or the command type for ``command_topic``).
    - ``command_topic`` only when ``plant_clock_mode`` is ``'realtime'`` and no /clock was
      ever seen (``note_clock``, or ``clock_probe()`` true at a check): in lockstep a command
      advances the plant, so a client's command would drive the simulation. Once /clock is
      seen the command topic stays closed for the bridge's life.
    """

    def __init__(
        self,
        enabled: bool = False,
        client_topics: Iterable[str] = DEFAULT_CLIENT_TOPICS,
        plant_clock_mode: str = "unknown",
        command_topic: str = COMMAND_TOPIC,
        clock_probe: Callable[[], bool] | None = None,
    ):
        if plant_clock_mode not in PLANT_CLOCK_MODES:
            raise ValueError(
                f"plant_clock_mode: unknown {plant_clock_mode!r} "
                f"(expected one of: {', '.join(PLANT_CLOCK_MODES)})"
            )
        self.enabled = bool(enabled)
        self.client_topics = frozenset(client_topics)
        self.plant_clock_mode = plant_clock_mode
        self.command_topic = command_topic
        self.clock_probe = clock_probe
        self.clock_seen: str | None = None  # how /clock was first seen
        self.known_types = {**CONTRACT_TOPICS, command_topic: COMMAND_TYPE}

    def note_clock(self, how: str) -> bool:
        """/clock was seen (``how``: a publisher on the graph, a message). True the first time."""
        if self.clock_seen is not None:
            return False
        self.clock_seen = how
        return True

    def command_refusal(self, probe: bool = False) -> str | None:
        """Why the command topic is closed to clients now, or None. With ``probe`` the
        ``clock_probe`` is asked first (only on the thread that may query the graph)."""
        if self.plant_clock_mode != "realtime":
            return (
                f"{self.command_topic} is closed to clients: plant_clock_mode is "
                f"{self.plant_clock_mode!r} (only 'realtime' opens it)"
            )
        if probe and self.clock_seen is None and self.clock_probe is not None:
            if self.clock_probe():
                self.note_clock("a /clock publisher on the graph")
        if self.clock_seen is not None:
            return (
                f"{self.command_topic} is closed to clients: {self.clock_seen} (simulated time: "
                "a lockstep or fast plant, or a player)"
            )
        return None

    def advertise_refusal(self, topic: str, encoding: str, schema_name: str) -> str | None:
        """Why a client may not advertise ``topic``, or None."""
        if not self.enabled:
            return f"{topic}: the bridge is read-only (client_publish is false)"
        if topic not in self.client_topics:
            return f"{topic}: not open to clients (client_topics: {sorted(self.client_topics)})"
        if encoding != MESSAGE_ENCODING:
            return f"{topic}: message encoding {encoding!r} refused (only {MESSAGE_ENCODING!r})"
        try:
            type_name = normalize_type(schema_name or "")
        except schemas.UnknownMessageTypeError:
            return f"{topic}: schema name {schema_name!r} is not a ROS 2 message type"
        expected = self.known_types.get(topic)
        if expected is not None and type_name != expected:
            return f"{topic}: carries {expected}, not {type_name}"
        if topic == self.command_topic:
            return self.command_refusal()
        return None

    def publish_refusal(self, topic: str, probe: bool = False) -> str | None:
        """Why a client message on an advertised ``topic`` may not be published now, or None."""
        if not self.enabled:
            return f"{topic}: the bridge is read-only (client_publish is false)"
        if topic == self.command_topic:
            return self.command_refusal(probe)
        return None
