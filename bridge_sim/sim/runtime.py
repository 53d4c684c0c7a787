"""The simulation the node runs, without ROS: FD model + MSM amplitude equation + frames.

``BridgeRuntime`` composes small collaborators, one job each: the time-step policy
(``sim.timestep``), the wind input (``sim.wind_input``), the modal sampling and its
envelopes (``sim.sampling``), the regime rule (``sim.regime``) and the frame assembly
(``sim.assembly``). It owns the finite-difference simulation and the multiple-scale
amplitude equation integrated alongside it under the same wind history, and advances
them by simulated seconds in fixed integrator steps. Wall-clock pacing lives in
``sim.pacer``, the tick loop in ``sim.loop``; this class never reads a clock, and none
of its getters changes its state.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from bridge_sim.errors import SimError
from bridge_sim.physics.fd.simulation import FDSimulation, IntegrationError
from bridge_sim.physics.model.envelope import ModalProjector
from bridge_sim.physics.model.modes import ModeError, get_mode, parse_mode_name
from bridge_sim.physics.model.msm import (
    AmplitudeIntegrator,
    ModalMSM,
    critical_mode,
    next_critical_speed,
)
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.sim.assembly import FrameAssembler
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.frame import Event, Frame, Regime
from bridge_sim.sim.regime import BRANCH_SOURCE, NEXT_MODE_SOURCE, limit_from_branch, regime_at
from bridge_sim.sim.sampling import ModalSampler
from bridge_sim.sim.timestep import TimeStep, resolve_time_step
from bridge_sim.sim.wind_input import CALM_WIND_M_PER_S, WindInput, WindRejected

__all__ = ['CALM_WIND_M_PER_S', 'Advanced', 'BridgeRuntime', 'RunSummary',
           'WindRejected', 'parse_mode', 'run_profile']

#: the modes whose amplitudes the runtime reports (deck/mode_amplitudes), in order
REPORTED_MODES = (('antisymmetric', 1), ('symmetric', 1), ('antisymmetric', 2),
                  ('symmetric', 2))
#: their labels (deck/mode_amplitudes' layout, bridge/description's mode_labels)
MODE_LABELS = tuple(f'{k[0].upper()}{i}' for k, i in REPORTED_MODES)
#: highest mode index accepted for initial_mode (and never above N/4: resolvable)
MAX_MODE_INDEX = 20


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


def parse_mode(params: BridgeParams, text: str, crit: ModalMSM, n_intervals: int = 128):
    """The mode an initial_mode names (``physics.model.modes.parse_mode_name``, the one
    grammar): 'critical' -> the critical mode; its index 1..N/4 (and at most 20)."""
    try:
        name = parse_mode_name(text)
    except ModeError:
        raise SimError(
            f"initial_mode {text!r}: expected 'critical', 'antisymmetric N' or "
            "'symmetric N' (N = 1, 2, ...)"
        ) from None
    if name is None:
        return crit.mode
    kind, num = name
    top = max(1, min(MAX_MODE_INDEX, n_intervals // 4))
    if not 1 <= num <= top:
        raise SimError(
            f'initial_mode {text!r}: the mode index must be 1..{top} (at most N/4 = '
            f'{n_intervals // 4} for N = {n_intervals} intervals, and at most {MAX_MODE_INDEX})'
        )
    return get_mode(params.rho2, params.Lambda2, kind, num)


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
        self.msm = critical_mode(params)
        self.next_uc = next_critical_speed(params)
        # past this wind [m/s] the one-mode prediction is not trusted (regime BEYOND): by
        # default the next mode's Uc, a heuristic; use_branch() puts the FD cycle's own
        # Floquet stability in its place
        self.single_mode_limit = self.next_uc
        self.single_mode_source = NEXT_MODE_SOURCE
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
        self._galloping, self._amp_m = False, 0.0
        self._regime_key: tuple | None = None  # (u, wind, limit) of _regime
        self._regime = None
        self._out = Advanced()  # what the advance under way produces
        self.set_monitoring(monitoring)
        # modal coordinates of the reported modes (and the tracked one, if another)
        self.modes = [get_mode(params.rho2, params.Lambda2, k, i) for k, i in REPORTED_MODES]
        self.mode_labels = MODE_LABELS
        labels = [m.label for m in self.modes]
        shapes = list(self.modes)
        if self.tracked.mode.label not in labels:
            shapes.append(self.tracked.mode)
            labels.append(self.tracked.mode.label)
        self._tracked_index = labels.index(self.tracked.mode.label)
        self.projector = ModalProjector(shapes, n)
        self.sampler = ModalSampler(self.projector, self.sim.dt, self.tracked.mode.omega)
        self.frames = FrameAssembler(params.span, n, len(self.modes), self._tracked_index)
        self.x_m = self.frames.x_m
        self.sim_time_s = 0.0  # monotonic across resets: stamps never go back
        self.steps_done = 0  # integrator steps since the start (the profile's clock)
        self.wind_profile = None  # follow_wind's profile, or None (winds from set_wind)
        self._wind_every = 0
        self._carry_s = 0.0
        self.winds = WindInput(config.max_wind_speed)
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
        self.sampler.reset()
        self.sampler.sample(self.sim.x)
        self.sampler.fold()
        self.amp = AmplitudeIntegrator(self.tracked, self.modal_amplitude())

    @property
    def diverged(self) -> bool:
        return self.sim.status != 0

    @property
    def error(self) -> str:
        return self.sim.message

    @property
    def wind(self) -> float:
        """The wind applied [m/s] (the last valid one received)."""
        return self.winds.value

    @property
    def rejected(self) -> int:
        """How many wind speeds were rejected."""
        return self.winds.rejected

    def set_wind(self, U) -> float:
        """Validate and apply a wind speed [m/s]; the last valid wind is kept on error."""
        U = self.winds.set(U)
        self.sim.set_wind(self.params.u_from_U(U))
        return U

    def set_max_wind_speed(self, value: float):
        self.config = dataclasses.replace(self.config, max_wind_speed=float(value))
        self.winds.max_wind_speed = self.config.max_wind_speed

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

    def follow_wind(self, profile, every_s: float = 1.0) -> None:
        """Take the wind from ``profile`` (bridge time [s] since the start -> m/s) on
        bridge time: at every ``every_s`` of it, on a whole step (k x every_s, from
        t = 0), however the advances are cut. So a run is the same whatever the wall
        clock did (a step of the profile lands on the same integrator step in every run,
        where a wind topic lands where the tick that received it was). None: stop."""
        if profile is None:
            self.wind_profile = None
            return
        self._wind_every = max(1, int(round(float(every_s) / self.config.time_step)))
        self.wind_profile = profile

    def advance_steps(self, n: int) -> Advanced:
        """Advance n integrator steps, the modal coordinates sampled as they go
        (``sim.sampling``); with ``follow_wind``, the wind is set from the profile at each
        of its update steps on the way. Returns ``Advanced``."""
        if self.wind_profile is None:
            return self._advance_steps(n)
        out = Advanced(steps=n, wanted=n)
        left = n
        while left > 0:
            phase = self.steps_done % self._wind_every
            if phase == 0:
                U = self.winds.check(self.wind_profile(self.steps_done * self.time_step))
                if U != self.wind:
                    self.set_wind(U)
            k = min(left, self._wind_every - phase)
            part = self._advance_steps(k)
            out.samples += part.samples
            out.alarms += part.alarms
            left -= k
        self._out = out
        return out

    def _advance_steps(self, n: int) -> Advanced:
        self._out = out = Advanced(steps=n, wanted=n)
        if self.monitor is not None:  # the alarm's view of the state, once per advance
            self._galloping = self.regime() == Regime.GALLOPING
            self._amp_m = self.modal_amplitude() * self.params.span
        try:
            self.sampler.run(n, self._advance_fd, lambda: self.sim.x)
        except IntegrationError:
            self._carry_s = 0.0
            raise
        duration = n * self.sim.dt
        self.amp.advance(self.sim.u, duration)
        self.sim_time_s += n * self.config.time_step
        self.steps_done += n
        return out

    # --- observables (SI); none changes state ---------------------------------------------
    def _envelopes(self) -> np.ndarray:
        return self.sampler.envelopes(self.sim.x, self.sim.v)

    def modal_amplitude(self) -> float:
        """FD amplitude of the tracked mode (span fraction)."""
        return float(self._envelopes()[self._tracked_index])

    def mode_amplitudes_m(self) -> np.ndarray:
        """Amplitudes of A1, S1, A2, S2 [m], shape (4,)."""
        return self._envelopes()[:len(self.modes)] * self.params.span

    def dominant_mode(self) -> str:
        """Label of the reported mode with the largest modal energy (or 'none' at rest)."""
        env = self._envelopes()
        k = len(self.modes)
        energy = self.projector.energies(np.append(env[:k], [0.0] * (len(env) - k)))[:k]
        if not np.any(energy > 0):
            return 'none'
        return self.mode_labels[int(np.argmax(energy))]

    def use_branch(self, U, stable) -> str:
        """Base the single-mode limit on the FD limit cycles of ``bridge-sim continue``
        (winds ``U`` [m/s] in branch order and their stability; ``sim.regime.
        limit_from_branch``). Returns a sentence saying what was found.
        SimError if the branch is not of this bridge's tracked mode."""
        limit, how = limit_from_branch(U, stable, self.tracked.Uc, self.tracked.mode.label)
        self.single_mode_limit = limit
        self.single_mode_source = BRANCH_SOURCE
        return how

    def regime(self) -> Regime:
        # the regime is a function of the wind alone: kept for the last one (every tick
        # of a live run asks it at the same wind)
        key = (self.sim.u, self.wind, self.single_mode_limit)
        if key != self._regime_key:
            self._regime = regime_at(self.msm, *key)
            self._regime_key = key
        return self._regime

    def steady_amplitude_m(self) -> float:
        return self.tracked.steady_amplitude(self.sim.u) * self.params.span

    def frame(self, stamp_ns: int) -> Frame:
        """The current state as a Frame (``sim.assembly``): ``z_m`` is a fresh array,
        ``x_m`` the run's shared read-only grid."""
        return self.frames.build(
            stamp_ns, sim_time_s=self.sim_time_s, wind=self.wind,
            z=self.sim.displacement(), envelopes=self._envelopes(), msm_amplitude=self.amp.a,
            steady_amplitude_m=self.steady_amplitude_m(), regime=self.regime(),
            monitor=self.monitor)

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
