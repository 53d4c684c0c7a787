"""Record the bridge topics to a rosbag2 MCAP bag (like 'ros2 bag record -s mcap').

By default every bridge topic (deck/displacement, deck/points, wind/speed, ..., /diagnostics,
/clock) that appears on the ROS graph in the namespaces asked for is recorded, also topics
that appear after the start; --all records every topic on the graph. Messages are stored as
received (CDR bytes, never decoded), stamped with their receive time (wall clock), or with
--use-sim-time with the time of /clock (as 'ros2 bag record --use-sim-time'); the bag says
which in metadata.yaml (custom_data bridge_sim.log_time: wall|sim).

The bag is a directory, <output>/<name>_0.mcap plus metadata.yaml, and is never
overwritten. Stop with Ctrl-C or SIGTERM: the bag is closed cleanly. A recorder that is
killed (SIGKILL) still leaves a readable file up to its last chunk (written every second);
'bridge-sim info' then says it was not finalised, and 'bridge-sim recover' writes a
finalised copy. If the disk fills up, recording stops with a one-line error (exit 1) and
the bag stays readable up to its last chunk.

A message longer than a recording holds (63 MiB of CDR: what every reader takes) is not
recorded; nor is one that finds the write queue full (256 MiB waiting: the peers send
faster than the disk takes). Both are counted per topic, warned about (at most once per
5 s per topic), and noted in the bag ('bridge-sim info' shows them). Before the recorder
takes them, DDS keeps at most --depth messages per topic (1000: no loss at 1 kHz in
bursts on a loaded machine, where 100 lost 1 %), as long as the peer sends them; their
memory is freed as they are taken (docs/hardening.md).

examples:
  bridge-sim record                              # -> recordings/<date>_<time>/
  bridge-sim record -o recordings/run1 --duration 60
  bridge-sim record --namespace /b1 /b2          # two bridges side by side
  bridge-sim record --topics deck/displacement /clock
  bridge-sim record --all
  bridge-sim record --use-sim-time               # log times from /clock (fast runs)
  bridge-sim info recordings/run1                # then: bridge-sim replay recordings/run1
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from bridge_sim.errors import CliError

DEFAULT_DIR = Path('recordings')
MAX_PROGRESS_S = 86400.0  # a progress line at least once a day; more is a typo
#: the subscriptions' depth (Recorder's depth) and its largest value
DEFAULT_DEPTH = 1000
MAX_DEPTH = 100_000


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
                        help='stop after S seconds [s] of wall time (default: until Ctrl-C)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='log times from /clock instead of the receive time')
    parser.add_argument('--compression', choices=['zstd', 'lz4', 'none'], default='zstd',
                        help='MCAP chunk compression (default: zstd)')
    parser.add_argument('--progress', type=float, default=5.0, metavar='S',
                        help='print the message counts every S seconds; 0: never (default: 5)')
    parser.add_argument('--depth', type=int, default=DEFAULT_DEPTH, metavar='N',
                        help='messages DDS keeps per topic until the recorder takes them '
                        f'(default: {DEFAULT_DEPTH}); what a burst may hold is N times the '
                        f'message length (docs/hardening.md); 1-{MAX_DEPTH}')


def default_output(now: float | None = None, base: Path = DEFAULT_DIR) -> Path:
    """recordings/<YYYY-mm-dd_HH-MM-SS>, with a _2, _3 ... suffix if that exists already."""
    stamp = time.strftime('%Y-%m-%d_%H-%M-%S', time.localtime(now))
    p = base / stamp
    k = 2
    while p.exists():
        p = base / f'{stamp}_{k}'
        k += 1
    return p


def validate(args) -> None:
    """Check the arguments before anything is created; BridgeSimError names the fault."""
    from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_topic_name import validate_topic_name

    from bridge_sim.sim import topics as bridge_topics

    if args.output is not None and not args.output.strip():
        raise CliError('-o/--output is empty: give a bag directory, e.g. '
                             '-o recordings/run1')
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f'--duration must be a finite number of seconds > 0, got '
                             f'{args.duration:g}')
    if not (math.isfinite(args.progress) and 0 <= args.progress <= MAX_PROGRESS_S):
        raise CliError(f'--progress must be in [0, {MAX_PROGRESS_S:g}] s (0: never), '
                             f'got {args.progress:g}')
    if not 1 <= args.depth <= MAX_DEPTH:
        raise CliError(f'--depth must be a whole number of messages in [1, {MAX_DEPTH}], '
                       f'got {args.depth}')
    for ns in args.namespace:
        _utf8('--namespace', ns, 'namespace', '/bridge1')
    for t in args.topics or ():
        _utf8('--topics', t, 'topic name', '/deck/displacement')
    for ns in args.namespace:
        try:
            validate_namespace(ns if ns.startswith('/') else '/' + ns)
        except InvalidNamespaceException as exc:
            raise CliError(f'--namespace {ns!r} is not a valid ROS namespace: '
                                 f'{_why(exc)}') from None
    for t in args.topics or ():
        try:
            validate_topic_name(t)
            for ns in args.namespace:
                validate_full_topic_name(bridge_topics.resolve(t, ns))
        except (InvalidTopicNameException, ValueError) as exc:
            raise CliError(f'--topics {t!r} is not a valid ROS topic name: '
                                 f'{_why(exc)}') from None


def _utf8(flag: str, text: str, what: str, example: str) -> None:
    """ROS names are ASCII letters, digits, _ and /: a name that is not even UTF-8 (a
    surrogate-escaped byte from the command line) is refused before rclpy sees it."""
    try:
        text.encode('utf-8')
    except UnicodeEncodeError:
        from bridge_sim.cli.common import shown

        raise CliError(f'{flag} {shown(text)} is not a valid ROS {what}: it is not '
                             'UTF-8 text; use letters, digits and _ in parts separated by / '
                             f'(example: {example})') from None


def _why(exc) -> str:
    text = str(exc).splitlines()
    return text[0].rstrip(':') if text else type(exc).__name__


class StopSignals:
    """SIGINT and SIGTERM both set ``stopped`` (and call ``on_stop``) instead of raising:
    the spin loop sees it and the command finalises, the same way for either signal.

    (rclpy installs no handlers for a private Context, and a KeyboardInterrupt raised
    inside a write could leave the bag half-updated.) The previous handlers come back on
    exit.
    """

    SIGNALS = ('SIGINT', 'SIGTERM')

    def __init__(self, on_stop=None) -> None:
        self.stopped = False
        self.on_stop = on_stop
        self._old: dict = {}

    def _handle(self, signum, frame) -> None:
        from bridge_sim import signals

        signals.note(signum)  # the process exits 130 (bridge_sim.signals)
        self.stopped = True
        if self.on_stop is not None:
            self.on_stop()

    def __enter__(self) -> StopSignals:
        import signal

        for name in self.SIGNALS:
            sig = getattr(signal, name)
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)


def format_counts(counts: dict[str, int]) -> str:
    from bridge_sim.io.paths import plain

    total = sum(counts.values())
    parts = ', '.join(f'{plain(t)} {n}' for t, n in sorted(counts.items()))
    return f'{total} messages' + (f' ({parts})' if parts else '')


def main(args) -> int:
    validate(args)
    from rclpy.parameter import Parameter

    from bridge_sim.io import check_output_dir, inputs_checked
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.recorder import Recorder, steady_clock
    from msgs_adapter.mcap import BagWriter, check_new_bag

    out = Path(args.output) if args.output else default_output()
    check_output_dir(out, '-o/--output', create=False)  # names, links
    check_new_bag(out)  # not there yet, no .mcap: BagWriter's own checks, before any work
    inputs_checked('record')
    # refuses to overwrite, before ROS starts
    from bridge_sim.sim.recording_format import RECORDING_FORMAT

    writer = BagWriter(out, compression=args.compression,
                       log_time='sim' if args.use_sim_time else 'wall',
                       recording_format=RECORDING_FORMAT)
    print(f'recording to {out}' + (' (log time from /clock)' if args.use_sim_time else ''),
          flush=True)
    t0 = time.monotonic()
    recorder = None
    try:
        with StopSignals() as stop, \
                RosSession(getattr(args, 'ros_args', []), prog='bridge-sim-record',
                           executor='single') as ros:  # (EventsExecutor: no MessageInfo)
            import rclpy

            overrides = [Parameter('use_sim_time', value=True)] if args.use_sim_time else []
            from bridge_sim.ros.guard import no_type_description, parameter_services

            node = ros.add(rclpy.create_node('bridge_recorder', context=ros.context,
                                             parameter_overrides=no_type_description(overrides),
                                             start_parameter_services=False))
            node._parameter_service = parameter_services(node)  # bounded (guard.py)
            recorder = Recorder(
                node, writer, topics=args.topics, all_topics=args.all_topics,
                namespaces=args.namespace, use_sim_time=args.use_sim_time,
                depth=args.depth,
                on_new_topic=lambda t, typ: print(f'  + {t} [{typ}]', flush=True))
            if args.progress > 0:
                node.create_timer(args.progress, lambda: print(
                    f'  {time.monotonic() - t0:7.1f} s: {format_counts(writer.counts())}',
                    flush=True), clock=steady_clock())
            ros.spin(until=lambda: stop.stopped or recorder.error is not None,
                     timeout_s=args.duration)
            recorder.destroy()
    finally:
        writer.close()
    if recorder is not None and recorder.error is not None:
        print(f'bridge-sim record: error: {recorder.error}', file=sys.stderr, flush=True)
        return 1
    if recorder is not None and (recorder._pending or recorder.pre_clock_dropped):
        n = len(recorder._pending) + recorder.pre_clock_dropped
        print(f'bridge-sim record: warning: {n} messages arrived before any /clock and were '
              'not recorded (--use-sim-time needs a /clock publisher)', file=sys.stderr)
    if recorder is not None and recorder.oversize:
        print(f'bridge-sim record: warning: not recorded, each longer than the '
              f'{recorder.max_message_bytes} bytes a recording holds: '
              f'{format_counts(recorder.oversize)}; the bag says so (bridge-sim info)',
              file=sys.stderr, flush=True)
    if recorder is not None and recorder.topics_refused:
        print(f'bridge-sim record: warning: {len(recorder.topics_refused)} topics were not '
              "recorded: with them the bag's metadata.yaml would pass what the readers take; "
              'the bag says so (bridge-sim info)', file=sys.stderr, flush=True)
    if recorder is not None and recorder.queue_full:
        print('bridge-sim record: warning: not recorded, the write queue being full (the '
              f'peers sent faster than the disk took): {format_counts(recorder.queue_full)}; '
              'the bag says so (bridge-sim info)', file=sys.stderr, flush=True)
    size = writer.mcap_path.stat().st_size
    print(f'wrote {out}: {format_counts(writer.counts())}, {size / 1e6:.2f} MB, '
          f'{time.monotonic() - t0:.1f} s', flush=True)
    from bridge_sim.signals import SIGNAL_EXIT

    return SIGNAL_EXIT if stop.stopped else 0  # the bag is finalised either way

