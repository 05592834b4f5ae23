"""A lockstep participant's side of the handshake (the plant's side: wmr_sim/plant.py).

Until it receives the first sample a participant says it is ready, every ``READY_PERIOD``,
once it has matched the plant's publishers. From then on it tells the plant how far robot time
may advance as far as it is concerned (``allow``), and it watches the plant: when the
participant has finished everything it got and no new sample arrives for ``silence_timeout``
wall seconds, the plant is gone or stalled and the run ends with that said.
"""

from __future__ import annotations

from wmr_controller.common.constants import NS
from wmr_controller.common.params import ParamSpec, boolean, double, integer_param

READY_PERIOD = 0.1  # s between "ready" announcements before the first sample
NOT_READY_NOTE_S = 5.0  # s not ready before t = 0 after which a node says why (once)
READY, ALLOW = "ready", "allow"  # the two kinds of acknowledgement (header.frame_id)


class Participant:
    def __init__(self, name: str, silence_timeout: float, plant: str = "plant_sim"):
        self.name = name
        self.plant = plant
        self.silence_timeout = silence_timeout
        self.last_sample_ns: int | None = None
        self._last_sample_wall: float | None = None
        self._last_ready_wall = -1e300
        self._unready_since: float | None = None  # wall s, while not ready before t = 0
        self._noted = False

    @property
    def started(self) -> bool:
        return self.last_sample_ns is not None

    def not_ready(self, wall_now: float, why: str) -> str | None:
        """Not ready for t = 0 because ``why``: the line to log once that has lasted
        NOT_READY_NOTE_S (a node waiting for a reader that never comes says what it waits
        for, rather than only the plant naming it when its start_timeout ends), else None."""
        if self._unready_since is None:
            self._unready_since = wall_now
        waited = wall_now - self._unready_since
        if self._noted or self.started or waited < NOT_READY_NOTE_S:
            return None
        self._noted = True
        return f"not ready for t = 0 after {waited:.1f} s: {why}"

    def ready_due(self, wall_now: float, matched: bool) -> bool:
        """Whether to announce "ready" now (before the first sample, once matched)."""
        if self.started or not matched or wall_now - self._last_ready_wall < READY_PERIOD:
            return False
        self._last_ready_wall = wall_now
        return True

    def sample(self, t_ns: int, wall_now: float) -> None:
        """A sample (a /clock) of robot time t_ns arrived."""
        if self.last_sample_ns is None or t_ns > self.last_sample_ns:
            self.last_sample_ns, self._last_sample_wall = t_ns, wall_now

    def silence(self, wall_now: float, idle: bool = True) -> str | None:
        """Why the run cannot go on (the plant silent while we wait for nothing), or None."""
        if not self.started or not idle:
            return None
        quiet = wall_now - self._last_sample_wall
        if quiet <= self.silence_timeout:
            return None
        return (
            f"lockstep: no sample from {self.plant} for {quiet:.1f} s after t = "
            f"{self.last_sample_ns / NS:.3f} s (stopped or dead)"
        )


class AckThrottle:
    """At most one acknowledgement per ``period`` wall seconds, for a participant robot time
    need not wait for at each sample (the recorder: the plant lets robot time run ahead of it,
    lockstep.recorder_lag): a publish per sample is most of what an acknowledgement costs. An
    offer within ``period`` of the last one sent is held; ``flush``, every ``period``, sends
    what is held. So no acknowledgement is later than ``period``, and the last one is sent.
    ``period`` 0: every offer is sent."""

    def __init__(self, period: float):
        self.period = period
        self.held: int | None = None
        self._sent_wall = -1e300

    def offer(self, t_ns: int, wall_now: float) -> int | None:
        """Finished through t_ns: the robot time to acknowledge now, or None (held)."""
        if wall_now - self._sent_wall >= self.period:
            self._sent_wall, self.held = wall_now, None
            return t_ns
        self.held = t_ns
        return None

    def flush(self, wall_now: float) -> int | None:
        """The held robot time to acknowledge now, or None."""
        held, self.held = self.held, None
        if held is not None:
            self._sent_wall = wall_now
        return held


def participant_specs():
    """The parameters of a node that can take part in a lockstep run."""
    return (
        boolean(
            "lockstep.participate",
            False,
            "Take part in the lockstep handshake (plant_sim's lockstep.participants lists us)",
            read_only=True,
        ),
        ParamSpec(
            "lockstep.readers",
            "string_array",
            [],
            "Nodes that must be matched readers of what we publish before we say ready for "
            "t = 0, in every clock mode (each subscribes to one of our topics, and every "
            "compatible subscription there is matched): a writer sends to matched readers only. "
            "run_closed_loop names the recorder, so the bag holds everything from t = 0",
            read_only=True,
        ),
        double(
            "lockstep.silence_timeout",
            6.0,
            "Lockstep: with nothing left to do, no new sample for this long ends the run with an "
            "error (the plant is stopped or dead)",
            "s",
            0.1,
            3600.0,
            read_only=True,
        ),
    )


def background_specs():
    """The scheduling parameter of a node off the loop's critical path."""
    return (
        integer_param(
            "nice",
            0,
            "Raise the nice value of all the node's threads by this at start (any user may): a "
            "lockstep participant robot time does not wait for at every sample then yields the "
            "CPU to the plant and the controller (faster on an idle machine, slower beside other "
            "jobs: docs/performance.md); 0: unchanged",
            "",
            0,
            19,
            read_only=True,
        ),
        cpu_affinity_spec(),
    )


def cpu_affinity_spec() -> ParamSpec:
    """The CPUs a node's threads run on (ros2_control's controller_manager has it too)."""
    return ParamSpec(
        "cpu_affinity",
        "int_array",
        [],
        "The CPUs all the node's threads may run on (the DDS threads too), set at start (any "
        "user may): run_closed_loop puts the plant and the controller of a lockstep run on one "
        "CPU, which they take in turn, and the other nodes on the rest (docs/performance.md); "
        "[]: unchanged. A CPU not available to the process: one warning, unchanged",
        read_only=True,
        validation={"gt_eq<>": [0]},
    )


def realtime_specs():
    """The scheduling parameters of a node on the control path (as ros2_control's
    controller_manager has them): SCHED_FIFO priority for all its threads, memory locked."""
    return (
        integer_param(
            "thread_priority",
            0,
            "SCHED_FIFO priority (1-99) of all the node's threads, against tick jitter under "
            "load; 0: the normal scheduler. Needs CAP_SYS_NICE (else one warning)",
            "",
            0,
            99,
            read_only=True,
        ),
        boolean(
            "lock_memory",
            False,
            "Lock the process's memory (mlockall), so no page fault delays a tick. Needs "
            "CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK (else one warning)",
            read_only=True,
        ),
        cpu_affinity_spec(),
    )
