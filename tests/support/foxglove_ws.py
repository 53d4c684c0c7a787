"""A minimal client of the Foxglove WebSocket protocol on the standard library alone, for
tests: the handshake and the client's frames of ``bridge_sim.ros.foxglove_client`` (both
subprotocol names offered, as Foxglove's app does), then the server's ``serverInfo`` and
``advertise``, the client's ``subscribe``, and binary Message Data frames (opcode 0x01:
uint32 subscription id, uint64 log time [ns], payload), decoded with mcap-ros2-support
from the schema text the server advertised (not our code's)."""
from __future__ import annotations

import json
import struct
import threading
import time

from bridge_sim.ros.foxglove_client import SUBPROTOCOLS, client_frame, connect

__all__ = ['SUBPROTOCOLS', 'FoxgloveClient']


class FoxgloveClient:
    def __init__(self, host: str, port: int, timeout: float = 10.0):
        self.sock, self.subprotocol, self._pending = connect(host, port, timeout)
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}  # id -> advertised channel
        self.by_topic: dict[str, dict] = {}
        self.messages: list[tuple[int, int, bytes]] = []  # (subscription, log time, data)
        self._subs: dict[int, int] = {}  # subscription id -> channel id
        self._lock = threading.Lock()
        self._stop = False
        self.sock.settimeout(0.2)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    # --- framing ------------------------------------------------------------------------
    def _recv_exact(self, n: int) -> bytes:
        buf, self._pending = self._pending[:n], self._pending[n:]
        while len(buf) < n:
            try:
                chunk = self.sock.recv(n - len(buf))
            except TimeoutError:
                if self._stop:
                    raise ConnectionError('stopped') from None
                continue
            if not chunk:
                raise ConnectionError('closed')
            buf += chunk
        return buf

    def _frame(self) -> tuple[int, bytes]:
        b0, b1 = self._recv_exact(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack('>H', self._recv_exact(2))[0]
        elif n == 127:
            n = struct.unpack('>Q', self._recv_exact(8))[0]
        mask = self._recv_exact(4) if b1 & 0x80 else None
        data = self._recv_exact(n)
        if mask:
            data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
        return b0 & 0x0F, data  # (fragmented frames are not used by the server here)

    def _send(self, opcode: int, data: bytes) -> None:
        with self._lock:
            self.sock.sendall(client_frame(opcode, data))

    def _run(self) -> None:
        try:
            while not self._stop:
                op, data = self._frame()
                if op == 1:
                    msg = json.loads(data)
                    if msg.get('op') == 'serverInfo':
                        self.server_info = msg
                    elif msg.get('op') == 'advertise':
                        for ch in msg['channels']:
                            self.channels[ch['id']] = ch
                            self.by_topic[ch['topic']] = ch
                elif op == 2 and data and data[0] == 0x01:
                    sub, log_time = struct.unpack_from('<IQ', data, 1)
                    self.messages.append((sub, log_time, data[13:]))
                elif op == 9:
                    self._send(10, data)
                elif op == 8:
                    return
        except (ConnectionError, OSError):
            return

    # --- protocol -----------------------------------------------------------------------
    def wait_for(self, predicate, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.02)
        return bool(predicate())

    def subscribe(self, topic: str) -> int:
        ch = self.by_topic[topic]
        sub = len(self._subs) + 1
        self._subs[sub] = ch['id']
        self._send(1, json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub, 'channelId': ch['id']}]}).encode())
        return sub

    def decoded(self, sub: int) -> list:
        """The messages of subscription ``sub``, decoded from the advertised schema."""
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        ch = self.channels[self._subs[sub]]
        schema = Schema(id=1, name=ch['schemaName'], encoding=ch['schemaEncoding'],
                        data=ch['schema'].encode())
        decode = DecoderFactory().decoder_for(ch['encoding'], schema)
        return [decode(data) for s, _, data in list(self.messages) if s == sub]

    @property
    def connected(self) -> bool:
        """Whether the connection is still open (the reader ends when the server closes
        it, or on stop_reading and close)."""
        return self._thread.is_alive()

    def stop_reading(self) -> None:
        """Never read again, the socket left open: a client whose buffers fill (the
        server sees a slow client that never catches up)."""
        self._stop = True
        self._thread.join(timeout=5)

    def close(self) -> None:
        self._stop = True
        try:
            self._send(8, b'')
        except OSError:
            pass
        self._thread.join(timeout=2)
        self.sock.close()
