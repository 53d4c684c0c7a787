"""Publish a wind-speed profile on the bridge's wind/speed topic (std_msgs/Float64, m/s).

    bridge-sim wind constant 38                   # 38 m/s until Ctrl-C
    bridge-sim wind ramp 20 40 600                # 20 -> 40 m/s over 600 s
    bridge-sim wind triangle 20 40 1800           # up over 1800 s, back down over 1800 s
    bridge-sim wind steps --hold 300 30 36 30 24  # hold each speed 300 s
    bridge-sim wind sine 32 4 120                 # 32 +- 4 m/s, period 120 s
    bridge-sim wind gusty 36 --intensity 0.1 --seed 7 --duration 600
    bridge-sim wind csv profile.csv               # rows: time [s], speed [m/s]
    bridge-sim wind triangle 20 40 1800 --dry-run # print the profile, publish nothing

Profile times are bridge seconds. With a node running faster than real time, either
pass --time-scale equal to its real_time_factor, or --follow-clock (the node must run
with publish_clock:=true) so that the profile follows the simulation's own clock.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from . import wind as W


def add_arguments(parser):
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group('publishing')
    g.add_argument('--rate', type=float, default=10.0,
                   help='messages per wall second (default 10)')
    g.add_argument('--duration', type=float,
                   help='stop after this many profile seconds (default: the profile length; '
                   'endless profiles run until Ctrl-C)')
    g.add_argument('--loop', action='store_true', help='start the profile again at its end')
    g.add_argument('--namespace', default='/',
                   help="namespace of the target bridge node (default '/')")
    g.add_argument('--time-scale', type=float, default=1.0,
                   help="profile seconds per wall second (match the node's real_time_factor)")
    g.add_argument('--follow-clock', action='store_true',
                   help='take profile time from /clock (node with publish_clock:=true)')
    g.add_argument('--dry-run', action='store_true',
                   help='print "time, speed" at the publish rate and exit')
    g.add_argument('--quiet', action='store_true', help='no progress lines')
    sub = parser.add_subparsers(dest='profile', metavar='PROFILE', required=True)
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser('constant', parents=[common], help='one speed', formatter_class=fmt)
    p.add_argument('speed', type=float, help='[m/s]')
    p = sub.add_parser('ramp', parents=[common], help='linear from -> to', formatter_class=fmt)
    p.add_argument('start', metavar='from', type=float, help='[m/s]')
    p.add_argument('end', metavar='to', type=float, help='[m/s]')
    p.add_argument('ramp_duration', metavar='duration', type=float, help='[s]')
    p = sub.add_parser('steps', parents=[common], help='a sequence of held speeds',
                       formatter_class=fmt)
    p.add_argument('speeds', type=float, nargs='+', help='[m/s]')
    p.add_argument('--hold', type=float, required=True, help='seconds at each speed')
    p = sub.add_parser('triangle', parents=[common], help='up then down (hysteresis loop)',
                       formatter_class=fmt)
    p.add_argument('low', type=float, help='[m/s]')
    p.add_argument('high', type=float, help='[m/s]')
    p.add_argument('rise', type=float, help='seconds from low to high')
    p.add_argument('fall', type=float, nargs='?', help='seconds back down (default: rise)')
    p = sub.add_parser('sine', parents=[common], help='mean + amplitude sin(2 pi t / period)',
                       formatter_class=fmt)
    p.add_argument('mean', type=float, help='[m/s]')
    p.add_argument('amplitude', type=float, help='[m/s]')
    p.add_argument('period', type=float, help='[s]')
    p = sub.add_parser('gusty', parents=[common],
                       help='mean + von Karman turbulence', formatter_class=fmt)
    p.add_argument('mean', type=float, help='[m/s]')
    p.add_argument('--intensity', type=float, default=0.1, help='turbulence intensity')
    p.add_argument('--seed', type=int, default=0, help='random seed (reproducible)')
    p.add_argument('--length-scale', type=float, default=150.0, help='integral scale [m]')
    p = sub.add_parser('csv', parents=[common], help='from a file of time, speed rows',
                       formatter_class=fmt)
    p.add_argument('file', help='CSV: time [s], speed [m/s]; optional header')


def build_profile(args):
    pr = args.profile
    if pr == 'constant':
        return W.constant(args.speed)
    if pr == 'ramp':
        return W.ramp(args.start, args.end, args.ramp_duration)
    if pr == 'steps':
        return W.steps(args.speeds, args.hold)
    if pr == 'triangle':
        return W.triangle(args.low, args.high, args.rise, args.fall)
    if pr == 'sine':
        return W.sine(args.mean, args.amplitude, args.period)
    if pr == 'gusty':
        return W.gusty(args.mean, args.intensity, args.duration or 600.0, seed=args.seed,
                       length_scale=args.length_scale)
    return W.from_csv(args.file)


def _check_args(args):
    if not (math.isfinite(args.rate) and 0 < args.rate <= 10000):
        raise W.WindProfileError(f'--rate must be in (0, 10000] Hz, got {args.rate:g}')
    if not (math.isfinite(args.time_scale) and args.time_scale > 0):
        raise W.WindProfileError(f'--time-scale must be > 0, got {args.time_scale:g}')
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise W.WindProfileError(f'--duration must be > 0 seconds, got {args.duration:g}')


def main(args) -> int:
    _check_args(args)
    prof = build_profile(args)
    length = args.duration if args.duration is not None else prof.duration
    if args.dry_run:
        if not math.isfinite(length):
            raise W.WindProfileError('an endless profile needs --duration for --dry-run')
        step = args.time_scale / args.rate
        print('time_s,speed_m_per_s')
        n = int(math.floor(length / step + 1e-9))
        for k in range(n + 1):
            t = k * step
            print(f'{t:.6g},{prof(t):.6g}')
        return 0
    return publish(prof, length, args)


def publish(prof, length: float, args, context=None) -> int:
    """Publish ``prof`` until ``length`` profile seconds (or forever), then exit."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock as ClockMsg
    from std_msgs.msg import Float64

    from msgs_adapter.ros_msgs import ns_from_time

    from . import topics

    own = context is None
    if own:
        rclpy.init(args=['bridge-sim-wind'] + list(getattr(args, 'ros_args', []) or []))
    node = Node('bridge_wind', namespace=args.namespace, context=context)
    pub = node.create_publisher(Float64, topics.WIND, 10)
    state = {'t0': None, 'clock0': None, 'clock': None, 'done': False, 'sent': 0,
             'last_print': 0.0}
    if args.follow_clock:
        def on_clock(msg):
            ns = ns_from_time(msg.clock)
            if state['clock0'] is None:
                state['clock0'] = ns
            state['clock'] = ns

        node.create_subscription(ClockMsg, topics.CLOCK, on_clock, 10)

    def profile_time(now):
        if args.follow_clock:
            if state['clock'] is None:
                return None
            return (state['clock'] - state['clock0']) * 1e-9
        if state['t0'] is None:
            state['t0'] = now
        return (now - state['t0']) * args.time_scale

    def tick():
        now = time.monotonic()
        t = profile_time(now)
        if t is None:
            return
        if math.isfinite(length) and t > length:
            if args.loop:
                t = math.fmod(t, length)
            else:
                t = length
                state['done'] = True
        U = prof(t)
        pub.publish(Float64(data=float(U)))
        state['sent'] += 1
        if not args.quiet and (now - state['last_print'] >= 5.0 or state['done']):
            state['last_print'] = now
            total = f'/{length:.0f}' if math.isfinite(length) else ''
            print(f'[wind] t = {t:8.1f}{total} s  U = {U:6.2f} m/s  ({prof.name}, '
                  f'{state["sent"]} msgs)', flush=True)

    # wait (up to 5 s) for the bridge to subscribe so the first messages are not lost
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    deadline = time.monotonic() + 5.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    if pub.get_subscription_count() == 0 and not args.quiet:
        print(f'[wind] no subscriber on {node.resolve_topic_name(topics.WIND)} yet; '
              'publishing anyway (is the bridge node running, same ROS_DOMAIN_ID?)',
              flush=True)
    node.create_timer(1.0 / args.rate, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        while not state['done']:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':  # pragma: no cover
    from .cli import main as cli_main

    sys.exit(cli_main(['wind'] + sys.argv[1:]))
