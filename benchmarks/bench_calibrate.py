"""Speed of the calibrated twin (issue 32.6): 5 windows of 8 channels, identified and
calibrated, the propagation included, in at most 10 s on 2 cores.

    ./run.sh python benchmarks/bench_calibrate.py [--repeat 3] [--samples 400]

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
the wall time is the CPU time; the wall time under load is printed too). A benchmark,
not a test: nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import platform
import time

os.environ['OPENBLAS_NUM_THREADS'] = '1'

import numpy as np  # noqa: E402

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


def cpu_model() -> str:
    try:
        for line in open('/proc/cpuinfo'):
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--samples', type=int, default=400)
    args = ap.parse_args()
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
