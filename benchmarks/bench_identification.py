"""Benchmark the galloping early warning (issue 21): speed, and scoring against the truth.

    ./run.sh python benchmarks/bench_identification.py [--skip-speed] [--skip-score]
        [--bridges case_study stiff_deck long_span] [--duration 3600] [--n 32]
        [--fractions 0.4 0.55 0.7 0.85] [--lengths 1200 3600 10800] [--pyoma2]

1. Speed: identify_window on a synthetic 1 h, 8-channel, 20 Hz record (5 modes) on one
   core (OPENBLAS_NUM_THREADS=1), CPU seconds, with the CPU model; with --pyoma2 (if
   installed) the same record through pyOMA2's SSI-cov with its uncertainty.
2. Scoring on simulated recordings: the project's FD model (N = --n) buffeted by
   turbulence (I_u = 0.1) with 8 virtual accelerometers at 5 Hz, one record of --duration
   per wind at --fractions of the bridge's Uc; each window identified, the modes matched
   to the model's (A1, S1, A2, S2: MSM damping xi (1 - U/Uc)), the forecast against Uc.
3. Error against record length (--lengths, case study only).
A benchmark, not a test: it prints figures; nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

os.environ['OPENBLAS_NUM_THREADS'] = '1'

import numpy as np  # noqa: E402

from bridge_sim.identification import WindowResult, forecast, identify_window  # noqa: E402
from bridge_sim.identification.synthetic import beam_shapes, modal_record  # noqa: E402


def cpu_model() -> str:
    try:
        for line in open('/proc/cpuinfo'):
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def speed(with_pyoma2: bool) -> None:
    f = [0.35, 0.62, 1.10, 1.28, 1.9]
    z = [0.015, 0.013, 0.016, 0.007, 0.01]
    y = modal_record(f, z, beam_shapes(np.linspace(0.1, 0.9, 8), 5), 20.0, 3600, seed=1)
    t = time.process_time()
    res = identify_window(y, 20.0)
    cpu = time.process_time() - t
    print(f'speed: 1 h, 8 channels, 20 Hz on one core ({cpu_model()}): {cpu:.2f} s CPU')
    for m in res.modes:
        print(f'  {m.frequency_hz:.4f} Hz  zeta {m.damping_ratio:.4f} +- '
              f'{m.damping_ratio_std:.4f}')
    if with_pyoma2:
        try:
            from pyoma2.algorithms import SSI
            from pyoma2.setup import SingleSetup
        except ImportError:
            print('  pyOMA2 not installed: skipped')
            return
        t = time.process_time()
        ss = SingleSetup(y, fs=20.0)
        ss.add_algorithms(SSI(name='cov', method='cov', br=50, ordmax=60, step=2,
                              calc_unc=True, nb=10))
        ss.run_by_name('cov')
        ss.mpe('cov', sel_freq=f, order_in='find_min')  # pyOMA2 needs the frequencies
        r = ss['cov'].result
        print(f'  pyOMA2 SSI-cov + uncertainty + mpe: {time.process_time() - t:.2f} s CPU')
        for fi, zi, si in zip(r.Fn, r.Xi, r.Xi_std):
            print(f'  {fi:.4f} Hz  zeta {zi:.4f} +- {si:.4f}')


def simulate(params, U, duration, n_nodes, seed):
    """(times, accel (m, 8)) of the buffeted FD model at mean wind U, after spin-up."""
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

    dt = 0.04
    s = FDSimulation(params, n_nodes, dt * params.Omega)
    s.set_wind(params.u_from_U(U))
    stations = tuple(params.span * np.linspace(0.1, 0.9, 8))
    names = tuple(f's{k}' for k in range(8))
    m = Monitor(params, n_nodes, dt, MonitoringConfig(
        turbulence_intensity=0.1, sensor_rate=5.0, turbulence_seed=seed,
        sensor_stations=stations, sensor_names=names, psd_window=60.0))
    m.advance(s, int(300 / dt))
    chunks = []
    left = int(duration / dt)
    while left > 0:
        k = min(left, int(600 / dt))
        chunks.append(m.advance(s, k).samples)
        left -= k
        print(f'    simulated {sum(len(c) for c in chunks) / 5.0:.0f} s of {duration:.0f}',
              file=sys.stderr, flush=True)
    return np.concatenate([c.accel for c in chunks])


def model_truth(params):
    from bridge_sim.physics.model.msm import analyse_modes

    out = []
    for a in analyse_modes(params, 2):
        label = ('A' if a.mode.kind == 'antisymmetric' else 'S') + str(a.mode.n)
        uc = float(params.U_from_u(-a.d0 / a.d1))
        out.append((label, a.frequency_hz, a.damping_ratio, uc))
    return out


def score(name, duration, fractions, n_nodes, seed=0):
    from bridge_sim.io.bridge import load_params

    path = None if name == 'case_study' else f'bridge_sim/config/{name}.yaml'
    params = load_params(path)
    truth = model_truth(params)
    uc = min(t[3] for t in truth)
    crit = min(truth, key=lambda t: t[3])
    print(f'{name}: model Uc {uc:.2f} m/s ({crit[0]}, {crit[1]:.4f} Hz), N = {n_nodes}, '
          f'{duration:.0f} s per wind')
    windows = []
    for k, fr in enumerate(fractions):
        U = fr * uc
        acc = simulate(params, U, duration, n_nodes, seed + k)
        res = identify_window(acc, 5.0, fmin_hz=0.5 * min(t[1] for t in truth),
                              fmax_hz=2.0, wind_m_per_s=U)
        windows.append(WindowResult(0.0, duration, U, res.modes))
        for label, f0, z0, ucm in truth:
            zt = z0 * (1 - U / ucm)
            m = min(res.modes, key=lambda m: abs(m.frequency_hz - f0), default=None)
            if m is None or abs(m.frequency_hz / f0 - 1) > 0.03:
                print(f'  U {U:6.2f}  {label}: not identified')
                continue
            df = 100 * (m.frequency_hz / f0 - 1)
            print(f'  U {U:6.2f}  {label}: f {m.frequency_hz:.4f} ({df:+.2f} %)'
                  f'  zeta {m.damping_ratio:.5f} +- {m.damping_ratio_std:.5f} vs model '
                  f'{zt:.5f} ({m.damping_ratio - zt:+.5f})')
    out = forecast(windows)
    fc = out.forecast
    if fc is None:
        print(f'  forecast: none ({out.reason})')
    else:
        print(f'  forecast: {fc.critical_wind_m_per_s:.2f} m/s [{fc.low_m_per_s:.2f}, '
              f'{fc.high_m_per_s:.2f}] vs Uc {uc:.2f} '
              f'({100 * (fc.critical_wind_m_per_s / uc - 1):+.1f} %, '
              f'band holds Uc: {fc.low_m_per_s <= uc <= fc.high_m_per_s}), mode '
              f'{fc.mode_frequency_hz:.4f} Hz')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--skip-speed', action='store_true')
    ap.add_argument('--skip-score', action='store_true')
    ap.add_argument('--pyoma2', action='store_true')
    ap.add_argument('--bridges', nargs='+', default=['case_study', 'stiff_deck', 'long_span'])
    ap.add_argument('--duration', type=float, default=3600.0)
    ap.add_argument('--n', type=int, default=32)
    ap.add_argument('--fractions', type=float, nargs='+', default=[0.4, 0.55, 0.7, 0.85])
    ap.add_argument('--lengths', type=float, nargs='*', default=[1200.0, 3600.0, 10800.0])
    a = ap.parse_args(argv)
    if not a.skip_speed:
        speed(a.pyoma2)
    if not a.skip_score:
        for b in a.bridges:
            score(b, a.duration, a.fractions, a.n)
        for length in a.lengths:
            score('case_study', length, a.fractions, a.n, seed=100)
    return 0


if __name__ == '__main__':
    sys.exit(main())
