"""Hostile audiences for ``FoxgloveSink.close``, each run as a process of its own by
tests/test_foxglove_load.py (``python tests/support/foxglove_close.py CASE``): a deadlock
in the SDK holds the GIL, so only a parent process can time it out. Prints one JSON line
(``close`` returned: its result, the time it took, the sink's counters) and exits 0.

- ``silent``: three clients subscribe to a channel of 60 kB messages and never read
  again while 3000 are written (their sockets and queues full), then the sink closes.
  The SDK's ``stop`` waits for each client to take its Close frame: without a deadline
  that was forever.
- ``storm``: a client sends one frame of 200 000 subscriptions to a channel it was never
  advertised, and the sink closes while the server works through them. The SDK logs an
  error for each while it holds that client's channel map, and logging needs the GIL,
  which ``Channel.close`` holds while it waits for that map: with the SDK's logging on,
  a deadlock.
"""
from __future__ import annotations

import json
import struct
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for support.*

TOPIC, TYPE = '/big', 'std_msgs/msg/String'


def _string_cdr(n: int) -> bytes:
    """A std_msgs/String of ``n`` bytes as CDR (little-endian encapsulation)."""
    return b'\x00\x01\x00\x00' + struct.pack('<I', n + 1) + b'x' * n + b'\x00'


def _connect(fox, topic: str | None = TOPIC):
    from support.foxglove_ws import FoxgloveClient

    c = FoxgloveClient('127.0.0.1', fox.port)
    if not c.wait_for(lambda: TOPIC in c.by_topic, 30):
        raise SystemExit(f'the server advertised {sorted(c.by_topic)}, not {TOPIC}')
    if topic is not None:
        c.subscribe(topic)
    return c


def silent(fox) -> list:
    cdr = _string_cdr(60_000)
    fox.write(TOPIC, TYPE, cdr, 1)
    clients = [_connect(fox) for _ in range(3)]
    end = time.monotonic() + 30
    while fox.subscriptions < 3 and time.monotonic() < end:
        time.sleep(0.01)
    if fox.subscriptions < 3:
        raise SystemExit(f'{fox.subscriptions} subscriptions of 3')
    for c in clients:
        c.stop_reading()
    for i in range(3000):
        fox.write(TOPIC, TYPE, cdr, i + 2)
    return clients  # kept open, unread, until the process ends


def storm(fox) -> list:
    cdr = _string_cdr(8)
    fox.write(TOPIC, TYPE, cdr, 1)
    c = _connect(fox, None)
    unknown = max(c.channels) + 1_000_000
    c._send(1, json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': i + 1, 'channelId': unknown} for i in range(200_000)]}).encode())
    # the server reads the frame and starts on it meanwhile (each error logged took the
    # GIL and about 0.1 ms: 20 s of them), and the sink goes on writing
    end = time.monotonic() + 1.0
    i = 0
    while time.monotonic() < end:
        i += 1
        fox.write(TOPIC, TYPE, cdr, i + 1)
        time.sleep(0.01)
    return [c]


def main(case: str) -> int:
    from bridge_sim.ros.foxglove_server import FoxgloveSink

    fox = FoxgloveSink(port=0)
    clients = {'silent': silent, 'storm': storm}[case](fox)  # held open until the end
    t0 = time.monotonic()
    closed = fox.close(deadline_s=2.0)
    print(json.dumps({'closed': closed, 'close_s': time.monotonic() - t0,
                      'stop_overruns': fox.stop_overruns, 'messages': fox.messages,
                      'clients': len(clients)}),
          flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
