"""The client's end of the Foxglove WebSocket protocol, on the standard library alone:
the RFC 6455 opening handshake and a client's (masked) frames. What the tests and the
benchmarks that play an audience of ``foxglove_server`` share (tests/support/foxglove_ws.py
decodes every message; benchmarks/bench_foxglove_clients.py drains a hundred sockets in
bulk); the node itself never connects to a server.

The handshake offers both subprotocol names, as Foxglove's app does: ``foxglove.sdk.v1``
(the only one foxglove-sdk 0.30.3's server accepts: it refuses a handshake that offers
``foxglove.websocket.v1`` alone, measured) and the older ``foxglove.websocket.v1``.
"""
from __future__ import annotations

import base64
import hashlib
import os
import socket
import struct

SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
_GUID = '258EAFA5-E914-47DA-95CA-C5AB0DC85B11'  # RFC 6455 section 1.3


def connect(host: str, port: int, timeout: float = 10.0) -> tuple[socket.socket, str | None,
                                                                   bytes]:
    """(socket, the subprotocol the server chose, the bytes it sent after its answer) of
    a WebSocket opened on ``host:port``; ConnectionError if the server closes, refuses
    the upgrade or answers with the wrong Sec-WebSocket-Accept. The bytes after the
    answer are the start of the first frames (the server's serverInfo may come in the
    same segment): the caller reads them before the socket."""
    sock = socket.create_connection((host, port), timeout=timeout)
    try:
        key = base64.b64encode(os.urandom(16)).decode()
        sock.sendall((f'GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n'
                      f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                      'Sec-WebSocket-Version: 13\r\n'
                      f'Sec-WebSocket-Protocol: {", ".join(SUBPROTOCOLS)}\r\n\r\n').encode())
        buf = b''
        while b'\r\n\r\n' not in buf:
            chunk = sock.recv(4096)
            if not chunk:
                raise ConnectionError('closed during the handshake')
            buf += chunk
        head, _, rest = buf.partition(b'\r\n\r\n')
        lines = head.decode('latin-1').split('\r\n')
        if ' 101 ' not in lines[0] + ' ':
            raise ConnectionError(f'handshake refused: {lines[0]}')
        fields = {k.strip().lower(): v.strip() for k, _, v in
                  (ln.partition(':') for ln in lines[1:] if ln)}
        accept = base64.b64encode(hashlib.sha1((key + _GUID).encode()).digest()).decode()
        if fields.get('sec-websocket-accept') != accept:
            raise ConnectionError('bad Sec-WebSocket-Accept')
    except BaseException:
        sock.close()
        raise
    return sock, fields.get('sec-websocket-protocol'), rest


def client_frame(opcode: int, data: bytes) -> bytes:
    """One final frame as a client sends it (RFC 6455 5.2: masked, the length in 7, 16 or
    64 bits): opcode 1 text (the protocol's JSON), 2 binary, 8 close, 10 pong."""
    mask = os.urandom(4)
    n = len(data)
    head = bytes([0x80 | opcode])
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 65536:
        head += bytes([0x80 | 126]) + struct.pack('>H', n)
    else:
        head += bytes([0x80 | 127]) + struct.pack('>Q', n)
    return head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data))
