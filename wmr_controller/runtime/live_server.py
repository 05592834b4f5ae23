"""The live view's server: the Foxglove WebSocket server of the ``foxglove-sdk`` library
(protocol ``foxglove.sdk.v1``) with the channels of ``live_channels`` and the policy of
``live_policy``. Client requests arrive on the library's thread; they are checked there and
queued, and the bridge node carries them out on its executor thread
(``process_client_requests``), where the policy is checked again.

Parameters and services are never offered to clients (the server does not advertise those
capabilities, so the library refuses such requests with an error status).
"""

from __future__ import annotations

import collections
import ipaddress
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import foxglove
from foxglove.websocket import Capability, ServerListener

from wmr_controller.common.errors import WmrError
from wmr_controller.runtime.live_bridge_params import (
    DEFAULT_ADDRESS,
    DEFAULT_MESSAGE_BACKLOG,
    DEFAULT_PORT,
)
from wmr_controller.runtime.live_channels import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    ChannelSpec,
    normalize_type,
)
from wmr_controller.runtime.live_policy import PublishPolicy

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server accepts in the handshake
# Client requests waiting for the node's executor; beyond this a client flood is dropped.
MAX_PENDING_REQUESTS = 10_000


class LiveBridgeError(WmrError, OSError):
    """The live view cannot start (port in use, bad address...); the text is one line."""


def is_loopback(address: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if address.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(address.strip().strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to any interface


class ClientPublishSink(Protocol):
    """Where allowed client messages go (the bridge node: ROS publishers). Called only from
    ``LiveServer.process_client_requests``; each returns a refusal reason or None."""

    def open(self, topic: str, type_name: str) -> str | None: ...

    def publish(self, topic: str, data: bytes) -> str | None: ...

    def close(self, topic: str) -> None: ...


@dataclass
class BridgeStats:
    """Counters (for logs, tests and the bench)."""

    forwarded: int = 0  # ROS messages handed to the server
    client_advertise_refused: int = 0
    client_messages_published: int = 0
    client_messages_refused: int = 0


class Forwarder:
    """Hands one topic's raw messages to its channel; keeps the last one of a latched topic."""

    __slots__ = ("spec", "channel", "_log", "_stats", "last")

    def __init__(self, spec: ChannelSpec, context, stats: BridgeStats):
        self.spec = spec
        self.channel = foxglove.Channel(
            spec.topic,
            schema=foxglove.Schema(
                name=spec.schema_name,
                encoding=SCHEMA_ENCODING,
                data=spec.schema_text.encode("utf-8"),
            ),
            message_encoding=MESSAGE_ENCODING,
            context=context,
        )
        self._log = self.channel.base.log
        self._stats = stats
        self.last: tuple[bytes, int] | None = None

    def __call__(self, data: bytes, log_time_ns: int) -> None:
        """Forward one message received at ``log_time_ns`` (ns, the bridge's clock)."""
        if self.spec.latched:
            self.last = (data, log_time_ns)
        self._log(data, log_time_ns, None)
        self._stats.forwarded += 1

    def resend_latched(self) -> None:
        if self.spec.latched and self.last is not None:
            self._log(self.last[0], self.last[1], None)


@dataclass
class _ClientChannel:
    topic: str
    type_name: str
    refusal: str | None  # None: open
    reported: bool = False  # the refusal was already reported to the clients


def describe_start_error(address: str, port: int, exc: BaseException) -> str:
    """The library's bind failure as one readable line."""
    text = " ".join(str(exc).split())
    where = f"{address}:{port}"
    if "in use" in text:
        return f"cannot listen on {where}: port {port} is in use (another bridge? set port)"
    if "lookup address" in text or "not known" in text:
        return f"cannot listen on {where}: address {address!r} does not resolve"
    if "assign requested address" in text:
        return f"cannot listen on {where}: {address} is not an address of this machine"
    if "ermission denied" in text:
        return f"cannot listen on {where}: permission denied (use a port >= 1024)"
    return f"cannot listen on {where}: {text}"


class LiveServer:
    """A Foxglove WebSocket server (foxglove-sdk) serving ``ChannelSpec`` channels.

    ``add_channel`` returns the forwarder to call with each raw message and its receive
    time. With ``policy.enabled`` the server offers client publishing (CDR only); client
    requests are checked against ``policy`` and queued for ``process_client_requests``
    (``wake`` is called when there is work), which hands the allowed ones to ``sink``.
    """

    def __init__(
        self,
        address: str = DEFAULT_ADDRESS,
        port: int = DEFAULT_PORT,
        policy: PublishPolicy | None = None,
        sink: ClientPublishSink | None = None,
        wake: Callable[[], None] | None = None,
        message_backlog: int = DEFAULT_MESSAGE_BACKLOG,
        name: str = "wmr_controller foxglove_bridge",
        warn: Callable[[str], None] | None = None,
    ):
        self.address = address
        self.policy = policy or PublishPolicy()
        self.sink = sink
        self.wake = wake or (lambda: None)
        self.warn = warn or (lambda _text: None)
        self.stats = BridgeStats()
        self.forwarders: dict[str, Forwarder] = {}
        self._by_channel_id: dict[int, Forwarder] = {}
        self._client_channels: dict[tuple[int, int], _ClientChannel] = {}
        self._open_topics: collections.Counter[str] = collections.Counter()
        self._requests: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._context = foxglove.Context()
        publish = self.policy.enabled and sink is not None
        try:
            self._server = foxglove.start_server(
                name=name,
                host=address,
                port=port,
                capabilities=[Capability.ClientPublish] if publish else [],
                supported_encodings=[MESSAGE_ENCODING] if publish else None,
                server_listener=_Listener(self),
                context=self._context,
                message_backlog_size=message_backlog,
            )
        except (RuntimeError, OSError, ValueError, OverflowError) as exc:
            raise LiveBridgeError(describe_start_error(address, port, exc)) from None
        self.port = self._server.port

    @property
    def url(self) -> str:
        host = f"[{self.address}]" if ":" in self.address else self.address
        return f"ws://{host}:{self.port}"

    # -- server -> clients
    def add_channel(self, spec: ChannelSpec) -> Forwarder:
        """The forwarder of ``spec.topic`` (created, and advertised to clients, once)."""
        existing = self.forwarders.get(spec.topic)
        if existing is not None and existing.spec.type_name == spec.type_name:
            if existing.spec.latched != spec.latched:
                existing.spec = spec
            return existing
        if existing is not None:
            self.remove_channel(spec.topic)
        forwarder = Forwarder(spec, self._context, self.stats)
        self.forwarders[spec.topic] = forwarder
        self._by_channel_id[forwarder.channel.id()] = forwarder
        return forwarder

    def remove_channel(self, topic: str) -> None:
        forwarder = self.forwarders.pop(topic, None)
        if forwarder is not None:
            self._by_channel_id.pop(forwarder.channel.id(), None)
            forwarder.channel.close()

    def status(self, message: str, error: bool = True) -> None:
        """A status message to every connected client."""
        level = foxglove.StatusLevel.Error if error else foxglove.StatusLevel.Warning
        self._server.publish_status(message, level)

    def stop(self) -> None:
        self._server.stop()

    # -- clients -> ROS (library thread: check, queue)
    def _on_subscribe(self, channel_id: int) -> None:
        forwarder = self._by_channel_id.get(channel_id)
        if forwarder is not None:
            forwarder.resend_latched()

    def _on_client_advertise(self, client_id: int, channel) -> None:
        refusal = self.policy.advertise_refusal(
            channel.topic, channel.encoding, channel.schema_name
        )
        type_name = ""
        if refusal is None:
            type_name = normalize_type(channel.schema_name)
        with self._lock:
            self._client_channels[(client_id, channel.id)] = _ClientChannel(
                channel.topic, type_name, refusal, reported=refusal is not None
            )
            if refusal is None:
                self._queue(("open", (client_id, channel.id)))
        if refusal is not None:
            self.stats.client_advertise_refused += 1
            self._refuse(f"client advertise refused: {refusal}")

    def _on_client_unadvertise(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            self._queue(("unadvertise", (client_id, channel_id)))

    def _on_message_data(self, client_id: int, channel_id: int, data: bytes) -> None:
        key = (client_id, channel_id)
        with self._lock:
            state = self._client_channels.get(key)
            if state is None:
                return  # the library reports unknown channels itself
            refusal = state.refusal or self.policy.publish_refusal(state.topic)
            if refusal is None:
                if len(self._requests) >= MAX_PENDING_REQUESTS:
                    refusal = f"{state.topic}: too many client messages waiting, dropped"
                else:
                    self._queue(("publish", key, bytes(data)))
                    return
            self.stats.client_messages_refused += 1
            report = not state.reported
            state.reported = True
        if report:  # once per client channel: a refused stream is not a status flood
            self._refuse(f"client message refused: {refusal}")

    def _queue(self, request) -> None:
        self._requests.append(request)
        self.wake()

    def _refuse(self, text: str) -> None:
        self.warn(text)
        self.status(text)

    # -- clients -> ROS (node thread: carry out)
    def process_client_requests(self) -> None:
        """Carry out the queued client requests (call on the thread that owns the sink)."""
        while True:
            with self._lock:
                if not self._requests:
                    return
                request = self._requests.popleft()
                state = self._client_channels.get(request[1])
            if state is None:
                continue
            kind = request[0]
            if kind == "open":
                self._open(request[1], state)
            elif kind == "unadvertise":
                self._unadvertise(request[1], state)
            else:
                self._publish(state, request[2])

    def _open(self, key, state: _ClientChannel) -> None:
        if state.refusal is None and self._open_topics[state.topic] == 0:
            reason = self.sink.open(state.topic, state.type_name)
            if reason is not None:
                state.refusal = reason
                state.reported = True
                self.stats.client_advertise_refused += 1
                self._refuse(f"client advertise refused: {reason}")
                return
        if state.refusal is None:
            self._open_topics[state.topic] += 1

    def _unadvertise(self, key, state: _ClientChannel) -> None:
        with self._lock:
            self._client_channels.pop(key, None)
        if state.refusal is None:
            self._release(state.topic)

    def _release(self, topic: str) -> None:
        self._open_topics[topic] -= 1
        if self._open_topics[topic] <= 0:
            del self._open_topics[topic]
            self.sink.close(topic)

    def _publish(self, state: _ClientChannel, data: bytes) -> None:
        refusal = state.refusal or self.policy.publish_refusal(state.topic, probe=True)
        if refusal is None:
            refusal = self.sink.publish(state.topic, data)
            if refusal is None:
                self.stats.client_messages_published += 1
                return
        self.stats.client_messages_refused += 1
        if not state.reported:
            state.reported = True
            self._refuse(f"client message refused: {refusal}")

    def close_refused_topics(self) -> None:
        """Close every open client channel the policy now refuses (/clock appeared: the
        command topic closes); its later messages are refused."""
        with self._lock:
            states = list(self._client_channels.values())
        for state in states:
            if state.refusal is not None:
                continue
            refusal = self.policy.publish_refusal(state.topic)
            if refusal is not None:
                state.refusal = refusal
                self._release(state.topic)
                self._refuse(f"client channel closed: {refusal}")


class _Listener(ServerListener):
    """foxglove-sdk callbacks (on the library's thread) -> LiveServer; an exception in a
    callback is reported, never propagated into the library."""

    def __init__(self, server: LiveServer):
        self.server = server

    def _guard(self, what: str, call, *args) -> None:
        try:
            call(*args)
        except Exception as exc:  # a bug here must not stop the server
            self.server.warn(f"{what} failed: {type(exc).__name__}: {exc}")

    def on_subscribe(self, client, channel) -> None:
        self._guard("subscribe", self.server._on_subscribe, channel.id)

    def on_client_advertise(self, client, channel) -> None:
        self._guard("client advertise", self.server._on_client_advertise, client.id, channel)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self._guard(
            "client unadvertise", self.server._on_client_unadvertise, client.id, client_channel_id
        )

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self._guard(
            "client message", self.server._on_message_data, client.id, client_channel_id, data
        )
