"""``recorder``: record topics, as published (raw CDR), into an MCAP bag folder.

Run: ``recorder --ros-args -p output:=bag_run1 -p topics:="['/odom', '/clock']"``. A topic is
subscribed as its publishers appear, with QoS matched to them the way rosbag2 does it
(nodes/topic_discovery.py); its channel records the QoS they offer. SIGINT or SIGTERM finish
the bag and exit 0; the bag's verdict says how its run went (recording/bag_state.py).
"""

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

from wmr_controller.common.topics import (
    CLOCK,
    CONTRACT,
    CONTRACT_TOPICS,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    ODOM,
    RECORDED_TOPICS,
    RECORDER_DEPTH,
    TRACKING_ERROR,
    WHEEL_COMMANDS,
)
from wmr_controller.nodes import topic_discovery
from wmr_controller.nodes.lockstep import LockstepParticipant
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import message_class, stamp_or_none, type_problem
from wmr_controller.nodes.qos import contract_qos, offered_record
from wmr_controller.nodes.ros_args import refuse_unknown
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import bag_state, schemas
from wmr_controller.recording.bag_writer import BagWriteError, BagWriter
from wmr_controller.runtime.lockstep import AckThrottle
from wmr_controller.runtime.recording_params import custom_data, recorder_spec

DRAIN_S = 1.0  # at the end, at most this wall time to take the messages still on their way
LOOP_TOPICS = (ODOM, JOINT_STATES, WHEEL_COMMANDS, TRACKING_ERROR, CLOCK, DESIRED_TRAJECTORY)


class RecorderNode(Node):
    """Subscribes raw to the requested topics and writes every message to a BagWriter."""

    spec = staticmethod(recorder_spec)

    def __init__(self, **node_kwargs):
        super().__init__("recorder", **node_kwargs)
        self.params = DeclaredParameters(self, recorder_spec())
        refuse_unknown(self, node_kwargs.get("parameter_overrides", ()))
        v = self.params.values
        output = v["output"] or time.strftime("bag_%Y_%m_%d-%H_%M_%S")
        # Names as on the graph after --ros-args remapping; the contract type is looked up by
        # the name that was asked for.
        self.requested_names: dict[str, str] = {}
        for topic in [t for t in (v["topics"] or list(RECORDED_TOPICS)) if t]:
            try:
                self.requested_names[self.resolve_topic_name(topic)] = topic
            except RuntimeError as exc:  # rclpy's RCLError: an invalid topic name
                self.get_logger().warning(f"not recording {topic!r}: {str(exc).split(', at ')[0]}")
        for name in self.requested_names.values():  # refuse now what could not be recorded
            problem = name in CONTRACT_TOPICS and type_problem(CONTRACT_TOPICS[name])
            if problem:
                raise schemas.UnknownMessageTypeError(f"cannot record {name}: {problem}")
        self.bag = BagWriter(
            output,
            compression=v["compression"],
            chunk_size=v["chunk_size"],
            custom_data=custom_data(v["custom_data"]),
            file_compression=v["compression_format"] if v["compression_mode"] == "file" else "",
        )
        self.run_status_file = v["run_status_file"]
        self.failure: str | None = None
        self.exit_code = 0
        self.done = Future()  # completes when recording cannot go on (then exit_code != 0)
        self.last_message_wall = time.monotonic()
        self.publishers_seen = bag_state.PublisherLedger()  # contract topic -> publishers
        self.lockstep = None
        if v["lockstep.participate"]:
            self.lockstep = LockstepParticipant(
                self,
                lambda: True,
                self._lockstep_failed,
                v["lockstep.silence_timeout"],
                matched=self._loop_topics_seen,
                # its clock: each /clock it records (set in its callback), when it records it
                time_from_samples=CLOCK in self.requested_names.values(),
            )
            # robot time does not wait for each of its acknowledgements (plant_sim's
            # lockstep.recorder_lag): one per ack_period of wall time is enough
            self._acks = AckThrottle(v["lockstep.ack_period"])
            if self._acks.period > 0:
                self.create_timer(
                    self._acks.period,
                    self._flush_ack,
                    clock=Clock(clock_type=ClockType.STEADY_TIME),
                )
        clock = self.get_clock()
        sim_time = self.get_parameter("use_sim_time").value
        self._now_ns = (lambda: clock.now().nanoseconds) if sim_time else time.time_ns
        self.get_logger().info(f"recording to {self.bag.mcap_path}")
        self.discovery = topic_discovery.TopicDiscovery(
            self, self.requested_names, self._subscribe, RECORDER_DEPTH
        )
        self.recorded_subscriptions = self.discovery.subscriptions
        self.create_timer(topic_discovery.PERIOD_S, self._poll)
        self.discovery.start()
        self._poll()

    def _poll(self) -> None:
        """Subscriptions as publishers appear (topic_discovery), each topic's channel once it
        has them, and the nodes publishing each contract topic (a second one contaminates)."""
        self.discovery.poll()
        for topic, type_name in list(self.discovery.types.items()):
            publishers = self.get_publishers_info_by_topic(topic)
            try:
                if publishers and self.failure is None:
                    self._add_topic(topic, type_name, publishers)
            except BagWriteError as exc:
                self._fail(f"recording stopped: {exc}", 1)
            self._note_publishers(topic, publishers)

    def _note_publishers(self, topic: str, publishers) -> None:
        """The endpoints publishing a contract topic (bag_state.PublisherLedger)."""
        if (name := self.discovery.contract_name(topic)) in CONTRACT:
            self.publishers_seen.note(
                name, ((p.endpoint_gid, p.node_namespace, p.node_name) for p in publishers)
            )

    def _add_topic(self, topic: str, type_name: str, publishers) -> None:
        """The topic's channel, with the QoS its publishers offer (from the graph; none seen:
        the contract's), once."""
        if topic in self.bag.summary.topics:
            return
        name = self.discovery.contract_name(topic)
        offered = [offered_record(p.qos_profile, name) for p in publishers]
        if not offered and name in CONTRACT:
            offered = [offered_record(contract_qos(name), name)]
        type_hash = str(getattr(publishers[0], "topic_type_hash", "") or "") if publishers else ""
        self.bag.add_topic(
            topic, type_name, offered, type_hash if type_hash.startswith("RIHS") else None
        )
        self.get_logger().info(f"recording {topic} [{type_name}]")

    def _subscribe(self, topic: str, type_name: str, qos):
        problem = type_problem(type_name)
        if problem:
            self.get_logger().warning(f"not recording {topic}: {problem}")
            return None
        stamped = schemas.starts_with_header(type_name)
        callback = self._make_callback(topic, type_name, stamped)
        return self.create_subscription(message_class(type_name), topic, callback, qos, raw=True)

    def _make_callback(self, topic: str, type_name: str, stamped: bool):
        write, now_ns, recorded = self.bag.write, self._now_ns, self.bag.summary.topics
        acknowledge = robot_time = None
        if self.lockstep is not None and self.requested_names.get(topic) == CLOCK:
            acknowledge = self._acknowledge  # finished through each /clock it has written
            robot_time = self.lockstep.robot_time

        def on_message(data: bytes) -> None:
            if self.failure is not None:
                return
            if robot_time is not None:
                robot_time(stamp_or_none(data))  # a Clock's CDR starts with its Time
            log_time = now_ns()
            self.last_message_wall = time.monotonic()
            stamp = stamp_or_none(data) if stamped else None
            try:
                if topic not in recorded:  # before the graph showed its publisher
                    self._add_topic(topic, type_name, self.get_publishers_info_by_topic(topic))
                write(topic, type_name, data, log_time, stamp if stamp and stamp > 0 else log_time)
            except BagWriteError as exc:
                self._fail(f"recording stopped: {exc}", 1)
                return
            if acknowledge is not None:
                acknowledge(stamp_or_none(data))  # a Clock's CDR starts with its Time

        return on_message

    def _acknowledge(self, t_ns: int) -> None:
        t_ns = self._acks.offer(t_ns, time.monotonic())
        if t_ns is not None:
            self.lockstep.allow(t_ns)

    def _flush_ack(self) -> None:
        t_ns = self._acks.flush(time.monotonic())
        if t_ns is not None:
            self.lockstep.allow(t_ns)

    def _loop_topics_seen(self) -> bool:
        """Ready for t = 0: every loop topic we record is subscribed and our subscription has
        matched a publisher (a reader drops what comes from a writer it has not matched): the
        writers' side is theirs to wait for (their lockstep.readers name us)."""
        for topic, name in self.requested_names.items():
            if name in LOOP_TOPICS and (
                topic not in self.recorded_subscriptions
                or self.recorded_subscriptions[topic].get_publisher_count() < 1
            ):
                return False
        return True

    def _fail(self, reason: str, code: int) -> None:
        self.failure = reason
        self.exit_code = code
        self.get_logger().error(reason)
        if not self.done.done():
            self.done.set_result(None)

    def _lockstep_failed(self, reason: str) -> None:
        self._fail(reason, 3)

    def verdict(self) -> bag_state.Verdict:
        """How the run went, as far as the recorder knows (bag_state.recorder_verdict), with
        a last look at the graph: a run that a foreign publisher ended before the next poll
        still names it."""
        for topic in list(self.discovery.types):
            self._note_publishers(topic, self.get_publishers_info_by_topic(topic))
        return bag_state.recorder_verdict(
            self.failure,
            bag_state.read_run_status(self.run_status_file),
            self.publishers_seen.nodes(),
        )

    def close(self) -> None:
        """Finish the bag (last chunk, summary, metadata.yaml with the verdict)."""
        try:
            summary = self.bag.close(self.verdict())
        except BagWriteError as exc:
            self.failure = self.failure or str(exc)
            self.exit_code = self.exit_code or 1
            self.get_logger().error(str(exc))
            return
        verdict = bag_state.verdict_of(summary.custom_data)
        self.get_logger().info(
            f"wrote {summary.message_count} messages on {len(summary.topics)} topics "
            f"to {self.bag.folder} (verdict {verdict.text()})"
        )


def main(args=None) -> int:
    return run_node(RecorderNode, args, on_exit=lambda node: node.close(), drain=DRAIN_S)


if __name__ == "__main__":
    sys.exit(main())
