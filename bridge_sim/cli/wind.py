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

from bridge_sim.physics import wind as W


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


class WindPublisher:
    """A node publishing ``prof`` on wind/speed at ``rate`` Hz (wall clock), in profile
    time from the wall clock x ``time_scale`` or from /clock (``follow_clock``).
    ``done`` turns true after ``length`` profile seconds unless ``loop``."""

    def __init__(self, prof, length: float, *, context=None, namespace: str = '/',
                 rate: float = 10.0, time_scale: float = 1.0, follow_clock: bool = False,
                 loop: bool = False, quiet: bool = False):
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock as ClockMsg
        from std_msgs.msg import Float64

        from bridge_sim.sim import topics

        self.prof, self.length, self.loop, self.quiet = prof, length, loop, quiet
        self.time_scale, self.follow_clock = time_scale, follow_clock
        self.node = Node('bridge_wind', namespace=namespace, context=context)
        self.pub = self.node.create_publisher(Float64, topics.WIND, 10)
        self._Float64 = Float64
        self.t0 = self.clock0 = self.clock = None
        self.done = False
        self.sent = 0
        self.last_t = 0.0
        self._last_print = 0.0
        if follow_clock:
            self.node.create_subscription(ClockMsg, topics.CLOCK, self._on_clock, 10)
        self.timer = self.node.create_timer(1.0 / rate, self._tick,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME),
                                            autostart=False)

    def start(self):
        self.timer.reset()

    def _on_clock(self, msg):
        from msgs_adapter.ros_msgs import ns_from_time

        ns = ns_from_time(msg.clock)
        if self.clock0 is None:
            self.clock0 = ns
        self.clock = ns

    def profile_time(self, now: float):
        if self.follow_clock:
            return None if self.clock is None else (self.clock - self.clock0) * 1e-9
        if self.t0 is None:
            self.t0 = now
        return (now - self.t0) * self.time_scale

    def _tick(self):
        now = time.monotonic()
        t = self.profile_time(now)
        if t is None or self.done:
            return
        if math.isfinite(self.length) and t > self.length:
            if self.loop:
                t = math.fmod(t, self.length)
            else:
                t = self.length
                self.done = True
        U = self.prof(t)
        self.pub.publish(self._Float64(data=float(U)))
        self.sent += 1
        self.last_t = t
        if not self.quiet and (now - self._last_print >= 5.0 or self.done):
            self._last_print = now
            total = f'/{self.length:.0f}' if math.isfinite(self.length) else ''
            print(f'[wind] t = {t:8.1f}{total} s  U = {U:6.2f} m/s  ({self.prof.name}, '
                  f'{self.sent} msgs)', flush=True)


def publish(prof, length: float, args) -> int:
    """Publish ``prof`` until ``length`` profile seconds (or forever), then exit."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from bridge_sim.sim import topics

    rclpy.init(args=['bridge-sim-wind'] + list(getattr(args, 'ros_args', []) or []))
    wp = WindPublisher(prof, length, namespace=args.namespace, rate=args.rate,
                       time_scale=args.time_scale, follow_clock=args.follow_clock,
                       loop=args.loop, quiet=args.quiet)
    ex = SingleThreadedExecutor()
    ex.add_node(wp.node)
    try:
        # wait (up to 5 s) for the bridge to subscribe so the first messages are not lost
        deadline = time.monotonic() + 5.0
        while wp.pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if wp.pub.get_subscription_count() == 0 and not args.quiet:
            print(f'[wind] no subscriber on {wp.node.resolve_topic_name(topics.WIND)} yet; '
                  'publishing anyway (is the bridge node running, same ROS_DOMAIN_ID?)',
                  flush=True)
        wp.start()
        while not wp.done:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if rclpy.ok():  # let the last profile value reach the bridge before leaving
            from rclpy.duration import Duration

            wp.pub.wait_for_all_acked(Duration(seconds=1))
        wp.node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':  # pragma: no cover
    from bridge_sim.cli.main import main as cli_main

    sys.exit(cli_main(['wind'] + sys.argv[1:]))
