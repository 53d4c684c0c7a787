"""An accelerometer record and the data rules applied before any identification.

``Record`` holds what a monitoring system gives: sample times, one acceleration column per
channel in m/s^2 and, optionally, an anemometer's mean wind. ``prepare`` turns a raw record
into one the identification can trust and says, one line per problem, what it did:

- times that are not finite, unsorted or repeated: sorted, repeats and non-finite rows
  dropped;
- a channel of NaN, or constant (a dead or saturated sensor): dropped, named;
- gravity or any offset: the per-channel mean is removed (so an Imu at rest reading +g,
  REP 145, and a gravity-free one give the same record); ``identify_window`` removes the
  window's own linear trend again;
- uneven sampling: stamps within ``JITTER`` of a period of a regular grid are snapped to
  it; missing samples (gaps) become NaN rows, which the correlation estimator skips
  (no value is invented); stamps that fit no grid are resampled by linear interpolation
  only when ``resample=True``, else refused with the reason.

Units: time [s], acceleration [m/s^2], wind [m/s]. Physics-free: numpy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.io.paths import plain

from .errors import IdentificationError

#: stamps within this fraction of a period of the regular grid are snapped to it
JITTER = 0.1
#: a record whose regular grid would be more than this fraction gap is refused (issue 31.2)
MAX_GAP_FRACTION = 0.5
#: a channel with more than this fraction of NaN is dropped rather than used with gaps
MAX_NAN_FRACTION = 0.5
#: a sample beyond this magnitude is not a reading in any unit (1e15 m/s^2 is 1e20 ug):
#: missing, with a note, before any correlation or SVD sees it (a single 1e308 cell made
#: the SVD fail to converge, and a Welch spectrum of inf)
MAX_ABS_SAMPLE = 1e15
#: a wind reading above this [m/s] is not a wind (the bridge node refuses any above its
#: max_wind_speed, at most 200 m/s; the strongest gust measured is about 113 m/s): ignored
#: with the NaN and negative ones. A record's wind column in other units (km/h x 1e5) or
#: a few 1e300 spikes gave windows at 1e6 m/s and a 'calibrated' Uc of 2e6 m/s, exit 0
MAX_WIND_M_PER_S = 200.0
#: more than this fraction of repeated stamps is refused: the stamps do not say when the
#: samples were taken (20 Hz data stamped in pairs would be analysed at 10 Hz); the
#: bag readers' rule too (cli.identify_input.MAX_REPEATED_STAMPS)
MAX_REPEATED_FRACTION = 0.01


@dataclass(frozen=True)
class Record:
    """Accelerometer channels on common stamps, and an optional wind record.

    time_s : ndarray, shape (n,) [s]
    acc : ndarray, shape (n, k) [m/s^2], NaN where a sample is missing
    channels : tuple of k str
    wind_time_s, wind_m_per_s : ndarray, shape (w,) [s], [m/s], or None: the mean wind
        speed measured at its own stamps (held until the next reading)
    fs : float [Hz], the sampling rate once ``prepare``d (nan before)
    origin_s : float [s], what time_s = 0 is in the user's own time (a CSV's first stamp,
        epoch seconds or any other origin; 0 for ISO date-times and recordings): readers
        give time_s from the first stamp, subtracted exactly, so that the results do not
        depend on the origin; only what is shown adds it back
    """

    time_s: np.ndarray
    acc: np.ndarray
    channels: tuple
    wind_time_s: np.ndarray | None = None
    wind_m_per_s: np.ndarray | None = None
    fs: float = math.nan
    notes: tuple = field(default=())
    origin_s: float = 0.0

    def __post_init__(self):
        t = np.asarray(self.time_s, float)
        a = np.asarray(self.acc, float)
        if a.ndim == 1:
            a = a[:, None]
        if t.ndim != 1 or a.ndim != 2 or a.shape[0] != t.shape[0]:
            raise IdentificationError(f'time_s has shape {t.shape} and acc {a.shape}: acc '
                                      'must be (n samples, k channels) with n = len(time_s)')
        if len(self.channels) != a.shape[1]:
            raise IdentificationError(f'{len(self.channels)} channel names for '
                                      f'{a.shape[1]} acceleration columns')
        object.__setattr__(self, 'time_s', t)
        object.__setattr__(self, 'acc', a)
        object.__setattr__(self, 'channels', tuple(str(c) for c in self.channels))
        if (self.wind_time_s is None) != (self.wind_m_per_s is None):
            raise IdentificationError('give both wind_time_s and wind_m_per_s, or neither')
        if self.wind_time_s is not None:
            wt = np.asarray(self.wind_time_s, float).ravel()
            wv = np.asarray(self.wind_m_per_s, float).ravel()
            if wt.shape != wv.shape:
                raise IdentificationError(f'wind_time_s has {wt.size} stamps and '
                                          f'wind_m_per_s {wv.size} values')
            object.__setattr__(self, 'wind_time_s', wt)
            object.__setattr__(self, 'wind_m_per_s', wv)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) + 1.0 / self.fs if len(self.time_s) \
            else 0.0

    def mean_wind(self, start_s: float, end_s: float) -> float | None:
        """Mean wind [m/s] over [start_s, end_s): each reading held until the next, sampled
        at the record's stamps in the interval; None without a reading before end_s."""
        if self.wind_time_s is None or self.wind_time_s.size == 0:
            return None
        t = self.time_s[(self.time_s >= start_s) & (self.time_s < end_s)]
        if t.size == 0:
            return None
        i = np.searchsorted(self.wind_time_s, t, side='right') - 1
        i = i[i >= 0]
        if i.size == 0:
            return None
        return float(np.mean(self.wind_m_per_s[i]))


def _clean_times(t, acc, notes):
    keep = np.isfinite(t)
    if not keep.all():
        notes.append(f'{int((~keep).sum())} sample(s) with a non-finite time dropped')
        t, acc = t[keep], acc[keep]
    if np.any(np.diff(t) < 0):
        notes.append('times were not sorted: samples sorted by time')
        order = np.argsort(t, kind='stable')
        t, acc = t[order], acc[order]
    rep = np.concatenate([[False], np.diff(t) == 0])
    if rep.sum() > MAX_REPEATED_FRACTION * len(t):
        raise IdentificationError(
            f'{int(rep.sum())} of {len(t)} samples repeat the time of another (first at '
            f'{t[rep][0]:.6g} s): the stamps do not say when the samples were taken (a '
            'clock too coarse for the rate?); fix the time column before identifying')
    if rep.any():
        notes.append(f'{int(rep.sum())} repeated time(s) (first at {t[rep][0]:.6g} s): '
                     'the first sample of each kept')
        t, acc = t[~rep], acc[~rep]
    return t, acc


def step_ns(t) -> int:
    """The sampling period [ns] of sorted stamps t [s] taken exactly: the stamps from the
    first in integer nanoseconds, and the median of their integer steps (the lower one
    of an even count: a step that occurs), never a float mean; at least 1."""
    rel = np.round((np.asarray(t, float) - t[0]) * 1e9).astype(np.int64)
    d = np.diff(rel)
    return max(1, int(np.partition(d, (len(d) - 1) // 2)[(len(d) - 1) // 2])) if d.size else 1


def _grid(t, resample, notes):
    """Regular grid for stamps t: (dt, index of each stamp on the grid, resampled), the
    period and the indices exact in integer nanoseconds (``step_ns``): the same samples
    give the same grid and rate whatever the time origin."""
    step = step_ns(t)
    dt = step / 1e9
    rel = np.round((t - t[0]) * 1e9).astype(np.int64)
    k = (rel + step // 2) // step
    off = np.abs(rel - k * step) / 1e9
    if np.all(off <= JITTER * dt) and np.all(np.diff(k) > 0):
        if np.any(off > 1e-6 * dt):
            notes.append(f'stamps jitter by up to {np.max(off) / dt:.1%} of the {dt:g} s '
                         'period: snapped to the regular grid')
        return dt, k.astype(np.int64), False
    if not resample:
        raise IdentificationError(
            f'samples are not evenly spaced (median period {dt:g} s, '
            f'{np.mean(off > JITTER * dt):.0%} of stamps more than {JITTER:.0%} of a period '
            'off the grid): not '
            'resampled, as interpolation filters the signal; pass resample=True (CLI: '
            '--resample) to interpolate linearly onto the median period')
    notes.append(f'uneven stamps resampled by linear interpolation onto {dt:g} s (this '
                 'low-passes the record: damping above about 0.1 fs is biased)')
    return dt, None, True


def prepare(record: Record, *, resample: bool = False, channels=None) -> Record:
    """The record cleaned by the data rules of the module docstring.

    channels : iterable of str, optional: keep only these channels (in this order).
    Returns a new Record on a regular grid (``fs`` set), offsets removed, NaN at missing
    samples, with ``notes`` (one line each) saying what was done. Raises
    IdentificationError when nothing usable is left.
    """
    notes = list(record.notes)
    t, acc, names = record.time_s, record.acc, list(record.channels)
    if channels is not None:
        want = list(channels)
        missing = [c for c in want if c not in names]
        if missing:
            notes.append(f'channel(s) {", ".join(missing)} not in the record')
        idx = [names.index(c) for c in want if c in names]
        acc, names = acc[:, idx], [names[i] for i in idx]
    if not names:
        raise IdentificationError('no accelerometer channel in the record')
    t, acc = _clean_times(t, acc, notes)
    if len(t) < 16:
        raise IdentificationError(f'{len(t)} samples: too few for an identification')
    keep = []
    acc = np.array(acc, float)  # a copy: the caller's record is never changed
    for j, name in enumerate(names):
        x = acc[:, j]
        huge = np.abs(np.where(np.isfinite(x), x, 0.0)) > MAX_ABS_SAMPLE
        if huge.any():
            notes.append(f'channel {plain(name)}: {int(huge.sum())} sample(s) beyond '
                         f'+-{MAX_ABS_SAMPLE:g} (first {x[huge][0]:.6g} at '
                         f'{t[huge][0]:.6g} s): not a reading in any unit, treated as '
                         'missing')
            x = np.where(huge, np.nan, x)
        bad = ~np.isfinite(x)
        if bad.all():
            notes.append(f'channel {plain(name)}: no finite sample (all NaN): dropped')
        elif bad.mean() > MAX_NAN_FRACTION:
            notes.append(f'channel {plain(name)}: {bad.mean():.0%} of samples NaN: dropped')
        elif np.nanstd(x) <= 1e-9 * max(1.0, abs(float(np.nanmean(x)))):
            notes.append(f'channel {plain(name)}: constant at {np.nanmean(x):.6g} m/s^2 (a dead '
                         'or saturated sensor): dropped')
        else:
            if bad.any():
                notes.append(f'channel {plain(name)}: {int(bad.sum())} NaN sample(s) treated as '
                             'missing')
            acc[:, j] = np.where(bad, np.nan, x)
            keep.append(j)
    if not keep:
        raise IdentificationError('no usable accelerometer channel: '
                                  + '; '.join(notes[-len(names):]))
    acc, names = acc[:, keep], [names[j] for j in keep]
    dt, k, resampled = _grid(t, resample, notes)
    grid_n = int(k[-1]) + 1 if not resampled else int(np.floor((t[-1] - t[0]) / dt)) + 1
    if grid_n > len(t) / (1.0 - MAX_GAP_FRACTION):  # before the grid is allocated
        raise IdentificationError(
            f'{len(t)} samples on a grid of {grid_n} at {1 / dt:g} Hz from '
            f'{t[0]:.6g} to {t[-1]:.6g} s: {1 - len(t) / grid_n:.2%} of the record would be '
            f'gap (at most {MAX_GAP_FRACTION:.0%} is accepted): a stamp far off '
            'the others? remove it, or identify the pieces separately')
    if resampled:
        grid = t[0] + dt * np.arange(grid_n)
        out = np.column_stack([_interp_nan(grid, t, acc[:, j]) for j in range(acc.shape[1])])
        t_out = grid
    else:
        n = grid_n
        out = np.full((n, acc.shape[1]), np.nan)
        out[k] = acc
        t_out = t[0] + dt * np.arange(n)
        missing = n - len(k)
        if missing:
            gaps = np.flatnonzero(np.diff(k) > 1)
            first = gaps[0]
            notes.append(f'{missing} missing sample(s) in {len(gaps)} gap(s) (first at '
                         f'{t[first]:.6g} s, {(k[first + 1] - k[first] - 1) * dt:.6g} s '
                         'long): left out of the correlations, not filled')
    out = out - np.nanmean(out, axis=0)
    wt, wv = record.wind_time_s, record.wind_m_per_s
    if wt is not None:
        with np.errstate(invalid='ignore'):
            ok = np.isfinite(wt) & np.isfinite(wv) & (wv >= 0) & (wv <= MAX_WIND_M_PER_S)
        if not ok.all():
            notes.append(f'wind: {int((~ok).sum())} reading(s) NaN, negative or above '
                         f'{MAX_WIND_M_PER_S:g} m/s (not a wind): ignored')
        wt, wv = wt[ok], wv[ok]
        order = np.argsort(wt, kind='stable')
        wt, wv = wt[order], wv[order]
        if wt.size == 0:
            notes.append('wind: no valid reading: windows get no wind speed')
    return Record(t_out, out, tuple(names), wt, wv, 1e9 / step_ns(t), tuple(notes),
                  record.origin_s)


def _interp_nan(grid, t, x):
    ok = np.isfinite(x)
    y = np.interp(grid, t[ok], x[ok])
    # a grid point whose neighbours were NaN stays missing
    nearest = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    y[~ok[nearest]] = np.nan
    return y


