"""`bridge-sim demo --early-warning`: the galloping forecast from the sensors, live.

Exit 0 when the run ends with a forecast of the critical wind from the data-only trends
or from the twin (``outcome``: the last line says which), 1 when neither gives one.

The bridge node (case study, N = 32, turbulence 0.1 unless --turbulence says otherwise,
three accelerometers) meets a turbulent wind rising in steps of one hour of bridge time
from 0.45 to 0.85 Uc, applied on bridge time (``BridgeRuntime.follow_wind``: the same seed
gives the same figures whatever the machine's speed); the monitor node, which sees only
the sensors and wind/speed, identifies 49 minutes of each step (the first 10 are the
transient, the last one a guard) and forecasts the critical wind after each, set against
Uc (the MSM) and the FD model's Hopf point at N = 32. The monitor is fed in process by
the bridge node (the bytes it publishes, as its recorder gets them): every sample, so the
same seed gives the same windows and figures to 1e-9 under any load. About a minute or
two of wall time at the default 200x (5 h of bridge time); the bag and the view (.rrd)
are kept.

The calibrated twin (issue 32.4, ``demo_twin``): the bridge simulated is the case study
with its structural damping and A1 off by factors seeded by --turbulence-seed (printed,
and written as ``<bag>-truth.yaml``); the monitor gets the case study's own file
(``<bag>-design.yaml``) as ``config_file``, recalibrates it after each window and
publishes the twin beside the data-only forecast; the view shows the predicted a(U) with
its band and the operating point; the report sets both against the truth.
"""
from __future__ import annotations

import os
import random
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

# no progress (bridge time, windows) for STALL_S wall seconds ends a run
from bridge_sim.cli.demo_report import STALL_S

FRACTIONS = (0.45, 0.55, 0.65, 0.75, 0.85)  # of the MSM Uc
HOLD_S = 3600.0     # bridge seconds per step (--step-hold)
SETTLE_S = 600.0    # the start of each step left out (1/(zeta omega) <= 230 s here)
GUARD_S = 60.0      # and its end: a wind reading is stamped on arrival (the next one early)
N_INTERVALS = 32    # FD grid: 0.1 % off the N = 128 Hopf wind, four times faster
TURBULENCE = 0.1
PUBLISH_RATE = 10.0  # Hz: the deck is not what this demo shows; fewer, longer ticks


def truth(params):
    """(MSM critical mode, its Uc [m/s], the FD Hopf wind at N_INTERVALS [m/s])."""
    from bridge_sim.physics.fd.linear import fd_hopf
    from bridge_sim.physics.model.msm import critical_mode

    a = critical_mode(params, 2)
    h = fd_hopf(params, N_INTERVALS, a.mode, -a.d0 / a.d1)
    return a, float(a.Uc), float(params.U_from_u(h.u))


@dataclass(frozen=True)
class Plan:
    """What a run is: the truth, the wind steps, the sensors and the windows."""

    crit: object            # the MSM critical mode (msm.critical_mode)
    uc: float               # its Uc [m/s]
    uc_fd: float            # the FD Hopf wind at N_INTERVALS [m/s]
    speeds: tuple           # the steps' winds [m/s] (fractions of the truth's Uc)
    hold: float             # bridge seconds per step
    settle: float           # the start of each step left out [s]
    guard: float            # and its end [s]
    profile: object         # the wind profile (steps on bridge time)
    turbulence: float
    rate: float             # sensor rate [Hz]
    rtf: float              # real-time factor (as the sensors allow)
    note: str | None        # why the factor was lowered, if it was
    design: object = None   # the design file's bridge (the case study): the monitor's
    real: object = None     # the simulated truth (demo_twin.perturbed)
    factors: dict | None = None  # truth / design of each perturbed parameter


def plan_run(args, rtf: float) -> Plan:
    """The run ``args`` ask for (``--step-hold``, ``--turbulence``) at factor ``rtf``."""
    from bridge_sim.cli.demo_sensors import sensor_plan, shown_frequency_hz
    from bridge_sim.cli.demo_twin import perturbed
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.physics.wind.profiles import steps

    design = BridgeParams.case_study()
    params, factors = perturbed(design, getattr(args, 'turbulence_seed', 0))
    crit, uc, uc_fd = truth(params)
    speeds = tuple(f * uc for f in FRACTIONS)
    hold = float(getattr(args, 'step_hold', HOLD_S))
    # the lowest rate that shows the modes (>= 5 x S1): each Imu message costs the node
    rate, rtf, note = sensor_plan(rtf, shown_frequency_hz(params), prefer_lowest=True)
    return Plan(crit, uc, uc_fd, speeds, hold, min(SETTLE_S, 0.25 * hold),
                min(GUARD_S, 0.05 * hold), steps(list(speeds), hold),
                args.turbulence or TURBULENCE, rate, rtf, note, design, params, factors)


class Windows:
    """The monitor's ``on_update``: one row a window (the report's), a line printed, and
    the early-warning view (Rerun) updated when there is one."""

    def __init__(self, plan: Plan, view=None):
        self.plan, self.view = plan, view
        self.rows: list = []

    def __call__(self, result, outlook, reason):
        fc = outlook.forecast
        self.rows.append({'window': None if result is None else result.to_dict(),
                          'reason': reason,
                          'forecast': None if fc is None else fc.to_dict(),
                          'forecast_reason': outlook.reason,
                          'cautions': [c.to_dict() for c in outlook.cautions]})
        print(f'  {self.line(result, fc, reason)}', flush=True)
        if self.view is not None:
            self.view.update(result, outlook)

    def line(self, result, fc, reason) -> str:
        if result is None:
            return f'window skipped: {reason}'
        f_crit = self.plan.crit.frequency_hz
        m = min(result.modes, key=lambda m: abs(m.frequency_hz - f_crit), default=None)
        seen = 'critical mode not identified' if m is None else (
            f'{m.frequency_hz:.4f} Hz, damping {m.damping_ratio:.4f} +- '
            f'{m.damping_ratio_std:.4f}')
        fct = (f'forecast {fc.critical_wind_m_per_s:.1f} m/s [{fc.low_m_per_s:.1f}, '
               f'{fc.high_m_per_s:.1f}]' if fc is not None else 'no forecast yet')
        return f'wind {result.wind_m_per_s or 0:5.2f} m/s: {seen}; {fct}'


def _bridge_node(ros, plan: Plan, bag: Path, seed: int, truth_file: Path):
    """The bridge node (the truth's file), paused, following the wind steps on bridge
    time."""
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import make_node

    node = make_node(ros.context, parameter_overrides=[
        Parameter('config_file', value=str(truth_file)),
        Parameter('real_time_factor', value=float(plan.rtf)),
        Parameter('publish_clock', value=True),
        Parameter('publish_rate', value=PUBLISH_RATE),
        Parameter('initial_wind_speed', value=float(plan.speeds[0])),
        Parameter('initial_amplitude', value=0.0),
        Parameter('n_intervals', value=N_INTERVALS),
        Parameter('record_path', value=str(bag)),
        Parameter('turbulence_intensity', value=float(plan.turbulence)),
        Parameter('turbulence_seed', value=int(seed)),
        Parameter('sensors', value=True),
        Parameter('sensor_rate', value=float(plan.rate))])
    node.rt.follow_wind(plan.profile)  # a wind topic lands where its tick was (3711, 3620 s)
    node.loop.paused = True  # until the wind reaches the node
    return ros.add(node)


def _monitor_node(ros, plan: Plan, node, on_update, design_file: Path, on_twin=None):
    """The monitor, fed in process by the bridge node (``MonitorNode(in_process=True)``):
    every Imu sample and each wind reading at the bridge time the node received it,
    whatever the load (over DDS a stalled subscriber loses samples, best effort or
    reliable: the Imu topics' first window once differed by 0.6 % in damping between
    two runs with bit-identical recordings)."""
    from rclpy.parameter import Parameter

    from bridge_sim.ros.monitor import MonitorNode

    mon = MonitorNode(context=ros.context, on_update=on_update, in_process=True,
                      on_twin=on_twin, parameter_overrides=[
                          Parameter('config_file', value=str(design_file)),
                          Parameter('window_s', value=plan.hold - plan.settle - plan.guard),
                          Parameter('hop_s', value=plan.hold),
                          Parameter('start_delay_s', value=plan.settle),
                          Parameter('fmin_hz', value=0.5 * plan.crit.frequency_hz),
                          Parameter('fmax_hz', value=min(2.0, 0.4 * plan.rate))])
    mon.align(node.loop.start_ns)  # windows at the same bridge times in every run
    node.add_tap(mon.tap())
    return ros.add(mon)


def _drive(ros, plan: Plan, node, windows: Windows, stop) -> None:
    """Start the wind, run the bridge through the steps, until every window is in."""
    from bridge_sim.cli.demo_report import Watchdog, run_over
    from bridge_sim.ros.wind_publisher import WindPublisher

    prof = plan.profile
    wind = WindPublisher(prof, prof.duration, context=ros.context, rate=20.0,
                         follow_clock=True, quiet=True)
    wind.clock0 = node.loop.start_ns  # profile time = bridge time (the /clock's)
    ros.add(wind.node)
    ros.spin(until=lambda: stop.stopped or wind.pub.get_subscription_count() > 0,
             timeout_s=30.0)
    wind.start()
    node.loop.pause(False)
    rt = node.rt
    watch = Watchdog(STALL_S)

    def finished() -> bool:
        if run_over(stop, rt):
            return True
        # bridge time past the profile's end is no progress: the windows are then due
        watch.check((min(rt.sim_time_s, prof.duration), len(windows.rows)),
                    lambda: f'bridge time {rt.sim_time_s:.0f} of {prof.duration:.0f} s, '
                            f'{len(windows.rows)} of {len(FRACTIONS)} windows')
        if rt.sim_time_s >= prof.duration and not node.loop.paused:
            # the steps are over: the bridge waits for the last windows (the worker also
            # recalibrates the twin), so the bag ends with the steps at any speed
            node.loop.pause(True)
        return wind.done and rt.sim_time_s >= prof.duration and \
            len(windows.rows) >= len(FRACTIONS)

    if ros.spin(until=finished) == 'signal' and not stop.stopped:
        stop.signum = signal.SIGINT


def run_early_warning(args, rtf: float, out: Path, stop) -> dict:
    """Run the demo (see the module docstring); the report (a dict), or what was done
    when a signal stopped it."""
    from bridge_sim.cli.demo_report import new_bag
    from bridge_sim.ros.lifecycle import RosSession

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from bridge_sim.cli.demo_twin import TwinRows, write_files

    plan = plan_run(args, rtf)
    bag, rrd, choice = new_bag(out, 'early-warning', args)
    design_file, truth_file = write_files(bag, plan.design, plan.real, plan.factors,
                                          args.turbulence_seed)
    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randrange(100, 200))
    said = ', '.join(f'{n} x {f:.3f}' for n, f in plan.factors.items())
    print(f'bridge_sim demo --early-warning: the case study with {said} (seed '
          f'{args.turbulence_seed}; the monitor calibrates the unperturbed design file '
          f'{design_file.name}), critical {plan.crit.mode.label} '
          f'at {plan.crit.frequency_hz:.4f} Hz, Uc = {plan.uc:.2f} m/s (MSM), '
          f'{plan.uc_fd:.2f} m/s (FD Hopf, N = {N_INTERVALS}); wind '
          f'{", ".join(f"{u:.1f}" for u in plan.speeds)} m/s, {plan.hold:g} s each, '
          f'turbulence {plan.turbulence:g}; sensors at {plan.rate:g} Hz; {plan.rtf:g}x '
          f'real time (~{plan.profile.duration / plan.rtf:.0f} s); ROS_DOMAIN_ID={domain}',
          flush=True)
    if plan.note:
        print(f'  {plan.note}', flush=True)
    viewer = None
    if choice is not None:
        from msgs_adapter.rerun.early_warning import EarlyWarningView, blueprint

        viewer = choice.start(application_id='bridge_sim_early_warning',
                              blueprint=blueprint(twin=True))
    view = None if viewer is None else EarlyWarningView(viewer.rec)
    windows = Windows(plan, view)
    twins = TwinRows(plan.uc, view)
    node = mon = None
    t_wall = time.monotonic()
    with RosSession(domain_id=domain, prog='bridge-sim-demo') as ros:
        try:
            node = _bridge_node(ros, plan, bag, args.turbulence_seed, truth_file)
            mon = _monitor_node(ros, plan, node, windows, design_file, twins)
            _drive(ros, plan, node, windows, stop)
            if not stop.stopped:
                _last_recalibration(ros, mon, windows, twins, stop)
            achieved = node.rt.sim_time_s / max(time.monotonic() - t_wall, 1e-9)
        finally:
            if mon is not None:
                mon.close()
            if node is not None:
                node.close()
            if viewer is not None:
                viewer.close()
    files = {'bag': str(bag), 'rrd': None if rrd is None else str(rrd)}
    if stop.stopped:
        return {'stopped_by': stop.name, 'sim_time_s': node.rt.sim_time_s if node else 0.0,
                'duration_s': plan.profile.duration, 'frames': len(windows.rows), **files}
    rep = report(plan, args, windows.rows, mon.status(), achieved,
                 time.monotonic() - t_wall, files)
    rep['twin'] = twin_report(plan, twins.rows, design_file, truth_file)
    rep['warning_from'] = warning_sources(rep)
    return rep


def _last_recalibration(ros, mon, windows, twins, stop) -> None:
    """Wait for the last window's recalibration: a second or two idle, minutes on a loaded
    machine (CPU work in the monitor's worker, bounded by its samples), so no deadline
    while it runs; the run went on after STALL_S with the last recalibration missing from
    the report, silently. Once the worker is idle, a row still missing after STALL_S is
    said and left out."""
    idle_since = [None]

    def done() -> bool:
        if stop.stopped:
            return True
        if not mon.twin.idle:
            idle_since[0] = None
            return False
        if len(twins.rows) >= len(windows.rows):
            return True
        idle_since[0] = idle_since[0] or time.monotonic()
        return time.monotonic() - idle_since[0] > STALL_S

    ros.spin(until=done)
    if not stop.stopped and len(twins.rows) < len(windows.rows):
        print(f'bridge-sim demo: {len(windows.rows) - len(twins.rows)} recalibration(s) '
              f'did not come back; the report has {len(twins.rows)} of '
              f'{len(windows.rows)}', file=sys.stderr, flush=True)


def twin_report(plan: Plan, rows: list, design_file: Path, truth_file: Path) -> dict:
    """The twin's part of the report: the truth, the design, each recalibration's
    forecast (Uc, band, fold, kind) and the last monitor/twin document."""
    from bridge_sim.physics.model.msm import critical_mode

    d = critical_mode(plan.design, 2)
    return {'design_file': str(design_file), 'truth_file': str(truth_file),
            'factors': plan.factors, 'Uc_design_m_per_s': float(d.Uc),
            'Uc_truth_m_per_s': plan.uc,
            'U_star_truth_m_per_s': float(plan.crit.U_star),
            'recalibrations': [None if r.get('forecast') is None else {
                'windows': r['calibrated_windows'],
                'critical_wind_m_per_s': r['forecast']['critical_wind_m_per_s'],
                'fold_wind_m_per_s': r['forecast']['fold_wind_m_per_s'],
                'bifurcation': r['forecast']['bifurcation']} for r in rows],
            'last': rows[-1] if rows else None}


def report(plan: Plan, args, rows, status, achieved: float, wall_s: float,
           files: dict) -> dict:
    """The run's report (``--report`` writes it as JSON)."""
    level, message, _ = status
    return {'mode': 'early-warning', 'Uc_m_per_s': plan.uc, 'Uc_fd_m_per_s': plan.uc_fd,
            'critical_mode': plan.crit.mode.label,
            'critical_frequency_hz': plan.crit.frequency_hz,
            'winds_m_per_s': list(plan.speeds), 'hold_s': plan.hold,
            'settle_s': plan.settle, 'n_intervals': N_INTERVALS,
            'turbulence_intensity': plan.turbulence,
            'turbulence_seed': args.turbulence_seed, 'sensor_rate_hz': plan.rate,
            'windows': rows, 'forecast': rows[-1]['forecast'] if rows else None,
            'forecast_reason': rows[-1]['forecast_reason'] if rows else 'no window',
            'diagnostics_level': level, 'diagnostics_message': message,
            'real_time_factor': plan.rtf, 'real_time_factor_achieved': achieved,
            'wall_s': wall_s, **files}


def print_report(r: dict) -> None:
    print('\nResult (forecast from the sensors and the wind topic alone)')
    for i, row in enumerate(r['windows']):
        fc = row['forecast']
        w = row['window']
        wind = f'{w["wind_m_per_s"]:5.2f} m/s' if w and w['wind_m_per_s'] else '   -    '
        if fc is None:
            why = row['forecast_reason'].removeprefix('no forecast: ').split('; ')[0]
            print(f'  after step {i + 1} ({wind}): no forecast ({why[:160]})')
            continue
        u, lo, hi = fc['critical_wind_m_per_s'], fc['low_m_per_s'], fc['high_m_per_s']
        print(f'  after step {i + 1} ({wind}): {u:6.2f} m/s [{lo:.2f}, {hi:.2f}], band '
              f'{hi - lo:.2f} m/s wide; against Uc {100 * (u / r["Uc_m_per_s"] - 1):+.1f} %,'
              f' the FD Hopf point {100 * (u / r["Uc_fd_m_per_s"] - 1):+.1f} %')
    fc = r['forecast']
    held = fc is not None and fc['low_m_per_s'] <= r['Uc_fd_m_per_s'] <= fc['high_m_per_s']
    print(f'  Uc = {r["Uc_m_per_s"]:.2f} m/s (MSM), FD Hopf point {r["Uc_fd_m_per_s"]:.2f} '
          f'm/s (N = {r["n_intervals"]})' + ('' if fc is None else (
              f'; the final 90 % band {"holds" if held else "misses"} the FD Hopf point')))
    print(f'  monitor /diagnostics: {r["diagnostics_level"].upper()}: '
          f'{r["diagnostics_message"]}')
    tw = r.get('twin')
    last = tw and tw['last']
    if last is not None and last.get('forecast') is not None:
        c = last['forecast']['critical_wind_m_per_s']
        f = last['forecast']['fold_wind_m_per_s']
        band = '' if c['low'] is None else f" [{c['low']:.2f}, {c['high']:.2f}]"
        held = c['low'] is not None and c['low'] <= tw['Uc_truth_m_per_s'] <= c['high']
        fold = '' if f['value'] is None else f", U* {f['value']:.2f} m/s (truth " \
            f"{tw['U_star_truth_m_per_s']:.2f})"
        print(f"  twin (calibrated from the design file, Uc {tw['Uc_design_m_per_s']:.2f} "
              f"m/s): Uc {c['value']:.2f} m/s{band} against the truth's "
              f"{tw['Uc_truth_m_per_s']:.2f} ({'held' if held else 'missed'} by the band)"
              + fold)
    elif tw is not None:
        print(f"  twin: none ({last and last.get('reason')})")
    print(f'  recording: {r["bag"]}' + (f'   view: {r["rrd"]}' if r['rrd'] else ''))
    print(f'  {r["wall_s"]:.0f} s wall at real-time factor {r["real_time_factor_achieved"]:.0f}'
          f' (asked {r["real_time_factor"]:g})')


def early_warning_main(args, rtf, out, report) -> int:
    import json
    import sys

    from bridge_sim.cli import common as C
    from bridge_sim.cli.demo_report import _stopped
    from bridge_sim.io import write_file_atomic

    with C.StopSignals() as stop:
        rep = run_early_warning(args, rtf, out, stop)
    if 'stopped_by' in rep:
        return _stopped(rep)
    print_report(rep)
    if report is not None:
        write_file_atomic(report, json.dumps(rep, indent=2) + '\n', force=args.force,
                          flag='--report')
        print(f'  report (JSON): {report}')
    code, said = outcome(rep)
    print(said, file=sys.stderr if code else sys.stdout)
    return code


def warning_sources(rep: dict) -> list:
    """Which forecasts of the critical wind the run ended with, in order: 'data-only'
    (the monitor's damping trends, ``report['forecast']``) and 'twin' (the calibrated
    model's, ``report['twin']['last']['forecast']``)."""
    last = (rep.get('twin') or {}).get('last') or {}
    return [name for name, fc in (('data-only', rep.get('forecast')),
                                  ('twin', last.get('forecast'))) if fc is not None]


def outcome(rep: dict) -> tuple[int, str]:
    """(exit code, the closing line) of a finished run. The demo is meant to show an
    early warning, a forecast of the wind at which the bridge gallops: it succeeded (0)
    when the run ended with one from either source (``warning_sources``), and says
    which; it failed (1) when neither gave one, with each one's reason."""
    got = warning_sources(rep)
    why = rep['forecast_reason'].removeprefix('no forecast: ')
    last = (rep.get('twin') or {}).get('last') or {}
    if got == ['data-only', 'twin']:
        return 0, 'early warning: forecasts from the data-only trends and from the twin'
    if got == ['twin']:
        return 0, (f'early warning: from the twin only (the data-only trends gave no '
                   f'forecast: {why})')
    if got == ['data-only']:
        return 0, (f"early warning: from the data-only trends only (the twin gave no "
                   f"forecast: {last.get('reason') or 'no recalibration'})")
    return 1, (f"no forecast: data-only: {why}; twin: "
               f"{last.get('reason') or 'no recalibration'}")
