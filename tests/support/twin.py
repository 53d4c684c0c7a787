"""The calibrated twin's test truths (issue 32), one copy for tests/test_calibrated_twin.py
and tests/test_calibrate_review.py: a design (the case study), a truth perturbed from it,
four stations, observations the truth's model gives and a logger CSV of the truth."""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.calibration import Observation
from bridge_sim.calibration.model import model_modes
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

DESIGN = BridgeParams.case_study()
TRUTH = DESIGN.replace(eta_b=DESIGN.eta_b * 1.3, ce_b=DESIGN.ce_b * 0.8,
                       A1=DESIGN.A1 * 1.12, EbIb=DESIGN.EbIb * 1.05,
                       EcAc=DESIGN.EcAc * 0.96)
STATIONS = tuple(f * DESIGN.span for f in (0.2, 0.35, 0.5, 0.7))
T = 3600.0
FRACTIONS = (0.45, 0.6, 0.72, 0.85)


def synthetic(truth=TRUTH, *, noise=1.0, seed=0, extra_hz=None, stations=STATIONS,
              fractions=FRACTIONS, uc=None):
    """Observations of the truth's first two modes of each kind at winds ``fractions``
    of its Uc (or of ``uc`` [m/s], for a truth that never gallops), as 1 h windows:
    each damping with the std 1.2 sqrt(zeta / (omega T))
    (1.08-1.33x that floor is what the identification scatters, docs/identification.md),
    each frequency with the std zeta f / 2; ``noise`` scales the noise drawn (the stated
    stds are kept). ``extra_hz``: a mode of that frequency the model does not have (a
    torsional shape: alternating signs at the stations)."""
    rng = np.random.default_rng(seed)
    modes = model_modes(truth, 2)
    uc = critical_mode(truth, 2).Uc if uc is None else uc
    out = []
    for k, frac in enumerate(fractions):
        U = frac * uc
        rows = [(m.frequency_hz, float(m.damping_ratio(U)),
                 m.shape_at(stations, truth.span)) for m in modes.values()]
        if extra_hz is not None:
            rows.append((extra_hz, 0.01, np.array([(-1.0) ** j for j in
                                                   range(len(stations))])))
        for f, z, shape in rows:
            zs = 1.2 * math.sqrt(z / (2 * math.pi * f * T))
            fs = 0.5 * z * f
            out.append(Observation(U, f + noise * fs * rng.standard_normal(), fs,
                                   z + noise * zs * rng.standard_normal(), zs,
                                   tuple(shape / np.abs(shape).max()),
                                   tuple(f'ch{j}' for j in range(len(stations))),
                                   stations, T, start_s=k * T))
    return out


def write_csv(path, truth=TRUTH, *, fractions=FRACTIONS, hold_s=1800.0, seed=1,
              wind=True):
    """A logger's CSV of ``truth`` at the 4 stations, 5 Hz (support.sensors.stepped_csv)."""
    from support.sensors import stepped_csv

    return stepped_csv(path, truth, STATIONS, fractions, hold_s=hold_s, seed=seed,
                       wind=wind)
