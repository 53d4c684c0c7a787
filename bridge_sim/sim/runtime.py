"""The simulation the node runs, without ROS: FD model + MSM amplitude equation + frames.

``BridgeRuntime`` owns the finite-difference simulation and the multiple-scale amplitude
equation integrated alongside it under the same wind history, validates wind input,
advances by simulated seconds in fixed integrator steps, and builds ``Frame``s in SI
units. Wall-clock pacing lives in the node; this class never reads a clock.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from bridge_sim.errors import BridgeSimError
from bridge_sim.physics.fd import FDSimulation, IntegrationError
from bridge_sim.physics.modes import get_mode
from bridge_sim.physics.msm import (
    AmplitudeIntegrator,
    ModalMSM,
    critical_mode,
    next_critical_speed,
)
from bridge_sim.physics.params import BridgeParams
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.frame import Frame, Regime

BEYOND = Regime.BEYOND  # kept for callers of the old name


class WindRejected(BridgeSimError, ValueError):
    """A wind speed that is NaN, infinite, negative or above the maximum."""


def parse_mode(params: BridgeParams, text: str, crit: ModalMSM):
    """'critical', 'antisymmetric 2', 'symmetric 1', 'a1', 's2' -> Mode."""
    t = text.strip().lower()
    if t in ('critical', ''):
        return crit.mode
    kind, _, num = t.replace('_', ' ').partition(' ')
    if not num and len(t) >= 2 and t[0] in 'as' and t[1:].isdigit():
        kind, num = t[0], t[1:]
    if not num.strip().isdigit():
        raise BridgeSimError(
            f"initial_mode {text!r}: expected 'critical', 'antisymmetric N' or "
            "'symmetric N' (N = 1, 2, ...)"
        )
    return get_mode(params.rho2, params.Lambda2, kind, int(num))


def warm_up(params: BridgeParams, dt: float):
    """Compile (or load from numba's cache) the FD kernel before real-time pacing starts,
    so the first tick does not pay for it."""
    FDSimulation(params, 8, dt).advance(1)


class BridgeRuntime:
    """FD simulation and MSM prediction advancing together; see module docstring."""

    def __init__(self, params: BridgeParams, config: RuntimeConfig | None = None):
        config = RuntimeConfig() if config is None else config
        self.params = params
        self.config = config
        self.msm = critical_mode(params)
        self.next_uc = next_critical_speed(params)
        self.init_mode = parse_mode(params, config.initial_mode, self.msm)
        self.sim = FDSimulation(params, config.n_intervals, config.time_step * params.Omega)
        warm_up(params, self.sim.dt)
        self._phi = self.msm.mode.on_grid(config.n_intervals)[1:-1]
        self.x_m = np.linspace(0.0, params.span, config.n_intervals + 1)
        self._z = np.zeros(config.n_intervals + 1)
        self.sim_time_s = 0.0  # monotonic across resets: stamps never go back
        self._carry_s = 0.0
        self.wind = 0.0
        self.rejected = 0
        self.set_wind(config.initial_wind_speed)
        self.reset()

    # --- control --------------------------------------------------------------------------
    def reset(self):
        """Back to the initial condition (mode shape at rest, MSM at the same amplitude)."""
        a0 = self.config.initial_amplitude / self.params.span
        self.sim.set_mode(self.init_mode, a0, t=self.sim.t)
        self.amp = AmplitudeIntegrator(self.msm, self.modal_amplitude())
        self._carry_s = 0.0

    @property
    def diverged(self) -> bool:
        return self.sim.status != 0

    @property
    def error(self) -> str:
        return self.sim.message

    def check_wind(self, U) -> float:
        """The wind speed U [m/s] if valid, else WindRejected saying why."""
        try:
            U = float(U)
        except (TypeError, ValueError):
            raise WindRejected(f'wind speed {U!r} is not a number') from None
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
        return U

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

    def advance(self, seconds: float, max_steps: int | None = None) -> tuple[int, int]:
        """Advance by ``seconds`` of bridge time in whole integrator steps (the remainder
        carries over), at most ``max_steps`` of them: past that the rest is dropped and
        simulated time lags (the physics, its time step included, never changes).
        Returns (steps taken, steps wanted). Raises IntegrationError on divergence."""
        total = self._carry_s + seconds
        wanted = int(total / self.config.time_step)
        self._carry_s = total - wanted * self.config.time_step
        n = wanted
        if max_steps is not None and wanted > max_steps:
            n, self._carry_s = max_steps, 0.0
        if n > 0:
            self.advance_steps(n)
        return max(n, 0), wanted

    def advance_steps(self, n: int) -> int:
        try:
            self.sim.advance(n)
        except IntegrationError:
            self._carry_s = 0.0
            raise
        duration = n * self.sim.dt
        self.amp.advance(self.sim.u, duration)
        self.sim_time_s += n * self.config.time_step
        return n

    # --- observables (SI) -----------------------------------------------------------------
    def modal_amplitude(self) -> float:
        """FD envelope on the critical mode (span fraction)."""
        norm = self._phi @ self._phi
        q = (self.sim.x @ self._phi) / norm
        qd = (self.sim.v @ self._phi) / norm
        return math.hypot(q, qd / self.msm.omega)

    def regime(self) -> Regime:
        if self.wind > self.next_uc:
            return BEYOND
        return Regime(self.msm.regime(self.sim.u))

    def steady_amplitude_m(self) -> float:
        return self.msm.steady_amplitude(self.sim.u) * self.params.span

    def frame(self, stamp_ns: int) -> Frame:
        """The current state as a Frame (arrays are fresh copies, safe to keep)."""
        l = self.params.span
        z = self.sim.displacement() * l
        return Frame(
            stamp_ns=int(stamp_ns),
            sim_time_s=self.sim_time_s,
            wind_speed=self.wind,
            x_m=self.x_m,
            z_m=z,
            modal_amplitude_m=self.modal_amplitude() * l,
            msm_amplitude_m=self.amp.a * l,
            steady_amplitude_m=self.steady_amplitude_m(),
            regime=self.regime(),
        )

    def summary(self) -> dict:
        """Static facts for diagnostics: Uc, U*, the critical mode."""
        return {
            'critical_mode': self.msm.mode.label,
            'Uc [m/s]': self.msm.Uc,
            'U* [m/s]': self.msm.U_star,
            'next mode Uc [m/s]': self.next_uc,
            'n_intervals': self.config.n_intervals,
            'time_step [s]': self.config.time_step,
        }
