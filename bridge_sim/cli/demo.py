"""The hysteresis demo: a suspension bridge meets a rising and falling wind.

    bridge-sim demo                 # about a minute; files under ./recordings/
    bridge-sim demo --view          # also open a Rerun viewer (needs a display)
    bridge-sim demo --quick         # the same run ten times faster (coarser sampling)

Starts the bridge node (the paper's case study, N = 128) at a real-time factor high
enough to finish in about a minute, from a small amplitude on the critical
(antisymmetric) mode; drives a triangle wind profile from below U* up past Uc and back
down below U* on wind/speed (following the node's /clock); records every message
in-process to a new MCAP bag under recordings/, writes a Rerun .rrd beside it, and
prints a report: the wind speeds at which the simulated deck jumped up and down, the
static predictions Uc and U*, the jumps of the MSM amplitude equation run under the
same wind history (a slow passage through a subcritical Hopf point is delayed, and the
amplitude equation predicts that delay too), the amplitude reached against a+, and the
files written. DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).

A jump is counted when the modal amplitude crosses a*, the amplitude of the stable
branch at its fold U* (the smallest limit cycle the bridge can sustain): above it the
deck is on the galloping branch, below it it is falling back to rest.
"""
from __future__ import annotations

import json
import math
import os
import random
import sys
import time
from datetime import datetime
from pathlib import Path

from bridge_sim.errors import BridgeSimError


def add_arguments(parser):
    g = parser.add_argument_group('wind profile (triangle, bridge seconds)')
    g.add_argument('--low', type=float, default=24.0, help='start and end wind [m/s]')
    g.add_argument('--high', type=float, default=48.0, help='peak wind [m/s]')
    g.add_argument('--rise', type=float, default=3600.0, help='seconds from low to high')
    g.add_argument('--fall', type=float, default=7200.0,
                   help='seconds from high back to low (slow: the jump down is a '
                   'saddle-node passage, delayed in proportion to rate^(2/3))')
    g = parser.add_argument_group('run')
    g.add_argument('--real-time-factor', type=float, default=200.0,
                   help='bridge seconds per wall second (default 200: ~55 s)')
    g.add_argument('--quick', action='store_true',
                   help='real-time factor 2000 (about 6 s); frames every 40 bridge seconds')
    g.add_argument('--initial-amplitude', type=float, default=0.2,
                   help='initial amplitude on the critical mode [m]')
    g.add_argument('--n-intervals', type=int, default=128, help='FD intervals N')
    g.add_argument('--out', default='recordings',
                   help='directory for the bag and the .rrd (default ./recordings)')
    g.add_argument('--view', action='store_true',
                   help='open a Rerun viewer on the .rrd at the end (needs a display)')
    g.add_argument('--no-rerun', action='store_true', help='do not write the .rrd')
    g.add_argument('--report', metavar='FILE.json', help='also write the report as JSON')


class Collector:
    """A sink that keeps the scalar history of the run for the report."""

    def __init__(self):
        self.t, self.wind, self.fd, self.msm, self.steady = [], [], [], [], []
        self.events = []

    def frame(self, f):
        self.t.append(f.sim_time_s)
        self.wind.append(f.wind_speed)
        self.fd.append(f.modal_amplitude_m)
        self.msm.append(f.msm_amplitude_m)
        self.steady.append(f.steady_amplitude_m)

    def event(self, e):
        self.events.append(e)

    def close(self):
        pass


def find_jumps(t, wind, amp, t_peak: float, threshold: float):
    """Wind at the first upward crossing of ``threshold`` before ``t_peak`` and at the
    first downward crossing after it (linear interpolation between frames)."""
    up = down = None
    for i in range(1, len(t)):
        a0, a1 = amp[i - 1], amp[i]
        if up is None and a0 < threshold <= a1:
            up = (i, _interp(wind, i, a0, a1, threshold))
        elif up is not None and down is None and t[i] > t_peak and a0 >= threshold > a1:
            down = (i, _interp(wind, i, a0, a1, threshold))
    return (None if up is None else up[1]), (None if down is None else down[1])


def _amp(a: float) -> str:
    return f'{a:8.3f}' if a >= 0.01 else f'{a:8.1e}'


def _interp(w, i, a0, a1, th):
    s = (th - a0) / (a1 - a0) if a1 != a0 else 1.0
    return w[i - 1] + s * (w[i] - w[i - 1])


def run_demo(args) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.cli.wind import WindPublisher
    from bridge_sim.physics.wind import triangle
    from bridge_sim.ros.node import make_node

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    rtf = 2000.0 if args.quick else args.real_time_factor
    if not (math.isfinite(rtf) and rtf > 0):
        raise BridgeSimError(f'--real-time-factor must be > 0, got {rtf:g}')
    prof = triangle(args.low, args.high, args.rise, args.fall)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    bag = out / f'demo-{stamp}'
    k = 1
    while bag.exists() or bag.with_suffix('.rrd').exists():
        bag = out / f'demo-{stamp}-{k}'
        k += 1
    rrd = None if args.no_rerun else bag.with_name(bag.name + '.rrd')
    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randrange(100, 200))

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    collector = Collector()
    node = wind = None
    try:
        node = make_node(ctx, parameter_overrides=[
            Parameter('real_time_factor', value=float(rtf)),
            Parameter('publish_clock', value=True),
            Parameter('initial_wind_speed', value=float(args.low)),
            Parameter('initial_amplitude', value=float(args.initial_amplitude)),
            Parameter('n_intervals', value=int(args.n_intervals)),
            Parameter('record_path', value=str(bag)),
        ], sinks=[collector])
        rt = node.rt
        msm, l = rt.msm, rt.params.span
        if rrd is not None:
            from msgs_adapter.rerun.view import RerunSink, start_viewer

            rec = start_viewer('save', str(rrd))
            node.sinks.append(RerunSink(rec, rt.params, msm))
        a_star = msm.a_plus(msm.u_star * (1 + 1e-9)) * l
        print(f'bridge_sim demo: {rt.params.source}; critical mode {msm.mode.label}, '
              f'Uc = {msm.Uc:.2f} m/s, U* = {msm.U_star:.2f} m/s, fold amplitude a* = '
              f'{a_star:.2f} m')
        print(f'wind: {prof.name} over {args.rise:g} + {args.fall:g} bridge seconds at '
              f'{rtf:g}x real time (~{prof.duration / rtf:.0f} s); ROS_DOMAIN_ID={domain}, '
              'DDS on localhost', flush=True)
        wind = WindPublisher(prof, prof.duration, context=ctx, rate=20.0, follow_clock=True,
                             quiet=True)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(wind.node)
        t_wall = time.monotonic()
        deadline = t_wall + 30 + 3 * prof.duration / rtf
        while wind.pub.get_subscription_count() == 0 and time.monotonic() < t_wall + 10:
            ex.spin_once(timeout_sec=0.05)
        wind.start()
        last_print = 0.0
        while not (wind.done and rt.sim_time_s >= prof.duration):
            ex.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if rt.diverged:
                raise BridgeSimError(f'the integration diverged: {rt.error}')
            if now > deadline:
                raise BridgeSimError('the demo did not finish in time: the machine may be '
                                     'overloaded (try a lower --real-time-factor)')
            if now - last_print >= 5.0 and collector.t:
                last_print = now
                print(f'  t = {rt.sim_time_s:7.0f}/{prof.duration:.0f} s  wind '
                      f'{rt.wind:5.1f} m/s  deck {_amp(collector.fd[-1])} m  MSM '
                      f'{_amp(collector.msm[-1])} m  {rt.regime()}', flush=True)
        rtf_achieved = rt.sim_time_s / (time.monotonic() - t_wall)
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if wind is not None:
            wind.node.destroy_node()
        rclpy.try_shutdown(context=ctx)

    c = collector
    up, down = find_jumps(c.t, c.wind, c.fd, args.rise, a_star)
    mup, mdown = find_jumps(c.t, c.wind, c.msm, args.rise, a_star)
    i_peak = max(range(len(c.fd)), key=lambda i: c.fd[i])
    rep = {
        'Uc_m_per_s': msm.Uc, 'U_star_m_per_s': msm.U_star, 'fold_amplitude_m': a_star,
        'fd_jump_up_m_per_s': up, 'fd_jump_down_m_per_s': down,
        'msm_jump_up_m_per_s': mup, 'msm_jump_down_m_per_s': mdown,
        'peak_amplitude_m': c.fd[i_peak], 'a_plus_at_peak_m': c.steady[i_peak],
        'wind_at_peak_amplitude_m_per_s': c.wind[i_peak],
        'min_amplitude_m': min(c.fd[: max(1, i_peak)]),
        'frames': len(c.t), 'real_time_factor': rtf, 'real_time_factor_achieved': rtf_achieved,
        'bag': str(bag), 'rrd': None if rrd is None else str(rrd),
    }
    return rep


def _fmt(v, unit='m/s'):
    return 'not reached' if v is None else f'{v:6.2f} {unit}'


def print_report(r: dict):
    def rel(a, b):
        return '' if a is None or b is None else f'({100 * (a / b - 1):+.1f} %)'

    print('\nResult')
    print(f'  jump up    (deck leaves rest):   FD {_fmt(r["fd_jump_up_m_per_s"])}   MSM '
          f'amplitude equation {_fmt(r["msm_jump_up_m_per_s"])} '
          f'{rel(r["fd_jump_up_m_per_s"], r["msm_jump_up_m_per_s"])}   static Uc '
          f'{r["Uc_m_per_s"]:.2f} m/s')
    print(f'  jump down  (deck falls to rest): FD {_fmt(r["fd_jump_down_m_per_s"])}   MSM '
          f'amplitude equation {_fmt(r["msm_jump_down_m_per_s"])}   static U* '
          f'{r["U_star_m_per_s"]:.2f} m/s {rel(r["fd_jump_down_m_per_s"], r["U_star_m_per_s"])}')
    print(f'  amplitude reached: {r["peak_amplitude_m"]:.2f} m at '
          f'{r["wind_at_peak_amplitude_m_per_s"]:.1f} m/s, a+ there {r["a_plus_at_peak_m"]:.2f} m '
          f'{rel(r["peak_amplitude_m"], r["a_plus_at_peak_m"])}; lowest amplitude before '
          f'the jump {r["min_amplitude_m"]:.1e} m')
    print('  The jump up comes well after Uc: below Uc the deck decayed to the amplitude '
          'above, and a slow\n  passage through a Hopf point keeps that memory; the '
          'amplitude equation run under the same wind\n  predicts the same delay. The '
          'jump down is close to U*, delayed slightly by the passage through the fold.')
    print(f'\nFiles\n  bag (rosbag2 MCAP): {r["bag"]}')
    if r['rrd']:
        print(f'  Rerun recording:    {r["rrd"]}   (open with: rerun {r["rrd"]})')
    print(f'  {r["frames"]} frames at real-time factor {r["real_time_factor_achieved"]:.0f}'
          f' (asked {r["real_time_factor"]:g})')


def main(args) -> int:
    rep = run_demo(args)
    print_report(rep)
    if args.report:
        Path(args.report).write_text(json.dumps(rep, indent=2))
    if args.view and rep['rrd']:
        if not os.environ.get('DISPLAY') and not os.environ.get('WAYLAND_DISPLAY'):
            print('no display here: open the .rrd on a machine with one (rerun FILE.rrd)',
                  file=sys.stderr)
        else:
            import subprocess

            subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'rerun'), rep['rrd']])
    ok = rep['fd_jump_up_m_per_s'] is not None and rep['fd_jump_down_m_per_s'] is not None
    if not ok:
        print('the deck did not complete the hysteresis loop with these settings: raise '
              '--high or --initial-amplitude, or slow the ramps', file=sys.stderr)
    return 0 if ok else 1
