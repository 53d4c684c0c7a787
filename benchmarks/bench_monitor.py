"""Benchmark the early-warning monitor (issue 21): does it leave the simulation's pace?

    ./run.sh python benchmarks/bench_monitor.py [--seconds 40] [--rtf 100] [--n 128]

The bridge node (N = --n, 3 sensors at 5 Hz, turbulence 0.1, wind 25 m/s) runs at
real-time factor --rtf for --seconds wall seconds, three ways, in this one run:

1. alone (the baseline; run first and last, the mean is the baseline: the machine is
   shared, and the two show how much it moved);
2. with the monitor node in the same process (its own executor thread; windows of 600 s
   every 100 s of sensor time, identified in its worker thread at nice +10);
3. with 'bridge-sim monitor' as a separate process (same windows).

Printed: the achieved real-time factor (simulated / wall seconds) and its ratio to the
baseline, this process's CPU per wall second and per simulated second (the cost), the
monitor's windows and its worker CPU per window; the CPU model. A benchmark, not a test:
nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from common import cpu_model

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

WINDOW, HOP = 600.0, 100.0




def bridge(ctx, rtf, n):
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import BridgeNode

    vals = dict(sensors=True, sensor_rate=5.0, n_intervals=n, turbulence_intensity=0.1,
                initial_amplitude=0.0, initial_wind_speed=25.0, real_time_factor=float(rtf))
    return BridgeNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                        for k, v in vals.items()])


def one(mode, seconds, rtf, n):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.ros.monitor import MonitorNode

    ctx = Context()
    rclpy.init(context=ctx)
    node = bridge(ctx, rtf, n)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    mon = proc = None
    stop = threading.Event()
    spinner = None
    if mode == 'in-process':
        mon = MonitorNode(context=ctx, parameter_overrides=[
            Parameter('window_s', value=WINDOW), Parameter('hop_s', value=HOP)])
        ex2 = SingleThreadedExecutor(context=ctx)
        ex2.add_node(mon)
        spinner = threading.Thread(target=lambda: [ex2.spin_once(timeout_sec=0.01)
                                                   for _ in iter(stop.is_set, True)])
        spinner.start()
    elif mode == 'process':
        exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
        proc = subprocess.Popen([str(exe), 'monitor', '--window', str(WINDOW), '--hop',
                                 str(HOP)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True)
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0, s0 = time.monotonic(), node.rt.sim_time_s
    while time.monotonic() < t0 + seconds:
        ex.spin_once(timeout_sec=0.01)
    wall, sim = time.monotonic() - t0, node.rt.sim_time_s - s0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    extra = ''
    if mon is not None:
        stop.set()
        spinner.join()
        k = mon.identified
        extra = (f'; monitor: {k} windows identified, worker CPU '
                 f'{mon.cpu_s / max(k, 1):.2f} s per window')
        mon.close()
    if proc is not None:
        with open(f'/proc/{proc.pid}/stat') as fh:
            f = fh.read().rsplit(')', 1)[1].split()
        pcpu = (int(f[11]) + int(f[12])) / os.sysconf('SC_CLK_TCK')
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        extra = (f"; monitor process: {out.count('window ')} window line(s), {pcpu:.1f} CPU "
                 f's in all ({pcpu / wall:.2f} per wall s, start-up included)')
    node.close()
    rclpy.try_shutdown(context=ctx)
    return sim / wall, cpu / wall, cpu / max(sim, 1e-9), extra


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=40.0)
    ap.add_argument('--rtf', type=float, default=100.0)
    ap.add_argument('--n', type=int, default=128)
    a = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; OPENBLAS_NUM_THREADS=1; '
          f'N = {a.n}, real-time factor asked {a.rtf:g}, {a.seconds:g} s wall each; '
          f'windows {WINDOW:g} s every {HOP:g} s', flush=True)
    rows = []
    for mode in ('alone', 'in-process', 'process', 'alone'):
        rows.append((mode, *one(mode, a.seconds, a.rtf, a.n)))
    base = sum(r[1] for r in rows if r[0] == 'alone') / 2
    for mode, rtf, cpu, per_sim, extra in rows:
        print(f'{mode:10s}: achieved factor {rtf:7.1f} ({rtf / base:.3f} x the mean alone), '
              f'this process {cpu:.2f} CPU s per wall s, {1e3 * per_sim:.2f} CPU ms per '
              f'simulated s{extra}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
