"""ROS helpers of the tests: domain ids, spin and wait loops, a bridge node, a listener.

Imported one way only, ``from support.ros import ...`` (tests/ is on sys.path: pytest puts
the test files' directory there), so the domain-id counter exists once per run.
"""
from __future__ import annotations

import itertools
import os
import random
import time

# Domain ids 0-232 are valid. BRIDGE_SIM_TEST_DOMAINS=START:COUNT gives this run a block
# of its own (for runs side by side that must never meet); without it, conftest.py picks
# a random block of 80 once per run (seeded by pid and time) and exports it before xdist
# starts its workers, so they all see the same block. The block is split between the
# workers (PYTEST_XDIST_WORKER gwK of PYTEST_XDIST_WORKER_COUNT): worker K owns the K-th
# slice, so two workers never share a domain. Each test takes the next id of its slice.
DOMAINS_ENV = 'BRIDGE_SIM_TEST_DOMAINS'
# 40 ids a worker on 2 cores: a SIGKILLed process's participant stays discovered until
# its lease runs out (Fast DDS: 20 s), so an id should not come round again sooner
RANDOM_BLOCK = 80


def random_block() -> str:
    """A START:COUNT block of RANDOM_BLOCK ids, for a run given none."""
    start = random.Random(os.getpid() ^ time.time_ns()).randrange(1, 232 - RANDOM_BLOCK)
    return f'{start}:{RANDOM_BLOCK}'


def parse_block(spec: str) -> tuple[int, int]:
    try:
        start, count = (int(v) for v in spec.split(':'))
    except ValueError:
        raise ValueError(f'{DOMAINS_ENV}={spec!r}: expected START:COUNT, e.g. 76:25') from None
    if not (0 <= start and 1 <= count and start + count <= 233):
        raise ValueError(f'{DOMAINS_ENV}={spec!r}: need START:COUNT within 0-232')
    return start, count


def worker_slice(start: int, count: int, worker: str, workers: int) -> tuple[int, int]:
    """(first id, number of ids) of xdist worker ``worker`` ('gw3'; '' without xdist) of
    ``workers`` in the block (start, count)."""
    if not worker:
        return start, count
    k = int(worker.removeprefix('gw'))
    size = count // workers
    if size < 1:
        raise ValueError(f'{DOMAINS_ENV}: {count} domain ids cannot be split between '
                         f'{workers} workers: give at least one per worker')
    return start + k * size, size


def _block() -> tuple[int, int]:
    start, count = parse_block(os.environ.get(DOMAINS_ENV) or random_block())
    return worker_slice(start, count, os.environ.get('PYTEST_XDIST_WORKER', ''),
                        int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')))


_slice: list[tuple[int, int]] = []  # this process's (first id, count), on first use
_ids = itertools.count()


def next_domain_id() -> int:
    if not _slice:
        _slice.append(_block())
    base, count = _slice[0]
    return base + next(_ids) % count


def wait_until(pred, timeout: float, step: float = 0.05) -> bool:
    """Poll ``pred`` until true or ``timeout`` s pass (a deadline, not a measurement)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())


def spin_until(executor, predicate, timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


def bridge_node(ctx, ns=None, cli_args=None, sinks=(), **params):
    """A BridgeNode on ``ctx`` with ``params`` as parameter overrides, and a
    SingleThreadedExecutor (on the same context) that spins it: (node, executor)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import BridgeNode

    node = BridgeNode(context=ctx, namespace=ns, cli_args=cli_args, sinks=sinks,
                      parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return node, ex


def ticks_on_time(node) -> None:
    """Pace ``node`` as an idle machine would: its pacer reads the tick count as its clock
    (every tick one period after the last) and every step as free (all the steps a tick
    wants fit its budget), so each tick brings exactly period x real_time_factor of
    bridge time however loaded the machine. The timer, the DDS and the physics stay
    real; what a late tick or a slow step does is tests/test_pacer.py's (exact)."""
    work = itertools.count()
    node.pacer.clock = lambda: node.ticks * node.pacer.period_s
    node.pacer.perf = lambda: next(work) * 1e-9  # 1 ns a measurement: never over budget


class Listener:
    """Plain subscriptions on ``node`` that note (monotonic receive time, message) per
    topic in ``got``; ``topics``: {name: message class}."""

    def __init__(self, node, topics, depth: int = 100):
        self.node = node
        self.got = {t: [] for t in topics}
        self.subs = [node.create_subscription(typ, t, self._cb(t), depth)
                     for t, typ in topics.items()]

    def _cb(self, topic):
        return lambda m: self.got[topic].append((time.monotonic(), m))

    def messages(self, topic) -> list:
        return [m for _, m in self.got[topic]]


# --- sockets of a process (ss, iproute2) ----------------------------------------------------
DDS_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
            'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_FASTRTPS_USE_QOS_FROM_XML')


def sockets_of(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address:port) of every UDP and TCP socket of process ``pid``
    (`ss -H -uanp` / `-tanp`)."""
    import subprocess

    out = []
    for proto, flag in (('udp', '-u'), ('tcp', '-t')):
        res = subprocess.run(['ss', '-H', flag, '-a', '-n', '-p'], capture_output=True,
                             text=True, check=True)
        out += [(proto, ln.split()[3]) for ln in res.stdout.splitlines()
                if f'pid={pid},' in ln]
    return out


def sockets_of_running(cmd: list[str], env: dict, settle_s: float = 3.0,
                       timeout: float = 90.0) -> tuple[list, int, str]:
    """Start ``cmd``, wait until it has DDS sockets (at least 3) and ``settle_s`` more,
    list them, stop it with SIGINT: (sockets, exit status, stderr)."""
    import signal
    import subprocess

    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        wait_until(lambda: len(sockets_of(proc.pid)) >= 3 or proc.poll() is not None,
                   timeout, step=0.2)
        time.sleep(settle_s)  # every transport is up
        socks = sockets_of(proc.pid)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    return socks, proc.returncode, err


class ParameterPeer:
    """A node of ours of ``kind`` ('bridge', 'monitor' or 'wind') with a double parameter
    (``param``, to be set to ``value``), and a peer on a participant of its own that calls
    the node's services as `ros2 param` does (``call``). A context manager: leaving it
    destroys both."""

    KINDS = ('bridge', 'monitor', 'wind')

    def __init__(self, ros_context, kind: str, timeout: float = 60.0):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from bridge_sim.physics.wind.profiles import constant
        from bridge_sim.ros.monitor import MonitorNode
        from bridge_sim.ros.node import BridgeNode
        from bridge_sim.ros.wind_publisher import WindPublisher

        if kind == 'bridge':
            self.node, self.name, self.param, self.value = (
                BridgeNode(context=ros_context), 'bridge_sim', 'real_time_factor', 3.0)
        elif kind == 'monitor':
            self.node, self.name, self.param, self.value = (
                MonitorNode(context=ros_context), 'bridge_monitor', 'window_s', 900.0)
        else:
            wind = WindPublisher(constant(20.0), 10.0, context=ros_context, quiet=True)
            wind.node.declare_parameter('probe', 1.0)  # a double, as the others'
            self.node, self.name, self.param, self.value = (wind.node, 'bridge_wind',
                                                            'probe', 2.0)
        self.timeout = timeout
        self.peer_ctx = Context()
        rclpy.init(context=self.peer_ctx, domain_id=ros_context.get_domain_id())
        self.peer = rclpy.create_node('param_peer', context=self.peer_ctx)
        self.ex = SingleThreadedExecutor(context=ros_context)
        self.ex.add_node(self.node)
        self.pex = SingleThreadedExecutor(context=self.peer_ctx)
        self.pex.add_node(self.peer)

    def call(self, srv, suffix: str, request):
        """The node's ``suffix`` service's answer to ``request`` (a deadline only against
        a hang)."""
        client = self.peer.create_client(srv, f'/{self.name}/{suffix}')
        assert spin_until(self.ex, lambda: self.pex.spin_once(timeout_sec=0.01) or
                          client.service_is_ready(), timeout=self.timeout), suffix
        fut = client.call_async(request)
        assert spin_until(self.ex, lambda: self.pex.spin_once(timeout_sec=0.01) or
                          fut.done(), timeout=self.timeout), f'no answer from {suffix}'
        return fut.result()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        self.peer.destroy_node()
        rclpy.try_shutdown(context=self.peer_ctx)
        if hasattr(self.node, 'close'):
            self.node.close()
        self.node.destroy_node()
