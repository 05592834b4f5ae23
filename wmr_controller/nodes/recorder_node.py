"""``recorder``: record topics, as published (raw CDR), into an MCAP bag folder.

Run: ``recorder --ros-args -p output:=bag_run1 -p topics:="['/odom', '/clock']"``. A topic is
subscribed once a publisher is seen (re-checked every 0.25 s), with QoS matched to the
publishers the way rosbag2 does it. SIGINT or SIGTERM finish the bag and exit 0.
"""

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from wmr_controller.common.topics import (
    CLOCK,
    CONTRACT_TOPICS,
    DESIRED_TRAJECTORY,
    JOINT_STATES,
    ODOM,
    RECORDED_TOPICS,
    RECORDER_DEPTH,
    TRACKING_ERROR,
    WHEEL_COMMANDS,
)
from wmr_controller.nodes.lockstep import LockstepParticipant
from wmr_controller.nodes.main import run_node
from wmr_controller.nodes.messages import message_class
from wmr_controller.nodes.qos import contract_subscription_qos, serves
from wmr_controller.nodes.ros_params import DeclaredParameters
from wmr_controller.recording import schemas
from wmr_controller.recording.bag_writer import (
    BagWriteError,
    BagWriter,
)
from wmr_controller.recording.qos_profiles import QosProfileRecord
from wmr_controller.runtime.lockstep import AckThrottle
from wmr_controller.runtime.recording_params import recorder_spec

DISCOVERY_PERIOD_S = 0.25
DRAIN_S = 1.0  # at the end, at most this wall time to take the messages still on their way
LOOP_TOPICS = (ODOM, JOINT_STATES, WHEEL_COMMANDS, TRACKING_ERROR, CLOCK, DESIRED_TRAJECTORY)
SUBSCRIPTION_DEPTH = RECORDER_DEPTH  # every subscription, the contract ones too (topics.py)


def to_qos_record(qos: QoSProfile) -> QosProfileRecord:
    """An rclpy QoSProfile (as reported for a publisher) as a rosbag2-style record."""

    def policy_name(policy) -> str:
        return str(getattr(policy, "name", policy)).lower()

    return QosProfileRecord(
        history=policy_name(qos.history),
        depth=int(qos.depth),
        reliability=policy_name(qos.reliability),
        durability=policy_name(qos.durability),
        deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=policy_name(qos.liveliness),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def request_qos(offered: list[QoSProfile]) -> QoSProfile:
    """Reliable / transient local only when every publisher offers it (as rosbag2 does)."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class RecorderNode(Node):
    """Subscribes raw to the requested topics and writes every message to a BagWriter."""

    spec = staticmethod(recorder_spec)

    def __init__(self, **node_kwargs):
        super().__init__("recorder", **node_kwargs)
        self.params = DeclaredParameters(self, recorder_spec())
        v = self.params.values
        topics, compression, chunk_size = v["topics"], v["compression"], v["chunk_size"]
        output = v["output"] or time.strftime("bag_%Y_%m_%d-%H_%M_%S")
        # Names as on the graph after --ros-args remapping; the contract type is looked up by
        # the name that was asked for.
        self.requested_names: dict[str, str] = {}
        for topic in [t for t in (topics or list(RECORDED_TOPICS)) if t]:
            try:
                self.requested_names[self.resolve_topic_name(topic)] = topic
            except RuntimeError as exc:  # rclpy's RCLError: an invalid topic name
                self.get_logger().warning(f"not recording {topic!r}: {str(exc).split(', at ')[0]}")
        self.pending_topics = list(self.requested_names)
        self.bag = BagWriter(output, compression=compression, chunk_size=chunk_size)
        self.failure: str | None = None
        self.exit_code = 0
        self.done = Future()  # completes when recording cannot go on (then exit_code != 0)
        self.last_message_wall = time.monotonic()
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
        self.recorded_subscriptions: dict[str, object] = {}
        self._provisional: dict[str, str] = {}  # contract subscriptions not yet seen matched
        sim_time = self.get_parameter("use_sim_time").value
        clock = self.get_clock()
        self._now_ns = (lambda: clock.now().nanoseconds) if sim_time else time.time_ns
        self._discovery_timer = self.create_timer(DISCOVERY_PERIOD_S, self.discover_topics)
        self.get_logger().info(f"recording to {self.bag.mcap_path}")
        self.subscribe_contract_topics()
        self.discover_topics()

    def subscribe_contract_topics(self) -> None:
        """Contract topics are subscribed at once with the contract's QoS (reliable, latched
        ones transient local, /clock best effort), so nothing a lockstep run publishes before
        graph discovery completes is missed. Should a publisher turn out to offer a QoS this
        subscription cannot match (a volatile /desired_path, a best-effort /odom), discovery
        replaces it with one matched to what is offered, as rosbag2 does."""
        for topic in list(self.pending_topics):
            name = self.requested_names.get(topic, topic)
            if name not in CONTRACT_TOPICS:
                continue
            qos = contract_subscription_qos(name, SUBSCRIPTION_DEPTH)
            self.pending_topics.remove(topic)
            self._subscribe(topic, CONTRACT_TOPICS[name], [qos])
            if topic in self.recorded_subscriptions:
                self._provisional[topic] = CONTRACT_TOPICS[name]

    def discover_topics(self) -> None:
        """Subscribe to every requested topic that now has a publisher; rematch the QoS of a
        contract subscription that its publishers cannot serve."""
        for topic, type_name in list(self._provisional.items()):
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            sub = self.recorded_subscriptions[topic]
            if not all(serves(q, sub.qos_profile) for q in offered):
                self.destroy_subscription(sub)
                stamped = schemas.starts_with_header(type_name)  # known: it was subscribed
                self._create_raw_subscription(topic, type_name, stamped, request_qos(offered))
                self.get_logger().info(f"{topic}: QoS matched to its publishers")
            del self._provisional[topic]
        if not self.pending_topics:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in list(self.pending_topics):
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if topic not in graph or not offered:
                continue
            self.pending_topics.remove(topic)
            self._subscribe(topic, self._choose_type(topic, graph[topic]), offered)

    def _choose_type(self, topic: str, graph_types: list[str]) -> str:
        contract_type = CONTRACT_TOPICS.get(self.requested_names.get(topic, topic))
        if contract_type in graph_types:
            return contract_type
        if contract_type is not None:
            self.get_logger().warning(
                f"{topic} is {graph_types[0]} on the graph, contract says {contract_type}; "
                f"recording {graph_types[0]}"
            )
        return graph_types[0]

    def _subscribe(self, topic: str, type_name: str, offered: list[QoSProfile]) -> None:
        message_type = message_class(type_name)
        if message_type is None:
            self.get_logger().warning(f"not recording {topic}: type {type_name} is not installed")
            return
        publishers = self.get_publishers_info_by_topic(topic)
        type_hash = str(getattr(publishers[0], "topic_type_hash", "") or "") if publishers else ""
        try:
            self.bag.add_topic(
                topic,
                type_name,
                [to_qos_record(q) for q in offered],
                type_hash if type_hash.startswith("RIHS") else None,
            )
            stamped = schemas.starts_with_header(type_name)
        except (schemas.UnknownMessageTypeError, BagWriteError) as exc:
            self.get_logger().warning(f"not recording {topic}: {exc}")
            return
        self._create_raw_subscription(topic, type_name, stamped, request_qos(offered))
        self.get_logger().info(f"recording {topic} [{type_name}]")

    def _create_raw_subscription(self, topic, type_name, stamped: bool, qos: QoSProfile) -> None:
        callback = self._make_callback(topic, type_name, stamped)
        self.recorded_subscriptions[topic] = self.create_subscription(
            message_class(type_name), topic, callback, qos, raw=True
        )

    def _make_callback(self, topic: str, type_name: str, stamped: bool):
        write, now_ns, header_stamp_ns = self.bag.write, self._now_ns, schemas.header_stamp_ns
        acknowledge = robot_time = None
        if self.lockstep is not None and self.requested_names.get(topic) == CLOCK:
            acknowledge = self._acknowledge  # finished through each /clock it has written
            robot_time = self.lockstep.robot_time

        def on_message(data: bytes) -> None:
            if self.failure is not None:
                return
            if robot_time is not None:
                robot_time(header_stamp_ns(data))  # a Clock's CDR starts with its Time
            log_time = now_ns()
            self.last_message_wall = time.monotonic()
            stamp = header_stamp_ns(data) if stamped else None
            try:
                write(topic, type_name, data, log_time, stamp if stamp and stamp > 0 else log_time)
            except BagWriteError as exc:
                self._fail(f"recording stopped: {exc}", 1)
                return
            if acknowledge is not None:
                acknowledge(header_stamp_ns(data))  # a Clock's CDR starts with its Time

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

    def close(self) -> None:
        """Take what is still arriving (the messages of the last samples, at most DRAIN_S),
        then finish the bag (last chunk, summary, metadata.yaml)."""
        try:
            summary = self.bag.close()
        except BagWriteError as exc:
            self.failure = self.failure or str(exc)
            self.exit_code = self.exit_code or 1
            self.get_logger().error(str(exc))
            return
        self.get_logger().info(
            f"wrote {summary.message_count} messages on {len(summary.topics)} topics "
            f"to {self.bag.folder}"
        )


def main(args=None) -> int:
    return run_node(RecorderNode, args, on_exit=lambda node: node.close(), drain=DRAIN_S)


if __name__ == "__main__":
    sys.exit(main())
