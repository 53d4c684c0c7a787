"""Benchmark the galloping early warning (issue 21): speed, and scoring against the truth.

    ./run.sh python benchmarks/bench_identification.py [--skip-speed] [--skip-score]
        [--bridges case_study stiff_deck long_span] [--duration 3600] [--n 32]
        [--fractions 0.4 0.55 0.7 0.85] [--lengths 1200 3600 10800] [--seeds 10]
        [--length-bridges case_study] [--pyoma2]

1. Speed: identify_window on a synthetic 1 h, 8-channel, 20 Hz record (5 modes) on one
   core (OPENBLAS_NUM_THREADS=1), CPU seconds, with the CPU model; with --pyoma2 (if
   installed) the same record through pyOMA2's SSI-cov with its uncertainty.
2. Scoring on simulated recordings: the project's FD model (N = --n, step 0.04 s)
   buffeted by turbulence (I_u = 0.1) with 8 virtual accelerometers at 5 Hz, one record of
   --duration per wind at --fractions of the FD model's own Hopf wind; each window
   identified and its modes matched to the truth of the simulated system: the FD model
   linearised about rest at that wind through its own time step (``fd_truth``; the MSM's
   xi (1 - U/Uc) is the continuum's, off by the grid and the step: -1.7 % in frequency
   for A2 at N = 32). Targets: frequencies within 1 %, the critical mode's damping within
   max(25 %, 0.001); the forecast within 5 % of the FD Hopf wind, its band holding it.
3. Error against record length (--lengths; --length-bridges, default the case study):
   --seeds records of the longest length per wind, each cut into independent pieces of
   every length, forecast with the smoothed-std weights and with each window's own std.
A benchmark, not a test: it prints figures; nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

os.environ['OPENBLAS_NUM_THREADS'] = '1'

import numpy as np  # noqa: E402
from common import cpu_model  # noqa: E402

from bridge_sim.identification import WindowResult, forecast, identify_window  # noqa: E402
from bridge_sim.identification.synthetic import beam_shapes, modal_record  # noqa: E402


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


DT = 0.04  # s, the integrator's step of the scored runs (sensors every 5th step)


def simulate(params, U, duration, n_nodes, seed, rate=5.0):
    """accel (m, 8) [m/s^2] of the buffeted FD model at mean wind U, after a 300 s spin-up."""
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

    s = FDSimulation(params, n_nodes, DT * params.Omega)
    s.set_wind(params.u_from_U(U))
    stations = tuple(params.span * np.linspace(0.1, 0.9, 8))
    names = tuple(f's{k}' for k in range(8))
    m = Monitor(params, n_nodes, DT, MonitoringConfig(
        turbulence_intensity=0.1, sensor_rate=rate, turbulence_seed=seed,
        sensor_stations=stations, sensor_names=names, psd_window=60.0))
    m.advance(s, int(300 / DT))
    chunks = []
    left = int(round(duration / DT))
    while left > 0:
        k = min(left, int(600 / DT))
        chunks.append(m.advance(s, k).samples)
        left -= k
    return np.concatenate([c.accel for c in chunks])


def fd_truth(params, U, n_nodes, count=4):
    """[(label, f [Hz], zeta)] of the simulated system itself at mean wind U: the FD model
    linearised about rest at N = n_nodes (``rest_eigenvalues``), mapped through its
    trapezoidal step of DT (z = (1 + lam h/2) / (1 - lam h/2), the Cayley map: frequencies
    warped by up to -0.7 % at 1.1 Hz here), labelled by the nearest MSM mode."""
    from bridge_sim.physics.fd.linear import rest_eigenvalues
    from bridge_sim.physics.model.msm import analyse_modes

    lam = rest_eigenvalues(params, n_nodes, params.u_from_U(U))
    lam = lam[lam.imag > 0]
    h = DT * params.Omega
    s = np.log((1 + lam * h / 2) / (1 - lam * h / 2)) / DT
    f, z = np.abs(s) / (2 * np.pi), -s.real / np.abs(s)
    order = np.argsort(f)[:count]
    msm = analyse_modes(params, 2)
    out = []
    for j in order:
        a = min(msm, key=lambda a: abs(a.frequency_hz - f[j]))
        out.append((('A' if a.mode.kind == 'antisymmetric' else 'S') + str(a.mode.n),
                    float(f[j]), float(z[j])))
    return out


def critical_winds(params, n_nodes):
    """(MSM Uc, FD Hopf wind at N = n_nodes, MSM label, MSM frequency) of the first mode
    to gallop."""
    from bridge_sim.physics.fd.linear import fd_hopf
    from bridge_sim.physics.model.msm import critical_mode

    a = critical_mode(params, 2)
    h = fd_hopf(params, n_nodes, a.mode, -a.d0 / a.d1)
    label = ('A' if a.mode.kind == 'antisymmetric' else 'S') + str(a.mode.n)
    return float(a.Uc), float(params.U_from_u(h.u)), label, a.frequency_hz


def score(name, duration, fractions, n_nodes, seed=0, quiet=False):
    """One forecast from one record of ``duration`` per wind; returns (Uc forecast, low,
    high, FD Uc) or None, and prints each identified mode against ``fd_truth``."""
    from bridge_sim.io.bridge import load_params

    path = None if name == 'case_study' else f'bridge_sim/config/{name}.yaml'
    params = load_params(path)
    uc_msm, uc, crit, f_crit = critical_winds(params, n_nodes)
    say = (lambda *a: None) if quiet else print
    say(f'{name}: critical {crit} ({f_crit:.4f} Hz), Uc {uc_msm:.2f} m/s (MSM), {uc:.2f} '
        f'm/s (FD Hopf at N = {n_nodes}); {duration:.0f} s per wind, seed {seed}')
    windows = []
    fails = {'f': 0, 'zeta': 0, 'seen': 0, 'missed': 0}
    for k, fr in enumerate(fractions):
        U = fr * uc
        truth = fd_truth(params, U, n_nodes)
        acc = simulate(params, U, duration, n_nodes, seed + k)
        res = identify_window(acc, 5.0, fmin_hz=0.5 * truth[0][1], fmax_hz=2.0,
                              wind_m_per_s=U)
        windows.append(WindowResult(0.0, duration, U, res.modes))
        for label, f0, zt in truth:
            if f0 > 2.0:
                continue
            m = min(res.modes, key=lambda m: abs(m.frequency_hz - f0), default=None)
            if m is None or abs(m.frequency_hz / f0 - 1) > 0.03:
                say(f'  U {U:6.2f}  {label}: not identified')
                fails['missed'] += 1
                continue
            df = 100 * (m.frequency_hz / f0 - 1)
            dz = m.damping_ratio - zt
            tol = max(0.25 * zt, 0.001)
            fails['seen'] += 1
            fails['f'] += abs(df) > 1.0
            fails['zeta'] += abs(dz) > tol and label == crit
            say(f'  U {U:6.2f}  {label}: f {m.frequency_hz:.4f} vs {f0:.4f} ({df:+.2f} %)'
                f'  zeta {m.damping_ratio:.5f} +- {m.damping_ratio_std:.5f} vs {zt:.5f} '
                f'({dz:+.5f}{", beyond 25 % / 0.001" if abs(dz) > tol else ""})')
    say(f'  modes: {fails["seen"]} identified, {fails["missed"]} missed; frequency beyond 1 '
        f'%: {fails["f"]}; critical-mode damping beyond max(25 %, 0.001): {fails["zeta"]}')
    out = forecast(windows)
    fc = out.forecast
    if fc is None:
        say(f'  forecast: none ({out.reason})')
        return None
    say(f'  forecast: {fc.critical_wind_m_per_s:.2f} m/s [{fc.low_m_per_s:.2f}, '
        f'{fc.high_m_per_s:.2f}] vs Uc {uc:.2f} (FD) '
        f'({100 * (fc.critical_wind_m_per_s / uc - 1):+.1f} %, '
        f'band holds Uc: {fc.low_m_per_s <= uc <= fc.high_m_per_s}), mode '
        f'{fc.mode_frequency_hz:.4f} Hz')
    return fc.critical_wind_m_per_s, fc.low_m_per_s, fc.high_m_per_s, uc


def lengths_study(lengths, fractions, n_nodes, seeds, name='case_study'):
    """The forecast against record length per wind, over ``seeds`` runs of one record of
    max(lengths) per wind, each cut into independent pieces of every length (a 3 h record
    gives three 1 h replicates and nine of 20 min), identified once; each replicate's
    forecast with the smoothed-std weights (the default) and with each window's own
    std. Counts: forecasts made, within 5 % of the FD Hopf wind, band holding it (any
    mode named: the wind is the question), and forecasts naming a mode other than the
    critical one (with how many of those carry a caution naming the critical one)."""
    from bridge_sim.identification.forecast import forecast as fc_of
    from bridge_sim.io.bridge import load_params

    path = None if name == 'case_study' else f'bridge_sim/config/{name}.yaml'
    params = load_params(path)
    _, uc, crit, _ = critical_winds(params, n_nodes)
    truth = [fd_truth(params, fr * uc, n_nodes) for fr in fractions]
    f_crit = [t for t in truth[-1] if t[0] == crit][0][1]
    longest = max(lengths)
    pieces = {L: [] for L in lengths}  # length -> [(seed, piece) -> [modes per wind]]
    t_start = time.monotonic()
    for r in range(seeds):
        per_wind = []
        for k, fr in enumerate(fractions):
            acc = simulate(params, fr * uc, longest, n_nodes, 1000 + 10 * r + k)
            per_wind.append(acc)
        for L in lengths:
            n = int(round(L * 5.0))
            for j in range(int(longest // L)):
                wins = []
                for k, fr in enumerate(fractions):
                    res = identify_window(per_wind[k][j * n:(j + 1) * n], 5.0,
                                          fmin_hz=0.5 * truth[k][0][1], fmax_hz=2.0)
                    wins.append(WindowResult(0.0, L, fr * uc, res.modes))
                pieces[L].append(wins)
        print(f'  {name}: seed {r + 1}/{seeds} simulated and identified '
              f'({time.monotonic() - t_start:.0f} s)', flush=True)
    print(f'{name}: forecast against record length per wind ({len(fractions)} winds '
          f'{fractions[0]:g}-{fractions[-1]:g} Uc, FD Uc {uc:.2f} m/s, critical {crit} '
          f'{f_crit:.4f} Hz; {seeds} seeds)')
    print('  per wind  weights  replicates  forecasts  mean err  std   worst  within 5 % '
          ' band holds  another mode named  (cautioned)')
    for L in lengths:
        for smooth in (True, False):
            errs, held, other, caut = [], 0, 0, 0
            for wins in pieces[L]:
                out = fc_of(wins, smooth=smooth)
                fc = out.forecast
                if fc is None:
                    continue
                # the operator's question is the wind: scored against Uc whichever mode
                # the forecast names; naming another mode is counted beside it
                errs.append(100 * (fc.critical_wind_m_per_s / uc - 1))
                held += fc.low_m_per_s <= uc <= fc.high_m_per_s
                if abs(fc.mode_frequency_hz / f_crit - 1) > 0.03:
                    other += 1
                    caut += any(abs(c.frequency_hz - t.frequency_hz) < 1e-12 for c in out.cautions
                                for t in out.trends
                                if abs(t.frequency_hz / f_crit - 1) <= 0.03)
            e = np.array(errs) if errs else np.array([np.nan])
            m = len(pieces[L])
            print(f'  {L / 60:6.0f} min {"smooth" if smooth else "own   "}  {m:10d}  '
                  f'{len(errs):9d}  {e.mean():+7.1f} % {e.std():5.1f} {np.abs(e).max():6.1f}  '
                  f'{np.sum(np.abs(e) <= 5):4d} / {m:<4d} {held:4d} / {m:<4d} '
                  f'{other:8d}           ({caut})', flush=True)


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
    ap.add_argument('--seeds', type=int, default=10,
                    help='seeds of the length study (each: one record of the longest '
                    'length per wind, cut into independent pieces)')
    ap.add_argument('--length-bridges', nargs='+', default=['case_study'],
                    help='bridges of the length study')
    a = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; OPENBLAS_NUM_THREADS=1',
          flush=True)
    if not a.skip_speed:
        speed(a.pyoma2)
    if not a.skip_score:
        for b in a.bridges:
            score(b, a.duration, a.fractions, a.n)
    if a.lengths:  # --lengths with nothing after it skips the study
        for b in a.length_bridges:
            lengths_study(a.lengths, a.fractions, a.n, a.seeds, b)
    return 0


if __name__ == '__main__':
    sys.exit(main())
