"""Alarm levels OK / WARN / ERROR (``sim.severity.Severity``, the one scale) from the
deck's vertical acceleration, with hysteresis.

Default thresholds, a serviceability (comfort) criterion on the vertical acceleration of
the deck:

- WARN at 0.7 m/s^2: the recommended maximum vertical acceleration of any part of a
  footbridge deck for pedestrian comfort, EN 1990:2002/A1:2005, Annex A2, A2.4.3.2(2);
- ERROR at 2.5 m/s^2: the upper limit of the Setra "minimum comfort" range (comfort
  class CL3, 1.0-2.5 m/s^2); above it the Setra guide calls the vibration unacceptable
  (Setra, Footbridges: assessment of vibrational behaviour due to pedestrian footfall,
  2006, Table 2).

WARN also when the caller says the deck is galloping, or past an optional amplitude
threshold. The metric is the peak |a| over all sensors in the last ``window`` seconds
(10 s: several A1 periods, 2.9 s, so a steady oscillation gives a steady peak). Going up
is immediate (an early warning errs early); going down is one level at a time (ERROR ->
WARN -> OK: the levels' order is kept) and needs the peak below ``release`` x the
current level's threshold for ``hold`` seconds of bridge time (hysteresis in value and
time). The hold, 300 s, is set by the buffeting response, not by the threshold: the
envelope of a lightly damped mode wanders over its correlation time 1/(zeta omega),
90-150 s for A1 at 0.3-0.5 % damping, so a shorter hold clears between two excursions
of the same storm. Measured on the case study's buffeting (N = 32, turbulence 0.1,
three sensors at 4 Hz, 1 h at each wind; changes of level in the hour):

| wind | window 5 s, hold 10 s (before) | 10 s, 60 s | 10 s, 120 s | 10 s, 300 s |
| --- | --- | --- | --- | --- |
| 22.2 m/s (peak 0.56 m/s^2) | 0 | 0 | 0 | 0 |
| 25.6 m/s (0.26 % of samples above 0.7) | 13 | 11 | 9 | 1 |
| 29.1 m/s (18 % above 0.7) | 24 | 3 | 1 | 1 |

(the demo's alarm flipped OK <-> WARN 62 times a run, every 20-60 s of bridge time).
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

from bridge_sim.errors import SimError
from bridge_sim.sim.severity import Severity


class AlarmError(SimError, ValueError):
    """Invalid alarm thresholds."""


@dataclass(frozen=True)
class AlarmParams:
    accel_warn: float = 0.7  # m/s^2, EN 1990 A2.4.3.2(2)
    accel_error: float = 2.5  # m/s^2, Setra 2006 CL3 upper limit
    amplitude_warn: float = math.inf  # m (modal amplitude); inf = not used
    window: float = 10.0  # s: the peak's window
    release: float = 0.8  # fraction of a threshold to go back down
    hold: float = 300.0  # s below release before going down a level (module docstring)

    def __post_init__(self):
        for name in ('accel_warn', 'accel_error', 'amplitude_warn', 'window', 'hold'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and not math.isnan(v)):
                raise AlarmError(f'alarm {name} = {v!r}: must be a number > 0')
        if not self.accel_error > self.accel_warn:
            raise AlarmError(f'alarm accel_error = {self.accel_error:g} m/s^2 must be above '
                             f'accel_warn = {self.accel_warn:g} m/s^2')
        if not (0.0 < self.release < 1.0):
            raise AlarmError(f'alarm release = {self.release!r}: must be in (0, 1)')


@dataclass(frozen=True)
class AlarmChange:
    time_s: float
    old: Severity
    new: Severity
    reason: str


class AlarmMonitor:
    """Feed ``update(t, peak_accel)`` once per sample time; it returns an AlarmChange when
    the level changes, else None. ``level`` and ``reason`` are always current."""

    def __init__(self, params: AlarmParams | None = None):
        self.p = AlarmParams() if params is None else params
        self.level = Severity.OK
        self.reason = 'at rest'
        self._win: collections.deque = collections.deque()  # (t, value), max over window
        self._below_since: float | None = None
        self.peak = 0.0

    def _window_peak(self, t: float, value: float) -> float:
        w = self._win
        while w and w[-1][1] <= value:  # monotone deque: running max in O(1) amortised
            w.pop()
        w.append((t, value))
        while w[0][0] < t - self.p.window:
            w.popleft()
        return w[0][1]

    def target(self, peak: float, galloping: bool, amplitude_m: float) -> tuple[Severity, str]:
        p = self.p
        if peak >= p.accel_error:
            return Severity.ERROR, f'peak |a| {peak:.3g} m/s^2 >= {p.accel_error:g} (Setra CL3)'
        if peak >= p.accel_warn:
            return Severity.WARN, f'peak |a| {peak:.3g} m/s^2 >= {p.accel_warn:g} (EN 1990 A2)'
        if galloping:
            return Severity.WARN, 'galloping'
        if amplitude_m >= p.amplitude_warn:
            return Severity.WARN, f'amplitude {amplitude_m:.3g} m >= {p.amplitude_warn:g} m'
        return Severity.OK, f'peak |a| {peak:.3g} m/s^2'

    def update(self, t: float, peak_accel: float, galloping: bool = False,
               amplitude_m: float = 0.0) -> AlarmChange | None:
        peak = self._window_peak(t, abs(float(peak_accel)))
        self.peak = peak
        new, why = self.target(peak, galloping, amplitude_m)
        if new > self.level:
            self._below_since = None
            return self._set(t, new, why)
        if new == self.level:
            self._below_since = None
            self.reason = why
            return None
        # going down: the peak must sit below release x the current level's threshold
        p = self.p
        limit = p.accel_error if self.level == Severity.ERROR else p.accel_warn
        clear = peak < p.release * limit and not (self.level == Severity.WARN and galloping)
        if self.level == Severity.WARN and amplitude_m >= p.release * p.amplitude_warn:
            clear = False
        if not clear:
            self._below_since = None
            return None
        if self._below_since is None:
            self._below_since = t
        if t - self._below_since >= p.hold:  # one level down; the next needs its own hold
            self._below_since = None
            step = Severity(self.level - 1)
            if step > new:
                why = (f'peak |a| {peak:.3g} m/s^2 < {p.release:g} x {limit:g} for '
                       f'{p.hold:g} s')
            return self._set(t, max(step, new), why)
        return None

    def _set(self, t, new, why):
        change = AlarmChange(t, self.level, Severity(new), why)
        self.level, self.reason = Severity(new), why
        return change
