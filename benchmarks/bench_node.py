"""Benchmark the bridge node across processes on this machine.

    ./run.sh python benchmarks/bench_node.py [--seconds 10] [--baseline DIR] [--quick]
    ./run.sh python benchmarks/bench_node.py --minimal 3 --seconds 8   # vs a minimal node
    ./run.sh python benchmarks/bench_node.py --minimal 1 --against DIR  # and DIR's node
    ./run.sh python benchmarks/bench_node.py --sensors --against DIR  # 100 Hz sensors

``--sensors`` (issue 27.8) measures what limits the node's real-time factor with three
100 Hz accelerometers (15 000 Imu messages a second at factor 50): in this process, the
CPU per bridge second of a node driven tick by tick, split into the integration with the
sensors' sampling and the Imu publication (so the factor one core allows, ``ceiling``);
then `bridge-sim run` at ``--factor`` (default 50) as a process, alone and beside
`bridge-sim monitor --window 300 --hop 150 --fmin 0.3 --fmax 2`, the factor it reports in
/diagnostics (median of the last ``--seconds``) and its CPU. With ``--against DIR`` (a
tree with bridge_sim/, e.g. `git archive REV | tar -x -C DIR`: run on this .venv with
DIR first on the path) every case runs that tree too, alternated in the same run.

``--minimal ROUNDS`` (issue 29.1) runs only the comparison with benchmarks/minimal_node.py
at 50 and 200 Hz: the node on EventsExecutor and on SingleThreadedExecutor, the minimal
node on SingleThreadedExecutor (the baseline) and on EventsExecutor (what the executor
alone costs), every kind once per round, back to back. It prints the CPU model, the
checkout's commit, the load average before and after each rate, CPU and received rate
per round, the ratios of the medians, and each target met or not in this run.

With ``--baseline DIR`` (a checkout of another version with its own .venv, e.g. the
main branch) every CPU case runs that version's `bridge-sim run` too, in the same run, so
the ratio is measured under the same load. CPU is CPU time (utime + stime of the node
process from /proc), not wall time: the machine is shared. The per-topic breakdown is the
CPU time (time.process_time) of building and publishing each topic's messages in a node
driven in this process, with a subscriber on every topic.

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
import subprocess
import sys
import time
from pathlib import Path

if os.environ.get('BENCH_BRIDGE_SIM_TREE'):  # --against: this process measures that tree
    sys.path.insert(0, os.environ['BENCH_BRIDGE_SIM_TREE'])
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['OPENBLAS_NUM_THREADS'] = '1'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

import numpy as np  # noqa: E402
from common import cpu_model, cpu_seconds, rounds_against, stop  # noqa: E402

TARGETS = """Targets (issue 4): rate within 1 % of requested; p99 latency < 5 ms at N = 128 /
50 Hz; real-time factor >= 2000 sustained while publishing at 50 Hz with /clock on.
Issue 23: the N = 128 node at real-time factor 1 at most 5 % of one core at 50 Hz and
15 % at 200 Hz. Issue 29.1 (--minimal): the node at most the minimal node's CPU, and at
least 195 Hz received at 200 Hz."""




def simd() -> str:
    """', AVX2' / ', AVX-512' (what the numba kernels may use), or ''."""
    flags = next((line.split(':', 1)[1].split() for line in
                  Path('/proc/cpuinfo').read_text().splitlines()
                  if line.startswith('flags')), [])
    return ''.join(f', {name}' for flag, name in (('avx2', 'AVX2'), ('avx512f', 'AVX-512'))
                   if flag in flags)


def version() -> str:
    """The checkout measured (git commit, '+changes' if its tree differs) and rclpy's."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    here = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(['git', '-C', str(here), 'rev-parse', '--short', 'HEAD'],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain',
                                '--untracked-files=no'],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        head, dirty = '', ''
    rclpy = 'unknown'
    for dist in ('ros-rclpy', 'ros-jazzy-rclpy'):
        try:
            rclpy = dist_version(dist)
            break
        except PackageNotFoundError:
            continue
    return f'commit {head or "unknown"}{" +changes" if dirty else ""}, rclpy {rclpy}'


#: `bridge-sim` with another tree's source first on the path (``--against``; before the
#: current directory, which ``python -c`` puts first, and this .venv's editable install)
_CONSOLE = ('import sys; sys.path.insert(0, {tree!r}); from bridge_sim.cli.main import main; '
            'sys.argv[0] = "bridge-sim"; sys.exit(main())')


def bridge_sim(args: list, tree: str | None = None, **kw) -> subprocess.Popen:
    """`bridge-sim ARGS` as a process: this .venv's, or with ``tree``'s source first."""
    if tree is None:
        return subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), *args], **kw)
    env = {k: v for k, v in os.environ.items() if k != 'BENCH_BRIDGE_SIM_TREE'}
    return subprocess.Popen([sys.executable, '-c',
                             _CONSOLE.format(tree=str(Path(tree).resolve())), *args],
                            env=env, **kw)


def start_node(params: dict, prefix: Path | None = None,
               tree: str | None = None) -> subprocess.Popen:
    """`bridge-sim run` with ``params`` (``prefix``'s venv, or ``tree``'s source on this
    one), or the minimal node for the executor kinds 'minimal*'."""
    if tree is not None:
        args = ['run', '--ros-args']
        for k, v in params.items():
            args += ['-p', f'{k}:={v}']
        return bridge_sim(args, tree, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    if str(params.get('executor')).startswith('minimal'):  # benchmarks/minimal_node.py
        args = [sys.executable, str(Path(__file__).with_name('minimal_node.py')),
                '--rate', str(params['publish_rate']), '--executor',
                'events' if params['executor'] == 'minimal-events' else 'single']
        return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    exe = (prefix or Path(sys.prefix)) / 'bin' / 'bridge-sim'
    args = [str(exe), 'run', '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


#: every deck topic and its type, for the "all subscribed" cases
DECK_TOPICS = {'deck/points': 'sensor_msgs.msg:PointCloud2',
               'deck/markers': 'visualization_msgs.msg:MarkerArray',
               'deck/modal_amplitude': 'std_msgs.msg:Float64',
               'deck/mode_amplitudes': 'std_msgs.msg:Float64MultiArray',
               'msm/amplitude': 'std_msgs.msg:Float64',
               'msm/steady_amplitude': 'std_msgs.msg:Float64'}


def _type(spec: str):
    import importlib

    mod, cls = spec.split(':')
    return getattr(importlib.import_module(mod), cls)


def measure(ex, node, n_intervals, rate, seconds, prefix=None, every_topic=False,
            executor=None, tree=None):
    from std_msgs.msg import Float64MultiArray

    recv = []

    def cb(msg, info):
        recv.append((time.time_ns(), info['source_timestamp'], len(msg.data)))

    sub = node.create_subscription(Float64MultiArray, 'deck/displacement', cb, 100)
    others = [node.create_subscription(_type(t), name, lambda m: None, 10)
              for name, t in DECK_TOPICS.items()] if every_topic else []
    params = {'n_intervals': n_intervals, 'publish_rate': float(rate),
              'real_time_factor': 1.0, 'initial_wind_speed': 39.0, 'publish_clock': True}
    if executor is not None:  # one new state per tick, so every tick publishes
        params.update(executor=executor, time_step=1.0 / rate)
    proc = start_node(params, prefix, tree)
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
        for o in others:
            node.destroy_subscription(o)
    lat = np.array([(r - s) * 1e-6 for r, s, _ in recv])
    assert all(n == n_intervals + 1 for _, _, n in recv)
    return len(recv) / wall, np.percentile(lat, 50), np.percentile(lat, 99), cpu


#: issue 29.1's absolute targets: the node on EventsExecutor, % of one core
CPU_TARGETS = {50: 5.0, 200: 15.0}
#: the rows of the --minimal comparison: (kind, what it is)
MINIMAL_KINDS = (('events', 'node, EventsExecutor (the default)'),
                 ('single', 'node, SingleThreadedExecutor (-p executor:=single)'),
                 ('minimal', 'minimal node, SingleThreadedExecutor (the baseline)'),
                 ('minimal-events', 'minimal node, EventsExecutor (the executor floor)'))


def versus_minimal(ex, node, seconds: float, repeats: int, tree: str | None = None) -> None:
    """Issue 29.1: the node (EventsExecutor, then SingleThreadedExecutor) against the
    minimal node (benchmarks/minimal_node.py) at 50 and 200 Hz, back to back, ``repeats``
    rounds, each round every kind once: CPU time of each process per wall second, the
    array's received rate and the load average around each rate's block. The minimal
    node on EventsExecutor is measured too: what the executor alone costs a node that
    does nothing else. Ends with each target and whether it was met in this run."""
    kinds = [k for k, _ in MINIMAL_KINDS] + (['against'] if tree else [])
    print(f'node vs the minimal node (one 129-value array and one Float64 per tick), '
          f'N = 128, one new state per tick, {repeats} round(s) back to back, '
          f'{seconds:g} s each:')
    for k, what in MINIMAL_KINDS + ((('against', f'node of {tree}, EventsExecutor '
                                      '(--against)'),) if tree else ()):
        print(f'  {k:>14}: {what}')
    print(f'{"rate":>5} {"kind":>14} {"CPU % per round":>24} {"median":>7} '
          f'{"received Hz per round":>24} {"CPU ms/msg":>10}')
    verdicts = []
    for rate in (50, 200):
        cpu = {k: [] for k in kinds}
        got = {k: [] for k in kinds}
        load0 = os.getloadavg()
        for r in range(repeats):
            for kind in kinds:
                print(f'  running: {kind}, {rate} Hz, round {r + 1}/{repeats}, load '
                      f'{os.getloadavg()[0]:.1f}', file=sys.stderr, flush=True)
                against = kind == 'against'
                hz, _, _, c = measure(ex, node, 128, rate, seconds,
                                      executor='events' if against else kind,
                                      tree=tree if against else None)
                cpu[kind].append(100 * c)
                got[kind].append(hz)
        load1 = os.getloadavg()
        for kind in kinds:
            per_msg = 10 * np.median(cpu[kind]) / max(np.median(got[kind]), 1e-9)
            print(f'{rate:>5} {kind:>14} {" ".join(f"{c:5.1f}" for c in cpu[kind]):>24} '
                  f'{np.median(cpu[kind]):>7.1f} '
                  f'{" ".join(f"{h:6.1f}" for h in got[kind]):>24} {per_msg:>10.3f}',
                  flush=True)
        med = {k: float(np.median(v)) for k, v in cpu.items()}
        ratio = med['events'] / med['minimal']
        print(f'  {rate} Hz: node on EventsExecutor / minimal node = {ratio:.2f}, '
              f'SingleThreadedExecutor / minimal node = {med["single"] / med["minimal"]:.2f}, '
              f'minimal node EventsExecutor / SingleThreadedExecutor = '
              f'{med["minimal-events"] / med["minimal"]:.2f} (CPU medians); load average '
              f'(1, 5, 15 min) {", ".join(f"{x:.1f}" for x in load0)} before this rate, '
              f'{", ".join(f"{x:.1f}" for x in load1)} after', flush=True)
        if tree:
            print(f'  {rate} Hz: against {tree}: node / minimal node = '
                  f'{med["against"] / med["minimal"]:.2f}; this node / that node = '
                  f'{med["events"] / med["against"]:.2f}', flush=True)
        verdicts.append((f'{rate} Hz: node CPU {med["events"]:.1f} % <= minimal node '
                         f'{med["minimal"]:.1f} %', med['events'] <= med['minimal']))
        verdicts.append((f'{rate} Hz: node CPU {med["events"]:.1f} % <= '
                         f'{CPU_TARGETS[rate]:g} % of a core', med['events'] <= CPU_TARGETS[rate]))
        if rate == 200:
            low = min(got['events'])
            verdicts.append((f'200 Hz: node array received at >= 195 Hz in every round '
                             f'(lowest {low:.1f} Hz)', low >= 195))
    print('issue 29.1 targets in this run (absolute figures move with the load; the ratio '
          'in one run is the comparison):')
    for text, ok in verdicts:
        print(f'  {"met    " if ok else "NOT met"}  {text}')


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


def breakdown(n_intervals: int, rate: float, ticks: int = 2000) -> tuple[float, dict]:
    """(CPU ms per tick, {topic: CPU us per tick}) of a node driven in this process with a
    subscriber on every topic: what building and publishing each topic costs."""
    import collections

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import BridgeNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=(int(os.environ['ROS_DOMAIN_ID']) + 1) % 230)
    try:
        node = BridgeNode(context=ctx, parameter_overrides=[
            Parameter('n_intervals', value=n_intervals),
            Parameter('publish_rate', value=float(rate)),
            Parameter('initial_wind_speed', value=39.0)])
        node.timer.cancel()  # driven below, one tick at a time
        lis = rclpy.create_node('bench_breakdown', context=ctx)
        from std_msgs.msg import Float64MultiArray
        subs = [lis.create_subscription(_type(t), name, lambda m: None, 10)
                for name, t in DECK_TOPICS.items()]
        subs.append(lis.create_subscription(Float64MultiArray, 'deck/displacement',
                                            lambda m: None, 10))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(lis)
        end = time.monotonic() + 3
        while time.monotonic() < end:  # match every subscriber
            ex.spin_once(timeout_sec=0.05)
        node.out._subscribers_due._last = -float('inf')
        cost: collections.Counter = collections.Counter()
        out = node.out
        send_cdr = out.send_cdr

        def timed_cdr(topic, data, stamp):
            t = time.process_time()
            send_cdr(topic, data, stamp)
            cost[f'publish {topic}'] += time.process_time() - t

        out.send_cdr = timed_cdr
        from bridge_sim.ros import sinks

        saved = {name: getattr(sinks.cdr, name) for name in
                 ('float64', 'float64_array', 'points', 'clock')}
        saved_markers = out._markers

        def timed(name, f):
            def g(*a, **k):
                t = time.process_time()
                r = f(*a, **k)
                cost[f'build {name}'] += time.process_time() - t
                return r
            return g

        for name, f in saved.items():
            setattr(sinks.cdr, name, timed(name, f))
        out._markers = timed('markers', saved_markers)
        period = 1.0 / rate
        t0 = time.process_time()
        for _ in range(ticks):
            node.pacer._last = node.pacer.clock() - period
            node._tick()
            ex.spin_once(timeout_sec=0)
        total = time.process_time() - t0
        for name, f in saved.items():
            setattr(sinks.cdr, name, f)
        node.close()
        node.destroy_node()
        lis.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return 1e3 * total / ticks, {k: 1e6 * v / ticks for k, v in cost.items()}


#: the sensors' case of --sensors: three accelerometers (the default stations) at 100 Hz,
#: buffeted (the monitor's example in docs/identification.md: modes need the excitation)
SENSOR_PARAMS = {'sensors': True, 'sensor_rate': 100.0, 'initial_wind_speed': 30.0,
                 'turbulence_intensity': 0.1}


def sensor_cpu(factor: float, ticks: int = 150) -> dict:
    """A node with SENSOR_PARAMS at ``factor`` driven ``ticks`` ticks in this process (no
    subscriber): CPU seconds per bridge second, in all, in the integration with the
    sensors' sampling (``rt.advance``) and in the Imu publication (``imu.publish_all``)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import BridgeNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=(int(os.environ['ROS_DOMAIN_ID']) + 2) % 230)
    try:
        params = {**SENSOR_PARAMS, 'real_time_factor': float(factor)}
        node = BridgeNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        node.timer.cancel()  # driven below, one tick at a time
        cost = {'advance': 0.0, 'publish': 0.0}

        def timed(key, f):
            def g(*a, **k):
                t = time.process_time()
                try:
                    return f(*a, **k)
                finally:
                    cost[key] += time.process_time() - t
            return g

        node.rt.advance = timed('advance', node.rt.advance)
        # (this tree publishes a tick's batches through publish_all, older ones each)
        name = 'publish_all' if hasattr(node.imu, 'publish_all') else 'publish'
        setattr(node.imu, name, timed('publish', getattr(node.imu, name)))
        period = node.pacer.period_s
        for _ in range(10):  # warm: the JIT, the first poses
            node.pacer._last = node.pacer.clock() - period
            node._tick()
        cost.update(advance=0.0, publish=0.0)
        b0, c0 = node.rt.sim_time_s, time.process_time()
        for _ in range(ticks):
            node.pacer._last = node.pacer.clock() - period
            node._tick()
        total = time.process_time() - c0
        bridge = node.rt.sim_time_s - b0
        node.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return {'total': total / bridge, 'advance': cost['advance'] / bridge,
            'publish': cost['publish'] / bridge, 'bridge_s': bridge}


def run_factor(factor: float, seconds: float, tree: str | None, with_monitor: bool,
               ex, node) -> tuple[float, float, float | None]:
    """`bridge-sim run` (``tree``'s, or this one's) with SENSOR_PARAMS at ``factor``,
    beside this tree's `bridge-sim monitor` if ``with_monitor``: (median factor its
    /diagnostics report over the last ``seconds``, node CPU [share of a core], monitor CPU
    or None)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from msgs_adapter.ros_msgs import diagnostics_values

    seen = []

    def on_diag(m):
        for d in diagnostics_values(m).values():
            if 'real_time_factor achieved' in d:
                seen.append((time.monotonic(), float(d['real_time_factor achieved'])))

    sub = node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    params = {**SENSOR_PARAMS, 'real_time_factor': float(factor)}
    args = ['run', '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={str(v).lower() if isinstance(v, bool) else v}']
    proc = bridge_sim(args, tree, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    mon = bridge_sim(['monitor', '--window', '300', '--hop', '150', '--fmin', '0.3',
                      '--fmax', '2'], stdout=subprocess.DEVNULL,
                     stderr=subprocess.STDOUT) if with_monitor else None
    try:
        deadline = time.monotonic() + 60
        while len(seen) < 3 and time.monotonic() < deadline:  # started, JIT warm
            ex.spin_once(timeout_sec=0.05)
        if len(seen) < 3:
            raise SystemExit('no /diagnostics from the node in 60 s: is DDS working here?')
        t0 = time.monotonic()
        c0 = cpu_seconds(proc.pid)
        m0 = cpu_seconds(mon.pid) if mon else 0.0
        while time.monotonic() - t0 < seconds:
            ex.spin_once(timeout_sec=0.05)
        wall = time.monotonic() - t0
        cpu = (cpu_seconds(proc.pid) - c0) / wall
        mcpu = (cpu_seconds(mon.pid) - m0) / wall if mon else None
    finally:
        for p in (proc, mon):
            if p is not None:
                stop(p)
        node.destroy_subscription(sub)
    got = [f for t, f in seen if t >= t0 + 1.0] or [f for _, f in seen[-1:]]
    return float(np.median(got)), cpu, mcpu


def versus_sensors(ex, node, factor: float, seconds: float, tree: str | None,
                   rounds: int) -> None:
    """Issue 27.8: what limits the factor with three 100 Hz sensors (module docstring)."""
    say = lambda *a: print(*a, flush=True)  # noqa: E731
    say(f'three accelerometers at 100 Hz, N = 128, dt = 0.01 s, turbulence 0.1; '
        f'{rounds} round(s)' + (f', this tree against {tree}, alternated' if tree else ''))
    if tree:
        theirs, mine = rounds_against(__file__, '--sensor-cpu', tree,
                                      lambda: sensor_cpu(factor), rounds,
                                      lambda t: print(t, file=sys.stderr, flush=True))
        rows = [('against', theirs), ('this', mine)]
    else:
        rows = [('this', [sensor_cpu(factor) for _ in range(rounds)])]
    say('in this process, no subscriber: CPU ms per bridge second (medians over rounds)')
    say(f'{"tree":>8} {"in all":>8} {"advance":>8} {"publish":>8} {"other":>8} '
        f'{"us/msg":>7} {"ceiling":>8}')
    med = {}
    for label, rs in rows:
        m = {k: float(np.median([r[k] for r in rs])) for k in ('total', 'advance', 'publish')}
        med[label] = m
        other = m['total'] - m['advance'] - m['publish']
        say(f'{label:>8} {1e3 * m["total"]:8.1f} {1e3 * m["advance"]:8.1f} '
            f'{1e3 * m["publish"]:8.1f} {1e3 * other:8.1f} '
            f'{1e6 * m["publish"] / 300:7.2f} {1 / m["total"]:7.0f}x')
    if tree:
        a, b = med['against'], med['this']
        say(f'  this / against: in all {b["total"] / a["total"]:.2f}, publish '
            f'{b["publish"] / a["publish"]:.2f}, advance {b["advance"] / a["advance"]:.2f}; '
            f'the factor one core allows {1 / b["total"]:.0f}x against {1 / a["total"]:.0f}x')
    say(f'`bridge-sim run` at real_time_factor {factor:g}, factor reported in /diagnostics '
        f'(median over {seconds:g} s) and CPU (% of a core):')
    say(f'{"tree":>8} {"monitor":>8} {"factor":>7} {"node CPU":>9} {"monitor CPU":>12} '
        f'{"load":>5}')
    trees = [('against', tree), ('this', None)] if tree else [('this', None)]
    for with_monitor in (False, True):
        for _ in range(rounds):
            for label, t in trees:
                f, cpu, mcpu = run_factor(factor, seconds, t, with_monitor, ex, node)
                say(f'{label:>8} {"beside" if with_monitor else "none":>8} {f:7.1f} '
                    f'{100 * cpu:9.1f} {"" if mcpu is None else f"{100 * mcpu:.1f}":>12} '
                    f'{os.getloadavg()[0]:5.1f}')


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=10.0, help='per case (default 10)')
    ap.add_argument('--baseline', type=Path, default=None, metavar='DIR',
                    help='also run the CPU cases with DIR/.venv/bin/bridge-sim')
    ap.add_argument('--quick', action='store_true',
                    help='the N = 128 CPU cases and the breakdown only')
    ap.add_argument('--minimal', type=int, default=0, metavar='ROUNDS',
                    help='only the comparison with the minimal node (issue 29.1), ROUNDS '
                    'rounds back to back')
    ap.add_argument('--sensors', action='store_true',
                    help='only the factor with three 100 Hz sensors (issue 27.8)')
    ap.add_argument('--factor', type=float, default=50.0,
                    help='--sensors: the real_time_factor asked (default 50)')
    ap.add_argument('--rounds', type=int, default=2, help='--sensors: rounds (default 2)')
    ap.add_argument('--against', metavar='DIR', default=None,
                    help="--sensors, --minimal: also measure the tree DIR's source, "
                    'alternated')
    ap.add_argument('--sensor-cpu', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.sensor_cpu:  # the child of --sensors --against: one JSON line
        import json

        print(json.dumps(sensor_cpu(args.factor)))
        return
    base = None
    if args.baseline is not None:
        base = args.baseline.resolve() / '.venv'
        if not (base / 'bin' / 'bridge-sim').exists():
            raise SystemExit(f'--baseline {args.baseline}: no .venv/bin/bridge-sim there')
    import rclpy
    from rclpy.node import Node

    from bridge_sim.ros.lifecycle import executor_kind, make_executor

    rclpy.init()
    node = Node('bench_listener')
    # the listener's callback takes the message info (source timestamps), which rclpy
    # 7.1.6's EventsExecutor fails on (SystemError: null argument to internal routine)
    ex = make_executor(rclpy.get_default_context(), 'single')
    ex.add_node(node)
    print(f'bench_node: {cpu_model()}, {os.cpu_count()} cores{simd()}, load average '
          f'(1, 5, 15 min) {", ".join(f"{x:.1f}" for x in os.getloadavg())}, '
          f'{version()}, OPENBLAS_NUM_THREADS=1, DDS on loopback, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {args.seconds:g} s per case; '
          'CPU = utime + stime of the node process / wall time (% of one core); the '
          f'listener spins a {executor_kind(ex)} executor')
    if args.sensors:
        versus_sensors(ex, node, args.factor, args.seconds, args.against, args.rounds)
        print(f'load average after (1, 5, 15 min): '
              f'{", ".join(f"{x:.1f}" for x in os.getloadavg())}')
        node.destroy_node()
        rclpy.shutdown()
        return
    if args.minimal:
        versus_minimal(ex, node, args.seconds, args.minimal, args.against)
        print(TARGETS)
        print(f'load average after (1, 5, 15 min): '
              f'{", ".join(f"{x:.1f}" for x in os.getloadavg())}')
        node.destroy_node()
        rclpy.shutdown()
        return
    print(f'{"version":>9} {"N":>6} {"rate":>5} {"subscribed":>10} {"achieved":>9} '
          f'{"p50 ms":>7} {"p99 ms":>7} {"node CPU %":>10}')
    versions = [('this', None)] + ([('baseline', base)] if base else [])
    cases = [(128, 50, False), (128, 200, False), (128, 50, True), (128, 200, True)]
    if not args.quick:
        cases += [(2048, 50, False), (2048, 200, False)]
    results = {}
    for n_int, rate, every in cases:
        for label, prefix in versions:
            print(f'  running: {label}, N = {n_int}, {rate} Hz for {args.seconds:g} s',
                  file=sys.stderr, flush=True)
            got, p50, p99, cpu = measure(ex, node, n_int, rate, args.seconds, prefix, every)
            results[label, n_int, rate, every] = cpu
            print(f'{label:>9} {n_int:>6} {rate:>5} '
                  f'{"every topic" if every else "displacement":>10} {got:>9.2f} '
                  f'{p50:>7.2f} {p99:>7.2f} {100 * cpu:>10.1f}', flush=True)
    if base:
        for (label, n_int, rate, every), cpu in results.items():
            if label == 'this':
                b = results['baseline', n_int, rate, every]
                print(f'  N = {n_int}, {rate} Hz, {"every topic" if every else "displacement"}'
                      f' subscribed: {100 * cpu:.1f} % vs {100 * b:.1f} % baseline '
                      f'(ratio {cpu / b:.2f})')
    for rate in (50.0, 200.0):
        ms, per_topic = breakdown(128, rate)
        print(f'breakdown, N = 128, {rate:g} Hz, every topic subscribed: {ms:.3f} ms CPU per '
              f'tick in the node ({100 * ms * rate / 1e3:.1f} % of a core before DDS and '
              'the executor); building + publishing per topic [us per tick]:')
        for topic, us in sorted(per_topic.items(), key=lambda kv: -kv[1]):
            print(f'    {topic:24s} {us:7.1f}')
    if args.quick:
        print(TARGETS)
        node.destroy_node()
        rclpy.shutdown()
        return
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
