"""The simulation the node runs, without ROS: FD model + MSM amplitude equation + frames.

``BridgeRuntime`` owns the finite-difference simulation and the multiple-scale amplitude
equation integrated alongside it under the same wind history, validates wind input,
advances by simulated seconds in fixed integrator steps, and builds ``Frame``s in SI
units. Wall-clock pacing lives in ``sim.pacer``; this class never reads a clock.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from bridge_sim.errors import SimError
from bridge_sim.physics.fd.simulation import FDSimulation, IntegrationError
from bridge_sim.physics.model.envelope import LockInEnvelope, ModalProjector
from bridge_sim.physics.model.modes import get_mode
from bridge_sim.physics.model.msm import (
    AmplitudeIntegrator,
    ModalMSM,
    critical_mode,
    next_critical_speed,
)
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.frame import Event, Frame, Regime
from bridge_sim.sim.timestep import TimeStep, resolve_time_step

BEYOND = Regime.BEYOND  # kept for callers of the old name

#: Winds below this are calm [m/s]: the aerodynamic force is switched off. Below a cup
#: anemometer's starting threshold (about 0.5 m/s) no real wind is measured, and the
#: quasi-steady force's (b3/U) v^3 and (b5/U^3) v^5 terms blow up as U -> 0 (the theory
#: needs |v_t| << U), so every tiny, subnormal or -0.0 wind maps to exactly 0.
CALM_WIND_M_PER_S = 0.5

#: the modes whose amplitudes the runtime reports (deck/mode_amplitudes), in order
REPORTED_MODES = (('antisymmetric', 1), ('symmetric', 1), ('antisymmetric', 2),
                  ('symmetric', 2))
#: highest mode index accepted for initial_mode (and never above N/4: resolvable)
MAX_MODE_INDEX = 20
#: the modal coordinates are sampled at least this often per period of the fastest
#: reported mode, for the lock-in amplitude estimate (physics.model.envelope.LockInEnvelope)
SAMPLES_PER_PERIOD = 64


@dataclasses.dataclass
class Advanced:
    """What one ``BridgeRuntime.advance`` did: the integrator steps taken and wanted (fewer
    taken when the run cannot keep up), and what the monitor produced meanwhile: sensor
    sample batches in time order and alarm changes. The node publishes them; nothing is
    left in the runtime for anyone to clear."""

    steps: int = 0
    wanted: int = 0
    samples: list = dataclasses.field(default_factory=list)  # sim.monitoring SensorBatch
    alarms: list = dataclasses.field(default_factory=list)  # sim.alarms AlarmChange

    @property
    def lagging(self) -> bool:
        return self.steps < self.wanted


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """Static facts of a run: the critical and tracked modes, their winds, the grid."""

    critical_mode: str
    tracked_mode: str
    uc_m_per_s: float
    u_star_m_per_s: float  # inf: none (a supercritical Hopf)
    next_uc_m_per_s: float
    n_intervals: int
    time_step_s: float


class WindRejected(SimError, ValueError):
    """A wind speed that is NaN, infinite, negative or above the maximum."""


def parse_mode(params: BridgeParams, text: str, crit: ModalMSM, n_intervals: int = 128):
    """'critical', 'antisymmetric 2', 'symmetric 1', 'a1', 's2' -> Mode."""
    t = str(text).strip().lower()
    if t in ('critical', ''):
        return crit.mode
    kind, _, num = t.replace('_', ' ').partition(' ')
    if not num and len(t) >= 2 and t[0] in 'as' and t[1:].isdigit():
        kind, num = t[0], t[1:]
    num = num.strip()
    if not num.isdigit() or kind not in ('a', 'anti', 'antisymmetric', 's', 'sym', 'symmetric'):
        raise SimError(
            f"initial_mode {text!r}: expected 'critical', 'antisymmetric N' or "
            "'symmetric N' (N = 1, 2, ...)"
        )
    top = max(1, min(MAX_MODE_INDEX, n_intervals // 4))
    if not 1 <= len(num) <= 3 or not 1 <= int(num) <= top:
        raise SimError(
            f'initial_mode {text!r}: the mode index must be 1..{top} (at most N/4 = '
            f'{n_intervals // 4} for N = {n_intervals} intervals, and at most {MAX_MODE_INDEX})'
        )
    return get_mode(params.rho2, params.Lambda2, kind, int(num))


def warm_up(params: BridgeParams, dt: float):
    """Compile (or load from numba's cache) the FD kernel before real-time pacing starts,
    so the first tick does not pay for it."""
    FDSimulation(params, 8, dt).advance(1)


class BridgeRuntime:
    """FD simulation and MSM prediction advancing together; see module docstring.

    ``msm`` is the critical mode's analysis (Uc, U*, the regime); ``tracked`` is the
    analysis of the mode the amplitude equation follows: the initial mode when one is
    given explicitly, else the critical one.
    """

    def __init__(self, params: BridgeParams, config: RuntimeConfig | None = None,
                 monitoring=None):
        config = RuntimeConfig() if config is None else config
        self.params = params
        self.config = config
        self.msm = critical_mode(params)
        self.next_uc = next_critical_speed(params)
        # past this wind [m/s] the one-mode prediction is not trusted (regime BEYOND): by
        # default the next mode's Uc, a heuristic; use_branch() puts the FD cycle's own
        # Floquet stability in its place
        self.single_mode_limit = self.next_uc
        self.single_mode_source = "next mode's Uc (heuristic)"
        n = config.n_intervals
        self.init_mode = parse_mode(params, config.initial_mode, self.msm, n)
        same = self.init_mode.label == self.msm.mode.label
        self.tracked = self.msm if same else ModalMSM(params, self.init_mode)
        #: the step and what to say about it (sim.timestep: the time-step policy)
        self.step: TimeStep = resolve_time_step(params, config, self.init_mode, same)
        self.config = config = dataclasses.replace(config, time_step=self.step.seconds)
        self.sim = FDSimulation(params, n, config.time_step * params.Omega)
        warm_up(params, self.sim.dt)
        self.monitor = None
        self._frames = 0
        self._galloping, self._amp_m = False, 0.0
        self._out = Advanced()  # what the advance under way produces
        self.set_monitoring(monitoring)
        # modal coordinates of the reported modes (and the tracked one, if another)
        self.modes = [get_mode(params.rho2, params.Lambda2, k, i) for k, i in REPORTED_MODES]
        self.mode_labels = tuple(f'{k[0].upper()}{i}' for k, i in REPORTED_MODES)
        labels = [m.label for m in self.modes]
        shapes = list(self.modes)
        if self.tracked.mode.label not in labels:
            shapes.append(self.tracked.mode)
            labels.append(self.tracked.mode.label)
        self._tracked_index = labels.index(self.tracked.mode.label)
        self.projector = ModalProjector(shapes, n)
        # one definition of amplitude: the sliding one-period first-harmonic (lock-in)
        # amplitude of each modal coordinate, sampled every `sample_stride` steps (64 a
        # period of the tracked mode); a mode too fast for that sampling keeps the
        # instantaneous envelope
        per_period = 2 * math.pi / (self.tracked.mode.omega * self.sim.dt)
        self.sample_stride = max(1, int(per_period // SAMPLES_PER_PERIOD))
        self._lockins = []
        for w in self.projector.omega:
            try:
                self._lockins.append(LockInEnvelope(w, self.sample_stride * self.sim.dt))
            except ValueError:
                self._lockins.append(None)
        windows = [lk.window for lk in self._lockins if lk is not None] or [1]
        self._keep = max(windows)
        self._samples = np.zeros((len(self._lockins), 2 * self._keep))
        self._n_samples = 0
        self.x_m = np.linspace(0.0, params.span, n + 1)
        self.x_m.flags.writeable = False  # shared by every frame
        self.sim_time_s = 0.0  # monotonic across resets: stamps never go back
        self._carry_s = 0.0
        self.wind = 0.0
        self.rejected = 0
        self.set_wind(config.initial_wind_speed)
        self.reset()

    def set_monitoring(self, monitoring) -> None:
        """Turbulence, virtual sensors and alarms (``sim.monitoring.MonitoringConfig``),
        or None for the paper's steady wind and no sensors. A bad config raises
        MonitoringError and leaves the current one in place."""
        from bridge_sim.sim.monitoring import Monitor

        if monitoring is None:
            self.monitor = None
            return
        self.monitor = Monitor(self.params, self.config.n_intervals, self.config.time_step,
                               monitoring)

    def _advance_fd(self, k: int) -> None:
        if self.monitor is None:
            self.sim.advance(k)
            return
        out = self.monitor.advance(self.sim, k, galloping=self._galloping,
                                   amplitude_m=self._amp_m)
        if len(out.samples):
            self._out.samples.append(out.samples)
        self._out.alarms.extend(out.alarms)

    # --- control --------------------------------------------------------------------------
    def reset(self):
        """Back to the initial condition (mode shape at rest, MSM at the same amplitude).
        Simulated time (and so the stamps) keeps running."""
        a0 = self.config.initial_amplitude / self.params.span
        self.sim.set_mode(self.init_mode, a0, t=self.sim.t)
        # whole steps are counted from half a step, so a tick of exactly k steps gives k
        # steps even when the wall clock jitters by less than half a step
        self._carry_s = 0.5 * self.config.time_step
        for lock in self._lockins:
            if lock is not None:
                lock.reset()
        self._n_samples = 0
        self._to_sample = 0
        self._sample()
        self.amp = AmplitudeIntegrator(self.tracked, self.modal_amplitude())

    @property
    def diverged(self) -> bool:
        return self.sim.status != 0

    @property
    def error(self) -> str:
        return self.sim.message

    def check_wind(self, U) -> float:
        """The wind speed U [m/s] if valid (calm winds as exactly 0), else WindRejected."""
        try:
            U = float(U)
        except (TypeError, ValueError, OverflowError):
            raise WindRejected(f'wind speed {str(U)[:40]!r} is not a number') from None
        if not math.isfinite(U):
            raise WindRejected(f'wind speed {U} m/s is not finite')
        if U < 0:
            raise WindRejected(
                f'wind speed {U:g} m/s is negative (the topic carries the mean speed '
                'normal to the bridge, >= 0)'
            )
        if U > self.config.max_wind_speed:
            raise WindRejected(
                f'wind speed {U:g} m/s exceeds max_wind_speed = '
                f'{self.config.max_wind_speed:g} m/s'
            )
        return 0.0 if U < CALM_WIND_M_PER_S else U

    def set_wind(self, U) -> float:
        """Validate and apply a wind speed [m/s]; the last valid wind is kept on error."""
        try:
            U = self.check_wind(U)
        except WindRejected:
            self.rejected += 1
            raise
        self.wind = U
        self.sim.set_wind(self.params.u_from_U(U))
        return U

    def set_max_wind_speed(self, value: float):
        self.config = dataclasses.replace(self.config, max_wind_speed=float(value))

    # --- time -----------------------------------------------------------------------------
    @property
    def time_step(self) -> float:
        return self.config.time_step

    def advance(self, seconds: float, max_steps: int | None = None) -> Advanced:
        """Advance by ``seconds`` of bridge time in whole integrator steps (the remainder
        carries over), at most ``max_steps`` of them: past that the rest is dropped and
        simulated time lags (the physics, its time step included, never changes).
        Returns what happened (``Advanced``). Raises IntegrationError on divergence."""
        total = self._carry_s + seconds
        wanted = int(total / self.config.time_step)
        self._carry_s = total - wanted * self.config.time_step
        n = wanted
        if max_steps is not None and wanted > max_steps:
            n, self._carry_s = max_steps, 0.0
        out = self.advance_steps(n) if n > 0 else Advanced()
        out.wanted = wanted
        return out

    def advance_steps(self, n: int) -> Advanced:
        """Advance n integrator steps. The modal coordinates are sampled every
        ``sample_stride`` steps over the last lock-in window only: a longer advance runs
        its first part in one kernel call (so sampling costs at most one window of short
        calls per advance, whatever the real-time factor). Returns ``Advanced``."""
        self._out = out = Advanced(steps=n, wanted=n)
        left = n
        tail = (self._keep + 1) * self.sample_stride
        if self.monitor is not None:  # the alarm's view of the state, once per advance
            self._galloping = self.regime() == Regime.GALLOPING
            self._amp_m = self.modal_amplitude() * self.params.span
        try:
            if left > 2 * tail:
                bulk = left - tail
                self._advance_fd(bulk)
                left -= bulk
                for lock in self._lockins:
                    if lock is not None:
                        lock.reset()
                self._n_samples = 0
                self._to_sample = 0
            while left > 0:
                k = min(left, self._to_sample or self.sample_stride)
                self._advance_fd(k)
                left -= k
                self._to_sample = (self._to_sample or self.sample_stride) - k
                if self._to_sample == 0:
                    self._sample()
        except IntegrationError:
            self._carry_s = 0.0
            raise
        duration = n * self.sim.dt
        self.amp.advance(self.sim.u, duration)
        self.sim_time_s += n * self.config.time_step
        return out

    # --- observables (SI) -----------------------------------------------------------------
    def _sample(self):
        """Store the modal coordinates now (cheap); the lock-ins read them on demand."""
        if self._n_samples == self._samples.shape[1]:  # keep only what a window needs
            self._samples[:, :self._keep] = self._samples[:, -self._keep:]
            self._n_samples = self._keep
        q, _ = self.projector.coordinates(self.sim.x)
        self._samples[:, self._n_samples] = q
        self._n_samples += 1

    def _envelopes(self) -> np.ndarray:
        """Amplitude of every projected mode (span fractions): the lock-in estimate over
        the last period once one period has been sampled, before that (and right after a
        reset, or for a mode too fast for the sampling) the instantaneous envelope
        sqrt(q^2 + (q'/omega)^2)."""
        if self._n_samples:
            block = self._samples[:, :self._n_samples]
            for k, lock in enumerate(self._lockins):
                if lock is not None:
                    lock.update(block[k])
            self._n_samples = 0
        inst = self.projector.amplitudes(self.sim.x, self.sim.v)
        return np.array([a if lk is None or not lk.ready else lk.value
                         for lk, a in zip(self._lockins, inst)])

    def modal_amplitude(self) -> float:
        """FD amplitude of the tracked mode (span fraction)."""
        return float(self._envelopes()[self._tracked_index])

    def mode_amplitudes_m(self) -> np.ndarray:
        """Amplitudes of A1, S1, A2, S2 [m], shape (4,)."""
        return self._envelopes()[:len(self.modes)] * self.params.span

    def dominant_mode(self) -> str:
        """Label of the reported mode with the largest modal energy (or 'none' at rest)."""
        env = self._envelopes()[:len(self.modes)]
        energy = self.projector.energies(np.append(env, [0.0] * (len(self._lockins)
                                                                - len(env))))[:len(env)]
        if not np.any(energy > 0):
            return 'none'
        return self.mode_labels[int(np.argmax(energy))]

    def use_branch(self, U, amplitude_m, stable) -> str:
        """Base the single-mode limit on the FD limit cycles of ``bridge-sim continue``
        (arrays in branch order, from the Hopf point): the wind where the stable cycle
        of the tracked mode first loses stability (a Floquet multiplier leaves the unit
        circle: torus or period doubling, i.e. two-mode motion), or the branch's end if
        it never does. Returns a sentence saying what was found. BridgeSimError if the
        branch is not of this bridge's tracked mode (its Hopf point is not its Uc)."""
        U = np.asarray(U, dtype=float)
        stable = np.asarray(stable, dtype=bool)
        if U.size < 2 or not np.all(np.isfinite(U)):
            raise SimError('the branch file holds no usable branch (fewer than two '
                                 'points or non-finite winds)')
        uc = self.tracked.Uc
        if not abs(U[0] - uc) <= 0.02 * uc:
            raise SimError(
                f"the branch starts at {U[0]:.2f} m/s, not at this bridge's Uc {uc:.2f} m/s "
                f'({self.tracked.mode.label}): it was computed for another bridge or mode '
                '(run bridge-sim continue with the same --config and --mode)')
        on = np.flatnonzero(stable)
        if on.size == 0:
            raise SimError('the branch file has no stable cycle: nothing to follow')
        first = on[0]
        off = np.flatnonzero(~stable[first:])
        if off.size:
            k = first + off[0]
            limit = 0.5 * (U[k - 1] + U[k])
            how = (f'the FD cycle loses stability at {limit:.2f} m/s (a Floquet multiplier '
                   'leaves the unit circle)')
        else:
            limit = float(np.max(U[first:]))
            how = (f'the FD cycle stays stable up to the end of the branch, {limit:.2f} m/s '
                   '(no multiplier leaves the unit circle)')
        self.single_mode_limit = float(limit)
        self.single_mode_source = 'Floquet stability of the FD cycle (branch file)'
        return how

    def regime(self) -> Regime:
        if self.wind > self.single_mode_limit:
            return Regime.BEYOND
        return Regime(self.msm.regime(self.sim.u))

    def steady_amplitude_m(self) -> float:
        return self.tracked.steady_amplitude(self.sim.u) * self.params.span

    def frame(self, stamp_ns: int) -> Frame:
        """The current state as a Frame: ``z_m`` is a fresh array, ``x_m`` the run's
        shared read-only grid."""
        l = self.params.span
        env = self._envelopes()
        k = len(self.modes)
        frame = Frame(
            stamp_ns=int(stamp_ns),
            sim_time_s=self.sim_time_s,
            wind_speed=self.wind,
            x_m=self.x_m,
            z_m=self.sim.displacement() * l,
            modal_amplitude_m=float(env[self._tracked_index]) * l,
            msm_amplitude_m=self.amp.a * l,
            steady_amplitude_m=self.steady_amplitude_m(),
            regime=self.regime(),
            extra={'mode_amplitudes_m': env[:k] * l},
        )
        if self.monitor is not None:
            self._frames += 1
            from bridge_sim.sim.monitoring import PSD_EVERY  # loaded with the monitor
            frame.extra.update(self.monitor.frame_extra(with_psd=self._frames % PSD_EVERY == 1))
        return frame

    def summary(self) -> RunSummary:
        """Static facts of the run: Uc, U*, the critical and tracked modes, the grid."""
        return RunSummary(
            critical_mode=self.msm.mode.label, tracked_mode=self.tracked.mode.label,
            uc_m_per_s=self.msm.Uc, u_star_m_per_s=self.msm.U_star,
            next_uc_m_per_s=self.next_uc, n_intervals=self.config.n_intervals,
            time_step_s=self.config.time_step)


def run_profile(rt: BridgeRuntime, wind, *, steps_per_frame: int, epoch_ns: int,
                until_s: float | None = None, frames: int | None = None):
    """Frames and regime-change Events as the node builds them, without ROS or a clock.

    wind : callable, bridge time [s] since the start -> wind speed [m/s], applied before
    each frame's steps; one Frame per ``steps_per_frame`` steps, stamped ``epoch_ns`` +
    simulated time, until ``until_s`` of bridge time or ``frames`` frames. An Event
    precedes the first frame of each new regime (at the regime's severity).
    For tests, documentation and offline views that want the node's output shape.
    """
    regime = None
    k = 0
    while (frames is None or k < frames) and (until_s is None or rt.sim_time_s < until_s):
        U = rt.set_wind(wind(rt.sim_time_s))
        rt.advance_steps(steps_per_frame)
        f = rt.frame(epoch_ns + int(round(rt.sim_time_s * 1e9)))
        if f.regime != regime:
            yield Event(f.stamp_ns, f.regime.level,
                        f'regime {regime} -> {f.regime} at wind {U:.2f} m/s')
            regime = f.regime
        yield f
        k += 1
