"""Record the bridge topics to a rosbag2 MCAP bag (like 'ros2 bag record -s mcap').

By default every bridge topic (deck/displacement, deck/points, wind/speed, ..., /diagnostics,
/clock) that appears on the ROS graph in the namespaces asked for is recorded, also topics
that appear after the start; --all records every topic on the graph. Messages are stored as
received (CDR bytes, never decoded), stamped with their receive time.

The bag is a directory, <output>/<name>_0.mcap plus metadata.yaml, and is never
overwritten. Stop with Ctrl-C or SIGTERM: the bag is closed cleanly. A recorder that is
killed (SIGKILL) still leaves a readable file up to its last chunk (written every second);
'bridge-sim info' then says it was not finalised.

examples:
  bridge-sim record                              # -> recordings/<date>_<time>/
  bridge-sim record -o recordings/run1 --duration 60
  bridge-sim record --namespace /b1 /b2          # two bridges side by side
  bridge-sim record --topics deck/displacement /clock
  bridge-sim record --all
  bridge-sim info recordings/run1                # then: bridge-sim replay recordings/run1
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from bridge_sim.sim import topics as bridge_topics

DEFAULT_DIR = Path('recordings')


def add_arguments(parser) -> None:
    parser.add_argument('-o', '--output', metavar='PATH',
                        help='bag directory to create (default: recordings/<date>_<time>); '
                        'an existing path is never overwritten')
    sel = parser.add_mutually_exclusive_group()
    sel.add_argument('--topics', nargs='+', metavar='TOPIC',
                     help='record these topics only (relative names are resolved in each '
                     'namespace)')
    sel.add_argument('--all', action='store_true', dest='all_topics',
                     help='record every topic on the graph')
    parser.add_argument('--namespace', nargs='+', default=['/'], metavar='NS',
                        help="namespaces of the bridge nodes to record (default: '/')")
    parser.add_argument('--duration', type=float, metavar='S',
                        help='stop after S seconds [s] (default: until Ctrl-C)')
    parser.add_argument('--compression', choices=['zstd', 'lz4', 'none'], default='zstd',
                        help='MCAP chunk compression (default: zstd)')
    parser.add_argument('--progress', type=float, default=5.0, metavar='S',
                        help='print the message counts every S seconds; 0: never (default: 5)')


def default_output(now: float | None = None, base: Path = DEFAULT_DIR) -> Path:
    """recordings/<YYYY-mm-dd_HH-MM-SS>, with a _2, _3 ... suffix if that exists already."""
    stamp = time.strftime('%Y-%m-%d_%H-%M-%S', time.localtime(now))
    p = base / stamp
    k = 2
    while p.exists():
        p = base / f'{stamp}_{k}'
        k += 1
    return p


def wanted_topics(namespaces, topics=None) -> dict[str, str | None]:
    """Fully qualified topic -> expected type (None: whatever the graph says)."""
    namespaces = list(namespaces) or ['/']
    if topics:
        return {bridge_topics.resolve(t, ns): None for t in topics for ns in namespaces}
    return {bridge_topics.resolve(t, ns): typ
            for t, typ in bridge_topics.TYPES.items() for ns in namespaces}


def subscription_qos(publisher_profiles, depth: int = 1000):
    """A QoS that matches every offered profile (as rosbag2 adapts its subscriptions).

    Best effort if any publisher is best effort (a reliable reader would not match it);
    transient local only if all publishers are. The depth is large so that a busy
    single-threaded executor does not drop samples at 1 kHz.
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from msgs_adapter.mcap.io import keep_last_qos

    profiles = list(publisher_profiles)
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in profiles)
    transient = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return keep_last_qos(depth, best_effort=best_effort, transient_local=transient)


class Recorder:
    """Raw (CDR) subscriptions to the topics to record, created as they appear on the graph.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to subscribe with (its context and executor are the caller's).
    writer : msgs_adapter.mcap_io.BagWriter
    topics : explicit topic names, or None for the bridge topics (bridge_sim.topics.TYPES)
    all_topics : record every topic that has a publisher
    namespaces : namespaces in which relative names are resolved
    discovery_period_s : how often the graph is polled for new topics [s]
    on_new_topic : called with (topic, type_name) when a subscription is made
    """

    def __init__(self, node, writer, *, topics=None, all_topics: bool = False,
                 namespaces=('/',), discovery_period_s: float = 0.2, depth: int = 1000,
                 on_new_topic=None) -> None:
        self.node = node
        self.writer = writer
        self.all_topics = bool(all_topics)
        self.wanted = {} if all_topics else wanted_topics(namespaces, topics)
        self.depth = int(depth)
        self.on_new_topic = on_new_topic
        self.subscriptions: dict[str, object] = {}
        self._warned: set[str] = set()
        self.discover()
        self._timer = node.create_timer(discovery_period_s, self.discover)

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        from msgs_adapter.mcap.io import message_class, qos_yaml

        for name, types in self.node.get_topic_names_and_types():
            if name in self.subscriptions or not types:
                continue
            if not self.all_topics and name not in self.wanted:
                continue
            type_name = types[0]
            expected = self.wanted.get(name)
            if expected is not None and expected not in types:
                self._warn(name, f'{name} has type {", ".join(types)}, not {expected}: '
                           'not recorded')
                continue
            type_name = expected or type_name
            if len(types) > 1:
                self._warn(name, f'{name} has several types ({", ".join(types)}); '
                           f'recording {type_name}')
            pubs = [p for p in self.node.get_publishers_info_by_topic(name)
                    if p.topic_type == type_name]
            if not pubs:
                continue  # only subscribers so far: nothing to record yet
            try:
                cls = message_class(type_name)
            except Exception as exc:  # noqa: BLE001 (an uninstalled type: skip that topic)
                self._warn(name, f'{name}: {exc}')
                continue
            profiles = [p.qos_profile for p in pubs]
            self.writer.add_topic(name, type_name, qos_yaml(profiles))
            self.subscriptions[name] = self.node.create_subscription(
                cls, name, self._callback(name, type_name),
                subscription_qos(profiles, self.depth), raw=True)
            if self.on_new_topic is not None:
                self.on_new_topic(name, type_name)

    def _callback(self, topic: str, type_name: str):
        write = self.writer.write

        def on_message(data: bytes, info: dict) -> None:
            # log time = receive time (DDS's own stamp, same clock as time.time_ns())
            received = info.get('received_timestamp') or time.time_ns()
            write(topic, type_name, data, received, info.get('source_timestamp') or None)

        return on_message

    def _warn(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            print(f'bridge-sim record: warning: {text}', file=sys.stderr, flush=True)

    def destroy(self) -> None:
        self._timer.cancel()
        self.node.destroy_timer(self._timer)
        for sub in self.subscriptions.values():
            self.node.destroy_subscription(sub)
        self.subscriptions.clear()


def format_counts(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    parts = ', '.join(f'{t} {n}' for t, n in sorted(counts.items()))
    return f'{total} messages' + (f' ({parts})' if parts else '')


def main(args) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.task import Future

    from msgs_adapter.mcap.io import BagWriter

    out = Path(args.output) if args.output else default_output()
    if args.duration is not None and not args.duration > 0:
        from bridge_sim.errors import BridgeSimError

        raise BridgeSimError(f'--duration must be > 0 s, got {args.duration}')
    writer = BagWriter(out, compression=args.compression)  # refuses to overwrite, before ROS
    print(f'recording to {out}', flush=True)
    t0 = time.monotonic()
    node = recorder = None
    try:
        rclpy.init(args=['bridge-sim-record', *getattr(args, 'ros_args', [])])
        node = rclpy.create_node('bridge_recorder')
        recorder = Recorder(
            node, writer, topics=args.topics, all_topics=args.all_topics,
            namespaces=args.namespace,
            on_new_topic=lambda t, typ: print(f'  + {t} [{typ}]', flush=True))
        if args.progress and args.progress > 0:
            node.create_timer(args.progress, lambda: print(
                f'  {time.monotonic() - t0:7.1f} s: {format_counts(writer.counts())}',
                flush=True))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if args.duration:
            done = Future()
            node.create_timer(args.duration, lambda: done.set_result(True))
            executor.spin_until_future_complete(done)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if recorder is not None:
            recorder.destroy()
        writer.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    size = writer.mcap_path.stat().st_size
    print(f'wrote {out}: {format_counts(writer.counts())}, {size / 1e6:.2f} MB, '
          f'{time.monotonic() - t0:.1f} s', flush=True)
    return 0
