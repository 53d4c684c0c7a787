"""Republish a recording on its topics with the recorded timing (like 'ros2 bag play').

Messages go out as recorded (CDR bytes, not decoded), spaced as their recorded log times,
scaled by --rate and paced against a monotonic clock (no drift builds up over long
replays). Before the first message the replay waits briefly for subscribers to match.
With --clock, /clock (rosgraph_msgs/Clock) is published from the recorded time (a recorded
/clock topic is then not replayed), so nodes with use_sim_time follow the replay.
Bags with wall-clock log times and bags recorded with --use-sim-time (log time = /clock)
both replay with their recorded spacing. Skipped (corrupt) chunks are reported as they are
met and at the end, with how many messages were lost and where; so are recorded messages
whose CDR cannot be published (an empty or short payload): skipped, counted per topic and
reported at the end. Stop with Ctrl-C or
SIGTERM (both end the replay cleanly, exit 0).

examples:
  bridge-sim replay recordings/run1
  bridge-sim replay recordings/run1 --rate 10 --loop
  bridge-sim replay recordings/run1 --start-offset 30 --topics deck/displacement
  bridge-sim replay recordings/run1 --clock      # for nodes run with use_sim_time:=true
  bridge-sim replay recordings/run1 --foxglove   # also to the Foxglove app (ws://127.0.0.1:8765)
"""
from __future__ import annotations

import sys

from bridge_sim.cli.common import add_foxglove_args
from bridge_sim.io.paths import plain
from bridge_sim.ros.replayer import MAX_RATE, MIN_RATE, ReplayError, check_rates

__all__ = ['ReplayError', 'add_arguments', 'main']


def add_arguments(parser) -> None:
    parser.add_argument('file', metavar='FILE', help='bag directory or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, metavar='R',
                        help=f'speed factor: 2 plays twice as fast, {MIN_RATE:g} to {MAX_RATE:g} '
                        '(default: 1)')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the recording [s]')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay these topics only (default: all)')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the recorded time')
    parser.add_argument('--clock-rate', type=float, default=50.0, metavar='HZ',
                        help='/clock messages per second of wall time (default: 50)')
    parser.add_argument('--wait', type=float, default=2.0, metavar='S',
                        help='wait up to S seconds for subscribers before starting '
                        '(default: 2)')
    add_foxglove_args(parser, 'also serve the replayed messages')
    parser.add_argument('--progress', type=float, default=5.0, metavar='S',
                        help='print progress every S seconds; 0: never (default: 5)')


def _validate(args) -> None:
    import math

    check_rates(args.rate, args.start_offset, args.clock_rate if args.clock else None,
                cli=True)
    for name in ('wait', 'progress'):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise ReplayError(f'--{name} must be a finite number of seconds >= 0, got {v:g}')
    if args.foxglove:
        from bridge_sim.ros.foxglove_server import check_max_clients

        check_max_clients(args.foxglove_clients)


def _progress(r) -> None:
    span = r.span_s
    pct = 100 * r.position_s / span if span > 0 else 100.0
    print(f'  pass {r.stats.loops + 1}: {r.position_s:8.1f} / {span:.1f} s recorded '
          f'({pct:3.0f} %), {r.stats.message_count} messages published', flush=True)


def _warn(text: str) -> None:
    print(f'bridge-sim replay: warning: {text}', file=sys.stderr, flush=True)


def main(args) -> int:
    _validate(args)
    from msgs_adapter.mcap import read_messages

    read_messages(args.file)  # a missing, non-regular or non-MCAP file fails before ROS
    if args.start_offset > 0:  # an offset past the end fails before ROS too
        from msgs_adapter.mcap import summarize

        info = summarize(args.file)
        if info.start_ns is not None and \
                args.start_offset * 1e9 > info.end_ns - info.start_ns:
            raise ReplayError(f'--start-offset {args.start_offset:g} s is past the end of the '
                              f'recording ({info.duration_ns / 1e9:.3f} s): give at most that')
    from bridge_sim.io import inputs_checked

    inputs_checked('replay')
    fox = None
    if args.foxglove:
        from bridge_sim.ros.foxglove_server import FoxgloveSink

        fox = FoxgloveSink(args.foxglove_port, max_clients=args.foxglove_clients)
        print(f'Foxglove: open {fox.url} in the Foxglove app', flush=True)
    try:
        return _replay(args, fox)
    finally:
        if fox is not None:
            fox.close()


def _replay(args, fox) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from bridge_sim.cli.record import StopSignals
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.replayer import Replayer

    replayer = None
    with StopSignals(lambda: replayer and replayer.stop()) as stop, \
            RosSession(getattr(args, 'ros_args', []), prog='bridge-sim-replay') as ros:
        from bridge_sim.ros.guard import no_type_description, parameter_services

        node = ros.add(rclpy.create_node('bridge_replay', context=ros.context,
                                         parameter_overrides=no_type_description(),
                                         start_parameter_services=False))
        node._parameter_service = parameter_services(node)  # bounded (guard.py)
        replayer = Replayer(
            node, args.file, rate=args.rate, loop=args.loop,
            start_offset_s=args.start_offset, topics=args.topics, clock=args.clock,
            clock_hz=args.clock_rate, executor=ros.executor,
            on_progress=_progress if args.progress > 0 else None,
            progress_s=args.progress if args.progress > 0 else 5.0,
            on_damage=lambda d: _warn(f'skipped {d}'), taps=[fox] if fox else [])
        for topic, why in sorted(replayer.refused_topics.items()):
            _warn(f'topic {plain(topic)} not replayed: {why}')
        names = ', '.join(plain(t) for t in sorted(replayer.publishers))
        kind = 'sim time' if replayer.log_time == 'sim' else 'wall clock'
        print(f'replaying {plain(args.file)}: {replayer.span_s:.1f} s recorded ({kind} log '
              f'times) at '
              f'rate {args.rate:g}{" (looping)" if args.loop else ""} on {names}'
              f'{" + /clock" if args.clock else ""}', flush=True)
        for d in replayer.info.damage:
            if d.lost_data:
                _warn(f'damaged recording: {d}')
            else:
                print(f'  note: {d}', flush=True)
        if replayer.skipped_clock:
            print('  the recorded /clock is not replayed: --clock publishes it', flush=True)
        if stop.stopped:
            replayer.stop()
        try:
            if not replayer.wait_for_subscribers(args.wait):
                print(f'  no subscriber after {args.wait:g} s: replaying anyway', flush=True)
            replayer.run()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            replayer.destroy()
    from bridge_sim.signals import SIGNAL_EXIT

    if replayer is None:  # stopped by a signal while setting up
        return SIGNAL_EXIT
    st = replayer.stats
    print(f'published {st.message_count} messages'
          f'{f" and {st.clock_messages} clock messages" if st.clock_messages else ""} '
          f'in {st.wall_s:.1f} s ({st.loops} pass{"es" if st.loops != 1 else ""}); '
          f'lateness mean {st.lateness_mean_s * 1e3:.2f} ms, '
          f'max {st.lateness_max_s * 1e3:.2f} ms', flush=True)
    if replayer.damage:
        shown = replayer.damage[:3]  # each was warned about as it was met
        where = '; '.join(str(d) for d in shown) + (
            f'; and {len(replayer.damage) - len(shown)} more' if replayer.damage[3:] else '')
        _warn(f'{replayer.skipped_messages} messages were skipped in '
              f'{sum(d.parts for d in replayer.damage)} damaged part(s) of the recording: '
              f'{where}')
    if replayer.unpublishable:
        _warn(f'{replayer.unpublishable_count} recorded messages were skipped: their CDR '
              f'could not be published (corrupt payloads): {replayer.unpublishable_text()}')
    return SIGNAL_EXIT if stop.stopped else 0
