"""Wind-speed profiles U(t) [m/s] for driving the node (pure functions, no ROS).

Each profile is a callable ``U(t)`` for t in [0, duration] seconds, with a ``duration``
attribute (math.inf for endless ones). Speeds are never negative.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge_sim.errors import BridgeSimError


class WindProfileError(BridgeSimError, ValueError):
    """A wind profile argument is invalid; the message says which and why."""


def _check(name, value, *, positive=False, nonneg=False):
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WindProfileError(f'{name} must be a finite number, got {value!r}')
    if positive and value <= 0:
        raise WindProfileError(f'{name} must be > 0, got {value:g}')
    if nonneg and value < 0:
        raise WindProfileError(f'{name} must be >= 0, got {value:g}')
    return float(value)


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear speed through (times, speeds), held after the last point."""

    times: np.ndarray
    speeds: np.ndarray
    duration: float
    name: str

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.times, self.speeds))


def constant(speed: float, duration: float = math.inf) -> Profile:
    s = _check('speed', speed, nonneg=True)
    return Profile(np.array([0.0]), np.array([s]), duration, f'constant {s:g} m/s')


def ramp(start: float, end: float, duration: float) -> Profile:
    a = _check('from', start, nonneg=True)
    b = _check('to', end, nonneg=True)
    d = _check('duration', duration, positive=True)
    return Profile(np.array([0.0, d]), np.array([a, b]), d, f'ramp {a:g} -> {b:g} m/s')


def triangle(low: float, high: float, rise: float, fall: float | None = None) -> Profile:
    """Up from ``low`` to ``high`` over ``rise`` s, then back down over ``fall`` s: the
    hysteresis loop of the subcritical Hopf bifurcation."""
    lo = _check('low', low, nonneg=True)
    hi = _check('high', high, nonneg=True)
    r = _check('rise', rise, positive=True)
    f = r if fall is None else _check('fall', fall, positive=True)
    return Profile(np.array([0.0, r, r + f]), np.array([lo, hi, lo]), r + f,
                   f'triangle {lo:g} -> {hi:g} -> {lo:g} m/s')


def steps(speeds: list[float], hold: float) -> Profile:
    """Hold each speed for ``hold`` seconds in turn (sharp steps)."""
    if not speeds:
        raise WindProfileError('steps needs at least one speed')
    sp = [_check(f'speed #{i + 1}', s, nonneg=True) for i, s in enumerate(speeds)]
    h = _check('hold', hold, positive=True)
    t, u = [], []
    eps = 1e-9 * h
    for i, s in enumerate(sp):
        t += [i * h + (eps if i else 0.0), (i + 1) * h]
        u += [s, s]
    return Profile(np.array(t), np.array(u), len(sp) * h,
                   'steps ' + ', '.join(f'{s:g}' for s in sp) + ' m/s')


def sine(mean: float, amplitude: float, period: float, duration: float = math.inf):
    m = _check('mean', mean, nonneg=True)
    a = _check('amplitude', amplitude, nonneg=True)
    p = _check('period', period, positive=True)
    if a > m:
        raise WindProfileError(f'amplitude {a:g} > mean {m:g} would give negative speeds')

    class _Sine:
        name = f'sine {m:g} +- {a:g} m/s, period {p:g} s'

        def __init__(self):
            self.duration = duration

        def __call__(self, t):
            return m + a * math.sin(2 * math.pi * t / p)

    return _Sine()


def gusty(mean: float, intensity: float, duration: float, *, seed: int = 0,
          length_scale: float = 150.0, f_max: float = 2.0, n_freq: int = 400) -> Profile:
    """Mean speed plus along-wind turbulence with the von Karman spectrum.

    S(n) = 4 sigma^2 (L/U) / (1 + 70.8 (n L / U)^2)^(5/6), sigma = intensity * mean,
    synthesised as a sum of cosines with random phases (reproducible with ``seed``) on
    frequencies from 1/duration to f_max Hz, sampled at 10 f_max.
    """
    U = _check('mean', mean, positive=True)
    Iu = _check('intensity', intensity, nonneg=True)
    d = _check('duration', duration, positive=True)
    if Iu > 0.5:
        raise WindProfileError(f'turbulence intensity {Iu:g} is absurd (> 0.5); typical '
                               'values are 0.05-0.2')
    L = _check('length_scale', length_scale, positive=True)
    sigma = Iu * U
    n = np.linspace(1.0 / d, f_max, n_freq)
    dn = n[1] - n[0]
    S = 4 * sigma**2 * (L / U) / (1 + 70.8 * (n * L / U) ** 2) ** (5 / 6)
    amp = np.sqrt(2 * S * dn)
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, n_freq)
    t = np.arange(0.0, d + 1e-12, 1.0 / (10 * f_max))
    u = U + (amp[None, :] * np.cos(2 * np.pi * n[None, :] * t[:, None] + phase)).sum(axis=1)
    return Profile(t, np.maximum(u, 0.0), d,
                   f'gusty {U:g} m/s, intensity {Iu:g}, seed {seed}')


def from_csv(path: str | Path) -> Profile:
    """Two columns, time [s] and speed [m/s]; an optional header line; times increasing."""
    path = Path(path)
    try:
        rows = list(csv.reader(path.read_text().splitlines()))
    except OSError as exc:
        raise WindProfileError(f'cannot read wind file {path}: {exc.strerror}') from None
    t, u = [], []
    for i, row in enumerate(rows, 1):
        if not row or row[0].strip().startswith('#'):
            continue
        if len(row) < 2:
            raise WindProfileError(f'{path}:{i}: expected "time, speed", got {",".join(row)!r}')
        try:
            ti, ui = float(row[0]), float(row[1])
        except ValueError:
            if i == 1:
                continue  # header
            raise WindProfileError(f'{path}:{i}: not numbers: {",".join(row)!r}') from None
        if not (math.isfinite(ti) and math.isfinite(ui)) or ui < 0:
            raise WindProfileError(f'{path}:{i}: time and speed must be finite, speed >= 0')
        if t and ti <= t[-1]:
            raise WindProfileError(f'{path}:{i}: times must increase ({ti:g} after {t[-1]:g})')
        t.append(ti)
        u.append(ui)
    if not t:
        raise WindProfileError(f'{path}: no (time, speed) rows')
    t0 = t[0]
    return Profile(np.array(t) - t0, np.array(u), t[-1] - t0, f'csv {path.name}')
