"""Synthetic ambient-vibration records with a known truth (tests, benchmarks, comparisons).

A structure given by its modes (frequency f_r [Hz], damping ratio zeta_r, shape at the
sensors phi_r) is driven by independent white-noise modal forces held constant over each
sample (zero-order hold). Each modal oscillator q'' + 2 zeta w q' + w^2 q = w(t) is then
discretised exactly (``scipy.signal.cont2discrete``, matrix exponential), so the sampled
accelerations y = sum_r phi_r q_r'' have the discrete poles exp(lambda_r / fs) to
round-off: the truth of the identification is f_r and zeta_r themselves.
"""
from __future__ import annotations

import math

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


def _zoh(f_hz: float, zeta: float, fs: float):
    """(Ad, Bd) of q'' + 2 zeta w q' + w^2 q = u, state (q, q'), zero-order hold at fs."""
    from scipy.linalg import expm

    w = 2 * np.pi * f_hz
    M = np.zeros((3, 3))
    M[:2, :2] = [[0.0, 1.0], [-w * w, -2 * zeta * w]]
    M[1, 2] = 1.0
    E = expm(M / fs)
    return E[:2, :2], E[:2, 2]


def _segment(Ad, Bd, C, x0, u):
    """One mode over one segment: acceleration C x + u at each sample (x the state before
    the sample's force), and the state after the last, for force samples u (n,)."""
    from scipy.signal import lfilter

    # zero-state response of each state component: transfer functions from u
    lam, V = np.linalg.eig(Ad)
    den = np.real(np.poly(lam))
    adj = [np.array([0.0, Bd[j], Ad[j, 1 - j] * Bd[1 - j] - Ad[1 - j, 1 - j] * Bd[j]])
           for j in range(2)]
    xs = np.column_stack([lfilter(adj[j], den, u) for j in range(2)])
    # plus the free response from x0: Ad^k x0 = V diag(lam^k) V^-1 x0
    k = np.arange(u.size)
    c = np.linalg.solve(V, x0.astype(complex))
    xs += np.real((V[None, :, :] * (lam[None, :] ** k[:, None])[:, None, :]) @ c)
    x_end = Ad @ xs[-1] + Bd * u[-1]
    return xs @ C + u, x_end


def stepped_modal_record(modes, segments, shapes, fs: float, *, seed: int = 0,
                         noise_fraction: float = 0.02, spin_up_s: float = 0.0,
                         colour_hz: float | None = None, common: float = 0.0):
    """Accelerations (n, k) of modes whose frequency and damping change in steps, the
    state carried across each step (a continuous stream: the response settles to each
    new wind over its own decay time).

    modes(U) -> (frequencies [Hz], damping ratios, modal force stds) at mean wind U;
    segments: [(U, duration_s)]; shapes (k, m). The modal forces are white (zero-order
    hold) or, with ``colour_hz``, first-order low-passed at that corner (a buffeting
    spectrum falling across the band), and share a fraction ``common`` of their variance
    (one wind loads every mode). ``spin_up_s`` of the first segment's wind come first and
    are dropped (the record then starts stationary). Sensor noise: noise_fraction of each
    channel's RMS over each segment."""
    from scipy.signal import lfilter

    phi = np.asarray(shapes, float)
    m = phi.shape[1]
    rng = np.random.default_rng(seed)
    segs = ([(segments[0][0], spin_up_s)] if spin_up_s > 0 else []) + list(segments)
    counts = [int(round(d * fs)) for _, d in segs]
    n = sum(counts)
    white = rng.standard_normal((n, m))
    if common > 0:
        white = math.sqrt(1 - common) * white + \
            math.sqrt(common) * rng.standard_normal((n, 1))
    if colour_hz is not None:
        a = math.exp(-2 * math.pi * colour_hz / fs)
        white = lfilter([math.sqrt(1 - a * a)], [1.0, -a], white, axis=0)
    q = np.empty((n, m))
    x = np.zeros((m, 2))
    at = 0
    for (U, _), c in zip(segs, counts):
        f, z, s = (np.broadcast_to(np.asarray(v, float), (m,)) for v in modes(U))
        for r in range(m):
            Ad, Bd = _zoh(f[r], z[r], fs)
            w = 2 * np.pi * f[r]
            C = np.array([-w * w, -2 * z[r] * w])
            q[at:at + c, r], x[r] = _segment(Ad, Bd, C, x[r], s[r] * white[at:at + c, r])
        at += c
    y = q @ phi.T
    at = 0
    for c in counts:
        part = y[at:at + c]
        part += noise_fraction * part.std(axis=0) * rng.standard_normal(part.shape)
        at += c
    return y[counts[0]:] if spin_up_s > 0 else y
