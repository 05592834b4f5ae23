"""A Foxglove WebSocket protocol client for tests (``websockets``), independent of the server
library: it speaks the protocol's JSON and binary frames itself and decodes what it receives
with mcap_ros2's decoder built from the advertised ``ros2msg`` schema text."""

from __future__ import annotations

import json
import struct
import time
import warnings
from collections import defaultdict

from mcap.records import Schema
from websockets.sync.client import connect

with warnings.catch_warnings():  # mcap_ros2 imports a deprecated mcap_ros1 module
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.decoder import DecoderFactory

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # server binary opcode; also the client's message data opcode


class LiveClient:
    """One connection (a context manager): server info, advertised channels, statuses,
    received messages."""

    def __init__(self, url: str, open_timeout: float = 10.0):
        self._connection = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=open_timeout)
        self.ws = self._connection.__enter__()
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}  # channel id -> advertised channel
        self.statuses: list[dict] = []
        self.service_call_failures: list[dict] = []
        self.messages: dict[str, list[tuple[int, bytes]]] = defaultdict(list)  # (log_time, data)
        self._subscriptions: dict[int, int] = {}  # subscription id -> channel id
        self._decoders = {}

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *exc_info) -> None:
        self._connection.__exit__(*exc_info)

    # -- receiving
    def pump(self, timeout: float = 0.0) -> bool:
        """Handle one frame if one arrives within ``timeout`` s; False if none did."""
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return False
        if isinstance(frame, bytes):
            if frame[0] == MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = self.channels[self._subscriptions[sub_id]]["topic"]
                self.messages[topic].append((log_time, frame[13:]))
            return True
        message = json.loads(frame)
        op = message["op"]
        if op == "serverInfo":
            self.server_info = message
        elif op == "advertise":
            for channel in message["channels"]:
                self.channels[channel["id"]] = channel
        elif op == "unadvertise":
            for channel_id in message["channelIds"]:
                self.channels.pop(channel_id, None)
        elif op == "status":
            self.statuses.append(message)
        elif op == "serviceCallFailure":
            self.service_call_failures.append(message)
        return True

    def pump_all(self) -> None:
        while self.pump(0.0):
            pass

    def wait_for(self, condition, timeout: float = 10.0, between=None) -> bool:
        """Pump frames (calling ``between()`` between them, e.g. to spin ROS) until
        ``condition()`` or ``timeout`` wall seconds; returns condition()."""
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            self.pump(0.005 if between else 0.05)
            if between:
                between()
        return condition()

    def channel_for(self, topic: str) -> dict | None:
        return next((c for c in self.channels.values() if c["topic"] == topic), None)

    def errors(self) -> list[str]:
        return [s["message"] for s in self.statuses if s["level"] == 2]

    # -- decoding (independent of rclpy: mcap_ros2 from the schema text)
    def decode(self, topic: str, data: bytes):
        channel = self.channel_for(topic)
        key = channel["id"]
        if key not in self._decoders:
            schema = Schema(
                id=1,
                name=channel["schemaName"],
                encoding=channel["schemaEncoding"],
                data=channel["schema"].encode(),
            )
            self._decoders[key] = DecoderFactory().decoder_for(channel["encoding"], schema)
        return self._decoders[key](data)

    # -- sending
    def subscribe(self, topics) -> None:
        subscriptions = []
        for topic in topics:
            channel = self.channel_for(topic)
            sub_id = len(self._subscriptions) + 1
            self._subscriptions[sub_id] = channel["id"]
            subscriptions.append({"id": sub_id, "channelId": channel["id"]})
        self.send_json({"op": "subscribe", "subscriptions": subscriptions})

    def advertise(self, channel_id: int, topic: str, schema_name: str, encoding="cdr") -> None:
        channel = {
            "id": channel_id,
            "topic": topic,
            "encoding": encoding,
            "schemaName": schema_name,
        }
        self.send_json({"op": "advertise", "channels": [channel]})

    def publish(self, channel_id: int, data: bytes) -> None:
        self.ws.send(bytes([MESSAGE_DATA]) + struct.pack("<I", channel_id) + data)

    def send_json(self, message: dict) -> None:
        self.ws.send(json.dumps(message))
