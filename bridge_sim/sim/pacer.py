"""Real-time pacing: how much bridge time each tick asks for, and how many steps fit.

The pacer is the only place that reads a clock (injected: ``clock`` for wall time,
``perf`` for measuring work), so pacing and its overrun accounting are testable without
DDS or sleeping. The node calls, per timer tick::

    seconds, max_steps = pacer.plan()
    t0 = pacer.perf()
    done = runtime.advance(seconds, max_steps)  # done.steps, done.wanted
    pacer.done(done.steps, done.wanted, pacer.perf() - t0, runtime.sim_time_s)
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable

#: at most this fraction of a tick integrates; the rest publishes and serves DDS
BUDGET_FRACTION = 0.8
#: weight of each tick's measured cost per step in its running estimate
COST_SMOOTHING = 0.1
#: cost per step assumed before the first measurement [s] (N = 128 costs about 2 us)
INITIAL_STEP_COST_S = 5e-6
#: the achieved real-time factor is measured over windows of this length [s]
RTF_WINDOW_S = 1.0
#: "behind real time" once the achieved factor falls below this fraction of the request
BEHIND_FRACTION = 0.9


class RealTimePacer:
    """Advance bridge time at ``real_time_factor`` x wall time, within a step budget.

    rate_hz : tick rate [Hz]; real_time_factor : bridge seconds per wall second.
    """

    def __init__(self, rate_hz: float, real_time_factor: float, *,
                 clock: Callable[[], float] = time.monotonic,
                 perf: Callable[[], float] = time.perf_counter):
        self.period_s = 1.0 / float(rate_hz)
        self.real_time_factor = float(real_time_factor)
        self.clock = clock
        self.perf = perf
        self.step_cost_s = INITIAL_STEP_COST_S
        self.last_tick_s = 0.0
        self.overruns = 0
        self.achieved_rtf = 0.0
        self._last: float | None = None  # the first tick simulates one period
        self._window: tuple[float, float] | None = None

    def resume(self) -> None:
        """Forget the wall time that passed (after a pause): it is not simulated."""
        self._last = self.clock()

    @property
    def max_steps(self) -> int:
        return max(1, int(BUDGET_FRACTION * self.period_s / self.step_cost_s))

    def plan(self) -> tuple[float, int]:
        """(bridge seconds wanted by this tick, steps that fit in its budget)."""
        now = self.clock()
        wall = self.period_s if self._last is None else now - self._last
        self._last = now
        return wall * self.real_time_factor, self.max_steps

    def done(self, steps: int, wanted: int, elapsed_s: float, sim_time_s: float) -> bool:
        """Account a tick's work; True if it overran (wanted more steps than fit)."""
        if steps > 0:
            cost = elapsed_s / steps
            self.step_cost_s += COST_SMOOTHING * (cost - self.step_cost_s)
        self.last_tick_s = elapsed_s
        now = self.clock()
        if self._window is None:
            self._window = (now, sim_time_s)
        elif now - self._window[0] >= RTF_WINDOW_S:
            self.achieved_rtf = (sim_time_s - self._window[1]) / (now - self._window[0])
            self._window = (now, sim_time_s)
        overran = wanted > steps
        self.overruns += overran
        return overran

    @property
    def behind(self) -> bool:
        """Overruns happened and the achieved factor is well below the request."""
        return bool(self.overruns) and self.achieved_rtf < BEHIND_FRACTION * self.real_time_factor


class Throttle:
    """True at most once per ``period_s`` of ``clock`` time (diagnostics, warnings)."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic):
        self.period_s = float(period_s)
        self.clock = clock
        self._last = -float('inf')

    def due(self) -> bool:
        now = self.clock()
        if now - self._last >= self.period_s:
            self._last = now
            return True
        return False

    def mark(self) -> None:
        """Count now as a firing (something was published out of turn)."""
        self._last = self.clock()


class ClockFollower:
    """Lockstep with an external clock (``use_sim_time:=true`` and another node's /clock):
    the bridge's time follows each clock time and never passes it.

    The first clock time seen is the bridge's time 0 (``origin_ns``); each tick, ``steps``
    is the number of whole integrator steps of ``dt_s`` that bring the bridge up to the
    clock's latest time, never beyond it (the remainder waits for the next clock time). A
    clock that goes back (a replay restarted) is counted in ``went_back`` and ignored: the
    bridge waits until the clock passes its time again.
    """

    #: steps are counted to within this fraction of a step, so float sums of the steps
    #: (about 1e-12 s off) neither lose a step nor gain one (1e-9 step < 1 ns of stamp)
    STEP_SLACK = 1e-9

    def __init__(self, dt_s: float):
        self.dt_s = float(dt_s)
        self.origin_ns: int | None = None
        self.latest_ns: int | None = None
        self.went_back = 0
        self._back: tuple[int, int] | None = None  # (from, to) of a jump not yet told
    #: behind the followed clock: more than this much of its time not simulated yet [s]
    LAG_WARN_S = 1.0

    def lag_s(self, sim_time_s: float) -> float:
        """Clock time not simulated yet (the clock's own seconds; 0 before any clock)."""
        if self.latest_ns is None or self.origin_ns is None:
            return 0.0
        return max(0.0, (self.latest_ns - self.origin_ns) * 1e-9 - sim_time_s)

    def behind(self, sim_time_s: float) -> bool:
        """Lagging the clock it follows by more than LAG_WARN_S (and two steps)."""
        return self.lag_s(sim_time_s) > max(self.LAG_WARN_S, 2 * self.dt_s)

    def waiting_s(self, sim_time_s: float) -> float:
        """How far the bridge is ahead of the clock (> 0 after the clock went back: the
        bridge holds until the clock passes its time again) [s]."""
        if self.latest_ns is None or self.origin_ns is None:
            return 0.0
        ahead = sim_time_s - (self.latest_ns - self.origin_ns) * 1e-9
        return ahead if ahead > self.dt_s else 0.0

    def state(self, sim_time_s: float) -> dict:
        """The ``sim.diagnostics.NodeState`` fields of following this clock."""
        return {'clock_lag_s': self.lag_s(sim_time_s),
                'clock_lagging': self.behind(sim_time_s),
                'clock_waiting_s': self.waiting_s(sim_time_s),
                'clock_jumps_back': self.went_back}

    def jump_note(self, sim_time_s: float) -> str | None:
        """Once per jump back: the line that says it (None otherwise)."""
        if self._back is None:
            return None
        (old, new), self._back = self._back, None
        o = self.origin_ns or 0
        return (f'the followed /clock went back {(old - new) * 1e-9:.6g} s (from '
                f'{(old - o) * 1e-9:.6g} to {(new - o) * 1e-9:.6g} s after its first time): '
                f'the bridge holds at {sim_time_s:.6g} s until the clock passes it again '
                f'({self.went_back} jump(s) back so far)')

    def steps(self, now_ns: int, sim_time_s: float) -> int:
        """Whole steps from ``sim_time_s`` up to clock time ``now_ns`` (0 while no clock
        has been received: ROS time 0 means none yet)."""
        now_ns = int(now_ns)
        if now_ns <= 0:
            return 0
        if self.origin_ns is None:
            self.origin_ns = now_ns
        if self.latest_ns is not None and now_ns < self.latest_ns:
            self.went_back += 1
            self._back = (self.latest_ns, now_ns)
        self.latest_ns = now_ns
        ahead_s = (now_ns - self.origin_ns) * 1e-9 - sim_time_s
        return max(0, math.floor(ahead_s / self.dt_s + self.STEP_SLACK))
