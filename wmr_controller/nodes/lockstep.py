"""A lockstep participant on the graph: "ready" and "allow" acknowledgements on /lockstep/ack
(sensor_msgs/TimeReference: ``source`` the node's name, ``time_ref`` and the header stamp the
robot time allowed, ``header.frame_id`` the kind), and the watch on a silent plant: the node
runs on sim time, so its own clock is the robot time of the last sample it got. In realtime
and fast a node says only "ready", before t = 0 (``StartAnnouncer``).

A participant's clock is set from the stamps of the samples it handles (``robot_time``), not by
rclpy's TimeSource: its own /clock subscription would be one more delivery (and a message
conversion) per sample for a time every participant has already in the sample it waits for."""

from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.time import Time
from rclpy.time_source import TimeSource
from sensor_msgs.msg import TimeReference

from wmr_controller.common import topics
from wmr_controller.nodes.qos import contract_qos, publishers_on, readers_unmatched
from wmr_controller.runtime.lockstep import ALLOW, READY, READY_PERIOD, Participant
from wmr_controller.wire.cdr import TimeReferenceWriter

ROS_TIME = ClockType.ROS_TIME


class _Announcer:
    """What every participant does before t = 0: says "ready" on /lockstep/ack once
    ``matched()`` holds and the nodes ``readers`` are matched readers of its ``publishers``
    (``core``, its Participant, keeps when and whether; ``silence_timeout``: lockstep's watch)."""

    def __init__(self, node, matched, publishers=(), readers=(), silence_timeout=math.inf):
        self.node = node
        self.core = Participant(node.get_name(), silence_timeout)
        self._matched = matched
        self._publishers = tuple(publishers)
        self._readers = tuple(readers)
        self._writers: dict[str, TimeReferenceWriter] = {}  # kind -> its acknowledgement
        self._pub = node.create_publisher(
            TimeReference, topics.LOCKSTEP_ACK, contract_qos(topics.LOCKSTEP_ACK)
        )

    def _ready(self) -> bool:
        """Ready for t = 0: what the node reads matched, and its readers match what it writes
        (what it still waits for is said once, after a while: Participant.not_ready)."""
        if not self._matched():
            return self._not_ready("the plant's topics are not matched yet")
        missing = readers_unmatched(self.node, self._publishers, self._readers)
        if missing:
            return self._not_ready(f"lockstep.readers {list(self._readers)}: {'; '.join(missing)}")
        return True

    def _not_ready(self, why: str) -> bool:
        note = self.core.not_ready(time.monotonic(), why)
        if note:
            self.node.get_logger().warning(note)
        return False

    def _send(self, kind: str, t_ns: int) -> None:
        writer = self._writers.get(kind)
        if writer is None:
            writer = self._writers[kind] = TimeReferenceWriter(kind, self.node.get_name())
        self._pub.publish(writer.encode(t_ns, t_ns))  # CDR bytes


class StartAnnouncer(_Announcer):
    """Realtime and fast: the node says "ready" (every READY_PERIOD) until robot time has
    started (``robot_time``, at its first /odom). plant_sim starts a recorded run only once
    every participant but the recorder has said it, so the recorder, one of ``readers``, gets
    what the node writes from t = 0 (a writer sends to matched readers only)."""

    def __init__(self, node, matched=None, publishers=(), readers=()):
        super().__init__(
            node, matched or (lambda: publishers_on(node, topics.ODOM) >= 1), publishers, readers
        )
        self._timer = node.create_timer(
            READY_PERIOD / 2, self._watch, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def robot_time(self, t_ns: int) -> None:
        """A sample of robot time t_ns arrived: robot time has started, nothing more to say."""
        if not self.core.started:
            self.core.sample(t_ns, time.monotonic())
            self._timer.cancel()

    def _watch(self):
        if self.core.ready_due(time.monotonic(), self._ready()):
            self._send(READY, 0)


def lockstep_failed(node, reason: str) -> None:
    """A lockstep run cannot go on (the plant is silent): the reason logged, exit code 3, the
    node's ``done`` completed (run_node ends it)."""
    node.get_logger().error(reason)
    node.exit_code = 3
    if not node.done.done():
        node.done.set_result(None)


class RunRole:
    """A loop node's role in a run, from its ``lockstep.*`` parameters (``values``): with
    lockstep.participate its LockstepParticipant (``lockstep``), else its StartAnnouncer
    (``start_gate``). ``idle`` and ``allow_at_start``: as LockstepParticipant takes them;
    ``matched``: when the node may say it is ready (default: the plant's /clock seen in
    lockstep, its /odom otherwise), ``ready`` one more condition on that default;
    ``publishers``: what the nodes of lockstep.readers must read matched. On failure
    ``on_failure(reason)``, by default ``lockstep_failed`` (the node ends with code 3)."""

    def __init__(
        self,
        node,
        values,
        idle,
        publishers,
        matched=None,
        allow_at_start=None,
        ready=None,
        on_failure=None,
    ):
        self._node = node
        readers = values["lockstep.readers"]
        participate = values["lockstep.participate"]
        if matched is None and ready is not None:
            seen = topics.CLOCK if participate else topics.ODOM
            matched = lambda: publishers_on(node, seen) >= 1 and ready()  # noqa: E731
        self.lockstep = None
        if participate:
            self.lockstep = LockstepParticipant(
                node,
                idle,
                on_failure or (lambda reason: lockstep_failed(node, reason)),
                values["lockstep.silence_timeout"],
                allow_at_start=allow_at_start,
                matched=matched,
                publishers=publishers,
                readers=readers,
            )
        # realtime and fast: "ready" before t = 0 (a recorded run's plant waits for it)
        self.start_gate = None
        if self.lockstep is None:
            self.start_gate = StartAnnouncer(node, matched, publishers, readers)

    def robot_time(self, t_ns: int) -> None:
        """A sample of robot time t_ns is being handled: in lockstep the node's clock goes
        there; otherwise robot time has started (no more "ready")."""
        if self.lockstep is not None:
            self.lockstep.robot_time(t_ns)
        else:
            self.start_gate.robot_time(t_ns)

    def now_ns(self) -> int:
        """The node's clock (ns): in lockstep its participant's (no Time built)."""
        if self.lockstep is not None:
            return self.lockstep.now_ns()
        return self._node.get_clock().now().nanoseconds


class LockstepParticipant(_Announcer):
    """Makes ``node`` a participant: call ``allow(t_ns)`` when robot time may go to t_ns;
    ``idle()`` says whether the node waits for nothing (its own work is done); ``on_failure``
    gets the one-line reason when the plant went silent; ``allow_at_start()`` what it allows
    before the first sample (default t = 0); ``matched()`` when it may say it is ready, once
    the nodes ``readers`` (its lockstep.readers) are matched readers of ``publishers``.
    On sim time the node's clock follows ``robot_time(t_ns)`` (rclpy's /clock subscription is
    removed): call it with the stamp of each sample before anything reads the clock."""

    def __init__(
        self,
        node,
        idle,
        on_failure,
        silence_timeout: float,
        allow_at_start=None,
        matched=None,
        time_from_samples: bool = True,
        publishers=(),
        readers=(),
    ):
        # ready once matched (default: the plant's /clock is seen); each node adds what it
        # must have matched for t = 0 to lose nothing, and the nodes of its lockstep.readers
        # (the recorder) read all it publishes
        super().__init__(
            node,
            matched or (lambda: publishers_on(node, topics.CLOCK) >= 1),
            publishers,
            readers,
            silence_timeout,
        )
        self._clock = node.get_clock()
        self._clock_ns = self._clock.now().nanoseconds
        self._allowed_ns = -(2**63)  # the last "allow" sent
        self._sample_clock = time_from_samples and bool(node.get_parameter("use_sim_time").value)
        if self._sample_clock:
            drop_clock_subscription(node)
        self._idle, self._on_failure = idle, on_failure
        self._allow_at_start = allow_at_start
        # on wall time: the node's own clock stands still while the plant does
        self._timer = node.create_timer(
            0.05, self._watch, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def allow(self, t_ns: int) -> None:
        """Finished through t_ns; a repeat of the last one is not sent (it tells the plant
        nothing). An older one is: what was said before the plant listened may be lost."""
        if t_ns != self._allowed_ns:
            self._allowed_ns = t_ns
            self._send(ALLOW, t_ns)

    def robot_time(self, t_ns: int) -> None:
        """A sample of robot time t_ns is being handled: the node's clock goes there (never
        back), with its ROS-time timers, as rclpy's TimeSource would on its /clock."""
        if self._sample_clock and t_ns > self._clock_ns:
            self._clock_ns = t_ns
            self._clock.set_ros_time_override(Time(nanoseconds=t_ns, clock_type=ROS_TIME))

    @property
    def allowed_ns(self) -> int:
        """The robot time this node last allowed (-2**63 before its first "allow")."""
        return self._allowed_ns

    @property
    def samples_clock(self) -> bool:
        """Whether the node's clock is set from the samples (sim time), not by rclpy."""
        return self._sample_clock

    def now_ns(self) -> int:
        """The node's clock now (ns): on sample time the robot time ``robot_time`` last set,
        which is what ``get_clock().now()`` reads then, without building its Time (~3 us)."""
        if self._sample_clock:
            return self._clock_ns
        return self._clock.now().nanoseconds

    def _watch(self):
        now = time.monotonic()
        robot_ns = self.node.get_clock().now().nanoseconds
        if robot_ns > 0:
            self.core.sample(robot_ns, now)
        # the graph query (count_publishers) only while "ready" may still be due
        if not self.core.started and self.core.ready_due(now, self._ready()):
            allowed = self._allow_at_start() if self._allow_at_start else 0
            self._send(READY, 0 if allowed is None else allowed)
        reason = self.core.silence(now, self._idle())
        if reason:
            self._timer.cancel()
            self._on_failure(reason)


def drop_clock_subscription(node) -> None:
    """Destroy the /clock subscription rclpy's TimeSource made for a node on sim time (public
    API only: the node's subscriptions, destroy_subscription). The node's clock stays on ROS
    time, active, and is set from the samples instead (``set_ros_time_override``)."""
    for subscription in list(node.subscriptions):  # not the node's own (the recorder's)
        if isinstance(getattr(subscription.callback, "__self__", None), TimeSource):
            node.destroy_subscription(subscription)
