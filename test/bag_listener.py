"""A subscriber for player tests: every played topic of a bag, raw, reliable, KEEP_ALL.

In-process: ``BagListener(context, bag)`` subscribes at once and spins in a thread;
``received`` maps topic -> list of raw CDR payloads in arrival order. As a process:
``python test/bag_listener.py BAG OUT.json [TIMEOUT_S [TOPIC...]]`` subscribes (to the
TOPICs only, when given), stops when every message of the bag on them has arrived (or at the
timeout) and writes {topic: [hex payload, ...]}.
Messages from other publishers (the player's own /rosout, /parameter_events) arrive too;
tests tell them apart by content. Payloads are compared 4-byte aligned (``aligned``): DDS
pads a raw CDR payload with up to 3 zero bytes on the way.
"""

import json
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wmr_controller.nodes.messages import message_class  # noqa: E402
from wmr_controller.recording.bag_reader import BagReader  # noqa: E402

LISTENER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def aligned(payload: bytes) -> bytes:
    """The payload padded with zero bytes to a multiple of 4, as it arrives over DDS."""
    return bytes(payload) + b"\x00" * (-len(payload) % 4)


def bag_messages(bag) -> dict[str, list[bytes]]:
    """topic -> aligned payloads in bag order, for the topics whose type is installed."""
    with BagReader(bag, on_warning=lambda text: None) as reader:
        playable = {t for t, info in reader.topics().items() if message_class(info.type_name)}
        found: dict[str, list[bytes]] = {}
        for message in reader:
            if message.topic in playable:
                found.setdefault(message.topic, []).append(aligned(message.data))
    return found


class BagListener:
    def __init__(self, context, bag, node_name="bag_listener", topics=()):
        self.expected = bag_messages(bag)
        if topics:
            self.expected = {t: v for t, v in self.expected.items() if t in topics}
        self.node = rclpy.create_node(node_name, context=context, enable_rosout=False)
        self.received: dict[str, list[bytes]] = {topic: [] for topic in self.expected}
        with BagReader(bag, on_warning=lambda text: None) as reader:
            types = {t: info.type_name for t, info in reader.topics().items()}
        for topic in self.expected:
            self.node.create_subscription(
                message_class(types[topic]),
                topic,
                lambda data, topic=topic: self.received[topic].append(aligned(data)),
                LISTENER_QOS,
                raw=True,
            )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def complete(self) -> bool:
        """Every bag message has arrived (extra messages from other publishers aside)."""
        for topic, wanted in self.expected.items():
            got = Counter(self.received[topic])
            if any(got[payload] < n for payload, n in Counter(wanted).items()):
                return False
        return True

    def wait(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self.complete() and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.complete()

    def stop(self):
        self.running = False
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


def main(argv) -> int:
    bag, out = argv[1], Path(argv[2])
    timeout_s = float(argv[3]) if len(argv) > 3 else 60.0
    rclpy.init()
    listener = BagListener(rclpy.get_default_context(), bag, topics=argv[4:])
    try:
        listener.wait(timeout_s)
        time.sleep(0.2)  # late duplicates, if any, would show up now
        # leave after the player: a participant deleted while a peer's leaves can deadlock in
        # rmw_fastrtps (common/process.py, exit_unless_cancelled); the player exits first
        deadline = time.monotonic() + 10.0
        while "player" in listener.node.get_node_names() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)  # its departure handled here before ours
    finally:
        listener.stop()
        rclpy.try_shutdown()
    out.write_text(json.dumps({t: [p.hex() for p in v] for t, v in listener.received.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
