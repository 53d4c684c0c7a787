"""A live Foxglove connection without a ROS install: the bridge's topics on a Foxglove
WebSocket server (the ``foxglove-sdk`` package), bound to 127.0.0.1.

``FoxgloveSink.write(topic, type_name, cdr, log_time_ns)`` takes what the in-process
recorder takes: each message's CDR bytes, the same bytes the node published. A topic's
channel is advertised with its ROS 2 schema (``ros2msg``, the text rosbag2 stores:
``msgs_adapter.mcap.schemas.schema_text``) and ``cdr`` encoding, so Foxglove's app
(``ws://127.0.0.1:8765``) decodes them as it decodes a ROS 2 bag; nothing is sent for a
channel no client subscribes to (the SDK's server filters).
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
        try:
            self.server = foxglove.start_server(name=name, host=host, port=int(port),
                                                context=self._context)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise FoxgloveError(f'cannot serve Foxglove on {host}:{port}: {exc} (pick '
                                'another --foxglove-port)') from None
        self.host = host
        self.port = self.server.port
        self._channels: dict = {}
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

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        self._channel(topic, type_name).log(bytes(cdr), log_time=int(log_time_ns))
        self.messages += 1

    def close(self) -> None:
        server, self.server = getattr(self, 'server', None), None
        if server is not None:
            for ch in self._channels.values():
                ch.close()
            server.stop()
