"""The hysteresis demo: a suspension bridge meets a rising and falling wind.

    bridge-sim demo                 # about a minute; files under ./recordings/
    bridge-sim demo --view          # also open a Rerun viewer (needs a display)
    bridge-sim demo --quick         # the same run ten times faster (coarser sampling)

Starts the bridge node (the paper's case study, N = 128) fast enough to finish in about a
minute, from a small amplitude on the critical mode; drives a triangle wind from below U*
past Uc and back on wind/speed (following the node's /clock); records every message to a
new MCAP bag under recordings/ and a Rerun .rrd beside it; and reports the winds at which
the deck jumped up and down against Uc and U*, the jumps of the MSM amplitude equation
under the same wind (a slow passage through a subcritical Hopf point is delayed, and the
amplitude equation predicts that too), and the amplitude reached against a+. A jump is
where the modal amplitude crosses a*, the stable branch's amplitude at its fold U*. DDS
stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).

Every option is checked before anything starts (exit 2, one line): --low < --high within
[0, 80] m/s, the node's ranges, an --out that is (or can be made) a directory, a --report
whose directory exists and which is not overwritten unless --force. SIGINT and SIGTERM
stop the run alike: the bag and the .rrd are finalised, named, and the exit is 130.
"""
from __future__ import annotations

import json
import os
import random
import signal
import sys
import time
from pathlib import Path

from bridge_sim.cli import common as C
from bridge_sim.cli.demo_report import (
    Collector,
    Watchdog,
    _amp,
    hysteresis_report,
    new_bag,
    open_viewer,
    print_report,
    run_over,
)
from bridge_sim.cli.demo_sensors import (
    DEMO_SENSOR_RATE,
    _monitoring_parameters,
    sensor_plan,
    shown_frequency_hz,
)
from bridge_sim.cli.rerun_args import add_rerun_args, choose
from bridge_sim.errors import CliError
from bridge_sim.io import check_output_dir, check_output_file, write_file_atomic
from bridge_sim.sim.config import PARAMETERS

NODE_MAX_WIND = PARAMETERS['max_wind_speed'][0]  # [m/s]: the node rejects faster wind


def _node_range(name: str):  # (lo, hi) of a node parameter
    return PARAMETERS[name][2]


#: the triangle demo's options and their defaults: an early-warning run has its own fixed
#: plan (demo_early_warning: the perturbed case study, N = 32, five wind steps), so one of
#: these given with --early-warning would be ignored; it is refused instead
TRIANGLE_DEFAULTS = {'low': 24.0, 'high': 48.0, 'rise': 3600.0, 'fall': 7200.0,
                     'initial_amplitude': 0.2, 'n_intervals': 128, 'view': False}
STEP_HOLD_S = 3600.0  # --step-hold's default (early-warning only)


def add_arguments(parser):
    rtf_lo, rtf_hi = _node_range('real_time_factor')
    n_lo, n_hi = _node_range('n_intervals')
    a_lo, a_hi = _node_range('initial_amplitude')
    speed = C.real(0.0, NODE_MAX_WIND, unit='m/s',
                   hint="the demo's node rejects faster wind: its max_wind_speed")
    seconds = C.real(1.0, 1e7, unit='s')
    g = parser.add_argument_group('wind profile (triangle, bridge seconds)')
    d = TRIANGLE_DEFAULTS
    g.add_argument('--low', type=speed, default=d['low'], help='start and end wind [m/s]')
    g.add_argument('--high', type=speed, default=d['high'],
                   help=f'peak wind [m/s], at most {NODE_MAX_WIND:g}')
    g.add_argument('--rise', type=seconds, default=d['rise'],
                   help='seconds from low to high')
    g.add_argument('--fall', type=seconds, default=d['fall'],
                   help='seconds from high back to low (the jump down lags as rate^(2/3))')
    g = parser.add_argument_group('run')
    g.add_argument('--real-time-factor', type=C.real(rtf_lo, rtf_hi), default=200.0,
                   help=f'bridge seconds per wall second, {rtf_lo:g}-{rtf_hi:g} '
                   '(default 200: ~55 s)')
    g.add_argument('--quick', action='store_true',
                   help='real-time factor 2000 (about 6 s); frames every 40 bridge seconds')
    g.add_argument('--initial-amplitude', type=C.real(a_lo, a_hi, unit='m'),
                   default=d['initial_amplitude'],
                   help=f'initial amplitude on the critical mode [m], {a_lo:g}-{a_hi:g}')
    g.add_argument('--n-intervals', type=C.integer(n_lo, n_hi), default=d['n_intervals'],
                   help=f'FD intervals N, {n_lo}-{n_hi}')
    g.add_argument('--out', default='recordings', help='directory for the bag and the .rrd '
                   '(default ./recordings; created if needed)')
    g.add_argument('--view', action='store_true',
                   help='open a Rerun viewer on the saved .rrd at the end (needs a display)')
    add_rerun_args(parser, 'the view is saved next to the bag (OUT/demo-STAMP.rrd); '
                   '--save puts it elsewhere, --spawn/--serve/--connect stream it live')
    g = parser.add_argument_group('monitoring (turbulence and virtual sensors)')
    t_lo, t_hi = _node_range('turbulence_intensity')
    g.add_argument('--turbulence', type=C.real(t_lo, t_hi), default=0.0, metavar='I',
                   help="turbulence intensity sigma_u/U (Kaimal, Davenport; 0 = the paper's "
                   'steady wind, 0.1 typical): the deck is buffeted and jumps 0-3 m/s above '
                   'Uc; three accelerometers (never below 5 x the highest mode they show: a '
                   'faster run is slowed to keep them so) feed the alarm and the PSD')
    g.add_argument('--turbulence-seed', type=C.integer(0, 2**31 - 1), default=0,
                   help='seed of the turbulent field (default 0)')
    g.add_argument('--early-warning', action='store_true',
                   help='instead of the triangle: turbulent wind (0.1 unless --turbulence) in '
                   'hour-long steps from 0.45 to 0.85 Uc, the monitor node forecasting '
                   'galloping from the sensors alone, against Uc and the FD Hopf point, '
                   'and its twin calibrated from the design file; exit 0 when the run '
                   'ends with a forecast of the critical wind from either (the data-only '
                   "damping trends or the twin: the last line says which, the report's "
                   'warning_from too), 1 when neither gives one')
    g.add_argument('--step-hold', type=C.real(600.0, 36000.0, unit='s'), default=STEP_HOLD_S,
                   metavar='SECONDS', help='with --early-warning: bridge seconds per wind '
                   'step (default 3600; the first 600, or a quarter if less, are left out)')
    g = parser.add_argument_group('output')
    g.add_argument('--report', metavar='FILE.json',
                   help='also write the report as JSON (its directory must exist)')
    g.add_argument('--force', action='store_true',
                   help='let --report replace an existing file')


def check_args(args) -> tuple[float, Path, Path | None]:
    """Everything checked before any work: (real-time factor, --out, --report)."""
    if getattr(args, 'ros_args', None):
        raise CliError('demo takes no --ros-args: its node is set up by the options '
                             '(see bridge-sim demo --help), or use bridge-sim run')
    if not args.low < args.high:
        raise CliError(f'--low ({args.low:g} m/s) must be below --high '
                             f'({args.high:g} m/s): the wind rises from low to high')
    if args.early_warning:
        given = [f'--{n.replace("_", "-")}' for n, v in TRIANGLE_DEFAULTS.items()
                 if getattr(args, n) != v]
        if given:
            raise CliError(f'{", ".join(given)}: not used by --early-warning (its run is fixed: '
                           'the case study perturbed, N = 32, five wind steps from 0.45 to '
                           '0.85 Uc); its own options are --step-hold, --turbulence, '
                           '--turbulence-seed and --real-time-factor or --quick')
    elif args.step_hold != STEP_HOLD_S:
        raise CliError('--step-hold is for --early-warning (the wind steps it holds); the '
                       'triangle demo takes --low, --high, --rise and --fall')
    rtf = 2000.0 if args.quick else args.real_time_factor
    report = None
    if args.report is not None:
        report = check_output_file(args.report, '--report', force=args.force)
    out = check_output_dir(args.out, '--out', create=False)
    choice = choose(args, 'save', Path('demo.rrd'))  # contradictory flags: refused now
    if choice is not None and choice.mode == 'save' and args.save is not None:
        check_output_file(args.save, '--save', force=args.force)
    if report is not None and report.resolve() in (out.resolve(),):
        raise CliError('--report must be a file, not the --out directory')
    return rtf, out, report


def run_demo(args, rtf: float, out: Path, stop: C.StopSignals) -> dict:
    from rclpy.parameter import Parameter

    from bridge_sim.physics.wind.profiles import triangle
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.node import make_node
    from bridge_sim.ros.wind_publisher import WindPublisher

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    prof = triangle(args.low, args.high, args.rise, args.fall)
    rate = DEMO_SENSOR_RATE
    if args.turbulence:
        from bridge_sim.physics.model.params import BridgeParams

        rate, rtf, note = sensor_plan(rtf, shown_frequency_hz(BridgeParams.case_study()))
        if note:
            print(f'bridge_sim demo: {note}', flush=True)
    bag, rrd, choice = new_bag(out, 'demo', args)
    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randrange(100, 200))

    collector = Collector()
    progress = C.Progress(5.0)
    node = rt = None
    with RosSession(domain_id=domain, prog='bridge-sim-demo') as ros:
        try:
            node = make_node(ros.context, parameter_overrides=[
                Parameter('real_time_factor', value=float(rtf)),
                Parameter('publish_clock', value=True),
                Parameter('initial_wind_speed', value=float(args.low)),
                Parameter('initial_amplitude', value=float(args.initial_amplitude)),
                Parameter('n_intervals', value=int(args.n_intervals)),
                Parameter('record_path', value=str(bag)),
                *_monitoring_parameters(args, rate),
            ], sinks=[collector])
            ros.add(node)
            rt = node.rt
            msm, l = rt.msm, rt.params.span
            if choice is not None:
                from bridge_sim.sim.description import natural_frequencies_hz
                from msgs_adapter.rerun import RerunSink

                node.sinks.append(RerunSink(choice.start(), rt.params, msm,
                                            natural_frequencies=natural_frequencies_hz(
                                                rt.params)))
            if not msm.u_star == msm.u_star:  # NaN: no turning point (not subcritical)
                raise CliError(f'the demo needs a subcritical bridge (a hysteresis '
                                     f'loop); this one is {msm.kind}')
            a_star = msm.a_plus(msm.u_star * (1 + 1e-9)) * l
            print(f'bridge_sim demo: {rt.params.source}; critical mode {msm.mode.label}, '
                  f'Uc = {msm.Uc:.2f} m/s, U* = {msm.U_star:.2f} m/s, fold amplitude a* = '
                  f'{a_star:.2f} m')
            print(f'wind: {prof.name} over {args.rise:g} + {args.fall:g} bridge seconds at '
                  f'{rtf:g}x real time (~{prof.duration / rtf:.0f} s); ROS_DOMAIN_ID={domain}'
                  ', DDS on localhost', flush=True)
            wind = WindPublisher(prof, prof.duration, context=ros.context, rate=20.0,
                                 follow_clock=True, quiet=True)
            ros.add(wind.node)
            t_wall = time.monotonic()
            ros.spin(until=lambda: stop.stopped or wind.pub.get_subscription_count() > 0,
                     timeout_s=10.0)
            wind.start()
            watch = Watchdog()

            def finished() -> bool:
                if run_over(stop, rt):
                    return True
                watch.check((min(rt.sim_time_s, prof.duration), wind.done),
                            lambda: f'bridge time {rt.sim_time_s:.0f} of '
                                    f'{prof.duration:.0f} s')
                if collector.t:
                    progress.maybe(lambda: f'  t = {rt.sim_time_s:7.0f}/{prof.duration:.0f} '
                                   f's  wind {rt.wind:5.1f} m/s  deck '
                                   f'{_amp(collector.fd[-1])} m  MSM '
                                   f'{_amp(collector.msm[-1])} m  {rt.regime()}')
                return wind.done and rt.sim_time_s >= prof.duration

            if ros.spin(until=finished) == 'signal' and not stop.stopped:
                stop.signum = signal.SIGINT  # rclpy saw the signal first
            rtf_achieved = rt.sim_time_s / max(time.monotonic() - t_wall, 1e-9)
        finally:
            if node is not None:
                node.close()  # finalises the bag and the .rrd, whatever happened

    files = {'bag': str(bag), 'rrd': None if rrd is None else str(rrd)}
    if stop.stopped:
        return {'stopped_by': stop.name, 'sim_time_s': 0.0 if rt is None else rt.sim_time_s,
                'duration_s': prof.duration, 'frames': len(collector.t), **files}
    return hysteresis_report(collector, msm, a_star, args, {
        'sensor_rate_hz': rate if args.turbulence else None, 'real_time_factor': rtf,
        'real_time_factor_achieved': rtf_achieved, **files})


def main(args) -> int:
    rtf, out, report = check_args(args)
    from bridge_sim.io import inputs_checked

    inputs_checked('demo')
    if args.early_warning:
        from bridge_sim.cli.demo_early_warning import early_warning_main

        return early_warning_main(args, rtf, out, report)
    with C.StopSignals() as stop:
        rep = run_demo(args, rtf, out, stop)
    if 'stopped_by' in rep:
        files = rep['bag'] + (f' and {rep["rrd"]}' if rep['rrd'] else '')
        print(f'bridge-sim demo: stopped by {rep["stopped_by"]} at t = {rep["sim_time_s"]:.0f}'
              f' of {rep["duration_s"]:.0f} bridge seconds ({rep["frames"]} frames); '
              f'finalised: {files}', file=sys.stderr, flush=True)
        return C.SIGNAL_EXIT
    print_report(rep)
    if report is not None:
        write_file_atomic(report, json.dumps(rep, indent=2) + '\n', force=args.force,
                            flag='--report')
        print(f'  report (JSON):      {report}')
    if args.view and rep['rrd']:
        open_viewer(rep['rrd'])
    ok = rep['fd_jump_up_m_per_s'] is not None and rep['fd_jump_down_m_per_s'] is not None
    if not ok:
        print('the deck did not complete the hysteresis loop with these settings: raise '
              '--high or --initial-amplitude, or slow the ramps', file=sys.stderr)
    return 0 if ok else 1
