"""The Foxglove audience never sets the simulation's pace (issue 31.9): each client has a
bounded queue of its own, a numerous audience is thinned, and whatever the clients do
the server's close returns. Real node, real WebSocket clients on 127.0.0.1; no timing
assertion: ticks and messages are counted, memory is compared with what an unbounded
queue would hold, and a hang is a deadline missed (the failing case in a process of its
own: a deadlock there holds the GIL, so nothing in the process could time it out)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from support.ros import bridge_node, spin_until


def _rss_mb() -> float:
    with open(f'/proc/{os.getpid()}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    raise AssertionError('no VmRSS')


@pytest.mark.ros
def test_clients_that_never_read_neither_grow_memory_nor_stop_the_ticks(ros_context):
    """20 clients subscribe to every channel and never read a byte again; one more reads.
    While the node writes 40 000 more messages to the sink (about 20 MB to each client:
    held for them, 400 MB), the node's memory grows by less than what the bounded queues
    can hold (20 x CLIENT_BACKLOG x the largest message, plus 30 MB of slack), the ticks
    go on (counted), the reading client keeps receiving, and when the silent ones leave
    their subscriptions go and the node goes on."""
    from bridge_sim.ros.foxglove_server import CLIENT_BACKLOG, FoxgloveSink
    from support.foxglove_ws import FoxgloveClient

    node, ex = bridge_node(ros_context, sensors=True, real_time_factor=10.0,
                           initial_wind_speed=30.0)
    fox = FoxgloveSink(port=0)
    node.add_tap(fox)
    silent, reader = [], None
    try:
        assert spin_until(ex, lambda: fox.messages > 200, timeout=60)
        for _ in range(20):
            c = FoxgloveClient('127.0.0.1', fox.port)
            assert spin_until(ex, lambda c=c: len(c.by_topic) >= 10, timeout=30), c.by_topic
            for topic in list(c.by_topic):
                c.subscribe(topic)
            silent.append(c)
        reader = FoxgloveClient('127.0.0.1', fox.port)
        assert spin_until(ex, lambda: len(reader.by_topic) >= 10, timeout=30)
        imu = next(t for t in reader.by_topic if t.endswith('/imu'))
        sub = reader.subscribe(imu)
        n_topics = len(silent[0].by_topic)
        assert spin_until(ex, lambda: fox.subscriptions == 20 * n_topics + 1, timeout=30), \
            fox.subscriptions
        for c in silent:
            c.stop_reading()
        # fill what the kernel and the queues hold, then measure
        start = fox.messages
        assert spin_until(ex, lambda: fox.messages > start + 10_000, timeout=300)
        rss0, ticks0, got0, msgs0 = _rss_mb(), node.loop.ticks, len(reader.messages), \
            fox.messages
        largest = 0
        while fox.messages < msgs0 + 40_000:
            assert spin_until(ex, lambda m=fox.messages: fox.messages > m + 1000,
                              timeout=300), 'the node stopped writing'
            largest = max(largest, _rss_mb() - rss0)
        ticks = node.loop.ticks - ticks0
        got = sum(1 for s, _, _ in list(reader.messages)[got0:] if s == sub)
        # the largest message a client holds: deck/markers, under 16 kB at N = 128
        bound = 20 * CLIENT_BACKLOG * 16e3 / 1e6 + 30
        assert largest < bound, (largest, bound)
        assert ticks > 100, ticks  # 40 000 messages are >= 300 ticks at 3 sensors
        assert got > 100, got  # the reading client is still served
        for c in silent:
            c.close()
        silent = []
        assert spin_until(ex, lambda: fox.subscriptions == 1, timeout=60), fox.subscriptions
        ticks1 = node.loop.ticks
        assert spin_until(ex, lambda: node.loop.ticks > ticks1 + 50, timeout=60)
    finally:
        for c in silent + ([reader] if reader else []):
            c.close()
        node.close()


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class _Sink:
    fanout_per_s = 1000.0
    fanout_bytes_per_s = 1e12


def test_thinning_is_even_and_spares_the_slow_topics():
    """Over the budget every topic offered faster than THIN_FLOOR_HZ passes the same
    share, evenly spread; a slow topic passes whole. 10 clients x (800 + 4) messages a
    second against 1000 client-messages a second: k = 8.04, so the fast topic passes
    one message in 8.04 (12.4 %, to within one message of a window) and the 4 Hz one all."""
    from bridge_sim.ros.foxglove_server import WINDOW_S, _Thinning

    clock = _Clock()
    thin = _Thinning(_Sink(), clock=clock)
    passed = {'fast': [], 'slow': []}
    for window in range(6):
        for i in range(400):  # 800 Hz over a window of 0.5 s
            clock.t = window * WINDOW_S + i * WINDOW_S / 400
            passed['fast'].append(thin.admit('fast', 10, 300))
            if i % 200 == 0:  # 4 Hz
                passed['slow'].append(thin.admit('slow', 10, 300))
    assert thin.k == pytest.approx(10 * 804 / 1000, rel=1e-3)
    late = passed['fast'][800:]  # after the first window and the one measured
    assert abs(sum(late) - len(late) / thin.k) <= 4, (sum(late), len(late) / thin.k)
    at = [i for i, p in enumerate(late) if p]
    gaps = [b - a for a, b in zip(at, at[1:])]
    assert set(gaps) <= {8, 9}, set(gaps)  # evenly: one in 8 or 9
    assert all(passed['slow'])


_CLOSE_CASES = Path(__file__).parent / 'support' / 'foxglove_close.py'


@pytest.mark.slow
@pytest.mark.parametrize('case', ['silent', 'storm'])
def test_close_returns_whatever_the_clients_do(case):
    """``FoxgloveSink.close`` returns, and its process exits, with real hostile clients
    still connected (tests/support/foxglove_close.py, one process per case): three that
    subscribed to 60 kB messages and never read again (the SDK's stop waited forever
    for them to take a Close frame), or one whose 200 000 subscriptions to a channel it
    was never advertised the server is still working through (the SDK logged each under
    a lock that Channel.close waits for, holding the GIL the log needed: a deadlock, 3 of
    3 runs before). A close that gives up waiting says so in one line and counts it. The
    120 s are a deadline against a hang, not a speed: close itself gives up after 2 s."""
    try:
        out = subprocess.run([sys.executable, str(_CLOSE_CASES), case], capture_output=True,
                             text=True, timeout=120, cwd=Path(__file__).parents[1])
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f'{case}: close or the exit after it hung for 120 s; stderr: '
                    f'{(exc.stderr or b"")[-2000:]!r}')
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res['clients'] >= 1 and res['messages'] > 1, res
    if res['closed']:
        assert res['stop_overruns'] == 0, res
    else:
        assert res['stop_overruns'] == 1, res
        assert out.stderr.count('foxglove: warning: the server did not stop within 2 s') \
            == 1, out.stderr[-3000:]
    assert 'Traceback' not in out.stderr, out.stderr[-3000:]


def test_the_sdk_never_needs_the_gil_to_log():
    """The pinned foxglove-sdk has the switch that turns its Rust side's logging off
    (``disable_logging``): without it a record logged by a server thread under an SDK
    lock waits for the GIL (see test_close_returns_whatever_the_clients_do[storm])."""
    from bridge_sim.ros.foxglove_server import quiet_sdk_log

    assert quiet_sdk_log(), ('this foxglove-sdk has no _foxglove_py.disable_logging: '
                             'its server threads may need the GIL while holding its locks')


def _float64_cdr(x: float) -> bytes:
    import struct

    return b'\x00\x01\x00\x00' + struct.pack('<d', x)


def _client(fox):
    """A real client that has been advertised /wind/speed and subscribed to it, or None
    when the server cut it during its handshake (refused)."""
    from support.foxglove_ws import FoxgloveClient

    try:
        c = FoxgloveClient('127.0.0.1', fox.port)
    except (ConnectionError, OSError):
        return None
    if c.wait_for(lambda: '/wind/speed' in c.by_topic or not c.connected, 30) and \
            c.connected:
        try:
            c.subscribe('/wind/speed')
        except OSError:
            pass
    return c


def _served(fox, clients, value: float) -> bool:
    """Write ``value`` until every client in ``clients`` has received it."""
    from support.foxglove_ws import FoxgloveClient

    cdr = _float64_cdr(value)

    def got_it(c: FoxgloveClient) -> bool:
        return any(data == cdr for _, _, data in list(c.messages))

    return clients[0].wait_for(lambda: fox.write('/wind/speed', 'std_msgs/msg/Float64',
                                                 cdr, 1) or all(map(got_it, clients)), 30)


def test_clients_beyond_the_cap_are_refused_and_the_others_served(capfd):
    """max_clients=3 (the default is MAX_CLIENTS): three real clients connect and
    subscribe and are served; two more are cut by the server (their connection closes),
    counted in ``refused``, and reported in warning lines whose counts add up to it;
    the three go on being served; when one of them leaves, a new client is admitted in
    its place and served. (Each wait is a deadline against a hang, not a speed.)"""
    from bridge_sim.ros.foxglove_server import FoxgloveSink

    fox = FoxgloveSink(port=0, max_clients=3)
    fox.write('/wind/speed', 'std_msgs/msg/Float64', _float64_cdr(1.0), 1)
    clients = []
    try:
        for _ in range(3):
            c = _client(fox)
            assert c is not None and c.connected
            clients.append(c)
            assert c.wait_for(lambda: fox.clients == len(clients), 30), fox.clients
        assert _served(fox, clients, 2.0), 'the three admitted clients are not served'
        extra = [_client(fox) for _ in range(2)]
        clients += [c for c in extra if c is not None]
        assert clients[0].wait_for(lambda: fox.refused == 2, 30), fox.refused
        assert all(c is None or c.wait_for(lambda c=c: not c.connected, 30)
                   for c in extra), 'a refused client is still connected'
        assert fox.clients == 3
        first = clients[:3]
        assert all(c.connected for c in first)
        assert _served(fox, first, 3.0), 'the admitted clients lost service'
        first[0].close()
        assert first[0].wait_for(lambda: fox.clients == 2, 30), fox.clients
        late = _client(fox)
        assert late is not None
        clients.append(late)
        assert late.wait_for(lambda: fox.clients == 3, 30), fox.clients
        assert _served(fox, first[1:] + [late], 4.0), 'the client admitted late is not served'
        assert late.connected and fox.refused == 2
    finally:
        for c in clients:
            c.close()
        fox.close()
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if 'client(s) refused' in ln]
    assert lines, err[-2000:]
    assert sum(int(ln.split('warning: ')[1].split()[0]) for ln in lines) == 2, lines
    assert all(ln.startswith('foxglove: warning: ') and 'at most 3 are served' in ln
               for ln in lines), lines


@pytest.mark.parametrize('argv', [['run', '--foxglove', '--foxglove-clients', '0'],
                                  ['replay', 'missing.mcap', '--foxglove',
                                   '--foxglove-clients', '100001']])
def test_the_cap_is_checked_before_any_work(argv, capsys, tmp_path, monkeypatch):
    """A cap out of 1..100000 is one line and exit 2 before any work: before the node or
    ROS starts (run), before the recording is even opened (replay)."""
    from bridge_sim.cli.main import main
    from bridge_sim.ros.foxglove_server import FoxgloveError, FoxgloveSink

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'--foxglove-clients {argv[-1]} must be 1..100000' in err[0], err
    with pytest.raises(FoxgloveError, match=r'--foxglove-clients 0 must be 1\.\.100000'):
        FoxgloveSink(port=0, max_clients=0)
