"""The damping's finite-record bias near Uc (issue 27 item 3): SSI-cov against an
independent maximum-likelihood fit, on generated truths.

    ./run.sh python benchmarks/bench_damping_bias.py [--records 40] [--truths ...]

Each truth is ``synthetic.modal_record`` (modal oscillators under white noise, exact
discretisation, 8 channels, 2 % sensor noise). Per record: ``identify_window`` with its
defaults (the damping corrected by ``ssi.finite_record_bias``), the same with the
correction added back (uncorrected), and a Whittle maximum-likelihood fit of the
critical mode's peak in channel 0's periodogram (+-20 % around it; the acceleration
spectrum of one mode, three parameters), an estimator independent of ours. Printed per
truth: mean relative error +- its standard error, the scatter against the floor
sqrt(zeta / (omega T)) (the Cramer-Rao bound of one mode under white noise; the issue's
sqrt(zeta / (2 omega T)) is sqrt(2) lower), and the c of c / (omega T) that the
uncorrected mean implies, with its weighted mean over the truths (docs/identification.md,
"Damping near Uc"). A benchmark, not a test: it prints figures; nothing is asserted.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
from common import cpu_model  # noqa: E402

from bridge_sim.identification import identify_window  # noqa: E402
from bridge_sim.identification.ssi import finite_record_bias  # noqa: E402
from bridge_sim.identification.synthetic import beam_shapes, modal_record  # noqa: E402

# name: (frequencies [Hz], dampings, rate [Hz], duration [s]); the first mode is scored
TRUTHS = {
    'one_mode_0.35': ([0.35], [0.002], 5.0, 3600.0),
    'four_modes_0.15%': ([0.35, 0.62, 1.10, 1.28], [0.0015, 0.013, 0.016, 0.007], 5.0,
                         3600.0),
    'four_modes_0.3%': ([0.35, 0.62, 1.10, 1.28], [0.003, 0.013, 0.016, 0.007], 5.0,
                        3600.0),
    'one_mode_1.1': ([1.1], [0.002], 5.0, 3600.0),
    'two_modes_20Hz_6000s': ([0.35, 0.62], [0.002, 0.01], 20.0, 6000.0),
}


def whittle(y: np.ndarray, fs: float, f0: float, z0: float) -> float:
    """Maximum-likelihood (Whittle) damping of the mode near f0 from one channel."""
    from scipy.optimize import minimize

    n = y.size
    P = np.abs(np.fft.rfft(y - y.mean())) ** 2 / n
    w = 2 * np.pi * np.fft.rfftfreq(n, 1 / fs)
    w0 = 2 * np.pi * f0
    band = (w > 0.8 * w0) & (w < 1.2 * w0)
    wb, Pb = w[band], P[band]

    def shape(wn, z):
        return wb ** 4 / ((wn ** 2 - wb ** 2) ** 2 + (2 * z * wn * wb) ** 2)

    c0 = float(np.median(Pb / shape(w0, z0)))

    def nll(p):
        S = math.exp(p[2]) * shape(p[0], math.exp(p[1]))
        return float(np.sum(np.log(S) + Pb / S))
    r = minimize(nll, [w0, math.log(z0), math.log(c0)], method='Nelder-Mead',
                 options=dict(xatol=1e-8, fatol=1e-8, maxiter=4000))
    return math.exp(r.x[1])


def run(name: str, records: int, seed0: int) -> dict:
    f, z, fs, T = TRUTHS[name]
    phi = beam_shapes(np.linspace(0.1, 0.9, 8), len(f))
    ours, raw, ml = [], [], []
    for k in range(records):
        y = modal_record(f, z, phi, fs, T, seed=seed0 + k)
        m = min(identify_window(y, fs).modes, key=lambda m: abs(m.frequency_hz - f[0]))
        if abs(m.frequency_hz / f[0] - 1) > 0.02:
            continue
        ours.append(m.damping_ratio / z[0] - 1)
        raw.append((m.damping_ratio + float(finite_record_bias(m.frequency_hz, T)))
                   / z[0] - 1)
        ml.append(whittle(y[:, 0], fs, f[0], z[0]) / z[0] - 1)
    floor = math.sqrt(1 / (z[0] * 2 * math.pi * f[0] * T))
    unit = 1 / (z[0] * 2 * math.pi * f[0] * T)  # relative bias per unit of c
    out = {'name': name, 'n': len(ours), 'floor': floor, 'unit': unit}
    for key, e in (('ours', ours), ('uncorrected', raw), ('whittle', ml)):
        e = np.array(e)
        out[key] = (e.mean(), e.std(ddof=1) / math.sqrt(e.size), e.std(ddof=1) / floor)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--records', type=int, default=40, help='records per truth')
    ap.add_argument('--truths', nargs='+', default=list(TRUTHS), choices=list(TRUTHS))
    ap.add_argument('--seed', type=int, default=500_000, help='first record seed')
    a = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, load {os.getloadavg()[0]:.1f}; {a.records} records per truth',
          flush=True)
    rows, t0 = [], time.monotonic()
    for j, name in enumerate(a.truths):
        r = run(name, a.records, a.seed + 10_000 * j)
        rows.append(r)
        print(f'  {name}: done ({time.monotonic() - t0:.0f} s)', flush=True)
    print('| truth | records | ours (corrected) | uncorrected | Whittle ML | c implied '
          '(uncorrected / (1 / (zeta omega T))) | scatter / floor: ours, ML |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    cs, ws = [], []
    for r in rows:
        c, se = r['uncorrected'][0] / r['unit'], r['uncorrected'][1] / r['unit']
        cs.append(c)
        ws.append(1 / se ** 2)
        print(f'| {r["name"]} | {r["n"]} | '
              + ' | '.join(f'{100 * r[k][0]:+.1f} +- {100 * r[k][1]:.1f} %'
                           for k in ('ours', 'uncorrected', 'whittle'))
              + f' | {c:.2f} +- {se:.2f} | {r["ours"][2]:.2f}, {r["whittle"][2]:.2f} |',
              flush=True)
    w = np.array(ws)
    c = float(np.sum(w * np.array(cs)) / w.sum())
    print(f'weighted c = {c:.2f} +- {1 / math.sqrt(w.sum()):.2f} (ssi.BIAS_DECAY is the '
          'value subtracted)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
