"""The one settling rule: when an FD run has reached rest or a limit cycle.

Used by ``validate`` (single and batched runs), by the sweep's members and by the
benchmarks. A run is sampled ``SETTLING_SAMPLES_PER_PERIOD`` times a period of the
critical mode; every ``WINDOW_PERIODS`` periods the Hann-weighted mean of its amplitude
over that window is handed to a :class:`Tracker`, which answers

- ``Outcome.REST``: the run's size (its amplitude, or a total size given with it) fell below
  ``REST_FRACTION`` of its start;
- ``Outcome.CYCLE``: ``REPEATS`` stationary windows in a row (below);
- ``Outcome.PENDING``: not yet.

A window is *stationary* when the amplitude (and the size, when given) changed by at
most ``RTOL`` (relative) since the previous window **and** the trend of those changes
says the run has stopped moving on the scale of its own slowest rate (the separatrix
guard). With the window-to-window changes d_k of the amplitude and the ratio
rho = d_k / d_(k-1) of the last two:

- 0 < rho < 1 (converging geometrically, at the run's own rate): the projected
  remaining change d_k rho / (1 - rho) must also be within RTOL of the amplitude. A slow
  approach (rho near 1, a small Floquet or growth rate) is therefore not taken for
  arrival however small one window's change is;
- rho >= 1 (the change is not shrinking): never stationary. A run lingering near the
  unstable cycle a- leaves it ever faster, so this is how such a run is told from a
  cycle (issue 24: a footbridge start 0.3 mm below a- passed a 5-period, 1e-4 drift test
  while it was still shrinking, and decays to rest 2500 s later);
- rho < 0 (the change flips sign: the ripple of the estimate around a settled value):
  stationary if the change itself is within RTOL;
- a change below ``ROUNDOFF_RTOL`` of the amplitude is stationary whatever its trend.

The first window has no previous one and the second no trend: a cycle needs at least
``REPEATS + 1`` windows. A run that does neither before its time limit is
``'unsettled'``; :func:`time_limit` scales that limit with the run's slowest growth or
decay time, so a near-Bautin bridge (growth times of thousands of time units) is given
the time it needs. Dimensionless time throughout (1/Omega units).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

#: samples of a run's amplitude per period of the critical mode, for the settling windows
#: (not the live run's lock-in sampling: sim.sampling.LOCKIN_SAMPLES_PER_PERIOD)
SETTLING_SAMPLES_PER_PERIOD = 16
WINDOW_PERIODS = 10
RTOL = 1e-5
REPEATS = 2
ROUNDOFF_RTOL = 1e-12
REST_FRACTION = 1e-3
MAX_TIME = 3000.0  # the floor of every time limit (dimensionless; 3.3 h of the case study)
E_FOLDS = 30.0  # a limit of 30 slowest e-folding times: ln(1e5) = 11.5 to converge, the
#                rest for leaving a small start or the neighbourhood of a-



class Outcome(StrEnum):
    """How a run ended (a StrEnum: it writes and compares as the strings validate's
    tables and files have always carried). PENDING: the Tracker's "not yet"."""

    REST = 'rest'
    CYCLE = 'cycle'
    UNSETTLED = 'unsettled'
    DIVERGED = 'diverged'
    PENDING = ''

    def __str__(self) -> str:
        return self.value


#: the outcomes of a finished run
OUTCOMES = (Outcome.REST, Outcome.CYCLE, Outcome.UNSETTLED, Outcome.DIVERGED)


@dataclass(frozen=True)
class Windows:
    """How a run is sampled: every ``stride`` steps, windows of ``n_win`` samples averaged
    with the Hann ``weights``, at most ``max_windows`` of them within ``max_time``."""

    stride: int
    n_win: int
    weights: np.ndarray
    max_windows: int

    @classmethod
    def plan(cls, omega: float, dt: float, max_time: float = MAX_TIME) -> Windows:
        period = 2 * math.pi / omega
        stride = max(1, round(period / (SETTLING_SAMPLES_PER_PERIOD * dt)))
        n_win = max(8, round(WINDOW_PERIODS * period / (stride * dt)))
        weights = np.hanning(n_win + 2)[1:-1]
        return cls(stride, n_win, weights / weights.sum(),
                   max(REPEATS + 1, math.ceil(max_time / (n_win * stride * dt))))

    @property
    def steps(self) -> int:
        """Time steps per window."""
        return self.n_win * self.stride

    def mean(self, samples: np.ndarray) -> float:
        """The Hann-weighted mean of one window's samples."""
        return float(self.weights @ samples)


def time_limit(rates, floor: float = MAX_TIME) -> float:
    """A run's time limit: ``E_FOLDS`` of its slowest e-folding time 1/|rate| (rates: the
    growth or decay rates along its path, e.g. the MSM's d(da/dt)/da at the start and at
    the end state), and never below ``floor``. A zero rate (a run started on a fold or a
    Hopf point) gives an infinite limit: the caller's --max-time then decides."""
    slow = min((abs(float(r)) for r in rates), default=math.inf)
    if slow == 0 or not math.isfinite(slow):
        return math.inf if slow == 0 else floor
    return max(floor, E_FOLDS / slow)


@dataclass
class Tracker:
    """The rule applied to one run, window after window (module doc)."""

    start: float  # the run's size at t = 0 (rest is judged against it)
    amplitude: float = math.nan  # the last window's mean amplitude
    drift: float = math.nan  # its relative change since the window before
    calm: int = 0  # stationary windows in a row
    calm_since: int = -1  # index of the first of them
    windows: int = 0
    _change: float = math.nan  # signed change of the amplitude, last window
    _size: float = math.nan

    def update(self, amplitude: float, size: float | None = None) -> str:
        """Judge one more window: Outcome.REST, CYCLE or PENDING (not yet)."""
        size = amplitude if size is None else size
        prev_a, prev_size, prev_change = self.amplitude, self._size, self._change
        self.windows += 1
        self.amplitude, self._size = amplitude, size
        if size <= REST_FRACTION * self.start:
            return Outcome.REST
        if math.isnan(prev_a):
            return Outcome.PENDING
        change = amplitude - prev_a
        self._change = change
        self.drift = abs(change) / amplitude if amplitude > 0 else 0.0
        if self.stationary(change, prev_change, amplitude, size, prev_size):
            if self.calm == 0:
                self.calm_since = self.windows - 1
            self.calm += 1
        else:
            self.calm = 0
        return Outcome.CYCLE if self.calm >= REPEATS else Outcome.PENDING

    @staticmethod
    def stationary(change: float, prev_change: float, amplitude: float, size: float,
                   prev_size: float) -> bool:
        d = abs(change)
        if abs(size - prev_size) > RTOL * size:
            return False  # the run's total size still moves (other modes)
        if d <= ROUNDOFF_RTOL * amplitude:
            return True
        if d > RTOL * amplitude:
            return False
        if math.isnan(prev_change):
            return False  # no trend yet
        if prev_change == 0:
            return False  # the change grew from nothing
        rho = change / prev_change
        if rho >= 1:
            return False  # not shrinking: leaving (near a-) or not converging
        if rho > 0:
            return d * rho / (1 - rho) <= RTOL * amplitude
        return True  # sign flip: ripple about a settled value
