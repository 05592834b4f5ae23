"""The ``recorder``'s and the ``player``'s parameters."""

from __future__ import annotations

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import (
    NodeSpec,
    ParamSpec,
    boolean,
    choice,
    double,
    integer_param,
    string,
)
from wmr_controller.common.topics import RECORDED_TOPICS
from wmr_controller.recording.mcap_scan import MAX_CHUNK_BYTES
from wmr_controller.recording.options import (
    COMPRESSION_NAMES,
    DEFAULT_CHUNK_SIZE,
    FILE_COMPRESSION_NAMES,
)
from wmr_controller.recording.player_wait import AUTO
from wmr_controller.runtime.lockstep import background_specs, participant_specs


def recorder_spec() -> NodeSpec:
    return NodeSpec(
        "recorder",
        "Records topics as published (raw CDR) into an MCAP bag folder in the rosbag2 layout; "
        "SIGINT or SIGTERM finish the bag.",
        (
            ParamSpec(
                "topics",
                "string_array",
                list(RECORDED_TOPICS),
                "Topics to record (empty: all contract topics)",
                read_only=True,
            ),
            string(
                "output",
                "",
                "Bag folder to create (must not exist or be empty); empty: bag_<date-time> here",
                read_only=True,
            ),
            choice("compression", "zstd", COMPRESSION_NAMES, "MCAP chunk compression", True),
            choice(
                "compression_mode",
                "none",
                ("none", "file"),
                "rosbag2's compression_mode: file compresses the closed MCAP file whole "
                "(<name>.mcap.zstd, metadata.yaml compression_mode FILE), besides its chunks",
                True,
            ),
            choice(
                "compression_format",
                "zstd",
                FILE_COMPRESSION_NAMES,
                "rosbag2's compression_format of compression_mode file",
                True,
            ),
            integer_param(
                "chunk_size",
                DEFAULT_CHUNK_SIZE,
                "Uncompressed MCAP chunk size; bounds what a crash can lose",
                "B",
                1,
                MAX_CHUNK_BYTES,
                read_only=True,
            ),
            ParamSpec(
                "custom_data",
                "string_array",
                [],
                "KEY=VALUE entries for metadata.yaml custom_data, as ros2 bag record "
                "--custom-data (run_closed_loop: scenario=...)",
                read_only=True,
            ),
            boolean("use_sim_time", False, "Log times from /clock (fast and lockstep runs)"),
            string(
                "run_status_file",
                "",
                "A file whose first word (completed, failed, interrupted) says how the run went "
                "when the recorder stops: its bag's verdict (run_closed_loop writes it); "
                "empty or absent: complete",
                read_only=True,
            ),
            *participant_specs(),
            *background_specs(),
            double(
                "lockstep.ack_period",
                0.01,
                "Lockstep: at most one acknowledgement per this wall time (0: one per /clock "
                "written). Robot time runs ahead of the recorder by plant_sim's "
                "lockstep.recorder_lag samples, so a sample waits for this only past that lag "
                "(and the last one, once)",
                "s",
                0.0,
                1.0,
                read_only=True,
            ),
        ),
        rules=(_custom_data_problem,),
        example="recorder --ros-args -p output:=bag_run1 -p topics:=\"['/odom', '/clock']\"",
    )


def custom_data(entries) -> dict[str, str]:
    """``['key=value', ...]`` -> ``{'key': 'value'}``; ConfigError naming a bad entry."""
    pairs = {}
    for entry in entries:
        key, separator, value = str(entry).partition("=")
        if not separator or not key.strip():
            raise ConfigError(f"custom_data: {entry!r} is not KEY=VALUE")
        pairs[key.strip()] = value
    return pairs


def _custom_data_problem(values: dict) -> str | None:
    try:
        custom_data(values["custom_data"])
    except ConfigError as exc:
        return str(exc)
    return None


def _rate_problem(values: dict) -> str | None:
    rate = values["rate"]
    if 0.0 < rate < 1e-3:
        return f"rate: must be 0 (as fast as possible) or >= 0.001, got {rate}"
    return None


def player_spec() -> NodeSpec:
    return NodeSpec(
        "player",
        "Replays a bag's raw messages to their topics on the recorded schedule, then exits. "
        "Takes ros2 bag play's flags as well: player BAG [--rate R] [--topics T ...] "
        "[--remap A:=B ...] [--clock [HZ]] [--delay S] (each the parameter of that name).",
        (
            string("bag", "", "Bag folder or .mcap file (required)", read_only=True),
            double(
                "rate", 1.0, "Speed factor; 0 = as fast as possible", "", 0.0, 1e3, read_only=True
            ),
            boolean("fast", False, "Play as fast as possible (rate 0)", read_only=True),
            boolean("publish_clock", False, "Publish /clock from the bag's log times", True),
            double("clock_frequency", 100.0, "/clock rate", "Hz", 1e-3, 1e6, read_only=True),
            ParamSpec("topics", "string_array", [], "Topics to play (empty: all)", "", True),
            ParamSpec("remap", "string_array", [], "Renames 'from:=to'", "", True),
            integer_param(
                "wait_for_subscribers",
                AUTO,
                "-1: wait until somebody subscribes to a played topic and every played topic "
                "has matched the subscriptions the graph shows on it (a topic nobody subscribes "
                "to plays at once); N >= 1: until every played topic has matched N; 0: no wait",
                "",
                AUTO,
                1000,
                read_only=True,
            ),
            ParamSpec(
                "wait_for_nodes",
                "string_array",
                [],
                "Also wait until these nodes (name or /ns/name) subscribe to a played topic and "
                "every compatible subscription on it is matched",
                read_only=True,
            ),
            double(
                "wait_timeout",
                5.0,
                "Give up waiting for subscribers (play nothing, exit 1) after this",
                "s",
                0.0,
                3600.0,
                read_only=True,
            ),
            double(
                "ack_timeout",
                30.0,
                "At the end, wait at most this long for reliable subscribers to acknowledge "
                "(else exit 3)",
                "s",
                0.0,
                3600.0,
                read_only=True,
            ),
            double(
                "start_delay",
                0.0,
                "Extra wait once subscribers matched",
                "s",
                0.0,
                3600.0,
                read_only=True,
            ),
            integer_param(
                "realtime_priority",
                0,
                "SCHED_FIFO priority (1-99) while playing, for sub-ms timing; 0 = off",
                "",
                0,
                99,
                read_only=True,
            ),
        ),
        rules=(_rate_problem,),
        example="player bag_run1 --rate 2.0   (= player --ros-args -p bag:=bag_run1 -p rate:=2.0)",
    )
