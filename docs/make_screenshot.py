"""Make docs/screenshot.png: a hysteresis run of the case-study bridge in the Rerun view.

The wind rises from 30 m/s past Uc (34.2 m/s) to 44 m/s, holds, then falls to 22 m/s,
below U* (26.0 m/s): the deck starts galloping past Uc, jumps to the a+ branch, follows it
down below Uc (hysteresis) and only falls back towards rest below U*. The run ends while
the motion decays, so the 3D view still shows the deck moving.
The FD model (N = 128) and the MSM amplitude equation run side by side, frames go through
the same RerunSink the node uses, into an .rrd file that the Rerun viewer then renders
headless (Xvfb + Mesa's software Vulkan):

    apt-get install -y xvfb xauth mesa-vulkan-drivers libgl1-mesa-dri xdotool
    ./run.sh bridge-sim continue --json branch.json     # the FD limit cycles (optional)
    ./run.sh python docs/make_screenshot.py [--out docs/screenshot.png] [--rrd run.rrd]
                                            [--branch branch.json] [--turbulence 0.1]

Not used by the tests.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
T0_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z: an epoch anchor like the node's

# (time [s], wind [m/s]) corners of a piecewise-linear profile
PROFILE = [(0, 30.0), (60, 30.0), (400, 44.0), (700, 44.0), (1200, 22.0), (1400, 22.0)]


def wind_at(t: float) -> float:
    ts, us = zip(*PROFILE)
    return float(np.interp(t, ts, us))


def simulate(viewer, *, rate_hz: float, exaggeration: float, trail_s: float,
             branch=None, turbulence: float = 0.0):
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.sim.frame import Event
    from bridge_sim.sim.runtime import BridgeRuntime, RuntimeConfig, run_profile
    from msgs_adapter.rerun import RerunSink

    p = BridgeParams.case_study()
    msm = critical_mode(p)
    dt = 0.01
    # start in the critical mode, as the paper does, at 0.2 m: below the unstable a- branch
    # at 30 m/s (0.6 m), so the deck stays near rest until the wind passes Uc
    monitoring = None
    if turbulence:  # buffeting, three accelerometers (25 Hz) and the alarms
        from bridge_sim.sim.monitoring import MonitoringConfig

        monitoring = MonitoringConfig(turbulence_intensity=turbulence, sensor_rate=25.0)
    rt = BridgeRuntime(p, RuntimeConfig(n_intervals=128,
                                        time_step=0.0 if turbulence else dt / p.Omega,
                                        sample_s=1 / 25.0 if turbulence else 0.0,
                                        initial_amplitude=0.2,
                                        initial_wind_speed=wind_at(0.0)),
                       monitoring=monitoring)
    dt = rt.sim.dt
    sink = RerunSink(viewer, p, msm, exaggeration=exaggeration, trail_s=trail_s,
                     fd_branch=branch)
    steps = max(1, round(p.Omega / (rate_hz * dt)))
    t_end = PROFILE[-1][0]
    n = 0
    cost = 0.0
    sink.event(Event(T0_NS, 'info', f'case-study bridge, {msm.mode.label} mode: '
                     f'Uc = {msm.Uc:.1f} m/s, U* = {msm.U_star:.1f} m/s'))
    for item in run_profile(rt, wind_at, steps_per_frame=steps, epoch_ns=T0_NS,
                            until_s=t_end):
        if isinstance(item, Event):
            sink.event(item)
            continue
        c0 = time.perf_counter()
        sink.frame(item)
        cost += time.perf_counter() - c0
        n += 1
    sink.close()
    print(f'{n} frames, {1e6 * cost / n:.0f} us per frame in RerunSink.frame', file=sys.stderr)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=str(HERE / 'screenshot.png'))
    ap.add_argument('--rrd', default=None, help='keep the .rrd here (default: a temp file)')
    ap.add_argument('--rate', type=float, default=10.0, help='frames per simulated second')
    ap.add_argument('--exaggeration', type=float, default=8.0)
    ap.add_argument('--size', default='1280x800')
    ap.add_argument('--turbulence', type=float, default=0.0, metavar='I',
                    help='buffet the deck (intensity I) and show the monitoring row: '
                    'accelerometers with alarm bands, the alarm timeline and the PSD')
    ap.add_argument('--branch', default=None, metavar='JSON',
                    help='FD limit cycles to draw on the diagram (bridge-sim continue --json)')
    args = ap.parse_args(argv)

    from msgs_adapter.rerun import load_fd_branch, rerun_executable, start_viewer

    branch = None if args.branch is None else load_fd_branch(args.branch)

    tmp = tempfile.mkdtemp(prefix='bridge_shot_')
    rrd = Path(args.rrd) if args.rrd else Path(tmp) / 'run.rrd'
    viewer = start_viewer('save', str(rrd))
    simulate(viewer, rate_hz=args.rate, exaggeration=args.exaggeration, trail_s=None,
             branch=branch, turbulence=args.turbulence)
    rerun = rerun_executable()
    w, h = args.size.split('x')
    # The pointer starts at the screen's centre, where it would hover over a view and
    # draw a tooltip: park it on the empty part of the top bar first (xdotool). The
    # viewer's warnings (Docker, software renderer) would show as toasts: RUST_LOG=error.
    inner = (f'xdotool mousemove {int(w) * 4 // 5} 8 2>/dev/null; exec "$@"')
    cmd = ['xvfb-run', '-a', '-s', f'-screen 0 {w}x{h}x24', 'sh', '-c', inner, 'sh',
           str(rerun), str(rrd), '--screenshot-to', args.out, '--window-size', args.size]
    env = dict(os.environ, RERUN_ANALYTICS='0', RUST_LOG='error')
    print(' '.join(cmd), file=sys.stderr)
    subprocess.run(cmd, check=True, env=env, timeout=300)
    if not args.rrd:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'wrote {args.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
