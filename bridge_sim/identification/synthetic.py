"""Synthetic ambient-vibration records with a known truth (tests, benchmarks, comparisons).

A structure given by its modes (frequency f_r [Hz], damping ratio zeta_r, shape at the
sensors phi_r) is driven by independent white-noise modal forces held constant over each
sample (zero-order hold). Each modal oscillator q'' + 2 zeta w q' + w^2 q = w(t) is then
discretised exactly (``scipy.signal.cont2discrete``, matrix exponential), so the sampled
accelerations y = sum_r phi_r q_r'' have the discrete poles exp(lambda_r / fs) to
round-off: the truth of the identification is f_r and zeta_r themselves.
"""
from __future__ import annotations

import numpy as np


def modal_record(frequencies_hz, damping_ratios, shapes, fs: float, duration_s: float, *,
                 force_std=None, noise_fraction: float = 0.02,
                 seed: int = 0) -> np.ndarray:
    """Accelerations (n, k) [m/s^2] of the given modes under white-noise excitation.

    shapes : array (k, m): mode r at the k sensors. force_std : (m,) modal force standard
    deviations (default: each mode's acceleration variance about the same).
    noise_fraction : sensor noise standard deviation as a fraction of each channel's RMS.
    """
    from scipy.signal import cont2discrete, lfilter, ss2tf

    f = np.asarray(frequencies_hz, float)
    z = np.asarray(damping_ratios, float)
    phi = np.asarray(shapes, float)
    n = int(round(duration_s * fs))
    rng = np.random.default_rng(seed)
    if force_std is None:
        # stationary acceleration variance of a mode under white noise ~ w / zeta
        force_std = np.sqrt(z / (2 * np.pi * f))
    q_acc = np.empty((n, f.size))
    for r, (fr, zr) in enumerate(zip(f, z)):
        w = 2 * np.pi * fr
        A = np.array([[0.0, 1.0], [-w * w, -2 * zr * w]])
        B = np.array([[0.0], [1.0]])
        C = A[1:2]
        D = np.array([[1.0]])
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), 1.0 / fs, method='zoh')
        num, den = ss2tf(Ad, Bd, Cd, Dd)
        q_acc[:, r] = lfilter(num[0], den, force_std[r] * rng.standard_normal(n))
    y = q_acc @ phi.T
    y += noise_fraction * y.std(axis=0) * rng.standard_normal(y.shape)
    return y


def beam_shapes(stations, count: int) -> np.ndarray:
    """sin(r pi s) of a simply supported span at stations s in (0, 1): (k, count)."""
    s = np.asarray(stations, float)
    return np.column_stack([np.sin((r + 1) * np.pi * s) for r in range(count)])
