"""Speed of the calibrated twin (issue 32.6): 5 windows of 8 channels, identified and
calibrated, the propagation included, in at most 10 s on 2 cores; and (--pooling) what
pooling every mode buys.

    ./run.sh python benchmarks/bench_calibrate.py [--repeat 3] [--samples 400]
    ./run.sh python benchmarks/bench_calibrate.py --pooling 40 [--png docs/calibration_pooling.png]

The record: the case study's first two antisymmetric and symmetric modes as a truth (the
design perturbed: eta_b x1.3, ce_b x0.8, A1 x1.12, EbIb x1.05), at 0.45, 0.55, 0.65, 0.75
and 0.85 of its Uc, 1 h each, eight accelerometers at k/9 of the span, 5 Hz
(``identification.synthetic.stepped_modal_record``: the exact modal truth, no FD run: the
point is the time). Timed separately, in CPU seconds of this process (one BLAS thread)
and wall seconds: the identification of the 5 windows (``identify_window``, identify's
defaults: the baseline, what every monitoring command already pays), the calibration
(``calibrate``, the default --free) and the propagation (``Calibration.forecast``, 400
samples). Printed: the figures, the twin's cost as a ratio of the identification's, and
the total CPU time against the 10 s target (one process, one thread: on an idle machine
the wall time is the CPU time; the wall time under load is printed too).

--pooling SEEDS: the forecast Uc from observations the model itself generates (no
identification: the noise is stated, so the comparison is of the methods alone). Each
seed draws a true bridge from the case study (eta_b, ce_b, eta_c x U(0.6, 1.4), A1 x
U(0.8, 1.2), EbIb, EcAc x U(0.92, 1.08)), and each of its first two antisymmetric and
symmetric modes at 0.45, 0.55, 0.65, 0.75, 0.85 of its Uc gives a damping drawn with the
std 1.2 sqrt(zeta / (omega T)), T = 1 h (1.08-1.33x that floor is the identification's
scatter, docs/identification.md), and a frequency with the std zeta f / 2. Compared on the
same observations: (a) a weighted line through the critical mode's damping, (b) the twin
calibrated on the critical mode alone, (c) the twin on every mode. --png draws one
seed's damping against the wind with the lines and the twin, and the errors of all.
A benchmark, not a test: nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ['OPENBLAS_NUM_THREADS'] = '1'

import numpy as np  # noqa: E402
from common import cpu_model  # noqa: E402

from bridge_sim.calibration import calibrate, observations_from_windows  # noqa: E402
from bridge_sim.calibration.model import model_modes  # noqa: E402
from bridge_sim.identification import identify_window  # noqa: E402
from bridge_sim.identification.synthetic import stepped_modal_record  # noqa: E402
from bridge_sim.physics.model.msm import critical_mode  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402

FRACTIONS = (0.45, 0.55, 0.65, 0.75, 0.85)
HOLD_S = 3600.0
FS = 5.0
TARGET_S = 10.0




def record(truth):
    modes = list(model_modes(truth, 2).values())
    stations = [truth.span * k / 9 for k in range(1, 9)]
    shapes = np.column_stack([m.shape_at(stations, truth.span) for m in modes])
    uc = critical_mode(truth, 2).Uc

    def at(U):
        f = np.array([m.frequency_hz for m in modes])
        z = np.array([float(m.damping_ratio(U)) for m in modes])
        return f, z, np.sqrt(z / f)

    winds = [f * uc for f in FRACTIONS]
    y = stepped_modal_record(at, [(U, HOLD_S) for U in winds], shapes, FS, seed=7,
                             spin_up_s=600.0)
    return y, winds, {f'acc{k}': x for k, x in enumerate(stations)}, uc


def timed(fn, *args, **kw):
    c, w = time.process_time(), time.perf_counter()
    out = fn(*args, **kw)
    return out, time.process_time() - c, time.perf_counter() - w


def identify_all(y, winds, names, per):
    return [identify_window(y[k * per:(k + 1) * per], FS, channels=names,
                            start_s=k * HOLD_S, wind_m_per_s=U, fmin_hz=None)
            for k, U in enumerate(winds)]


def synthetic_observations(truth, rng, T=HOLD_S):
    """The model's own observations of ``truth`` (the docstring's --pooling)."""
    from bridge_sim.calibration import Observation

    modes = model_modes(truth, 2)
    stations = tuple(truth.span * k / 9 for k in range(1, 9))
    uc = critical_mode(truth, 2).Uc
    out = []
    for k, frac in enumerate(FRACTIONS):
        U = frac * uc
        for m in modes.values():
            f, z = m.frequency_hz, float(m.damping_ratio(U))
            zs, fs = 1.2 * np.sqrt(z / (2 * np.pi * f * T)), 0.5 * z * f
            shape = m.shape_at(stations, truth.span)
            out.append(Observation(U, f + fs * rng.standard_normal(), fs,
                                   z + zs * rng.standard_normal(), zs,
                                   tuple(shape / np.abs(shape).max()),
                                   tuple(f'acc{j}' for j in range(8)), stations, T,
                                   start_s=k * T))
    return out


def line_uc(obs, f_crit):
    """Uc of a weighted line through the damping of the mode at f_crit."""
    pts = [(o.wind_m_per_s, o.damping_ratio, o.damping_ratio_std) for o in obs
           if abs(o.frequency_hz / f_crit - 1) < 0.05]
    U, z, s = map(np.array, zip(*pts))
    b, a = np.polyfit(U, z, 1, w=1 / s)
    return -a / b if b < 0 else np.inf, (a, b)


def pooling(seeds: int, png: str | None) -> None:
    design = BridgeParams.case_study()
    rows, example = [], None
    t0 = time.process_time()
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        f = {n: rng.uniform(0.6, 1.4) for n in ('eta_b', 'ce_b', 'eta_c')}
        f['A1'] = rng.uniform(0.8, 1.2)
        f.update({n: rng.uniform(0.92, 1.08) for n in ('EbIb', 'EcAc')})
        truth = design.replace(**{n: getattr(design, n) * v for n, v in f.items()})
        crit = critical_mode(truth, 2)
        obs = synthetic_observations(truth, rng)
        uc_line, ab = line_uc(obs, crit.frequency_hz)
        alone = [o for o in obs if abs(o.frequency_hz / crit.frequency_hz - 1) < 0.05]
        one = calibrate(design, alone).forecast(samples=200, seed=seed).critical_wind
        cal = calibrate(design, obs)
        allm = cal.forecast(samples=200, seed=seed).critical_wind
        rows.append([uc_line / crit.Uc - 1, one.value / crit.Uc - 1,
                     allm.value / crit.Uc - 1, one.low <= crit.Uc <= one.high,
                     allm.low <= crit.Uc <= allm.high,
                     (one.high - one.low) / one.value, (allm.high - allm.low) / allm.value])
        if example is None:
            example = (truth, obs, cal, crit)
    r = np.array(rows, float)
    print(f'pooling: {seeds} true bridges, 4 modes at {len(FRACTIONS)} winds '
          f'({", ".join(f"{x:g}" for x in FRACTIONS)} Uc), 1 h each; '
          f'{time.process_time() - t0:.1f} s CPU')
    print('| forecast of Uc | mean error | RMS error | worst | 90 % band holds Uc | '
          'band width |')
    print('| --- | --- | --- | --- | --- | --- |')
    for label, j, cover, width in (('line through the critical mode', 0, None, None),
                                   ('twin, the critical mode alone', 1, 3, 5),
                                   ('twin, every mode', 2, 4, 6)):
        e = 100 * r[:, j]
        held = '' if cover is None else f'{int(r[:, cover].sum())} / {seeds}'
        wide = '' if width is None else f'{100 * np.median(r[:, width]):.1f} %'
        print(f'| {label} | {e.mean():+.1f} % | {np.sqrt(np.mean(e * e)):.1f} % | '
              f'{e[np.argmax(np.abs(e))]:+.1f} % | {held} | {wide} |')
    if png:
        plot(png, example, r)


def plot(png, example, r) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from bridge_sim.calibration.model import model_modes as mm

    truth, obs, cal, crit = example
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    U = np.linspace(0, 1.05 * crit.Uc, 50)
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for k, (label, m) in enumerate(mm(cal.params, 2).items()):
        pts = [o for o in obs if abs(o.frequency_hz / m.frequency_hz - 1) < 0.05]
        c = colours[k % len(colours)]
        ax.errorbar([o.wind_m_per_s for o in pts], [100 * o.damping_ratio for o in pts],
                    [100 * o.damping_ratio_std for o in pts], fmt='o', color=c, ms=4,
                    label=f'{label} ({m.frequency_hz:.2f} Hz)')
        ax.plot(U, 100 * m.damping_ratio(U), '-', color=c, lw=1.5)
        _, (a, b) = line_uc(obs, m.frequency_hz)
        ax.plot(U, 100 * (a + b * U), ':', color=c, lw=1)
    ax.axhline(0, color='k', lw=0.5)
    ax.axvline(crit.Uc, color='k', ls='--', lw=0.8)
    ax.set_xlabel('mean wind U [m/s]')
    ax.set_ylabel('damping ratio [%]')
    ax.set_title('one truth: the twin (solid, one A1 for every mode)\n'
                 'against a line per mode (dotted); dashed: true Uc', fontsize=9)
    ax.legend(fontsize=7)
    bins = np.linspace(-20, 20, 41)
    for j, label in ((0, 'line through the critical mode'), (1, 'twin, critical mode alone'),
                     (2, 'twin, every mode')):
        bx.hist(100 * r[:, j], bins=bins, histtype='step', lw=1.5,
                label=f'{label}: RMS {100 * np.sqrt(np.mean(r[:, j] ** 2)):.1f} %')
    bx.set_xlabel('error of the forecast Uc [%]')
    bx.set_ylabel('true bridges')
    bx.set_title(f'{len(r)} true bridges, 4 modes x {len(FRACTIONS)} winds, 1 h each',
                 fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f'wrote {png}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--samples', type=int, default=400)
    ap.add_argument('--pooling', type=int, default=0, metavar='SEEDS')
    ap.add_argument('--png', default=None)
    args = ap.parse_args()
    if args.pooling:
        pooling(args.pooling, args.png)
        return
    design = BridgeParams.case_study()
    truth = design.replace(eta_b=design.eta_b * 1.3, ce_b=design.ce_b * 0.8,
                           A1=design.A1 * 1.12, EbIb=design.EbIb * 1.05)
    y, winds, stations, uc = record(truth)
    names = tuple(stations)
    per = int(HOLD_S * FS)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs, OPENBLAS_NUM_THREADS=1, '
          f'load {", ".join(f"{x:.1f}" for x in os.getloadavg())}')
    print(f'record: 5 windows of {HOLD_S:g} s, 8 channels at {FS:g} Hz, truth Uc '
          f'{uc:.2f} m/s')
    rows = []
    for rep in range(args.repeat):
        windows, c_id, w_id = timed(identify_all, y, winds, names, per)
        obs = observations_from_windows(windows, stations)
        cal, c_cal, w_cal = timed(calibrate, design, obs)
        fc, c_fc, w_fc = timed(cal.forecast, samples=args.samples, seed=rep)
        rows.append((c_id, w_id, c_cal, w_cal, c_fc, w_fc))
        cw = fc.critical_wind
        print(f'run {rep + 1}: identification {c_id:.2f} s CPU ({w_id:.2f} wall), '
              f'calibration {c_cal:.2f} ({w_cal:.2f}), propagation {c_fc:.2f} ({w_fc:.2f}) '
              f'[{len(obs)} modes; Uc {cw.value:.2f} [{cw.low:.2f} - {cw.high:.2f}] m/s]')
    r = np.median(np.array(rows), axis=0)
    twin = r[2] + r[4]
    total = r[0] + twin
    wall = r[1] + r[3] + r[5]
    print(f'median of {args.repeat}: identification {r[0]:.2f} s CPU, calibration '
          f'{r[2]:.2f} s, propagation ({args.samples} samples) {r[4]:.2f} s; the twin '
          f'costs {twin / r[0]:.2f}x the identification it follows')
    load = os.getloadavg()[0]
    print(f'total {total:.2f} s CPU on one core: {"within" if total <= TARGET_S else "OVER"} '
          f'the {TARGET_S:g} s target ({total / TARGET_S:.2f} of it); {wall:.2f} s wall at '
          f'load {load:.1f} on {os.cpu_count()} CPUs (the wall time is the CPU time on an '
          'idle core: nothing here runs in parallel)')


if __name__ == '__main__':
    main()
