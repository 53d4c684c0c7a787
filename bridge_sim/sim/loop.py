"""The node's tick loop, without ROS: what each timer tick and each control does.

``SimLoop`` paces a ``BridgeRuntime`` (``sim.pacer``: real time, or lockstep with another
node's clock) and turns what happened into outputs, in the order they must reach the
graph: ``Clock`` (first, so no message is stamped ahead of /clock), ``Samples`` (the
accelerometers' batches), ``Log`` lines and ``Event``s (their severity is data, never
found in their text), ``Frame``s and ``DIAGNOSTICS`` (publish /diagnostics now). The node
converts and publishes them; it decides nothing. Every method returns a list of outputs.
"""
from __future__ import annotations

from dataclasses import dataclass

from bridge_sim.physics.fd.simulation import IntegrationError
from bridge_sim.sim.frame import Event, Frame, Regime
from bridge_sim.sim.pacer import ClockFollower, RealTimePacer, Throttle
from bridge_sim.sim.runtime import Advanced, BridgeRuntime, WindRejected
from bridge_sim.sim.severity import Severity

#: /diagnostics period, besides every regime change [s]
DIAGNOSTICS_PERIOD_S = 1.0
#: how long the "cannot keep up" warning stays quiet after it was logged [s]
LAG_WARNING_PERIOD_S = 5.0
#: how long the "rejected wind" warning stays quiet after it was logged [s]
WIND_WARNING_PERIOD_S = 1.0


@dataclass(frozen=True)
class Log:
    """A line for the node's log at ``severity`` (OK: info)."""

    severity: Severity
    text: str


@dataclass(frozen=True)
class Clock:
    """Publish /clock at ``stamp_ns``."""

    stamp_ns: int


@dataclass(frozen=True)
class Samples:
    """Accelerometer batches (``sim.monitoring.SensorBatch``) to publish, stamped from
    ``epoch_ns``."""

    batches: list
    epoch_ns: int


class _Diagnostics:
    def __repr__(self) -> str:
        return 'DIAGNOSTICS'


#: the output "publish /diagnostics now"
DIAGNOSTICS = _Diagnostics()


class SimLoop:
    """Advances ``rt`` once per tick; see the module docstring.

    follower : a ``ClockFollower`` to follow another node's /clock in lockstep (stamps
    then start at its first time), or None for real-time pacing (stamps start at
    ``start_ns``, the wall clock at start). publish_clock : emit ``Clock`` each tick that
    advanced.
    """

    def __init__(self, rt: BridgeRuntime, pacer: RealTimePacer, *,
                 follower: ClockFollower | None = None, publish_clock: bool = True,
                 start_ns: int = 0):
        self.rt = rt
        self.pacer = pacer
        self.follower = follower
        self.publish_clock = publish_clock
        self.start_ns = 0 if follower is not None else int(start_ns)
        self.paused = False
        self.ticks = 0  # timer ticks so far (tests wait on it instead of sleeping)
        self.diagnostics_due = Throttle(DIAGNOSTICS_PERIOD_S)
        self._lag_quiet = Throttle(LAG_WARNING_PERIOD_S)
        self._wind_quiet = Throttle(WIND_WARNING_PERIOD_S)
        self._last_regime = rt.regime()
        self._last_stamp = None
        self.clock_publishers = 1  # publishers on /clock when last counted

    def stamp_ns(self) -> int:
        """Now on the run's timeline: the epoch + bridge time [ns]."""
        return self.start_ns + int(round(self.rt.sim_time_s * 1e9))

    def event(self, severity: Severity, text: str) -> Event:
        return Event(self.stamp_ns(), severity, text)

    # --- controls -------------------------------------------------------------------------
    def wind(self, value) -> list:
        """Apply a wind speed [m/s] received; a rejected one is an Event (and a log line,
        at most once a second) and keeps the last wind. While the runtime follows a wind
        profile on bridge time (``BridgeRuntime.follow_wind``), a wind received is
        recorded by the node but not applied."""
        if self.rt.wind_profile is not None:
            return []
        try:
            self.rt.set_wind(value)
        except WindRejected as exc:
            out = []
            if self._wind_quiet.due():
                out.append(Log(Severity.WARN, f'rejected wind message ({self.rt.rejected} '
                                              f'so far): {exc}; keeping {self.rt.wind:g} m/s'))
            return out + [self.event(Severity.WARN, f'rejected wind: {exc}')]
        return []

    def reset(self) -> list:
        self.rt.reset()
        return [self.event(Severity.OK, 'reset to the initial condition')]

    def pause(self, paused: bool) -> list:
        self.paused = bool(paused)
        self.pacer.resume()
        return [self.event(Severity.OK, 'paused' if self.paused else 'running')]

    def set_real_time_factor(self, value: float) -> list:
        self.pacer.real_time_factor = float(value)
        return [self.event(Severity.OK, f'real_time_factor set to {value:g}')]

    def clock_publishers_seen(self, n: int) -> list:
        """``n`` publishers on /clock now: a new one beside the node's own is warned
        about (use_sim_time nodes would see time jump back and forth)."""
        out = []
        if self.publish_clock and n > 1 and n != self.clock_publishers:
            out = [Log(Severity.WARN, (
                       f'{n} publishers on /clock: another node publishes a clock on this '
                       'graph, so use_sim_time nodes see time jump back and forth. Keep one '
                       'clock per ROS graph: publish_clock:=true on one bridge only, or give '
                       'each bridge its own ROS_DOMAIN_ID')),
                   self.event(Severity.WARN, f'{n} publishers on /clock (one clock per graph)')]
        self.clock_publishers = n
        return out

    # --- the tick -------------------------------------------------------------------------
    def tick(self, clock_now_ns: int = 0) -> list:
        """One timer tick; ``clock_now_ns``: the ROS clock now (read only in lockstep)."""
        self.ticks += 1
        seconds, budget = self.pacer.plan()
        out: list = []
        n = 0
        done = None
        if self.follower is not None:  # lockstep: up to the clock's time, never past it
            follow = self.follower.steps(clock_now_ns, self.rt.sim_time_s)
            self.start_ns = self.follower.origin_ns or 0
            jump = self.follower.jump_note(self.rt.sim_time_s)
            if jump is not None:  # once per jump; /diagnostics says it while waiting
                out += [Log(Severity.WARN, jump), self.event(Severity.WARN, jump),
                        DIAGNOSTICS]
        if not self.paused and not self.rt.diverged:
            t0 = self.pacer.perf()
            try:
                if self.follower is None:
                    done = self.rt.advance(seconds, max_steps=budget)
                else:
                    k = min(follow, budget)
                    done = self.rt.advance_steps(k) if k > 0 else Advanced()
                    done.wanted = follow
                n, wanted = done.steps, done.wanted
            except IntegrationError as exc:
                n, wanted = 0, 0
                out += [Log(Severity.ERROR, f'integration stopped: {exc}. Call ~/reset '
                            '(std_srvs/Trigger) to restart from the initial condition.'),
                        self.event(Severity.ERROR, f'integration diverged: {exc}'),
                        DIAGNOSTICS]
            lagged = self.pacer.done(n, wanted, self.pacer.perf() - t0, self.rt.sim_time_s)
            if lagged and self._lag_quiet.due():
                out.append(Log(Severity.WARN, (
                    f'cannot keep up with real_time_factor {self.pacer.real_time_factor:g}: '
                    f'{wanted} steps wanted in a {self.pacer.period_s * 1e3:.0f} ms tick, '
                    f'{budget} fit (achieved factor {self.pacer.achieved_rtf:.0f}); the '
                    'physics is unchanged, simulated time lags')))
        if n > 0 and self.publish_clock:
            out.append(Clock(self.stamp_ns()))
        if done is not None:
            out += self._sensors(done)
        if n > 0 and not self.rt.diverged:
            out += self._frame()
        elif self.diagnostics_due.due():
            out.append(DIAGNOSTICS)
        return out

    def _sensors(self, done: Advanced) -> list:
        out: list = [Samples(done.samples, self.start_ns)] if done.samples else []
        for ch in done.alarms:
            text = f'alarm {ch.old.name} -> {ch.new.name}: {ch.reason}'
            out += [Log(ch.new, text), self.event(ch.new, text)]
        if done.alarms:
            out.append(DIAGNOSTICS)
        return out

    def _frame(self) -> list:
        stamp = self.stamp_ns()
        if stamp == self._last_stamp:  # sub-nanosecond step: nothing new to stamp
            return []
        self._last_stamp = stamp
        frame: Frame = self.rt.frame(stamp)
        out: list = [frame]
        regime = frame.regime
        if regime != self._last_regime:
            out.append(self.event(regime.level, f'regime {self._last_regime} -> {regime} '
                                                f'at wind {frame.wind_speed:.2f} m/s'))
            if regime == Regime.BEYOND:
                out.append(Log(Severity.WARN, (
                    f'wind {frame.wind_speed:.1f} m/s is past the single-mode limit '
                    f'{self.rt.single_mode_limit:.1f} m/s ({self.rt.single_mode_source}): '
                    'the one-mode MSM prediction no longer describes the FD model: msm/* '
                    'topics pause until the wind drops below it')))
            self._last_regime = regime
            out.append(DIAGNOSTICS)
        elif self.diagnostics_due.due():
            out.append(DIAGNOSTICS)
        return out
