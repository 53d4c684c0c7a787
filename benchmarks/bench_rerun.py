"""Rerun view benchmark: what drawing a frame costs, and how fast a recording converts.

Part 1: RerunSink.frame on FD + MSM frames of the case-study bridge (N = 128), into an
.rrd file: wall time per call (mean, p99), process CPU per frame (all threads, so Rerun's
encoder and file writer too, flush included), as a share of a 50 Hz publish tick, and as
a ratio to the baseline measured in the same run: producing the frame
(BridgeRuntime.advance_steps + frame, what the node does per tick).

Part 2: a recording (default: recordings/samples/demo-hysteresis) -> frames -> .rrd:
messages per second through frames_from_messages + RerunSink, against the baseline of
reading the same messages alone (msgs_adapter.mcap.read_messages).

    ./run.sh python benchmarks/bench_rerun.py [--frames 2000] [--bag DIR]

Prints figures; asserts nothing about speed.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
T0 = 1_767_225_600_000_000_000


def part1(n_frames: int, steps: int, tmp: Path) -> None:
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.sim.runtime import BridgeRuntime, RuntimeConfig
    from msgs_adapter.rerun import RerunSink, start_viewer

    p = BridgeParams.case_study()
    msm = critical_mode(p)
    rt = BridgeRuntime(p, RuntimeConfig(n_intervals=128, time_step=0.01 / p.Omega,
                                        initial_amplitude=0.5, initial_wind_speed=36.0))
    frames, produce = [], []
    for _ in range(n_frames + 50):
        t0 = time.perf_counter()
        rt.advance_steps(steps)
        f = rt.frame(T0 + int(round(rt.sim_time_s * 1e9)))
        produce.append(time.perf_counter() - t0)
        frames.append(f)
    sink = RerunSink(start_viewer('save', str(tmp / 'bench.rrd'), announce=lambda s: None),
                     p, msm)
    for f in frames[:50]:  # warm-up: first-call costs
        sink.frame(f)
    wall = []
    cpu0 = time.process_time()
    for f in frames[50:]:
        t0 = time.perf_counter()
        sink.frame(f)
        wall.append(time.perf_counter() - t0)
    sink.close()  # includes flushing everything queued to the file
    cpu = (time.process_time() - cpu0) / len(wall)
    mean, p99 = float(np.mean(wall)), float(np.percentile(wall, 99))
    base = float(np.mean(produce[50:]))
    print(f'RerunSink.frame, {n_frames} frames, N = 128:')
    print(f'  wall per call: mean {mean * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us '
          f'({100 * mean / 0.02:.1f} % of a 50 Hz tick)')
    print(f'  CPU per frame (all threads, with flush): {cpu * 1e6:.0f} us '
          f'({100 * cpu / 0.02:.1f} % of a 50 Hz tick)')
    print(f'  baseline, producing the frame ({steps} FD + MSM steps + Frame): '
          f'{base * 1e6:.0f} us; sink / baseline = {mean / base:.2f} (wall), '
          f'{cpu / base:.2f} (CPU)')


def part2(bag: Path, tmp: Path) -> None:
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.sim.frame import Frame
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import RerunSink, frames_from_messages, start_viewer

    p = BridgeParams.case_study()
    msm = critical_mode(p)
    t0 = time.perf_counter()
    n = sum(1 for _ in read_messages(bag))
    read_s = time.perf_counter() - t0
    sink = RerunSink(start_viewer('save', str(tmp / 'conv.rrd'), announce=lambda s: None),
                     p, msm)
    t0 = time.perf_counter()
    for item in frames_from_messages(read_messages(bag), p, msm=msm):
        (sink.frame if isinstance(item, Frame) else sink.event)(item)
    sink.close()
    conv_s = time.perf_counter() - t0
    print(f'{bag.name}: {n} messages, {sink.frames} frames')
    print(f'  baseline, reading only: {read_s:.2f} s ({n / read_s:,.0f} messages/s)')
    print(f'  view conversion: {conv_s:.2f} s ({n / conv_s:,.0f} messages/s, '
          f'{1e6 * conv_s / max(sink.frames, 1):.0f} us per frame); '
          f'conversion / reading = {conv_s / read_s:.1f}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=2000)
    ap.add_argument('--steps', type=int, default=2, help='FD steps per frame')
    ap.add_argument('--bag', default=str(HERE.parent / 'recordings' / 'samples' /
                                         'demo-hysteresis'))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='bench_rerun_') as tmp:
        part1(args.frames, args.steps, Path(tmp))
        part2(Path(args.bag), Path(tmp))
    return 0


if __name__ == '__main__':
    sys.exit(main())
