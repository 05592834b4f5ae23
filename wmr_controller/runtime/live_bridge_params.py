"""``foxglove_bridge``'s parameter spec and defaults, apart from the server (no foxglove import:
scenario_params and the docs read it)."""

from __future__ import annotations

from wmr_controller.common.params import NodeSpec, ParamSpec, boolean, choice, integer_param, string
from wmr_controller.common.topics import RECORDED_TOPICS, WHEEL_COMMANDS
from wmr_controller.runtime.lockstep import cpu_affinity_spec

DEFAULT_ADDRESS = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_MESSAGE_BACKLOG = 1024
COMMAND_TOPIC = WHEEL_COMMANDS
PLANT_CLOCK_MODES = ("unknown", "realtime", "fast", "lockstep")
DEFAULT_CLIENT_TOPICS = ("/plan", COMMAND_TOPIC)


def bridge_spec() -> NodeSpec:
    """``foxglove_bridge``'s parameters (all read only: fixed for the server's life)."""
    return NodeSpec(
        "foxglove_bridge",
        "Serves the robot's topics live over the Foxglove WebSocket protocol (foxglove.sdk.v1): "
        "connect Foxglove to ws://localhost:8765 and import config/foxglove_layout.json. "
        "Read-only unless client_publish (docs/live_view.md).",
        (
            string(
                "address",
                DEFAULT_ADDRESS,
                "Address to listen on: 127.0.0.1 is this machine only; 0.0.0.0 every interface",
                read_only=True,
            ),
            integer_param(
                "port",
                DEFAULT_PORT,
                "WebSocket port (0: any free port, logged)",
                "",
                0,
                65535,
                True,
            ),
            ParamSpec(
                "topics",
                "string_array",
                list(RECORDED_TOPICS),
                "Topics to serve (subscribed once they have a publisher)",
                read_only=True,
            ),
            boolean(
                "client_publish",
                False,
                "Let clients publish on client_topics (false: read-only)",
                True,
            ),
            ParamSpec(
                "client_topics",
                "string_array",
                list(DEFAULT_CLIENT_TOPICS),
                "Topics clients may publish on when client_publish is true",
                read_only=True,
            ),
            choice(
                "plant_clock_mode",
                "unknown",
                PLANT_CLOCK_MODES,
                "The plant's clock mode; only realtime opens command_topic to clients (and only "
                "while no /clock is seen)",
                read_only=True,
            ),
            string(
                "command_topic",
                COMMAND_TOPIC,
                "Wheel command topic, closed to clients unless the plant runs in realtime",
                read_only=True,
            ),
            integer_param(
                "message_backlog",
                DEFAULT_MESSAGE_BACKLOG,
                "Messages queued per client; a slow client loses the oldest",
                "",
                1,
                1_000_000,
                True,
            ),
            boolean("use_sim_time", False, "Stamp with /clock (fast and lockstep runs)"),
            cpu_affinity_spec(),
        ),
        example="foxglove_bridge --ros-args -p use_sim_time:=true",
    )
