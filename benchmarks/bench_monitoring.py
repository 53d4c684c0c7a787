"""Benchmark the monitoring layer (issue 16): cost, field scaling, 1-hour identification.

    ./run.sh python benchmarks/bench_monitoring.py [--duration 3600] [--skip-hour]

1. Cost at N = 128 (time_step 0.04 s, 25 Hz sensors = the step rate; and time_step
   0.01 s with 100 Hz sensors): CPU seconds per simulated second, in ticks of 1/50 s of
   bridge time as the node advances at real-time factor 1, for the bare FD model
   (baseline, measured in the same run), + turbulence, + 3 sensors and alarms, + the Imu
   messages published by ImuSink on a real rclpy node. The extra CPU is compared with the
   real node's CPU per simulated second ('bridge-sim run' at real-time factor 1, measured
   in this run from /proc): that ratio is the cost on the node's real-time factor.
2. Field generation against N: seconds per block and per node-sample.
3. A 1-hour (--duration) turbulent run at U = 25 m/s, N = 128, written to a real MCAP bag
   and analysed by 'bridge-sim spectrum': peak frequencies against A1 and S1.
4. The demo's triangle wind without and with turbulence (I_u = 0.1): jump speeds.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

import numpy as np  # noqa: E402

from bridge_sim.physics.fd.simulation import FDSimulation  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402
from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulenceStream  # noqa: E402
from bridge_sim.sim.monitoring import Monitor, MonitoringConfig  # noqa: E402

P = BridgeParams.case_study()
U = 25.0


def _sim(N, dt_s):
    s = FDSimulation(P, N, dt_s * P.Omega)
    s.set_wind(P.u_from_U(U))
    s.advance(1)
    return s


def cost(N, dt_s, rate, seconds, node=None):
    """CPU s per simulated s: bare, +turbulence, +sensors, +Imu publishing."""
    per_tick = max(1, int(round(0.02 / dt_s)))  # a 50 Hz tick at real-time factor 1
    ticks = int(seconds / (per_tick * dt_s))
    out = {}
    cases = [('bare', None), ('turbulence', MonitoringConfig(turbulence_intensity=0.1,
                                                              sensor_rate=0.0)),
             ('turbulence + sensors', MonitoringConfig(turbulence_intensity=0.1,
                                                       sensor_rate=rate))]
    if node is not None:
        cases.append(('+ Imu publishing', cases[-1][1]))
    for label, cfg in cases:
        s = _sim(N, dt_s)
        mon = None if cfg is None else Monitor(P, N, dt_s, cfg)
        sink = None
        if label.startswith('+ Imu'):
            from bridge_sim.ros.sensors import ImuSink

            sink = ImuSink(node, mon.names)
        if mon is not None:
            mon.advance(s, 10)  # first block of the field, compile paths
        t0 = time.process_time()
        for _ in range(ticks):
            if mon is None:
                s.advance(per_tick)
            else:
                out_ = mon.advance(s, per_tick)
                if sink is not None:
                    sink.publish(out_.samples)
        out[label] = (time.process_time() - t0) / (ticks * per_tick * dt_s)
        if sink is not None:
            sink.destroy(node)
    return out


def node_baseline(seconds=15.0):
    """CPU of the real node ('bridge-sim run', N = 128, 50 Hz, real-time factor 1, no
    subscriber) in ms per simulated second, from /proc after a 5 s settle."""
    exe = os.path.join(sys.prefix, 'bin', 'bridge-sim')
    proc = subprocess.Popen([exe, 'run', '--ros-args', '-p', 'n_intervals:=128',
                             '-p', 'publish_rate:=50.0', '-p', 'initial_wind_speed:=25.0'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        time.sleep(5.0)
        c0, t0 = _cpu(proc.pid), time.monotonic()
        time.sleep(seconds)
        c1, t1 = _cpu(proc.pid), time.monotonic()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
    return (c1 - c0) / (t1 - t0)


def _cpu(pid):
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def field_scaling():
    print('\n2. field generation (u and w, block 8192 samples of dx = 1 m)')
    print(f'  {"N":>6} {"s per block pair":>17} {"us per node-sample":>19}')
    rows = []
    for N in (32, 64, 128, 256, 512, 1024):
        p = TurbulenceParams(intensity=0.1)
        st = [TurbulenceStream(p, c, N + 1, 195.0 / N) for c in 'uw']
        t0 = time.process_time()
        for s in st:
            s.samples(0, 2 * s.hop)
        dt = (time.process_time() - t0) / 2  # per block pair (u + w)
        rows.append((N, dt))
        print(f'  {N:>6} {dt:>17.4f} {1e6 * dt / (p.block * (N + 1)):>19.4f}')
    n = np.array([r[0] + 1 for r in rows], float)
    t = np.array([r[1] for r in rows])
    slope = np.polyfit(np.log(n[2:]), np.log(t[2:]), 1)[0]
    print(f'  fitted exponent t ~ N^{slope:.2f} for N >= 128 (the method is O(N) per sample: '
          'AR(1) recursion along the span + one FFT per node)')
    return slope


def hour(duration, N=128, dt_s=0.04, rate=25.0):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from bridge_sim.ros.sensors import IMU_TYPE, imu_msg, imu_topic
    from msgs_adapter.mcap import BagWriter

    print(f'\n3. {duration:.0f} s of bridge time at U = {U:g} m/s, I_u = 0.1, N = {N}, '
          f'time_step {dt_s:g} s, {rate:g} Hz sensors -> MCAP -> bridge-sim spectrum')
    s = _sim(N, dt_s)
    mon = Monitor(P, N, dt_s, MonitoringConfig(turbulence_intensity=0.1, sensor_rate=rate,
                                               turbulence_seed=1))
    mon.advance(s, int(300 / dt_s))  # spin-up: several decay times of A1
    tmp = tempfile.mkdtemp(prefix='bench_monitoring_')
    bag_path = os.path.join(tmp, 'hour')
    chunk = int(60 / dt_s)
    t_wall = time.monotonic()
    with BagWriter(bag_path, log_time='sim') as bag:
        done = 0
        while done * dt_s < duration:
            b = mon.advance(s, chunk).samples
            done += chunk
            for i, t in enumerate(b.times_s):
                ns = int(round(t * 1e9))
                if i % int(rate) == 0:
                    bag.write('/wind/speed', 'std_msgs/msg/Float64',
                              serialize_message(Float64(data=U)), ns, ns)
                for k, name in enumerate(b.names):
                    msg = imu_msg(ns, f'sensor_{name}', b.accel[i, k], b.variance)
                    bag.write('/' + imu_topic(name), IMU_TYPE, serialize_message(msg), ns, ns)
            print(f'  {done * dt_s:6.0f} / {duration:.0f} s simulated and recorded '
                  f'({time.monotonic() - t_wall:.0f} s wall)', file=sys.stderr, flush=True)
    size = sum(os.path.getsize(os.path.join(bag_path, f)) for f in os.listdir(bag_path))
    print(f'  recording: {size / 2**20:.1f} MiB; bridge-sim spectrum --segment 600:')
    t0 = time.monotonic()
    # as a user runs it (a process of its own: its start-up, about 1 s, is in the time)
    rc = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'bridge-sim'),
                         'spectrum', bag_path, '--segment', '600', '--config',
                         os.path.join(os.path.dirname(__file__), '..', 'bridge_sim', 'config',
                                      'case_study.yaml')]).returncode
    print(f'  (analysis {time.monotonic() - t0:.1f} s with the process start, exit {rc})')
    shutil.rmtree(tmp, ignore_errors=True)


def triangle_jumps(low=24.0, high=48.0, rise=3600.0, fall=7200.0, N=128, dt_s=0.04,
                   intensities=(0.0, 0.1)):
    """The demo's triangle (ROS-free): wind speeds of the jumps with and without
    turbulence, counted as the demo counts them (the FD envelope on the critical mode
    crossing a*, the cycle amplitude at the fold U*)."""
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.wind.profiles import triangle

    crit = critical_mode(P)
    a_star = crit.a_plus(crit.u_star * (1 + 1e-9))  # as the demo counts a jump
    phi = crit.mode.on_grid(N)[1:-1]
    prof = triangle(low, high, rise, fall)
    print(f'\n4. triangle {low:g} -> {high:g} -> {low:g} m/s over {rise:g} + {fall:g} s, '
          f'N = {N}, from 0.2 m on {crit.mode.label}; Uc = {crit.Uc:.2f} m/s, '
          f'U* = {crit.U_star:.2f} m/s, a* = {a_star * P.span:.3f} m')
    per = int(round(1.0 / dt_s))
    for I in intensities:
        s = FDSimulation(P, N, dt_s * P.Omega)
        s.set_mode(crit.mode, 0.2 / P.span)
        mon = Monitor(P, N, dt_s, MonitoringConfig(turbulence_intensity=I, sensor_rate=0.0,
                                                   turbulence_seed=3))
        t, w, a = [], [], []
        T = rise + fall
        k = 0
        while k * per * dt_s < T:
            U = prof(k * per * dt_s)
            s.set_wind(P.u_from_U(U))
            mon.advance(s, per)
            k += 1
            q, qd = s.x @ phi / (phi @ phi), s.v @ phi / (phi @ phi)
            t.append(k * per * dt_s)
            w.append(U)
            a.append(math.hypot(q, qd / crit.omega))
        a = np.array(a)
        t = np.array(t)
        up = next((w[i] for i in range(1, len(a)) if a[i - 1] < a_star <= a[i]), None)
        down = next((w[i] for i in range(1, len(a))
                     if t[i] > rise and a[i - 1] >= a_star > a[i]), None)
        rest = a[(t > 600) & (t < rise * (crit.Uc - low) / (high - low))]
        print(f'  I_u = {I:<4g} jump up at {_speed(up)} (Uc {crit.Uc:.2f}), jump down at '
              f'{_speed(down)} (U* {crit.U_star:.2f}); envelope below Uc before the jump: '
              f'median {np.median(rest) * P.span:.2e} m')


def _speed(v):
    return 'none' if v is None else f'{v:.2f} m/s'


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=3600.0)
    ap.add_argument('--seconds', type=float, default=120.0,
                    help='simulated seconds per cost case')
    ap.add_argument('--skip-hour', action='store_true')
    ap.add_argument('--only-triangle', action='store_true')
    args = ap.parse_args()
    if args.only_triangle:
        triangle_jumps()
        return

    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_monitoring', context=ctx)
    try:
        nb = node_baseline()
        print(f'0. the node today (bridge-sim run, N = 128, 50 Hz, real-time factor 1): '
              f'{1e3 * nb:.1f} ms CPU per simulated s')
        print('1. cost at N = 128 (CPU s per simulated s, 1/50 s ticks; baselines = bare FD '
              'and the node, measured in this run)')
        for dt_s, rate in ((0.04, 25.0), (0.01, 100.0)):
            c = cost(128, dt_s, rate, args.seconds, node)
            base = c['bare']
            print(f'  time_step {dt_s:g} s, sensors {rate:g} Hz:')
            for label, v in c.items():
                extra = '' if label == 'bare' else (
                    f'  (+{1e3 * (v - base):.2f} ms = {100 * (v - base) / nb:+.1f} % of the '
                    'node)')
                print(f'    {label:<24} {1e3 * v:8.3f} ms per simulated s{extra}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    field_scaling()
    if not args.skip_hour:
        hour(args.duration)
    triangle_jumps()


if __name__ == '__main__':
    main()
