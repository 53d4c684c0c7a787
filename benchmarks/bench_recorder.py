"""Recorder benchmark: write/read cost, bag size per hour, sent vs recorded at 1 kHz, and
replay pacing.

Part 0 (in process): BagWriter.write per message (129 doubles, CDR) against the bare mcap
library Writer.add_message as the baseline, and read_messages against the mcap library's
seeking reader, both measured in this run; the ratios are the cost of what we add (topic
bookkeeping, lock, timed flushes; damage tracking and per-chunk CRC checks).

Part 1 (in process, no DDS): the bag size of one hour at the node's default rates
(publish_rate 50 Hz: deck/displacement 129 doubles, deck/points 129 xyz float32, four
Float64 topics, /clock at 50 Hz; /diagnostics at 1 Hz), extrapolated from 60 s of
realistic (galloping-deck) messages written with BagWriter.

Part 2 (three processes over DDS, loopback only): a publisher process sends
deck/displacement (Float64MultiArray, 129 doubles) at --rate (1 kHz) and the four scalar
topics at --scalar-rate (default: also 1 kHz), a real 'bridge-sim record' process records
them; after --seconds the recorder is stopped with SIGINT and the bag is read back:
sent vs recorded per topic (zero lost is the target), recorder CPU, bytes per hour. A
publisher tick that finds itself behind the schedule publishes what is due (at most 50
messages per topic), so the rate holds on average on a loaded machine, in bursts.
With --depths (e.g. 1000,100) part 2 runs once per recorder depth (record --depth), one
after the other in this run, the first being the baseline (with --rmw-policy, the first
depth under rmw's own reader memory policy, as before the shipped profile's DYNAMIC
readers, runs first and is the baseline); --imu adds a 1 kHz
sensors/<name>/imu topic (sensor_msgs/Imu, the node's sensors) at --rate.

    ./run.sh python benchmarks/bench_recorder.py               # 60 s
    ./run.sh python benchmarks/bench_recorder.py --seconds 10 --scalar-rate 50
    ./run.sh python benchmarks/bench_recorder.py --seconds 20 --scalar-rate 50 --imu \
        --rmw-policy --depths 1000,100,50

Part 3 (in process, one private rclpy context): replay of a 2 s, 50 Hz bag at rate 1 and
10 to a plain subscriber; the fitted slope of receive time against recorded time (target:
1/rate within 2 %), the drift between the first and last 10 messages (target: < 2 % of the
span) and the worst single lateness. (These were wall-clock assertions in the tests.)

    ./run.sh python benchmarks/bench_recorder.py --seconds 10 --skip-live   # parts 0, 1, 3

Runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and OPENBLAS_NUM_THREADS=1 (set here for
every process), on a ROS domain of its own (ROS_DOMAIN_ID, default 150 + pid % 50).
"""
from __future__ import annotations

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from common import cpu_seconds  # noqa: E402

SCALARS = ('wind/speed', 'deck/modal_amplitude', 'msm/amplitude', 'msm/steady_amplitude')
IMU_TOPIC = 'sensors/s1/imu'
BURST = 50  # at most this many messages per topic in one publisher tick (catching up)
N_NODES = 129
HOUR = 3600.0


def deck_shape(k: int, rate_hz: float, x: np.ndarray) -> np.ndarray:
    """A galloping deck [m]: first two modes with slowly growing amplitude."""
    t = k / rate_hz
    span = x[-1]
    a1 = 0.4 * (1 - np.exp(-t / 30.0))
    return (a1 * np.sin(np.pi * x / span) * np.sin(2 * np.pi * 0.17 * t)
            + 0.05 * a1 * np.sin(2 * np.pi * x / span) * np.sin(2 * np.pi * 0.31 * t))


# --------------------------------------------------------------------------------------------
# Part 0: write and read cost against the bare mcap library
# --------------------------------------------------------------------------------------------

def write_read_cost(workdir: Path, n: int = 20000) -> dict:
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    from rclpy.serialization import serialize_message

    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter, read_messages, schema_text

    typ = 'std_msgs/msg/Float64MultiArray'
    data = serialize_message(rm.displacement_msg(np.random.default_rng(0).normal(size=129)))
    t0 = 1_750_000_000_000_000_000
    base_file = workdir / 'bare.mcap'
    with open(base_file, 'wb') as f:
        w = Writer(f, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile='ros2', library='bench')
        sid = w.register_schema(name=typ, encoding='ros2msg',
                                data=schema_text(typ).encode())
        cid = w.register_channel(topic='/deck/displacement', message_encoding='cdr',
                                 schema_id=sid, metadata={'offered_qos_profiles': ''})
        t = time.perf_counter()
        for k in range(n):
            w.add_message(cid, t0 + k * 1_000_000, data, t0 + k * 1_000_000, sequence=k)
        w.finish()
        bare_write = (time.perf_counter() - t) / n
    bag = workdir / 'ours'
    with BagWriter(bag) as b:
        t = time.perf_counter()
        for k in range(n):
            b.write('/deck/displacement', typ, data, t0 + k * 1_000_000)
        ours_write = (time.perf_counter() - t) / n
    t = time.perf_counter()
    with open(base_file, 'rb') as f:
        count_bare = sum(1 for _ in make_reader(f).iter_messages())
    bare_read = (time.perf_counter() - t) / count_bare
    t = time.perf_counter()
    count_ours = sum(1 for _ in read_messages(bag))
    ours_read = (time.perf_counter() - t) / count_ours
    assert count_bare == count_ours == n
    return {'n': n, 'bare_write_s': bare_write, 'ours_write_s': ours_write,
            'bare_read_s': bare_read, 'ours_read_s': ours_read}


# --------------------------------------------------------------------------------------------
# Part 3: replay pacing
# --------------------------------------------------------------------------------------------

def replay_pacing(workdir: Path, rate: float) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from bridge_sim.ros.replayer import Replayer
    from msgs_adapter.mcap import BagWriter

    hz, n, t0 = 50, 101, 1_750_000_000_000_000_000
    topic = f'/bench{os.getpid()}/wind/speed'
    bag = workdir / f'pacing_{rate:g}'
    with BagWriter(bag) as b:
        for k in range(n):
            b.write(topic, 'std_msgs/msg/Float64', serialize_message(Float64(data=float(k))),
                    t0 + k * 1_000_000_000 // hz)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        sub = rclpy.create_node('bench_listener', context=ctx)
        rep_node = rclpy.create_node('bench_replay', context=ctx)
        got: list[float] = []
        sub.create_subscription(Float64, topic, lambda m: got.append(time.monotonic()), 100)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sub)
        ex.add_node(rep_node)
        rep = Replayer(rep_node, bag, rate=rate, executor=ex)
        rep.wait_for_subscribers(5.0)
        stats = rep.run()
        end = time.monotonic() + 2.0
        while len(got) < n and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        rep.destroy()
    finally:
        rclpy.try_shutdown(context=ctx)
    recv = np.array(got)
    rec_t = np.arange(len(recv)) / hz
    slope = np.polyfit(rec_t, recv - recv[0], 1)[0] if len(recv) > 2 else float('nan')
    span = (n - 1) / hz / rate
    dev = (recv - recv[0]) - rec_t / rate
    drift = abs(dev[-10:].mean() - dev[:10].mean()) if len(recv) >= 20 else float('nan')
    return {'rate': rate, 'received': len(recv), 'n': n,
            'slope_error': slope * rate - 1.0, 'drift_frac': drift / span,
            'lateness_max_s': stats.lateness_max_s, 'lateness_mean_s': stats.lateness_mean_s}


# --------------------------------------------------------------------------------------------
# Part 1: bag size at the node's default rates
# --------------------------------------------------------------------------------------------

def size_at_default_rates(workdir: Path, seconds: float = 60.0) -> dict:
    from rclpy.serialization import serialize_message

    from bridge_sim.sim import topics
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter

    rate = 50.0
    x = np.linspace(0.0, 1000.0, N_NODES)
    t0 = time.time_ns()
    raw = 0
    path = workdir / 'default_rates'
    ticks = int(seconds * rate)
    with BagWriter(path) as bag:
        def put(topic, msg, t):
            nonlocal raw
            data = serialize_message(msg)
            raw += len(data)
            bag.write(topics.resolve(topic), topics.TYPES[topic], data, t)

        for k in range(ticks):
            t = t0 + int(k * 1e9 / rate)
            z = deck_shape(k, rate, x)
            put(topics.DISPLACEMENT, rm.displacement_msg(z), t)
            put(topics.POINTS, rm.points_msg(x, z, t, 'deck'), t)
            put(topics.MODAL_AMPLITUDE, rm.float64(float(np.abs(z).max())), t)
            put(topics.MSM_AMPLITUDE, rm.float64(0.39 + 1e-4 * k), t)
            put(topics.MSM_STEADY, rm.float64(0.4), t)
            put(topics.WIND, rm.float64(36.0), t)
            put(topics.CLOCK, rm.clock_msg(t), t)
            if k % int(rate) == 0:
                values = {'regime': 'galloping', 'wind_speed_m_s': 36.0,
                          'amplitude_m': float(np.abs(z).max()), 'msm_amplitude_m': 0.39,
                          'steady_amplitude_m': 0.4, 'real_time_factor': 1.0,
                          'achieved_rtf': 0.998, 'sim_time_s': k / rate, 'steps': 40 * k,
                          'overruns': 0, 'uc1_m_s': 23.1, 'uc2_m_s': 61.7}
                put(topics.DIAGNOSTICS, rm.diagnostics_msg(
                    t, 'bridge_sim: /bridge', '/bridge', 'ok', 'galloping at 36.00 m/s',
                    values), t)
    size = (path / f'{path.name}_0.mcap').stat().st_size
    return {'seconds': seconds, 'file_bytes': size, 'cdr_bytes': raw,
            'file_bytes_per_hour': size * HOUR / seconds,
            'cdr_bytes_per_hour': raw * HOUR / seconds}


# --------------------------------------------------------------------------------------------
# Part 2: publisher process
# --------------------------------------------------------------------------------------------

def publisher_main(args) -> int:
    """Publish until --seconds have passed after every topic has a subscriber."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64, Float64MultiArray

    from msgs_adapter import ros_msgs as rm

    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    disp = node.create_publisher(Float64MultiArray, 'deck/displacement', 10)
    scal = {t: node.create_publisher(Float64, t, 10) for t in SCALARS}
    pubs = [disp, *scal.values()]
    imu = None
    if args.imu:
        from sensor_msgs.msg import Imu

        imu = node.create_publisher(Imu, IMU_TOPIC, 10)
        pubs.append(imu)
        imu_msg = Imu()
        imu_msg.header.frame_id = 'deck/s1'
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 60
    while not all(p.get_subscription_count() > 0 for p in pubs):
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            print(json.dumps({'error': 'no recorder subscribed within 60 s'}), flush=True)
            return 1
    x = np.linspace(0.0, 1000.0, N_NODES)
    shapes = [deck_shape(k, 50.0, x) for k in range(500)]  # precomputed: cost is DDS only
    every = max(1, int(round(args.rate / args.scalar_rate)))
    sent = {'/deck/displacement': 0, **{'/' + t: 0 for t in SCALARS}}
    if imu is not None:
        sent['/' + IMU_TOPIC] = 0
    state = {'k': 0, 'done': False}
    t_start = time.monotonic()
    next_progress = t_start + 5.0

    def one(k):
        disp.publish(rm.displacement_msg(shapes[k % len(shapes)]))
        sent['/deck/displacement'] += 1
        if imu is not None:
            imu_msg.header.stamp.sec, imu_msg.header.stamp.nanosec = divmod(
                k * 1_000_000_000 // int(args.rate), 1_000_000_000)
            imu_msg.linear_acceleration.z = float(shapes[k % len(shapes)][64])
            imu.publish(imu_msg)
            sent['/' + IMU_TOPIC] += 1
        if k % every == 0:
            for t, p in scal.items():
                p.publish(Float64(data=float(k)))
                sent['/' + t] += 1

    def tick():
        # what is due by now, so the rate holds on average where the timer falls behind
        # (a loaded machine): bursts of up to BURST messages per topic
        due = int((time.monotonic() - t_start) * args.rate) + 1 - state['k']
        for _ in range(max(1, min(BURST, due))):
            one(state['k'])
            state['k'] += 1

    timer = node.create_timer(1.0 / args.rate, tick)
    while True:
        ex.spin_once(timeout_sec=0.01)
        now = time.monotonic()
        if now >= next_progress:
            next_progress += 5.0
            print(json.dumps({'progress_s': round(now - t_start, 1),
                              'sent': sum(sent.values())}), flush=True)
        if now - t_start >= args.seconds:
            break
    timer.cancel()
    elapsed = time.monotonic() - t_start
    # keep the publishers alive while the recorder drains (reliable QoS resends)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    print(json.dumps({'sent': sent, 'elapsed_s': elapsed,
                      'deck_rate_hz': sent['/deck/displacement'] / elapsed}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def live_benchmark(args, workdir: Path, depth: int, rmw_policy: bool = False) -> dict:
    from msgs_adapter.mcap import read_messages, summarize

    bag = workdir / f'live_{depth}{"_rmw" if rmw_policy else ""}'
    env = dict(os.environ)
    if rmw_policy:  # rmw's PREALLOCATED_WITH_REALLOC readers, as before the profile's
        env['RMW_FASTRTPS_USE_QOS_FROM_XML'] = '0'
    rec = subprocess.Popen(['bridge-sim', 'record', '-o', str(bag), '--progress', '5',
                            '--depth', str(depth)],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True)
    rec_lines: list[str] = []

    def echo_recorder():
        for line in rec.stdout:
            rec_lines.append(line)
            print(f'  [recorder] {line.rstrip()}', flush=True)

    reader_thread = threading.Thread(target=echo_recorder, daemon=True)
    reader_thread.start()
    pub = subprocess.Popen(
        [sys.executable, __file__, '--publisher', '--seconds', str(args.seconds),
         '--rate', str(args.rate), '--scalar-rate', str(args.scalar_rate),
         *(['--imu'] if args.imu else [])],
        env=env, stdout=subprocess.PIPE, text=True)
    result = None
    cpu0 = t0 = None  # from the first progress line: recorder started and subscribed
    for line in pub.stdout:
        msg = json.loads(line)
        if 'progress_s' in msg:
            if cpu0 is None:
                cpu0, t0 = cpu_seconds(rec.pid), time.monotonic()
            print(f'  [publisher] {msg["progress_s"]:5.1f} s: sent {msg["sent"]}', flush=True)
        else:
            result = msg
            if cpu0 is not None:
                rec_cpu, wall = cpu_seconds(rec.pid) - cpu0, time.monotonic() - t0
    pub.wait()
    if cpu0 is None:
        rec_cpu, wall = float('nan'), 1.0
    rec.send_signal(signal.SIGINT)
    rec.wait(60)
    reader_thread.join(5)
    if not result or 'sent' not in result:
        raise SystemExit(f'publisher failed: {result}')
    got: dict[str, int] = {}
    for m in read_messages(bag):
        got[m.topic] = got.get(m.topic, 0) + 1
    info = summarize(bag)
    size = sum(f.stat().st_size for f in info.files)
    return {'sent': result['sent'], 'recorded': got, 'elapsed_s': result['elapsed_s'],
            'deck_rate_hz': result['deck_rate_hz'], 'file_bytes': size,
            'file_bytes_per_hour': size * HOUR / result['elapsed_s'],
            'recorder_cpu_s': rec_cpu, 'wall_s': wall, 'finalized': info.finalized}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0, help='publishing time [s]')
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='deck/displacement rate [Hz] (default 1000)')
    parser.add_argument('--scalar-rate', type=float, default=1000.0,
                        help='rate of the four Float64 topics [Hz] (default 1000)')
    parser.add_argument('--keep', metavar='DIR', help='keep the bags in DIR')
    parser.add_argument('--skip-live', action='store_true',
                        help='skip part 2 (the DDS recorder run)')
    parser.add_argument('--depths', default='1000', metavar='N,N',
                        help='recorder depths (record --depth) to run part 2 with, one after '
                        'the other; the first is the baseline (default: 1000)')
    parser.add_argument('--rmw-policy', action='store_true',
                        help="first run part 2 at the first depth with rmw's own reader "
                        'memory policy (RMW_FASTRTPS_USE_QOS_FROM_XML=0: PREALLOCATED_WITH_'
                        "REALLOC, before the shipped profile's DYNAMIC readers): the baseline")
    parser.add_argument('--imu', action='store_true',
                        help='also publish sensors/s1/imu (sensor_msgs/Imu) at --rate')
    parser.add_argument('--publisher', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    try:
        depths = [int(d) for d in args.depths.split(',')]
    except ValueError:
        parser.error(f'--depths {args.depths!r}: give whole numbers separated by commas')
    if args.publisher:
        return publisher_main(args)

    print(f'bench_recorder: OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}, '
          f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs', flush=True)
    workdir = Path(tempfile.mkdtemp(prefix='bench_recorder_'))
    try:
        print('part 0: cost per message, 129 doubles (baseline: the bare mcap library)',
              flush=True)
        c = write_read_cost(workdir)
        wr, rr = c['ours_write_s'] / c['bare_write_s'], c['ours_read_s'] / c['bare_read_s']
        print(f'  write: BagWriter {c["ours_write_s"] * 1e6:.1f} us, mcap Writer '
              f'{c["bare_write_s"] * 1e6:.1f} us (ratio {wr:.2f}); '
              f'{1 / c["ours_write_s"]:.0f} msg/s', flush=True)
        print(f'  read:  read_messages {c["ours_read_s"] * 1e6:.1f} us, mcap seeking reader '
              f'{c["bare_read_s"] * 1e6:.1f} us (ratio {rr:.2f})', flush=True)
        print('part 1: bag size at the node defaults (50 Hz deck topics, 1 Hz diagnostics)',
              flush=True)
        d = size_at_default_rates(workdir)
        print(f'  {d["file_bytes"] / 1e6:.2f} MB for {d["seconds"]:.0f} s -> '
              f'{d["file_bytes_per_hour"] / 1e6:.0f} MB per hour in the bag (zstd chunks); '
              f'{d["cdr_bytes_per_hour"] / 1e6:.0f} MB per hour of raw CDR', flush=True)

        ok = True
        if not args.skip_live:
            lost_by_depth = {}
            runs = ([(depths[0], True)] if args.rmw_policy else []) + [
                (d, False) for d in depths]
            for depth, rmw_policy in runs:
                label = f'{depth}' + (" (rmw's memory policy)" if rmw_policy else '')
                print(f'part 2: publisher {args.rate:g} Hz deck/displacement + 4 x '
                      f'{args.scalar_rate:g} Hz Float64' + (f' + {args.rate:g} Hz Imu'
                                                             if args.imu else '')
                      + f' for {args.seconds:g} s -> bridge-sim record --depth {label}',
                      flush=True)
                r = live_benchmark(args, workdir, depth, rmw_policy)
                total_sent = sum(r['sent'].values())
                total_got = sum(r['recorded'].get(t, 0) for t in r['sent'])
                print(f'  {"topic":<24} {"sent":>8} {"recorded":>9} {"lost":>6}')
                for t, n in r['sent'].items():
                    g = r['recorded'].get(t, 0)
                    print(f'  {t:<24} {n:>8} {g:>9} {n - g:>6}')
                print(f'  {"total":<24} {total_sent:>8} {total_got:>9} '
                      f'{total_sent - total_got:>6}')
                print(f'  publisher achieved {r["deck_rate_hz"]:.1f} Hz deck rate over '
                      f'{r["elapsed_s"]:.1f} s; recorder CPU {r["recorder_cpu_s"]:.1f} s in '
                      f'{r["wall_s"]:.1f} s wall '
                      f'({100 * r["recorder_cpu_s"] / r["wall_s"]:.0f} % of a core); bag '
                      f'finalised: {r["finalized"]}')
                print(f'  bag {r["file_bytes"] / 1e6:.1f} MB -> '
                      f'{r["file_bytes_per_hour"] / 1e9:.2f} GB per hour at these rates; '
                      f'load average {os.getloadavg()[0]:.1f}', flush=True)
                lost_by_depth[label] = (total_sent - total_got, r['recorder_cpu_s'] / r['wall_s'])
                ok = ok and total_sent == total_got
            if len(runs) > 1:
                print('  lost (recorder CPU) by depth: ' + ', '.join(
                    f'{d}: {n} ({100 * c:.0f} %)' for d, (n, c) in lost_by_depth.items())
                    + '; the first is the baseline', flush=True)
        print('part 3: replay pacing, 2 s at 50 Hz (targets: slope and drift within 2 %)',
              flush=True)
        for rate in (1.0, 10.0):
            p = replay_pacing(workdir, rate)
            print(f'  rate {rate:4g}: {p["received"]}/{p["n"]} received, slope error '
                  f'{100 * p["slope_error"]:+.2f} %, drift {100 * p["drift_frac"]:.2f} % of '
                  f'the span, lateness mean {p["lateness_mean_s"] * 1e3:.2f} ms, max '
                  f'{p["lateness_max_s"] * 1e3:.2f} ms', flush=True)
        if args.keep:
            dst = Path(args.keep)
            dst.mkdir(parents=True, exist_ok=True)
            for p in workdir.iterdir():
                shutil.move(str(p), dst / p.name)
            print(f'  bags kept in {dst}')
        return 0 if ok else 1
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
