"""Identified windows a truth's model gives (for the live twin's tests): the first two
modes of each kind at winds ``fractions`` of its Uc, in back-to-back windows on one
stream's clock, each damping with the std 1.2 sqrt(zeta / (omega T)) (what the
identification scatters, docs/identification.md) and noise of that std drawn (seeded)."""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.calibration.model import model_modes
from bridge_sim.identification import Mode, WindowResult
from bridge_sim.physics.model.msm import critical_mode


def model_windows(truth, stations: dict, fractions, *, T: float = 3600.0, seed: int = 0,
                  noise: float = 1.0):
    rng = np.random.default_rng(seed)
    names = tuple(stations)
    xs = np.array([stations[n] for n in names])
    uc = critical_mode(truth, 2).Uc
    out = []
    for k, frac in enumerate(fractions):
        U = frac * uc
        modes = []
        for m in model_modes(truth, 2).values():
            z = float(m.damping_ratio(U))
            f = m.frequency_hz
            zs, fs = 1.2 * math.sqrt(abs(z) / (2 * math.pi * f * T)), 0.5 * abs(z) * f
            shape = m.shape_at(xs, truth.span)
            modes.append(Mode(f + noise * fs * rng.standard_normal(),
                              z + noise * zs * rng.standard_normal(), fs, zs,
                              tuple(shape / np.abs(shape).max()), names, 20, 20))
        out.append(WindowResult(k * T, (k + 1) * T, U, tuple(modes)))
    return out, uc
