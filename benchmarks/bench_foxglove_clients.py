"""Benchmark the node's pace and memory under a Foxglove audience (issue 31.9).

    ./run.sh python benchmarks/bench_foxglove_clients.py [--seconds 8] [--factor 10]
                                     [--caps default 128] [--baseline DIR] [--node-only]

First the sink alone in this process (see ``tick_costs``). Then, for each of ``--caps``
(the node's ``--foxglove-clients``; ``default``: none given, so 64), one
`bridge-sim run --foxglove` (sensors on, real_time_factor --factor) as its own process,
and real WebSocket clients on 127.0.0.1 from another process (the Foxglove protocol:
RFC 6455 handshake, ``subscribe`` to every advertised channel), in steps (``PLAN``): 0
clients, 10 reading clients, 100 clients asked (half of them never read a byte after
subscribing: slow clients whose socket buffers fill; the two kinds interleaved, so a cap
cuts both alike), all gone, 100 again, all gone (twice, the last long after). At each
step it prints the real-time factor the node reports in /diagnostics ('sim_time [s]'
over wall time), the node's RSS at the step's end and its CPU (utime + stime from /proc,
as a share of one core), the clients served (the others were cut by the cap) and the
machine's load; and the clients the node refused (its warning lines). The ratio is each
step's factor against the 0-client factor of the same node in the same run. With
``--baseline DIR`` (another checkout with its own .venv, e.g. main before the bounded
queues) the same steps run on that version's node too (cap 1000, if it has one).

Reading clients drain their sockets in bulk without decoding (so their own CPU stays
small); bytes received are counted to show that they are served.
"""
from __future__ import annotations

import argparse
import json
import os
import selectors
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

from common import cpu_model, cpu_seconds, rss_mb, stop  # noqa: E402

from bridge_sim.ros.foxglove_client import client_frame, connect  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


# --- the clients (run in their own process: `--clients-worker PORT N_READ N_STILL`) ------
class Client:
    """One Foxglove WebSocket connection: handshake, the advertised channels, a subscribe
    to all of them; then either drained in bulk (``reading``) or never read again. A
    client the server cuts (beyond its cap) is ``refused``."""

    def __init__(self, port: int, reading: bool):
        self.reading = reading
        self.refused = False
        self.received = 0
        try:
            self.sock, _, self.buf = connect('127.0.0.1', port, timeout=30)
        except OSError:  # ConnectionError included: cut during the handshake
            self.sock, self.refused = None, True

    def _frame(self):
        while True:
            if len(self.buf) >= 2:
                n, at = self.buf[1] & 0x7F, 2
                if n == 126 and len(self.buf) >= 4:
                    n, at = struct.unpack_from('>H', self.buf, 2)[0], 4
                elif n == 127 and len(self.buf) >= 10:
                    n, at = struct.unpack_from('>Q', self.buf, 2)[0], 10
                if n < 126 or at > 2:
                    if len(self.buf) >= at + n:
                        op, data = self.buf[0] & 0x0F, self.buf[at:at + n]
                        self.buf = self.buf[at + n:]
                        return op, data
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise ConnectionError('closed')
            self.buf += chunk

    def subscribe_all(self) -> int:
        """Subscribe to every channel advertised so far (the caller waited for them: the
        server advertises its channels as soon as the handshake is done); 0 when the
        server has cut this client (refused)."""
        if self.sock is None:
            return 0
        channels = {}
        self.sock.settimeout(0.05)  # what was sent is in the socket already
        try:
            while True:
                try:
                    op, data = self._frame()
                except TimeoutError:
                    break
                if op == 1:
                    msg = json.loads(data)
                    if msg.get('op') == 'advertise':
                        channels.update({c['id']: c['topic'] for c in msg['channels']})
                elif op == 8:
                    raise ConnectionError('closed')
            subs = [{'id': i + 1, 'channelId': cid}
                    for i, cid in enumerate(sorted(channels))]
            self.sock.sendall(client_frame(1, json.dumps(
                {'op': 'subscribe', 'subscriptions': subs}).encode()))
        except OSError:
            self.refused = True
            self.sock.close()
            self.sock = None
            return 0
        self.sock.setblocking(False)
        return len(subs)

    def drain(self) -> bool:
        try:
            while True:
                chunk = self.sock.recv(1 << 20)
                if not chunk:
                    self.refused = self.refused or self.received == 0
                    return False
                self.received += len(chunk)
        except BlockingIOError:
            return True
        except OSError:
            return False


def clients_worker(port: int, n_read: int, n_still: int) -> int:
    """Connect the clients (reading and silent ones interleaved, so a cap refuses both
    kinds alike), wait for the advertisements, subscribe each to all; print 'ready
    CHANNELS SERVED', serve until stdin closes, then print the bytes read and the
    reading clients the server cut."""
    n = n_read + n_still
    reading = [round((i + 1) * n_read / n) > round(i * n_read / n) for i in range(n)]
    clients = [Client(port, reading=r) for r in reading]
    time.sleep(2.0)  # the advertisements arrive, the server's cap cuts the surplus
    channels = [c.subscribe_all() for c in clients]
    served = [ch for ch in channels if ch]
    print(f'ready {min(served, default=0)} {len(served)}', flush=True)
    sel = selectors.DefaultSelector()
    for c in clients:
        if c.reading and c.sock is not None:
            sel.register(c.sock, selectors.EVENT_READ, c)
    sel.register(sys.stdin, selectors.EVENT_READ, None)
    while True:
        for key, _ in sel.select(timeout=1.0):
            if key.data is None:
                if not sys.stdin.readline():
                    cut = sum(1 for c in clients if c.reading and c.refused)
                    print(f'received {sum(c.received for c in clients)} {cut}', flush=True)
                    for c in clients:
                        if c.sock is not None:
                            c.sock.close()
                    return 0
            elif not key.data.drain():
                sel.unregister(key.fileobj)


class Audience:
    def __init__(self, port: int, n_read: int, n_still: int):
        self.proc = subprocess.Popen(
            [sys.executable, __file__, '--clients-worker', str(port), str(n_read),
             str(n_still)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline().split()
        if not line or line[0] != 'ready':
            raise RuntimeError(f'the clients did not connect ({line})')
        self.channels, self.served = int(line[1]), int(line[2])
        self.pid = self.proc.pid

    def close(self) -> int:
        """The bytes the reading clients got."""
        self.proc.stdin.close()
        out = self.proc.stdout.read().split()
        self.proc.wait(timeout=30)
        return int(out[1]) if len(out) > 1 else 0


# --- the sink alone, in this process ---------------------------------------------------------
#: one 20 ms tick of the node at real_time_factor 10 with three sensors (measured from a
#: client: 815 Imu messages a second per sensor, 17 a second per deck topic): (topic,
#: type, bytes, messages per tick)
TICK = ([(f'/sensors/s{i}/imu', 'sensor_msgs/msg/Imu', 340, 16) for i in range(3)]
        + [(f'/deck/t{i}', 'std_msgs/msg/Float64MultiArray', 1100, 1) for i in range(8)]
        + [('/deck/markers', 'visualization_msgs/msg/MarkerArray', 8000, 1)])


def tick_cost(n_read: int, n_still: int, seconds: float, thinning: bool) -> dict:
    """Feed a FoxgloveSink the node's stream at 50 ticks a second on this thread, with an
    audience in another process: the thread CPU the writes take per wall second, the
    ticks kept (of 50 a second: a tick that overruns delays the next), and the share of
    messages thinned away."""
    from bridge_sim.ros import foxglove_server as fs

    kw = {} if thinning else {'fanout_per_s': 1e12, 'fanout_bytes_per_s': 1e18}
    kw['max_clients'] = 1000  # the whole audience served: this measures the fan-out
    share, fs.TICK_SHARE = fs.TICK_SHARE, fs.TICK_SHARE if thinning else 1e9
    sink = fs.FoxgloveSink(port=0, **kw)
    payload = {size: bytes(size) for _, _, size, _ in TICK}
    try:
        for topic, typ, size, _ in TICK:
            sink.write(topic, typ, payload[size], 1)
        aud = Audience(sink.port, n_read, n_still) if n_read + n_still else None
        try:
            period, ticks, busy = 0.02, 0, 0.0
            t0 = time.monotonic()
            nxt = t0
            while time.monotonic() - t0 < seconds:
                c0 = time.thread_time()
                for topic, typ, size, n in TICK:
                    for _ in range(n):
                        sink.write(topic, typ, payload[size], time.time_ns())
                busy += time.thread_time() - c0
                ticks += 1
                nxt += period
                time.sleep(max(0.0, nxt - time.monotonic()))
            wall = time.monotonic() - t0
        finally:
            got = aud.close() if aud is not None else None
        return {'busy': 100 * busy / wall, 'ticks': ticks / wall,
                'thinned': 100 * sink.dropped / max(sink.messages, 1), 'read': got}
    finally:
        sink.close()
        fs.TICK_SHARE = share


def tick_costs(seconds: float) -> None:
    print("\nthe sink alone (this process): the node's stream at factor 10, 50 ticks/s; "
          "busy: the writes' thread CPU, % of the wall time; ticks: kept per second (50 "
          'asked); thinned: messages not handed to the server')
    print(f'  {"audience":34s} {"thinning":>8s} {"busy %":>7s} {"ticks/s":>7s} '
          f'{"thinned":>7s} {"read":>9s} {"load":>5s}')
    for n_read, n_still in ((0, 0), (10, 0), (50, 50)):
        for thinning in (False, True):
            r = tick_cost(n_read, n_still, seconds, thinning)
            read = '' if r['read'] is None else f'{r["read"] / 1e6:6.1f} MB'
            print(f'  {n_read + n_still:3d} clients ({n_still:2d} never read)'
                  f'{"":10s} {"on" if thinning else "off":>8s} {r["busy"]:7.1f} '
                  f'{r["ticks"]:7.1f} {r["thinned"]:6.0f}% {read:>9s} '
                  f'{os.getloadavg()[0]:5.1f}', flush=True)


# --- the node ------------------------------------------------------------------------------
def start_node(port: int, factor: float, prefix: Path | None, cap: int | None,
               log) -> subprocess.Popen:
    """``bridge-sim run --foxglove`` of the checkout at ``prefix`` (this one: None),
    serving at most ``cap`` clients (None: its default; a baseline from before the cap
    has none); its stderr to ``log`` (the refusals are counted from it)."""
    exe = (prefix or Path(sys.prefix)) / 'bin' / 'bridge-sim'
    args = [str(exe), 'run', '--foxglove', '--foxglove-port', str(port), '--ros-args',
            '-p', f'real_time_factor:={factor}', '-p', 'sensors:=true',
            '-p', 'initial_wind_speed:=30.0']
    if cap is not None and '--foxglove-clients' in subprocess.run(
            [str(exe), 'run', '--help'], text=True, capture_output=True).stdout:
        args[5:5] = ['--foxglove-clients', str(cap)]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=log)


def refused_in(log_path: Path) -> int:
    """The clients the node refused, from its last warning line ('N refused in all')."""
    import re

    found = re.findall(r'\((\d+) refused in all', log_path.read_text(errors='replace'))
    return int(found[-1]) if found else 0
class Listener:
    """/diagnostics in this process: the node's own achieved factor."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from msgs_adapter.ros_msgs import diagnostics_values

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('bench_foxglove_clients', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.seen: list[tuple[float, dict]] = []
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.seen.extend((time.monotonic(), v) for k, v in
                                       diagnostics_values(m).items() if 'bridge' in k), 10)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)

    def since(self, t0: float) -> tuple[float, float, float]:
        """(factor: bridge seconds per wall second between the first and last status
        since t0, bridge seconds simulated, median tick time [ms])."""
        got = [(t, float(v['sim_time [s]']), float(v.get('tick_time [ms]', 'nan')))
               for t, v in self.seen if t >= t0 and 'sim_time [s]' in v]
        if len(got) < 2:
            return float('nan'), float('nan'), float('nan')
        ticks = sorted(g[2] for g in got)
        sim = got[-1][1] - got[0][1]
        return sim / (got[-1][0] - got[0][0]), sim, ticks[len(ticks) // 2]

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def step(lis: Listener, pid: int, seconds: float, settle: float = 3.0,
         audience: int | None = None) -> dict:
    lis.spin(settle)
    t0, c0 = time.monotonic(), cpu_seconds(pid)
    a0 = cpu_seconds(audience) if audience else 0.0
    lis.spin(seconds)
    wall = time.monotonic() - t0
    cpu = cpu_seconds(pid) - c0
    factor, sim, tick = lis.since(t0)
    return {'factor': factor, 'rss': rss_mb(pid), 'cpu': 100 * cpu / wall,
            'cost': 1e3 * cpu / wall / factor if factor > 0 else float('nan'),
            'tick': tick, 'load': os.getloadavg()[0],
            'audience': 100 * (cpu_seconds(audience) - a0) / wall if audience else 0.0}


#: the node's steps after 0 clients: ('aud', reading, never reading) connects that audience
#: for a step, ('gone', settle seconds) measures without one; the second round of 100
#: tells memory kept once (the heap's high-water mark) from memory that grows each time
PLAN = (('aud', 10, 0), ('aud', 50, 50), ('gone', 5.0), ('aud', 50, 50), ('gone', 5.0),
        ('gone', 15.0))


def run_version(label: str, prefix: Path | None, factor: float, seconds: float,
                cap: int | None = None, plan=PLAN) -> list:
    """One node: 0 clients, then the steps of ``plan`` (an audience, or none for a while
    after one left); prints the table and returns its rows."""
    import tempfile

    port = free_port()
    lis = Listener()
    log = tempfile.NamedTemporaryFile('w+', prefix='bench_foxglove_', suffix='.log')
    node = start_node(port, factor, prefix, cap, log)
    rows = []
    try:
        lis.spin(0.0)
        deadline = time.monotonic() + 120
        while not lis.seen and time.monotonic() < deadline:  # the node is up
            lis.spin(0.5)
        if not lis.seen:
            raise RuntimeError(f'{label}: the node published no /diagnostics in 120 s')
        rows.append(('0 clients', step(lis, node.pid, seconds, settle=5.0), None))
        left = time.monotonic()
        for what in plan:
            if what[0] == 'gone':  # RSS taken at the step's end
                r = step(lis, node.pid, seconds, settle=what[1])
                rows.append((f'all gone ({time.monotonic() - left:.0f} s after they left)',
                             r, None))
                continue
            _, n_read, n_still = what
            aud = Audience(port, n_read, n_still)
            try:
                r = step(lis, node.pid, seconds, audience=aud.pid)
            finally:
                got = aud.close()
                left = time.monotonic()
            rows.append((f'{n_read + n_still} clients ({n_still} never read), '
                         f'{aud.served} served', r, got))
    finally:
        stop(node)
        lis.close()
        log.flush()
        refused = refused_in(Path(log.name))
        log.close()
    base = rows[0][1]['factor']
    cap_s = 'its default cap' if cap is None else f'--foxglove-clients {cap}'
    print(f'\n{label}: real_time_factor {factor:g} asked, {cap_s}; the node refused '
          f'{refused} client(s) in all', flush=True)
    print('  factor: bridge s per wall s; ratio: to 0 clients; CPU: the node, % of one '
          'core; ms/s: node CPU per simulated second; tick: median tick time; clients: '
          'their process, % of one core; read: bytes the reading clients got')
    print(f'  {"step":46s} {"factor":>6s} {"ratio":>5s} {"RSS MB":>6s} {"CPU %":>5s} '
          f'{"ms/s":>5s} {"tick":>5s} {"load":>5s} {"clients":>7s} {"read":>8s}')
    for name, r, got in rows:
        served = '' if got is None else f'{got / 1e6:6.1f} MB'
        print(f'  {name:46s} {r["factor"]:6.2f} {r["factor"] / base:5.2f} '
              f'{r["rss"]:6.0f} {r["cpu"]:5.0f} {r["cost"]:5.0f} {r["tick"]:5.1f} '
              f'{r["load"]:5.1f} {r["audience"]:6.0f}% {served:>8s}', flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=8.0, help='measured seconds per step')
    ap.add_argument('--factor', type=float, default=10.0, help='real_time_factor asked')
    ap.add_argument('--baseline', type=Path, metavar='DIR',
                    help='another checkout with its own .venv, measured in the same run')
    ap.add_argument('--sink-only', action='store_true',
                    help="only the in-process section (the sink fed the node's stream)")
    ap.add_argument('--node-only', action='store_true',
                    help='only the node section (bridge-sim run --foxglove)')
    ap.add_argument('--caps', nargs='+', default=['default', '128'], metavar='N',
                    help="the node's --foxglove-clients, one node each ('default': "
                         'none given; default: default 128)')
    ap.add_argument('--clients-worker', nargs=3, type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.clients_worker:
        return clients_worker(*args.clients_worker)
    print(f'{cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} at start',
          flush=True)
    if not args.node_only:
        tick_costs(args.seconds)
    if args.sink_only:
        return 0
    for cap in args.caps:
        run_version('this checkout', None, args.factor, args.seconds,
                    cap=None if cap == 'default' else int(cap))
    if args.baseline is not None:
        run_version(f'baseline {args.baseline}', args.baseline.resolve() / '.venv',
                    args.factor, args.seconds, cap=1000)
    print(f'\nload {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
