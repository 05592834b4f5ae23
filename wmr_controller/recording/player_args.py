"""``ros2 bag play``'s flags for the player: each one that has a parameter becomes it.

``player BAG --rate 2 --topics /odom /clock`` is ``player --ros-args -p bag:=BAG -p rate:=2.0
-p topics:="['/odom', '/clock']"``. Flags without an equivalent are refused with one line
that says so. No ROS here: ``to_ros_args`` rewrites the command line before rclpy reads it.
"""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError

# flag -> (parameter, kind); kind: "number", "list" (one value or more), "clock" (an optional Hz)
FLAGS = {
    "--rate": ("rate", "number"),
    "-r": ("rate", "number"),
    "--topics": ("topics", "list"),
    "--remap": ("remap", "list"),
    "-m": ("remap", "list"),
    "--clock": ("clock_frequency", "clock"),
    "--delay": ("start_delay", "number"),
    "-d": ("start_delay", "number"),
}
REFUSED = {
    "--loop": "the player plays a bag once (there is no loop parameter): start it again",
    "-l": "the player plays a bag once (there is no loop parameter): start it again",
    "--start-paused": "the player cannot pause",
    "--start-offset": "the player plays a bag from its start",
}


def _quoted(text: str) -> str:
    """A YAML single-quoted string: rcl reads ``-p`` values as YAML."""
    return "'" + text.replace("'", "''") + "'"


def _number(flag: str, text: str) -> str:
    try:
        return repr(float(text))
    except ValueError:
        raise ConfigError(f"{flag}: expected a number, got {text!r}") from None


def to_ros_args(own: list[str]) -> list[str]:
    """The ``--ros-args -p ...`` items for the flags in ``own`` (the arguments before any
    ``--ros-args``); ConfigError naming a flag that is refused or malformed."""
    params: list[str] = []
    bag = None
    i = 0
    while i < len(own):
        arg = own[i]
        flag, _, inline = arg.partition("=") if arg.startswith("--") else (arg, "", "")
        if flag in REFUSED:
            raise ConfigError(f"{flag}: {REFUSED[flag]}")
        if flag not in FLAGS:
            if arg.startswith("-"):
                raise ConfigError(
                    f"{arg}: not an option of the player; its settings are ROS parameters "
                    "(player --help: --ros-args -p NAME:=VALUE)"
                )
            if bag is not None:
                raise ConfigError(f"{arg}: one bag only (already {bag!r})")
            bag = arg
            i += 1
            continue
        name, kind = FLAGS[flag]
        values = [inline] if inline else []
        i += 1
        while not inline and i < len(own) and not own[i].startswith("-"):
            values.append(own[i])
            i += 1
            if kind != "list":
                break
        if kind == "clock":
            params += ["-p", "publish_clock:=true"]
            if values:
                params += ["-p", f"{name}:={_number(flag, values[0])}"]
            continue
        if not values:
            raise ConfigError(f"{flag} needs a value (the parameter {name})")
        if kind == "number":
            params += ["-p", f"{name}:={_number(flag, values[0])}"]
        else:
            params += ["-p", f"{name}:=[{', '.join(_quoted(v) for v in values)}]"]
    if bag is not None:
        params = ["-p", f"bag:={_quoted(bag)}", *params]
    return params
