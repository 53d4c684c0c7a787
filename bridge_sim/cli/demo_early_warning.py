"""`bridge-sim demo --early-warning`: the galloping forecast from the sensors, live.

The bridge node (case study, N = 32, turbulence 0.1 unless --turbulence says otherwise,
three accelerometers) meets a turbulent wind rising in steps of one hour of bridge time
from 0.45 to 0.85 Uc, applied on bridge time (``BridgeRuntime.follow_wind``: the same seed
gives the same figures whatever the machine's speed); the monitor node, which sees only
the sensors and wind/speed, identifies 49 minutes of each step (the first 10 are the
transient, the last one a guard) and forecasts the critical wind after each, set against
Uc (the MSM) and the FD model's Hopf point at N = 32. About a minute or two of wall time
at the default 200x (5 h of bridge time); the bag and the view (.rrd) are kept.
"""
from __future__ import annotations

import os
import random
import signal
import threading
import time
from pathlib import Path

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


def _spin_thread(executor, stop: threading.Event):
    from bridge_sim.ros.lifecycle import spin_once

    def loop():
        try:
            while not stop.is_set() and spin_once(executor, 0.02):
                pass
        except KeyboardInterrupt:
            pass
    t = threading.Thread(target=loop, name='monitor-executor', daemon=True)
    t.start()
    return t


def run_early_warning(args, rtf: float, out: Path, stop) -> dict:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.cli.demo_sensors import sensor_plan, shown_frequency_hz
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.physics.wind.profiles import steps
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.monitor import MonitorNode
    from bridge_sim.ros.node import make_node
    from bridge_sim.ros.wind_publisher import WindPublisher

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    params = BridgeParams.case_study()
    crit, uc, uc_fd = truth(params)
    speeds = [f * uc for f in FRACTIONS]
    hold = float(getattr(args, 'step_hold', HOLD_S))
    settle, guard = min(SETTLE_S, 0.25 * hold), min(GUARD_S, 0.05 * hold)
    prof = steps(speeds, hold)
    turb = args.turbulence or TURBULENCE
    # the lowest rate that shows the modes (>= 5 x S1): each Imu message costs the node
    rate, rtf, note = sensor_plan(rtf, shown_frequency_hz(params), prefer_lowest=True)
    from bridge_sim.cli.demo_report import new_bag, run_over

    bag, rrd, choice = new_bag(out, 'early-warning', args)
    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randrange(100, 200))
    print(f'bridge_sim demo --early-warning: case study, critical {crit.mode.label} at '
          f'{crit.frequency_hz:.4f} Hz, Uc = {uc:.2f} m/s (MSM), {uc_fd:.2f} m/s (FD Hopf, '
          f'N = {N_INTERVALS}); wind {", ".join(f"{u:.1f}" for u in speeds)} m/s, '
          f'{hold:g} s each, turbulence {turb:g}; sensors at {rate:g} Hz; {rtf:g}x real '
          f'time (~{prof.duration / rtf:.0f} s); ROS_DOMAIN_ID={domain}', flush=True)
    if note:
        print(f'  {note}', flush=True)
    rows, view, viewer = [], None, None
    if choice is not None:
        from msgs_adapter.rerun.early_warning import EarlyWarningView, blueprint

        viewer = choice.start(application_id='bridge_sim_early_warning',
                              blueprint=blueprint())
        view = EarlyWarningView(viewer.rec)

    def on_update(result, outlook, reason):
        fc = outlook.forecast
        rows.append({'window': None if result is None else result.to_dict(),
                     'reason': reason,
                     'forecast': None if fc is None else fc.to_dict(),
                     'forecast_reason': outlook.reason,
                     'cautions': [c.to_dict() for c in outlook.cautions]})
        if result is None:
            print(f'  window skipped: {reason}', flush=True)
        else:
            m = min(result.modes, key=lambda m: abs(m.frequency_hz - crit.frequency_hz),
                    default=None)
            seen = 'critical mode not identified' if m is None else (
                f'{m.frequency_hz:.4f} Hz, damping {m.damping_ratio:.4f} +- '
                f'{m.damping_ratio_std:.4f}')
            fct = (f'forecast {fc.critical_wind_m_per_s:.1f} m/s [{fc.low_m_per_s:.1f}, '
                   f'{fc.high_m_per_s:.1f}]' if fc is not None else 'no forecast yet')
            print(f'  wind {result.wind_m_per_s or 0:5.2f} m/s: {seen}; {fct}', flush=True)
        if view is not None:
            view.update(result, outlook)

    node = mon = None
    halt = threading.Event()
    spinner = None
    t_wall = time.monotonic()
    with RosSession(domain_id=domain, prog='bridge-sim-demo') as ros:
        try:
            node = make_node(ros.context, parameter_overrides=[
                Parameter('real_time_factor', value=float(rtf)),
                Parameter('publish_clock', value=True),
                Parameter('publish_rate', value=PUBLISH_RATE),
                Parameter('initial_wind_speed', value=float(speeds[0])),
                Parameter('initial_amplitude', value=0.0),
                Parameter('n_intervals', value=N_INTERVALS),
                Parameter('record_path', value=str(bag)),
                Parameter('turbulence_intensity', value=float(turb)),
                Parameter('turbulence_seed', value=int(args.turbulence_seed)),
                Parameter('sensors', value=True),
                Parameter('sensor_rate', value=float(rate))])
            node.rt.follow_wind(prof)  # a wind topic lands where its tick was (3711 s, 3620 s)
            node.loop.paused = True  # until the monitor and the wind are connected
            ros.add(node)
            mon = MonitorNode(context=ros.context, on_update=on_update, parameter_overrides=[
                Parameter('use_sim_time', value=True),  # the wind on the sensors' clock
                Parameter('window_s', value=hold - settle - guard),
                Parameter('hop_s', value=hold),
                Parameter('start_delay_s', value=settle),
                Parameter('fmin_hz', value=0.5 * crit.frequency_hz),
                Parameter('fmax_hz', value=min(2.0, 0.4 * rate))])
            # the monitor spins apart, as it would in its own process: one executor runs
            # one callback per spin, too few for the bursts of Imu messages of each tick
            ex2 = SingleThreadedExecutor(context=ros.context)
            ex2.add_node(mon)
            spinner = _spin_thread(ex2, halt)
            wind = WindPublisher(prof, prof.duration, context=ros.context, rate=20.0,
                                 follow_clock=True, quiet=True)
            wind.clock0 = node.loop.start_ns  # profile time = bridge time (the /clock's)
            ros.add(wind.node)
            sensors = len(node.rt.monitor.names)
            ros.spin(until=lambda: stop.stopped or (
                wind.pub.get_subscription_count() > 1 and len(mon.subscribed) >= sensors
                and node.imu is not None and node.imu.matched() >= sensors), timeout_s=30.0)
            wind.start()
            node.loop.pause(False)  # every sample from the first on reaches the monitor
            rt = node.rt

            def finished() -> bool:
                if run_over(stop, rt, t_wall + 60 + 3 * prof.duration / rtf):
                    return True
                return wind.done and rt.sim_time_s >= prof.duration and \
                    len(rows) >= len(FRACTIONS)

            if ros.spin(until=finished) == 'signal' and not stop.stopped:
                stop.signum = signal.SIGINT
            achieved = rt.sim_time_s / max(time.monotonic() - t_wall, 1e-9)
        finally:
            halt.set()
            if spinner is not None:
                spinner.join(timeout=5)
            if mon is not None:
                mon.close()
                ex2.remove_node(mon)
                mon.destroy_node()
                ex2.shutdown(timeout_sec=0.5)
            if node is not None:
                node.close()
            if viewer is not None:
                viewer.close()
    if stop.stopped:
        return {'stopped_by': stop.name, 'sim_time_s': node.rt.sim_time_s if node else 0.0,
                'duration_s': prof.duration, 'frames': len(rows), 'bag': str(bag),
                'rrd': None if rrd is None else str(rrd)}
    level, message, _ = mon.status()
    final = rows[-1]['forecast'] if rows else None
    return {'mode': 'early-warning', 'Uc_m_per_s': uc, 'Uc_fd_m_per_s': uc_fd,
            'critical_mode': crit.mode.label, 'critical_frequency_hz': crit.frequency_hz,
            'winds_m_per_s': speeds, 'hold_s': hold, 'settle_s': settle,
            'n_intervals': N_INTERVALS, 'turbulence_intensity': turb,
            'turbulence_seed': args.turbulence_seed, 'sensor_rate_hz': rate,
            'windows': rows, 'forecast': final,
            'forecast_reason': rows[-1]['forecast_reason'] if rows else 'no window',
            'diagnostics_level': level, 'diagnostics_message': message,
            'real_time_factor': rtf, 'real_time_factor_achieved': achieved,
            'wall_s': time.monotonic() - t_wall,
            'bag': str(bag), 'rrd': None if rrd is None else str(rrd)}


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
    if rep['forecast'] is None:
        print(f"no forecast: {rep['forecast_reason'].removeprefix('no forecast: ')}",
              file=sys.stderr)
        return 1
    return 0
