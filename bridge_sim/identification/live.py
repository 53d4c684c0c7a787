"""Sliding windows over a live stream of accelerometer samples (for a monitor node).

    live = SlidingWindows(window_s=1800, hop_s=600)
    live.add('mid', stamps_s, values)                 # any channel, any order of calls
    live.add_wind(t_s, wind_m_per_s)                  # a wind reading and its time
    job = live.next_window()                          # a Window when one is due, else None
    result = job.identify(fmin_hz=0.1)                # slow: run it in a worker thread
    outlook = live.accept(result)                     # the forecast on the kept windows

A window ends at ``end`` = first stamp + start_delay_s + window_s, then every hop_s; it
is due when every channel seen so far has a sample at or past ``end`` (or the newest
channel is a whole hop past it: a silent sensor does not stall the others); after a gap
in the stream longer than a hop the schedule restarts from the first sample after it.
Samples are put on one grid (rate: the median stamp interval of the busiest channel; a
stamp more than 10 % of a period off the grid is left out and counted); a missing sample
is NaN, which ``identify_window`` skips. The wind is a step signal through its readings
(each holds until the next) on the sensors' time axis; a window's wind is its time
average over the window (None before any reading). Pure numpy: no ROS here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import IdentificationError
from .forecast import Outlook, forecast
from .times import span
from .window import WindowResult, identify_window

SNAP = 0.1  # a stamp within this fraction of a period of the grid is on it


@dataclass(frozen=True)
class Window:
    """One window's samples on a grid: acc (n, k) [m/s^2] (NaN = missing), fs [Hz]."""

    start_s: float
    end_s: float
    fs: float
    acc: np.ndarray
    channels: tuple
    wind_m_per_s: float | None
    wind_std_m_per_s: float | None
    off_grid: int  # samples left out (stamps off the grid)

    def identify(self, **options) -> WindowResult:
        """``identify_window`` on this window (options: fmin_hz, fmax_hz, ...)."""
        return identify_window(self.acc, self.fs, channels=self.channels,
                               start_s=self.start_s, wind_m_per_s=self.wind_m_per_s,
                               **options)


def sample_interval(t: np.ndarray) -> float:
    """The sampling interval [s] of sorted stamps ``t`` with samples missing, however
    many: the median step, or the median of the steps below 3/4 of it while they are at
    least a tenth (so a stream that lost most of its samples, whose median step is two
    or three intervals, is not put on a grid at half its rate); then the span over the
    count of intervals it holds (each step rounded to a whole number of that interval):
    epoch stamps in float seconds resolve 0.24 us, which a one-step median carries into
    the rate, and a 1800 s window at 100 Hz would turn into periods of drift. nan with
    fewer than 2 distinct stamps."""
    d = np.diff(t)
    d = d[d > 0]
    if d.size == 0:
        return math.nan
    d0 = float(np.median(d))
    while True:
        low = d[d < 0.75 * d0]
        if low.size < 0.1 * d.size:
            break
        d0 = float(np.median(low))
    steps = float(np.maximum(np.round(d / d0), 1.0).sum())
    return float(d.sum() / steps)


#: grid points a window may have per sample of its busiest channel (``_grid``)
MAX_GRID_PER_SAMPLE = 20


class _Channel:
    """One channel's samples: appended chunks, joined (and sorted) only when read."""

    def __init__(self):
        self._chunks: list = []
        self._t = np.empty(0)
        self._x = np.empty(0)
        self._u = np.empty(0)
        self.last = -math.inf  # newest stamp [s]
        self.size = 0

    def extend(self, t, x, u):
        if t.size:
            self._chunks.append((t, x, u))
            self.last = max(self.last, float(t.max()))
            self.size += t.size

    def arrays(self):
        if self._chunks:
            t = np.concatenate([self._t] + [c[0] for c in self._chunks])
            x = np.concatenate([self._x] + [c[1] for c in self._chunks])
            u = np.concatenate([self._u] + [c[2] for c in self._chunks])
            self._chunks = []
            if np.any(np.diff(t) < 0):  # out of order: sort (stable)
                o = np.argsort(t, kind='stable')
                t, x, u = t[o], x[o], u[o]
            self._t, self._x, self._u = t, x, u
        return self._t, self._x, self._u

    def drop_before(self, t0):
        t, x, u = self.arrays()
        k = int(np.searchsorted(t, t0))
        if k:
            self._t, self._x, self._u = t[k:], x[k:], u[k:]
            self.size -= k

    def first(self):
        t = self.arrays()[0]
        return float(t[0]) if t.size else None


class SlidingWindows:
    """Buffers of every channel, the window schedule and the identified windows kept.

    window_s, hop_s [s] > 0; start_delay_s [s]: sensor time skipped before the first
    window (a transient); max_windows: identified windows kept for the forecast (the
    oldest are forgotten); forecast_options go to ``forecast`` (confidence, ...)."""

    def __init__(self, *, window_s: float, hop_s: float, max_windows: int = 100,
                 start_delay_s: float = 0.0, origin_s: float = 0.0, **forecast_options):
        for name, v in (('window_s', window_s), ('hop_s', hop_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise IdentificationError(f'{name} = {v!r} s: must be a finite number > 0')
        if not (isinstance(start_delay_s, (int, float)) and 0 <= start_delay_s < math.inf):
            raise IdentificationError(f'start_delay_s = {start_delay_s!r} s: must be a '
                                      'finite number >= 0')
        self.start_delay_s = float(start_delay_s)
        #: added to the stamps given (which are relative to it) in the windows made: a
        #: caller with epoch stamps passes them from a whole second near the first, so
        #: float seconds keep 1e-13 s, not 0.24 us (the rate, and so every frequency,
        #: carried 6e-10 of it in 420 s windows)
        self.origin_s = float(origin_s)
        if int(max_windows) < 1:
            raise IdentificationError(f'max_windows = {max_windows!r}: must be >= 1')
        self.window_s, self.hop_s = float(window_s), float(hop_s)
        self.max_windows = int(max_windows)
        self.forecast_options = forecast_options
        self.channels: dict[str, _Channel] = {}
        self.windows: list[WindowResult] = []
        self.next_end: float | None = None
        self.wind_t: list[float] = []
        self.wind_u: list[float] = []
        self.skipped = 0  # windows that could not be identified (their reasons: notes)
        self.notes: list[str] = []
        self._why = ''  # why the last window could not be gridded

    def add(self, channel: str, stamps_s, values):
        """Samples of one channel: stamps [s] from ``origin_s`` (the same for every
        channel and for the wind), values [m/s^2]."""
        t = np.atleast_1d(np.asarray(stamps_s, float))
        x = np.atleast_1d(np.asarray(values, float))
        if t.shape != x.shape:
            raise IdentificationError(f'{channel}: {t.size} stamps but {x.size} values')
        self.channels.setdefault(channel, _Channel()).extend(t, x, np.zeros_like(t))
        if self.next_end is None and t.size:
            self.next_end = float(t.min()) + self.start_delay_s + self.window_s

    def add_wind(self, t_s: float, wind_m_per_s: float) -> None:
        """A wind reading [m/s] at time t_s [s] (the sensors' time axis); it holds until
        the next one. Readings must come in time order; a non-finite one is ignored."""
        t, u = float(t_s), float(wind_m_per_s)
        if not (math.isfinite(t) and math.isfinite(u)):
            return
        if self.wind_t and t < self.wind_t[-1]:
            raise IdentificationError(f'wind reading at {t:.6g} s is older than the last '
                                      f'one ({self.wind_t[-1]:.6g} s)')
        self.wind_t.append(t)
        self.wind_u.append(u)

    def mean_wind(self, start: float, end: float) -> tuple[float | None, float | None]:
        """(time average [m/s], time-weighted std) of the wind step signal over
        [start, end]; None before any reading (the part before the first reading is left
        out)."""
        if not self.wind_t or end <= start:
            return None, None
        t = np.asarray(self.wind_t)
        u = np.asarray(self.wind_u)
        i0 = max(int(np.searchsorted(t, start, 'right')) - 1, 0)
        i1 = int(np.searchsorted(t, end, 'left'))
        edges = np.clip(np.append(t[i0:i1], end), start, end)
        w = np.diff(edges)
        vals = u[i0:i1]
        if vals.size == 0 or w.sum() <= 0:
            return (float(u[i1 - 1]), 0.0) if i1 > 0 and t[i1 - 1] <= end else (None, None)
        mean = float(np.sum(w * vals) / w.sum())
        return mean, float(np.sqrt(np.sum(w * (vals - mean) ** 2) / w.sum()))

    def newest_s(self) -> float:
        """The newest stamp of any channel [s] (nan before any sample)."""
        ends = [c.last for c in self.channels.values() if c.size]
        return max(ends) if ends else math.nan

    def next_window(self) -> Window | None:
        """The next due window (and the schedule moves on a hop), or None."""
        if self.next_end is None:
            return None
        ends = [c.last for c in self.channels.values() if c.size]
        if not ends:
            return None
        newest = max(ends)
        end = self.next_end
        if min(ends) < end and newest < end + self.hop_s:
            return None
        start = end - self.window_s
        self.next_end = end + self.hop_s
        self._why = 'too few samples to grid'
        win = self._grid(start, end)
        if win is None:
            self.skipped += 1
            self.notes.append(f'window {span(self.origin_s + start, self.origin_s + end)}: '
                              f'{self._why}')
        keep = self.next_end - self.window_s
        for c in self.channels.values():  # keep what later windows still need
            c.drop_before(keep)
        k = max(int(np.searchsorted(self.wind_t, keep, 'right')) - 1, 0)
        del self.wind_t[:k], self.wind_u[:k]  # the reading current at ``keep`` stays
        oldest = min((c.first() for c in self.channels.values() if c.size), default=None)
        if oldest is not None and oldest > self.next_end - self.window_s + self.hop_s:
            # a gap in the stream (a pause, a restart): the schedule restarts after it
            self.next_end = float(oldest) + self.window_s
        return win

    def _grid(self, start: float, end: float) -> Window | None:
        parts = {}
        for name, c in self.channels.items():
            t, x, u = c.arrays()
            a, b = np.searchsorted(t, [start, end])
            if b - a >= 2:
                parts[name] = (t[a:b], x[a:b], u[a:b])
        if not parts:
            return None
        busiest = max(parts.values(), key=lambda p: p[0].size)[0]
        dt = sample_interval(busiest)
        if not dt > 0:
            return None
        fs = 1.0 / dt
        n = int(math.floor((end - start) * fs + SNAP))
        # the grid is bounded by the samples there are: a peer's 6000 Imu stamps 1 us apart
        # made a 420 s window a grid of 420 million rows (6.4 GB), 1 ns apart a
        # MemoryError in the monitor's timer. A live stream that lost most of its
        # messages is still gridded (the monitor identifies through losses, and says
        # when it is blind): up to MAX_GRID_PER_SAMPLE points a sample, 95 % gap
        if n > MAX_GRID_PER_SAMPLE * busiest.size:
            self._why = (f'{busiest.size} samples at {fs:.6g} Hz would fill {n} grid '
                         f'points (more than {MAX_GRID_PER_SAMPLE} a sample): not gridded')
            return None
        names = tuple(sorted(parts))
        acc = np.full((n, len(names)), np.nan)
        off = 0
        t0 = busiest[0] - dt * math.floor((busiest[0] - start) * fs + SNAP)
        for j, name in enumerate(names):
            t, x, _ = parts[name]
            pos = (t - t0) * fs
            idx = np.round(pos).astype(int)
            ok = (np.abs(pos - idx) <= SNAP) & (idx >= 0) & (idx < n)
            off += int(np.count_nonzero(~ok))
            acc[idx[ok], j] = x[ok]
        mean, std = self.mean_wind(float(t0), float(t0 + n * dt))
        o = self.origin_s
        return Window(o + float(t0), o + float(t0 + n * dt), fs, acc, names, mean, std, off)

    def accept(self, result: WindowResult | None, reason: str | None = None):
        """Keep an identified window (None: it failed, ``reason`` why); the Outlook."""
        if result is None:
            self.skipped += 1
            if reason:
                self.notes.append(reason)
                del self.notes[:-20]
        else:
            self.windows.append(result)
            del self.windows[:-self.max_windows]
        return self.outlook()

    def outlook(self) -> Outlook:
        if not self.windows:
            return Outlook(None, f'no window identified yet ({self.skipped} skipped)', ())
        # one stream on one clock: overlapping windows are correlated (fit_trend)
        return forecast(self.windows, overlapping=True, **self.forecast_options)
