"""The peers of tests/test_peer_flood.py, each a process of its own (another participant
whose messages go through the transport, as a real peer's do):

    python tests/support/flood_peer.py hostile SERVICE BYTES BURST
    python tests/support/flood_peer.py wind N RATE [go]
    python tests/support/flood_peer.py raw TOPIC BYTES       (benchmarks/bench_peer_flood)
    python tests/support/flood_peer.py reader TOPIC

``hostile``: waits for the node's ``SERVICE`` (rcl_interfaces/ListParameters: what any
peer may call, with an unbounded prefix list) and sends requests (its queue 1000 deep:
every one goes out) of ``BYTES`` (one prefix
that long) without waiting for answers: ``BURST`` of them at once, printing ``burst N``,
then as fast as it can until its stdin closes; prints ``sent N``.
``wind``: waits for a subscriber of wind/speed (then, with ``go``, for a line on its
stdin: the subscriber's side has matched it too, which the parent sees; without, 2 s:
a best-effort reader that has not matched the writer yet misses its first messages),
sends ``N`` winds (std_msgs/Float64
10 + k / 100 m/s, k = 0..N-1, the default QoS: reliable, depth 10, what `ros2 topic pub`
offers) at ``RATE`` Hz, prints ``sent N``, and stays until its stdin closes (an exiting
writer would take its last samples with it).
``raw``: raw CDR of ``BYTES`` (a std_msgs/UInt8MultiArray's) on ``TOPIC`` as fast as it
can, printing ``flooding`` first, until its stdin closes; prints ``sent N``.
``reader``: takes ``TOPIC`` (UInt8MultiArray, raw) until its stdin closes.
"""
from __future__ import annotations

import selectors
import sys
import time


def _stdin_closed(timeout: float) -> bool:
    sel = selectors.DefaultSelector()
    sel.register(sys.stdin, selectors.EVENT_READ)
    return bool(sel.select(timeout)) and not sys.stdin.readline()


def hostile(service: str, size: int, burst: int) -> None:
    import rclpy
    from rcl_interfaces.srv import ListParameters
    from rclpy.qos import qos_profile_parameters

    rclpy.init()
    node = rclpy.create_node('hostile_flood')
    # 1000 requests kept until sent (a default client keeps 10: a burst would shrink)
    client = node.create_client(ListParameters, service, qos_profile=qos_profile_parameters)
    if not client.wait_for_service(timeout_sec=120):
        raise SystemExit(f'{service} never appeared')
    request = ListParameters.Request(prefixes=['x' * size])
    sent = 0
    for _ in range(burst):
        client.call_async(request)
        sent += 1
    print(f'burst {sent}', flush=True)
    while not _stdin_closed(0.0):
        client.call_async(request)
        sent += 1
        rclpy.spin_once(node, timeout_sec=0.0)  # answers, if any, are read and dropped
    print(f'sent {sent}', flush=True)


def wind(n: int, rate: float, go: bool) -> None:
    import rclpy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node('wind_peer')
    pub = node.create_publisher(Float64, 'wind/speed', 10)
    deadline = time.monotonic() + 120
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise SystemExit('no subscriber of wind/speed in 120 s')
        rclpy.spin_once(node, timeout_sec=0.1)
    print('matched', flush=True)
    if go:
        sys.stdin.readline()
    else:
        time.sleep(2.0)
    for k in range(n):
        pub.publish(Float64(data=10.0 + k / 100))
        time.sleep(1.0 / rate)
    print(f'sent {n}', flush=True)
    while not _stdin_closed(1.0):
        pass


def raw(topic: str, size: int) -> None:
    import os

    import rclpy
    from std_msgs.msg import UInt8MultiArray

    rclpy.init()
    node = rclpy.create_node('hostile_raw')
    pub = node.create_publisher(UInt8MultiArray, topic, 10)
    cdr = (b'\x00\x01\x00\x00' + bytes(8) + (size - 16).to_bytes(4, 'little')
           + os.urandom(size - 16))
    print('flooding', flush=True)
    sent = 0
    while not _stdin_closed(0.0):
        pub.publish(cdr)
        sent += 1
    print(f'sent {sent}', flush=True)


def reader(topic: str) -> None:
    import rclpy
    from std_msgs.msg import UInt8MultiArray

    rclpy.init()
    node = rclpy.create_node('flood_reader')
    node.create_subscription(UInt8MultiArray, topic, lambda _: None, 10, raw=True)
    while not _stdin_closed(0.0):
        rclpy.spin_once(node, timeout_sec=0.1)


if __name__ == '__main__':
    kind, *args = sys.argv[1:]
    if kind == 'hostile':
        hostile(args[0], int(args[1]), int(args[2]))
    elif kind == 'raw':
        raw(args[0], int(args[1]))
    elif kind == 'reader':
        reader(args[0])
    else:
        wind(int(args[0]), float(args[1]), args[2:] == ['go'])
