"""Benchmark: the share of the accelerometer samples a sensor-data subscriber receives.

    ./run.sh python benchmarks/bench_sensor_delivery.py [--seconds 3] [--factors 1,2,5,10]
                                                        [--depths 5,40]

Starts `bridge-sim run --ros-args -p sensors:=true -p real_time_factor:=F` as a separate
process for each factor and subscribes to /sensors/mid/imu from this process, best effort
(qos_profile_sensor_data, keep last 5, and the other depths asked for). Prints, per
factor and depth, the samples received over ``--seconds`` against those published in that
span (one every 10 ms of bridge time at the default 100 Hz), with the CPU model and the
load average: the figures of docs/ros-conventions.md. A delivery share depends on how
busy the machine is, so it is measured here and not asserted by the suite
(tests/test_ros_conventions.py checks order, uniqueness and the 10 ms grid).
DDS stays on loopback, a private ROS domain (ROS_DOMAIN_ID, default 97).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from common import cpu_model


def _share(factor: float, depth: int, seconds: float) -> tuple[int, int]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    from msgs_adapter.ros_msgs import ns_from_time

    proc = subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'run',
                             '--ros-args', '-p', 'sensors:=true', '-p',
                             f'real_time_factor:={factor}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx)
    qos = QoSProfile(depth=depth, reliability=qos_profile_sensor_data.reliability,
                     durability=qos_profile_sensor_data.durability,
                     history=qos_profile_sensor_data.history)
    stamps: list[int] = []
    lis = Node('bench_sensor_delivery', context=ctx)
    lis.create_subscription(Imu, '/sensors/mid/imu',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)), qos)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(lis)
    try:
        deadline = time.monotonic() + 60
        while len(stamps) <= 10 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        first = len(stamps)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
        lis.destroy_node()
        rclpy.try_shutdown(context=ctx)
    got = sorted(set(stamps[first:]))
    if len(got) < 2:
        return len(got), 0
    return len(got), round((got[-1] - got[0]) / 10_000_000) + 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=3.0)
    ap.add_argument('--factors', default='1,2,5,10')
    ap.add_argument('--depths', default='5')
    a = ap.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', '97')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(f'CPU: {cpu_model()}; load average {os.getloadavg()[0]:.1f} at the start')
    print('| real_time_factor | depth | received | published | share |')
    print('| ---: | ---: | ---: | ---: | ---: |')
    for f in (float(x) for x in a.factors.split(',')):
        for d in (int(x) for x in a.depths.split(',')):
            got, expected = _share(f, d, a.seconds)
            share = f'{100 * got / expected:.1f} %' if expected else 'n/a'
            print(f'| {f:g} | {d} | {got} | {expected} | {share} |', flush=True)
    print(f'load average {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
