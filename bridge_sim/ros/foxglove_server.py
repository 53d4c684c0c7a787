"""A live Foxglove connection without a ROS install: the bridge's topics on a Foxglove
WebSocket server (the ``foxglove-sdk`` package), bound to 127.0.0.1.

``FoxgloveSink.write(topic, type_name, cdr, log_time_ns)`` takes what the in-process
recorder takes: each message's CDR bytes, the same bytes the node published. A topic's
channel is advertised with its ROS 2 schema (``ros2msg``, the text rosbag2 stores:
``msgs_adapter.mcap.schemas.schema_text``) and ``cdr`` encoding, so Foxglove's app
(``ws://127.0.0.1:8765``) decodes them as it decodes a ROS 2 bag; nothing is sent for a
channel no client subscribes to (the SDK's server filters).

A latched topic (``latch(topic)``: bridge/description, transient local on ROS) keeps its
latest message, and every new subscriber of its channel gets it at once, as a late ROS
subscriber gets a transient-local topic's last sample: a client that connects long
after the description was published still learns the run. (The SDK logs to all of a
channel's subscribers at once, so the earlier ones get that message again: it is state,
the same bytes.)
"""
from __future__ import annotations

from bridge_sim.errors import RosError

DEFAULT_PORT = 8765
HOST = '127.0.0.1'


class FoxgloveError(RosError):
    """The Foxglove server could not start (port in use, package missing)."""


class FoxgloveSink:
    """A Foxglove WebSocket server on ``host``:``port`` carrying the written messages."""

    def __init__(self, port: int = DEFAULT_PORT, *, host: str = HOST,
                 name: str = 'bridge_sim'):
        try:
            import foxglove
        except ImportError:
            raise FoxgloveError('--foxglove needs the foxglove-sdk package: pip install '
                                '-r requirements.lock (./run.sh does)') from None
        if not 0 <= int(port) <= 65535:
            raise FoxgloveError(f'--foxglove-port {port} must be 0..65535')
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels: dict = {}
        self._latched: set[str] = set()
        self._latest: dict[str, tuple[bytes, int]] = {}  # latched topic -> its last message
        try:
            self.server = foxglove.start_server(name=name, host=host, port=int(port),
                                                context=self._context,
                                                server_listener=_Resend(self))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise FoxgloveError(f'cannot serve Foxglove on {host}:{port}: {exc} (pick '
                                'another --foxglove-port)') from None
        self.host = host
        self.port = self.server.port
        self.messages = 0

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def _channel(self, topic: str, type_name: str):
        ch = self._channels.get(topic)
        if ch is None:
            from msgs_adapter.mcap.schemas import schema_text

            schema = self._foxglove.Schema(name=type_name, encoding='ros2msg',
                                           data=schema_text(type_name).encode())
            ch = self._channels[topic] = self._foxglove.Channel(
                topic, schema=schema, message_encoding='cdr', context=self._context)
        return ch

    def latch(self, topic: str) -> None:
        """Keep ``topic``'s latest message for every later subscriber (see the module)."""
        self._latched.add(topic)

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        data = bytes(cdr)
        if topic in self._latched:
            self._latest[topic] = (data, int(log_time_ns))
        self._channel(topic, type_name).log(data, log_time=int(log_time_ns))
        self.messages += 1

    def _subscribed(self, topic: str) -> None:
        """A client subscribed to ``topic``: the latest message of a latched one."""
        latest, ch = self._latest.get(topic), self._channels.get(topic)
        if latest is not None and ch is not None:
            ch.log(latest[0], log_time=latest[1])

    def close(self) -> None:
        server, self.server = getattr(self, 'server', None), None
        if server is not None:
            for ch in self._channels.values():
                ch.close()
            server.stop()


class _Resend:
    """The server's listener (``foxglove.websocket.ServerListener``): a new subscription
    to a latched channel gets its latest message."""

    def __init__(self, sink: FoxgloveSink):
        self.sink = sink

    def on_subscribe(self, client, channel) -> None:
        self.sink._subscribed(channel.topic)
