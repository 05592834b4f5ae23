"""``plant_sim``'s parameters."""

from __future__ import annotations

from dataclasses import replace

from wmr_controller.common.params import (
    NodeSpec,
    ParamSpec,
    boolean,
    choice,
    double,
    integer_param,
    string,
)
from wmr_controller.common.topics import MAX_LAG_SAMPLES
from wmr_controller.laws.base import SAMPLE_PERIOD
from wmr_controller.model.integrator import INTEGRATION_STEP
from wmr_controller.model.robot_file import robot_param_specs
from wmr_controller.runtime.lockstep import realtime_specs
from wmr_controller.sim.sampling import sample_grid_rule

CLOCK_MODES = ("realtime", "fast", "lockstep")
# Samples robot time may run ahead of the recorder's acknowledgement (lockstep.recorder_lag).
# Unwritten messages on a recorded topic: at most (lag + 2) samples' worth (the samples the
# recorder may be behind, the one just published and one of ordering between its topics, its
# ack following the /clock it wrote), one message per sample on every loop topic (/odom,
# /clock, /joint_states, the command, /tracking_error; /desired_trajectory at most one). So
# lag <= MAX_LAG_SAMPLES = RECORDER_DEPTH - 2 never overwrites the DDS reader history of the
# recorder's subscriptions (keep last RECORDER_DEPTH = 1000); 100 leaves a margin of ten for
# bursts (a foreign command publisher's messages, refused but recorded).
RECORDER_LAG = 100
STATE_UNITS = {"x": "m", "y": "m", "theta": "rad", "v": "m/s", "omega": "rad/s"}


def plant_spec() -> NodeSpec:
    params = [
        choice(
            "clock_mode",
            "realtime",
            CLOCK_MODES,
            "realtime: wall clock; fast: own /clock at real_time_factor; lockstep: advance one "
            "period once every participant has answered",
            read_only=True,
        ),
        replace(INTEGRATION_STEP, read_only=True),
        replace(
            SAMPLE_PERIOD,
            description="Sample period T: odometry every T (lockstep: robot time advances by "
            "T per sample); in realtime and fast a command labelled with another sample period, "
            "or off the plant's sample instants, is refused",
            read_only=True,
        ),
        double("real_time_factor", 10.0, "Sim seconds per wall second in fast mode", "", 1e-3, 1e4),
        double(
            "command_timeout",
            0.5,
            "Zero torque after this long without a valid command",
            "s",
            1e-3,
            60.0,
        ),
        boolean(
            "command_stamps",
            True,
            "Realtime and fast: a command stamped by its source (ct_controller's label "
            "<node>@<t ns>/<T ns>) is refused when older than command_timeout on arrival or not "
            "newer than that source's last one (fast: or not at one of the plant's sample "
            "instants); false when the controller's clock is not the plant's (another machine, "
            "clocks not synchronized)",
        ),
        double("duration", 0.0, "Stop after this much robot time, 0 for never", "s", 0.0, 1e7),
        integer_param(
            "min_odom_subscribers",
            1,
            "Robot time starts once /odom has this many matched subscribers (2 with a recorder)",
            "",
            0,
            100,
        ),
        double(
            "lockstep_settle",
            0.3,
            "Wall time between everyone ready and t = 0, for discovery to complete on the far side",
            "s",
            0.0,
            60.0,
        ),
        string(
            "lockstep.controller",
            "ct_controller",
            "Node name of the loop's controller: in lockstep only its labelled answer to the "
            "current sample drives the robot",
            read_only=True,
        ),
        ParamSpec(
            "lockstep.participants",
            "string_array",
            [],
            "Nodes robot time waits for: before t = 0 until each is ready (realtime, fast: on "
            "the graph; with lockstep.recorder among them, each other says ready once the "
            "recorder reads what it writes), and in lockstep at each sample (the controller by "
            "its answer, path_publisher and recorder by what they allow; each runs with "
            "lockstep.participate)",
            read_only=True,
        ),
        string(
            "lockstep.recorder",
            "recorder",
            "Node name of the participant that records the run: it does not affect the result, "
            "so robot time may run ahead of its acknowledgements by lockstep.recorder_lag "
            "samples (the last sample waits for it: nothing is lost)",
            read_only=True,
        ),
        integer_param(
            "lockstep.recorder_lag",
            RECORDER_LAG,
            "Lockstep: samples robot time may run ahead of the recorder's acknowledgement "
            "(0: it is waited for at every sample); at most the recorder's history depth - 2",
            "",
            0,
            MAX_LAG_SAMPLES,
            read_only=True,
        ),
        double(
            "lockstep.timeout",
            3.0,
            "Wall time without the answers of a sample (or, before t = 0, start_timeout) after "
            "which the run ends with an error naming who is missing",
            "s",
            0.1,
            3600.0,
        ),
        double(
            "lockstep.start_timeout",
            30.0,
            "Wall time to wait for every participant to be ready before giving up",
            "s",
            0.1,
            3600.0,
        ),
        string("odom_frame", "odom", "Odometry frame id"),
        string("base_frame", "base_link", "Body frame id (at the CG)"),
        string("left_wheel_joint", "left_wheel_joint", "Joint name of the left wheel"),
        string("right_wheel_joint", "right_wheel_joint", "Joint name of the right wheel"),
        boolean("use_sim_time", False, "Run on /clock (never for the plant: it publishes it)"),
        *realtime_specs(),
    ]
    params += [
        double(f"initial_state.{n}", 0.0, f"Initial {n} of the CG", unit, read_only=True)
        for n, unit in STATE_UNITS.items()
    ]
    return NodeSpec(
        "plant_sim",
        "Integrates Bearcat III (RK4, zero-order hold) under /wheel_effort_controller/commands; "
        "publishes /odom, /joint_states and, in fast and lockstep, /clock.",
        tuple(params) + robot_param_specs(),
        rules=(sample_grid_rule("sample_period"),),
        example="plant_sim --ros-args -p clock_mode:=lockstep -p duration:=10.0",
    )
