"""Benchmark the bridge node across processes on this machine.

    ./run.sh python benchmarks/bench_node.py [--seconds 10]

Starts `bridge-sim run` as a separate process for each case and measures, from a
subscriber in this process: the achieved publish rate of deck/displacement, the
end-to-end latency (DDS source timestamp at publish -> subscriber callback, p50/p99),
and the node's CPU use (utime + stime from /proc, as a share of one core). Then the
sustained real-time factor at 50 Hz with /clock on, as the node itself reports it in
/diagnostics. DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), one BLAS
thread, a private ROS domain.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

import numpy as np  # noqa: E402

TARGETS = """Targets (issue 4): rate within 1 % of requested; p99 latency < 5 ms at N = 128 /
50 Hz; the N = 128 node at real-time factor 1 under 10 % of one core; real-time factor
>= 2000 sustained while publishing at 50 Hz with /clock on."""


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def start_node(params: dict) -> subprocess.Popen:
    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    args = [str(exe), 'run', '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def stop(proc):
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()


def measure(ex, node, n_intervals, rate, seconds):
    from std_msgs.msg import Float64MultiArray

    recv = []

    def cb(msg, info):
        recv.append((time.time_ns(), info['source_timestamp'], len(msg.data)))

    sub = node.create_subscription(Float64MultiArray, 'deck/displacement', cb, 100)
    proc = start_node({'n_intervals': n_intervals, 'publish_rate': float(rate),
                       'real_time_factor': 1.0, 'initial_wind_speed': 39.0})
    try:
        deadline = time.monotonic() + 30
        while not recv and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not recv:
            raise SystemExit('no message from the node in 30 s: is DDS working here?')
        t_warm = time.monotonic() + 2.0  # let discovery and the JIT settle
        while time.monotonic() < t_warm:
            ex.spin_once(timeout_sec=0.01)
        recv.clear()
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        while time.monotonic() - w0 < seconds:
            ex.spin_once(timeout_sec=0.01)
        cpu = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        wall = time.monotonic() - w0
    finally:
        stop(proc)
        node.destroy_subscription(sub)
    lat = np.array([(r - s) * 1e-6 for r, s, _ in recv])
    assert all(n == n_intervals + 1 for _, _, n in recv)
    return len(recv) / wall, np.percentile(lat, 50), np.percentile(lat, 99), cpu


def sustained_rtf(ex, node, seconds, requested=100000.0):
    from diagnostic_msgs.msg import DiagnosticArray

    from msgs_adapter.ros_msgs import diagnostics_values

    seen = []
    sub = node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: seen.append(next(iter(diagnostics_values(m).values()))), 10)
    proc = start_node({'n_intervals': 128, 'publish_rate': 50.0, 'publish_clock': True,
                       'real_time_factor': requested, 'initial_wind_speed': 39.0})
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds + 3:
            ex.spin_once(timeout_sec=0.05)
    finally:
        stop(proc)
        node.destroy_subscription(sub)
    vals = [float(d['real_time_factor achieved']) for d in seen[3:]]
    steps = [float(d['step_time [us]']) for d in seen[3:]]
    return float(np.median(vals)), float(np.median(steps)), int(seen[-1]['overruns'])


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=10.0, help='per case (default 10)')
    args = ap.parse_args()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    rclpy.init()
    node = Node('bench_listener')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print(f'bench_node: {os.cpu_count()} cores, OPENBLAS_NUM_THREADS=1, DDS on loopback, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {args.seconds:g} s per case')
    print(f'{"N":>6} {"rate asked":>10} {"achieved":>9} {"err %":>6} {"p50 ms":>7} '
          f'{"p99 ms":>7} {"node CPU %":>10}')
    for n_int, rate in ((128, 50), (128, 200), (2048, 50), (2048, 200)):
        print(f'  running: N = {n_int}, {rate} Hz for {args.seconds:g} s', file=sys.stderr,
              flush=True)
        got, p50, p99, cpu = measure(ex, node, n_int, rate, args.seconds)
        print(f'{n_int:>6} {rate:>10} {got:>9.2f} {100 * (got / rate - 1):>6.2f} '
              f'{p50:>7.2f} {p99:>7.2f} {100 * cpu:>10.1f}', flush=True)
    print('  running: as fast as it goes (real_time_factor 100000 asked), 50 Hz, /clock',
          file=sys.stderr, flush=True)
    rtf, step_us, overruns = sustained_rtf(ex, node, args.seconds)
    print(f'sustained real-time factor (N = 128, 50 Hz, /clock on, 100000 asked): {rtf:.0f} '
          f'(integrator step {step_us:.2f} us, {overruns} overrun ticks)')
    print(TARGETS)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
