"""Wind-speed profiles U(t) [m/s] for driving the node (pure functions, no ROS).

Each profile is a callable ``U(t)`` for t in [0, duration] seconds, with a ``duration``
attribute (math.inf for endless ones) and a ``name``. Speeds are never negative and never
above ``MAX_SPEED``; times and durations lie in [``MIN_TIME``, ``MAX_TIME``]. Every argument
is checked here, with a message naming it, so no profile can produce NaN or inf.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError

# The top of the node's max_wind_speed range (bridge_sim.sim.config): no node accepts more.
MAX_SPEED = 200.0  # [m/s]
# Durations, holds and periods: above MIN_TIME (a finer profile is aliased by any publish
# rate) and below MAX_TIME (31 years: float seconds still resolve microseconds there).
MIN_TIME = 1e-3  # [s]
MAX_TIME = 1e9  # [s]
# A wind CSV larger than this is refused before it is read (a million rows take ~20 MB).
MAX_SEED = 2**64 - 1


class WindProfileError(PhysicsError, ValueError):
    """A wind profile argument is invalid; the message says which and why."""


def _shown(value, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'


def _check(name, value, *, lo=None, hi=None, lo_open=False, unit=''):
    """``value`` as a float if finite and within [lo, hi] (lo excluded if ``lo_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise WindProfileError(f'{name} must be a number, got {_shown(value)}')
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise WindProfileError(f'{name} must be a finite number, got {_shown(value)}')
    v += 0.0  # -0.0 -> 0.0
    u = f' {unit}' if unit else ''
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise WindProfileError(f'{name} must be {">" if lo_open else ">="} {lo:g}{u}, '
                               f'got {v:g}{u}')
    if hi is not None and v > hi:
        raise WindProfileError(f'{name} must be <= {hi:g}{u}, got {v:g}{u}')
    return v


def _speed(name, value):
    return _check(name, value, lo=0.0, hi=MAX_SPEED, unit='m/s')


def _time(name, value):
    return _check(name, value, lo=MIN_TIME, hi=MAX_TIME, unit='s')


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear speed through (times, speeds), held after the last point."""

    times: np.ndarray
    speeds: np.ndarray
    duration: float
    name: str

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.times, self.speeds))

    def values(self, t: np.ndarray) -> np.ndarray:
        """U at each of the times ``t`` (shape (n,) [s]) -> shape (n,) [m/s]."""
        return np.interp(np.asarray(t, dtype=float), self.times, self.speeds)


def constant(speed: float, duration: float = math.inf) -> Profile:
    s = _speed('speed', speed)
    return Profile(np.array([0.0]), np.array([s]), duration, f'constant {s:g} m/s')


def ramp(start: float, end: float, duration: float) -> Profile:
    a = _speed('from', start)
    b = _speed('to', end)
    d = _time('duration', duration)
    return Profile(np.array([0.0, d]), np.array([a, b]), d, f'ramp {a:g} -> {b:g} m/s')


def triangle(low: float, high: float, rise: float, fall: float | None = None) -> Profile:
    """Up from ``low`` to ``high`` over ``rise`` s, then back down over ``fall`` s: the
    hysteresis loop of the subcritical Hopf bifurcation."""
    lo = _speed('low', low)
    hi = _speed('high', high)
    r = _time('rise', rise)
    f = r if fall is None else _time('fall', fall)
    return Profile(np.array([0.0, r, r + f]), np.array([lo, hi, lo]), r + f,
                   f'triangle {lo:g} -> {hi:g} -> {lo:g} m/s')


def steps(speeds: list[float], hold: float) -> Profile:
    """Hold each speed for ``hold`` seconds in turn (sharp steps)."""
    if not speeds:
        raise WindProfileError('steps needs at least one speed')
    sp = [_speed(f'speed #{i + 1}', s) for i, s in enumerate(speeds)]
    h = _time('hold', hold)
    if len(sp) * h > MAX_TIME:
        raise WindProfileError(f'{len(sp)} steps of {h:g} s last longer than {MAX_TIME:g} s')
    t, u = [], []
    eps = 1e-9 * h
    for i, s in enumerate(sp):
        t += [i * h + (eps if i else 0.0), (i + 1) * h]
        u += [s, s]
    shown = ', '.join(f'{s:g}' for s in sp[:8]) + (', ...' if len(sp) > 8 else '')
    return Profile(np.array(t), np.array(u), len(sp) * h, f'steps {shown} m/s')


class Sine:
    """mean + amplitude sin(2 pi t / period) [m/s]."""

    def __init__(self, mean: float, amplitude: float, period: float,
                 duration: float = math.inf):
        self.mean = _speed('mean', mean)
        self.amplitude = _speed('amplitude', amplitude)
        self.period = _time('period', period)
        if self.amplitude > self.mean:
            raise WindProfileError(f'amplitude {self.amplitude:g} > mean {self.mean:g} would '
                                   'give negative speeds')
        if self.mean + self.amplitude > MAX_SPEED:
            raise WindProfileError(f'mean + amplitude must be <= {MAX_SPEED:g} m/s')
        self.duration = duration
        self.name = f'sine {self.mean:g} +- {self.amplitude:g} m/s, period {self.period:g} s'

    def __call__(self, t: float) -> float:
        # reduced modulo the period first: finite for every finite t (sin(2 pi t / p)
        # overflows to sin(inf) = NaN for t near the float maximum)
        phase = math.fmod(float(t), self.period) / self.period
        return self.mean + self.amplitude * math.sin(2 * math.pi * phase)

    def values(self, t: np.ndarray) -> np.ndarray:
        """U at each of the times ``t`` (shape (n,) [s]) -> shape (n,) [m/s]."""
        phase = np.fmod(np.asarray(t, dtype=float), self.period) / self.period
        return self.mean + self.amplitude * np.sin(2 * np.pi * phase)


def sine(mean: float, amplitude: float, period: float, duration: float = math.inf) -> Sine:
    return Sine(mean, amplitude, period, duration)


class Gusts:
    """Mean speed plus along-wind turbulence, streamed: one point of the frozen von Karman
    field of ``physics.wind.turbulence`` (the one generator of turbulence, also the
    node's), carried past at the mean speed:

        U(t) = U + sigma g(U t),   sigma = intensity * U,   clipped at 0 m/s,

    g the unit-variance field with S(kappa) = 4 L / (1 + 70.8 (kappa L)^2)^(5/6), kappa =
    n / U (so S(n) = 4 sigma^2 (L/U) / (1 + 70.8 (n L / U)^2)^(5/6) in frequency), sampled
    every dt = 1 / (10 f_max) s (dx = U dt) and linearly interpolated between samples.
    Blocks of ``block`` samples are generated on demand, each from its own seed, so a
    sample depends only on its index (the same profile in any reading order) and memory
    is two blocks whatever the duration (``work_bytes``).
    """

    def __init__(self, mean: float, intensity: float, duration: float, *, seed: int = 0,
                 length_scale: float = 150.0, f_max: float = 2.0, block: int = 4096):
        from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulenceStream

        U = _check('mean', mean, lo=0.0, hi=MAX_SPEED, lo_open=True, unit='m/s')
        Iu = _check('intensity', intensity, lo=0.0)
        if Iu > 0.5:
            raise WindProfileError(f'turbulence intensity {Iu:g} is absurd (> 0.5); typical '
                                   'values are 0.05-0.2')
        d = _check('duration', duration, lo=1.0, hi=MAX_TIME, unit='s')
        L = _check('length_scale', length_scale, lo=1.0, hi=1e4, unit='m')
        fm = _check('f_max', f_max, lo=0.0, hi=1e3, lo_open=True, unit='Hz')
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
                0 <= seed <= MAX_SEED):
            raise WindProfileError(f'seed must be an integer in [0, 2**64 - 1], got '
                                   f'{_shown(seed)}')
        self.mean, self.intensity, self.duration, self.seed = U, Iu, d, int(seed)
        self.name = f'gusty {U:g} m/s, intensity {Iu:g}, seed {seed}'
        self.sigma = Iu * U
        self.dt = 1.0 / (10.0 * fm)
        self.n_samples = int(math.floor(d / self.dt + 1e-9)) + 1
        self._field = TurbulenceStream(
            TurbulenceParams(intensity=Iu, length_scale=L, seed=int(seed),
                             spectrum='von_karman', dx=U * self.dt, block=int(block),
                             overlap=int(block) // 8), 'u', n_nodes=2, node_spacing=1.0)

    @property
    def work_bytes(self) -> int:
        """Bytes of the two blocks kept (n_nodes x block doubles each): fixed by ``block``,
        independent of the duration."""
        return 2 * self._field.n_nodes * self._field.p.block * 8

    def samples(self, k) -> np.ndarray:
        """Speeds at sample indices ``k`` (x = k dx along the field)."""
        k = np.asarray(k, dtype=np.int64)
        out = np.empty(k.shape)
        for i, j in enumerate(k.ravel()):
            out.flat[i] = self._field.samples(int(j), int(j) + 1)[0, 0]
        return np.maximum(self.mean + self.sigma * out, 0.0)

    def __call__(self, t: float) -> float:
        return float(self.values(np.array([t]))[0])

    def values(self, t: np.ndarray) -> np.ndarray:
        """U at each of the times ``t`` (shape (n,) [s]) -> shape (n,) [m/s]; the same
        numbers as calling the profile at each time, two blocks in memory at a time."""
        x = np.clip(np.asarray(t, dtype=float), 0.0, self.duration) / self.dt
        k = np.minimum(x.astype(np.int64), self.n_samples - 1)
        frac = np.where(k == self.n_samples - 1, 0.0, x - k)
        out = np.empty(x.shape)
        hop = self._field.hop
        chunk = k // hop  # read a block's worth at a time, forward: each generated once
        for c in np.unique(chunk):
            sel = np.flatnonzero(chunk == c)
            k0, k1 = int(k[sel].min()), int(k[sel].max())
            rows = self._field.samples(k0, k1 + 2)[:, 0]
            i = k[sel] - k0
            out[sel] = rows[i] + frac[sel] * (rows[i + 1] - rows[i])
        return np.maximum(self.mean + self.sigma * out, 0.0)


def gusty(mean: float, intensity: float, duration: float, *, seed: int = 0,
          length_scale: float = 150.0, f_max: float = 2.0) -> Gusts:
    """Mean speed plus von Karman turbulence; see ``Gusts``."""
    return Gusts(mean, intensity, duration, seed=seed, length_scale=length_scale,
                 f_max=f_max)


def _lines(text: str):
    """The lines of ``text`` one at a time, without copying it (a StringIO holds four
    bytes a character): LF, CRLF or CR-only line ends."""
    if '\r' in text and '\n' not in text:
        text = text.replace('\r', '\n')
    pos, n = 0, len(text)
    while pos < n:
        end = text.find('\n', pos)
        end = n if end < 0 else end
        yield text[pos:end].rstrip('\r')
        pos = end + 1


def from_csv_text(text: str, source: str = 'csv') -> Profile:
    """A profile from the text of a CSV file (bridge_sim.io.wind reads the file): two
    columns, time [s] and speed [m/s]; an optional header line; '#' comments; times
    increasing, within +-MAX_TIME s; speeds in [0, MAX_SPEED] m/s. Errors name
    ``source`` and the line."""
    from array import array

    path = source
    # rows read one at a time into arrays of doubles: a list of every row's cells, then
    # of Python floats, took 3.4 GB for a 110 MB file (30 bytes a row), 8 GB at the
    # 256 MiB a wind file may have; now about 16 bytes a row beside the text
    t, u = array('d'), array('d')
    rows = enumerate(csv.reader(_lines(text)), 1)
    header_allowed = True
    while True:
        try:
            i, row = next(rows)
        except StopIteration:
            break
        except csv.Error as exc:
            raise WindProfileError(f'{path}: not a CSV file ({exc})') from None
        if not row or not ''.join(row).strip() or row[0].strip().startswith('#'):
            continue
        first, header_allowed = header_allowed, False
        if len(row) != 2:
            raise WindProfileError(f'{path}:{i}: expected 2 columns "time, speed", got '
                                   f'{len(row)}: {_shown(",".join(row))}')
        try:
            ti, ui = float(row[0]), float(row[1])
        except ValueError:
            if first:
                continue  # header
            raise WindProfileError(f'{path}:{i}: not numbers: {_shown(",".join(row))}') from None
        if not (math.isfinite(ti) and abs(ti) <= MAX_TIME):
            raise WindProfileError(f'{path}:{i}: time must be finite and within '
                                   f'+-{MAX_TIME:g} s, got {_shown(row[0].strip())}')
        if not (math.isfinite(ui) and 0 <= ui <= MAX_SPEED):
            raise WindProfileError(f'{path}:{i}: speed must be in [0, {MAX_SPEED:g}] m/s, got '
                                   f'{_shown(row[1].strip())}')
        if t and ti <= t[-1]:
            raise WindProfileError(f'{path}:{i}: times must increase ({ti:g} after {t[-1]:g})')
        t.append(ti)
        u.append(ui + 0.0)
    if not t:
        raise WindProfileError(f'{path}: no (time, speed) rows')
    t0 = t[0]
    if t[-1] - t0 > MAX_TIME:
        raise WindProfileError(f'{path}: the profile lasts {t[-1] - t0:g} s, more than '
                               f'{MAX_TIME:g} s')
    name = source.rsplit('/', 1)[-1]
    return Profile(np.frombuffer(t, float) - t0, np.frombuffer(u, float).copy(), t[-1] - t0,
                   f'csv {name}')
