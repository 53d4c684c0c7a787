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

Every argument is checked before anything is published (exit 2 with one line saying
which and why): speeds in [0, 200] m/s, times in [0.001, 1e9] s, --rate in [0.01, 10000]
Hz, --time-scale in [0.001, 100000], --seed in [0, 2**64 - 1], a valid ROS --namespace, a
CSV of exactly two columns. Gusts are one point of the node's von Karman turbulence field,
synthesised in blocks of about 180 s, so memory stays at a few MB for any --duration.
SIGINT and SIGTERM stop it alike (exit 130).
"""
from __future__ import annotations

import argparse
import math
import sys

from bridge_sim.cli.common import SIGNAL_EXIT, StopSignals, integer, namespace, real
from bridge_sim.physics.wind import profiles as W

MAX_DRY_RUN_ROWS = 10_000_000  # --dry-run lines at most (~200 MB of text)
SPEED = real(0.0, W.MAX_SPEED, unit='m/s')
TIME = real(W.MIN_TIME, W.MAX_TIME, unit='s')
NODE_MAX_WIND = 80.0  # the node's default max_wind_speed (bridge_sim.sim.config)


def add_arguments(parser):
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group('publishing')
    g.add_argument('--rate', type=real(0.01, 10000.0, unit='Hz'), default=10.0,
                   help='messages per wall second, 0.01-10000 (default 10)')
    g.add_argument('--duration', type=TIME,
                   help='stop after this many profile seconds (default: the profile length; '
                   'endless profiles run until Ctrl-C)')
    g.add_argument('--loop', action='store_true', help='start the profile again at its end')
    g.add_argument('--namespace', type=namespace, default='/',
                   help="namespace of the target bridge node (default '/')")
    g.add_argument('--time-scale', type=real(0.001, 100000.0), default=1.0,
                   help="profile seconds per wall second (match the node's real_time_factor)")
    g.add_argument('--follow-clock', action='store_true',
                   help='take profile time from /clock (node with publish_clock:=true)')
    g.add_argument('--dry-run', action='store_true',
                   help='print "time, speed" at the publish rate and exit')
    g.add_argument('--quiet', action='store_true', help='no progress lines')
    sub = parser.add_subparsers(dest='profile', metavar='PROFILE', required=True)
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser('constant', parents=[common], help='one speed', formatter_class=fmt)
    p.add_argument('speed', type=SPEED, help='[m/s]')
    p = sub.add_parser('ramp', parents=[common], help='linear from -> to', formatter_class=fmt)
    p.add_argument('start', metavar='from', type=SPEED, help='[m/s]')
    p.add_argument('end', metavar='to', type=SPEED, help='[m/s]')
    p.add_argument('ramp_duration', metavar='duration', type=TIME, help='[s]')
    p = sub.add_parser('steps', parents=[common], help='a sequence of held speeds',
                       formatter_class=fmt)
    p.add_argument('speeds', type=SPEED, nargs='+', help='[m/s]')
    p.add_argument('--hold', type=TIME, required=True, help='seconds at each speed')
    p = sub.add_parser('triangle', parents=[common], help='up then down (hysteresis loop)',
                       formatter_class=fmt)
    p.add_argument('low', type=SPEED, help='[m/s]')
    p.add_argument('high', type=SPEED, help='[m/s]')
    p.add_argument('rise', type=TIME, help='seconds from low to high')
    p.add_argument('fall', type=TIME, nargs='?', help='seconds back down (default: rise)')
    p = sub.add_parser('sine', parents=[common], help='mean + amplitude sin(2 pi t / period)',
                       formatter_class=fmt)
    p.add_argument('mean', type=SPEED, help='[m/s]')
    p.add_argument('amplitude', type=SPEED, help='[m/s]')
    p.add_argument('period', type=TIME, help='[s]')
    p = sub.add_parser('gusty', parents=[common],
                       help='mean + von Karman turbulence', formatter_class=fmt)
    p.add_argument('mean', type=real(0.0, W.MAX_SPEED, lo_open=True, unit='m/s'),
                   help='[m/s]')
    p.add_argument('--intensity', type=real(0.0, 0.5), default=0.1,
                   help='turbulence intensity, 0-0.5')
    p.add_argument('--seed', type=integer(0, W.MAX_SEED), default=0,
                   help='random seed, 0 to 2**64 - 1 (reproducible)')
    p.add_argument('--length-scale', type=real(1.0, 1e4, unit='m'), default=150.0,
                   help='integral scale [m], 1-10000')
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
        return W.gusty(args.mean, args.intensity, max(args.duration or 600.0, 1.0),
                       seed=args.seed, length_scale=args.length_scale)
    from bridge_sim.io.wind import from_csv

    return from_csv(args.file)


def check(args):
    """Everything about the arguments that argparse cannot see alone, and the profile;
    raises WindProfileError (exit 2) before anything is published."""
    prof = build_profile(args)
    length = args.duration if args.duration is not None else prof.duration
    if args.loop and not math.isfinite(length):
        raise W.WindProfileError('--loop needs a profile with an end: this one is endless; '
                                 'give --duration')
    if args.dry_run:
        if not math.isfinite(length):
            raise W.WindProfileError('an endless profile needs --duration for --dry-run')
        rows = length * args.rate / args.time_scale
        if rows > MAX_DRY_RUN_ROWS:
            raise W.WindProfileError(
                f'--dry-run would print {rows:.3g} rows (more than {MAX_DRY_RUN_ROWS:,}): '
                'lower --duration or --rate')
    return prof, length


def _warn_fast(prof, length):
    """The node rejects winds above its max_wind_speed (80 m/s unless raised): say so."""
    top = getattr(prof, 'speeds', None)
    top = float(top.max()) if top is not None else None
    if top is None and hasattr(prof, 'mean'):
        top = prof.mean + getattr(prof, 'amplitude', 4 * prof.mean * getattr(prof, 'intensity',
                                                                            0.0))
    if top is not None and top > NODE_MAX_WIND:
        print(f'bridge-sim wind: warning: the profile reaches {top:.1f} m/s; a node with the '
              f'default max_wind_speed ({NODE_MAX_WIND:g} m/s) rejects those messages and '
              'keeps its last wind: start it with -p max_wind_speed:=<higher>',
              file=sys.stderr, flush=True)


def dry_run(prof, length, args) -> int:
    """Print "time, speed" every time_scale / rate profile seconds, 4096 rows at a time."""
    import numpy as np

    step = args.time_scale / args.rate
    n = int(math.floor(length / step + 1e-9)) + 1
    out = sys.stdout
    out.write('time_s,speed_m_per_s\n')
    for k0 in range(0, n, 4096):
        ts = np.arange(k0, min(n, k0 + 4096)) * step
        us = prof.values(ts)
        out.write(''.join(f'{t:.6g},{u:.6g}\n' for t, u in zip(ts.tolist(), us.tolist())))
    out.flush()
    return 0


def main(args) -> int:
    prof, length = check(args)
    if args.dry_run:
        return dry_run(prof, length, args)
    _warn_fast(prof, length)
    from bridge_sim.ros.wind_publisher import publish

    with StopSignals() as stop:
        why = publish(prof, length, ros_args=list(getattr(args, 'ros_args', []) or []),
                      namespace=args.namespace, rate=args.rate, time_scale=args.time_scale,
                      follow_clock=args.follow_clock, loop=args.loop, quiet=args.quiet,
                      stop=lambda: stop.stopped)
    return 0 if why == 'done' else SIGNAL_EXIT


if __name__ == '__main__':  # pragma: no cover
    from bridge_sim.cli.main import main as cli_main

    sys.exit(cli_main(['wind'] + sys.argv[1:]))
