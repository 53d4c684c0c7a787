"""Multiple-scale (MSM) bifurcation analysis of one mode (Di Nino & Luongo 2020, Sec. 4).

For a mode (omega, phi) the amplitude a of v ~ a phi(s) cos(omega t + theta) obeys the
real normal form of a Hopf bifurcation (eq. 27), in dimensionless time and span units:

    da/dt = (d0 + u d1) a + d3/(4u) a^3 + d5/(16 u^3) a^5

    d0 = -[ce I2 + rho2 eta_b I(phi phi'''') + Lambda2 eta_c I(phi)^2 - eta_c I(phi phi'')]
         / (2 I2)
    d1 = -b1/2,  d3 = -(3/2) b3 omega^2 I4/I2,  d5 = -5 b5 omega^4 I6/I2

(I_k = int phi^k over (-1/2, 1/2)). d3 and d5 follow from averaging the cubic and
quintic aerodynamic damping over one cycle: <sin^4> = 3/8 and <sin^6> = 5/16; the test
suite checks the whole normal form against the finite-difference model.

At u = 0 there is no wind and hence no aerodynamic force: the rate is d0 a. The same holds
below the calm floor ``params.CALM_WIND`` (see there why): every float wind is handled.

Kinds of bifurcation at uc (``ModalMSM.kind``), from the signs of d3 and d5 (A = a^2
solves (d5/(16u^3)) A^2 + (d3/(4u)) A + (d0 + d1 u) = 0; a cycle is stable where that
quadratic decreases through its root):

- 'subcritical' (d3 > 0 > d5, the 2:1 rectangle of the case study): hard loss of
  stability at uc, a turning point u* < uc, hysteresis between u* and uc;
- 'supercritical' (d3 < 0, d5 <= 0; or d3 = 0 > d5): soft, the cycle grows from zero
  past uc; no u*;
- 'supercritical with fold' (d3 < 0 < d5): soft onset, but an unstable outer cycle
  bounds every basin (rest below uc, the cycle above it) and meets the stable cycle at a
  fold u_fold > uc (when d3^2 < 4 d5 d1): past it no cycle is left and the motion grows
  without bound within this model;
- 'unbounded' (d3 >= 0 and d5 >= 0): no stable cycle past uc ('unbounded growth');
  below uc rest is stable only inside the unstable cycle (``basin``).

Single-mode validity (issue 13.7). ``next_critical_speed`` (the second-lowest Uc) is a
heuristic for where one-mode theory stops: past it a second mode's rest state is
unstable too. Its known error: the FD model shows the symmetric-1 cycle of the case
study already two-mode (S1 + S2) at u = 1.08, below uc(S2) = 1.109, because a large S1
cycle changes the effective damping of S2 before S2's own rest state loses stability;
the antisymmetric-1 cycle still matches the MSM at u = 1.2, above uc(S1) = 1.05. The
right criterion is the stability (Floquet multipliers) of the cycle itself, computed by
the shooting/continuation code; until that is wired in, treat the heuristic as accurate
to a few percent in u either way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.physics.model.modes import Mode, natural_modes
from bridge_sim.physics.model.params import BridgeParams, aerodynamic_wind

# Quasi-steady aerodynamics needs vortex shedding well above the structural frequency
# (Sec. 6.1: "ns >> n0"). The paper calls its ns/n0 = 1.02/0.33 = 3.1 at Uc valid; with
# n0 from omega~ Omega (0.350 Hz, not its 0.33) the same case gives 2.93. We flag ratios
# below 2.5 as outside the theory's validity (equivalently a reduced velocity
# U / (n0 b) below 2.5 / St = 42 for St = 0.06).
QUASI_STEADY_MIN_RATIO = 2.5

REGIMES = ('stable', 'bistable', 'galloping', 'unbounded growth')

KINDS = ('subcritical', 'supercritical', 'supercritical with fold', 'unbounded')


@dataclass(frozen=True)
class LimitCycle:
    amplitude: float  # dimensionless (span fraction)
    stable: bool


class ModalMSM:
    """Closed-form bifurcation analysis of ``mode`` for the bridge ``params``."""

    def __init__(self, params: BridgeParams, mode: Mode):
        self.params = params
        self.mode = mode
        p, I = params, mode.integrals
        self.d0 = -(
            p.ce_nd * I['phi2']
            + p.rho2 * p.eta_b_nd * I['phi_d4']
            + p.Lambda2 * p.eta_c_nd * I['phi'] ** 2
            - p.eta_c_nd * I['phi_d2']
        ) / (2.0 * I['phi2'])
        self.d1 = -p.b1 / 2.0
        self.d3 = -1.5 * p.b3 * mode.omega**2 * I['phi4'] / I['phi2']
        self.d5 = -5.0 * p.b5 * mode.omega**4 * I['phi6'] / I['phi2']

    # --- linear stability -----------------------------------------------------------------
    @property
    def omega(self) -> float:
        return self.mode.omega

    @property
    def omega_dim(self) -> float:
        """Circular frequency [rad/s]."""
        return self.mode.omega * self.params.Omega

    @property
    def frequency_hz(self) -> float:
        return self.omega_dim / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """Structural modal damping ratio xi = -d0/omega (eq. 25)."""
        return -self.d0 / self.mode.omega

    @property
    def uc(self) -> float:
        """Critical (galloping) wind uc = -d0/d1; inf if the section cannot gallop."""
        return -self.d0 / self.d1 if self.d1 > 0 else math.inf

    @property
    def Uc(self) -> float:
        """Critical wind speed [m/s]."""
        return self.params.U_from_u(self.uc)

    @property
    def subcritical(self) -> bool:
        """Hard loss of stability (d3 > 0, d5 < 0): a turning point u* < uc exists."""
        return self.d3 > 0 and self.d5 < 0 and math.isfinite(self.uc)

    @property
    def kind(self) -> str:
        """One of KINDS (module docstring): how the cycle is born at uc and whether it
        saturates (a mode that cannot gallop, uc = inf, still has a kind: check uc first)."""
        if self.d3 > 0 and self.d5 < 0:
            return 'subcritical'
        if (self.d3 < 0 and self.d5 <= 0) or (self.d3 == 0 and self.d5 < 0):
            return 'supercritical'
        if self.d3 < 0 < self.d5:
            return 'supercritical with fold'
        return 'unbounded'

    def _fold(self) -> float:
        """Root of Delta(u) = 0: u (d3^2 - 4 d5 d1) = 4 d5 d0 (NaN if none > 0)."""
        den = self.d3**2 - 4 * self.d5 * self.d1
        if den == 0:
            return math.nan
        u = 4 * self.d5 * self.d0 / den
        return u if u > 0 else math.nan

    @property
    def u_star(self) -> float:
        """Turning point u* < uc (Delta(u*) = 0) where the two cycles are born, for a
        subcritical bifurcation; NaN when there is none (every other kind)."""
        if not self.subcritical:
            return math.nan
        return self._fold()

    @property
    def U_star(self) -> float:
        """u* in m/s (NaN when there is no turning point)."""
        return self.params.U_from_u(self.u_star)

    @property
    def fold_u(self) -> float:
        """Fold u_fold > uc where the stable cycle meets the unstable outer one and ends
        ('supercritical with fold', d3 < 0 < d5 and d3^2 < 4 d5 d1); NaN otherwise."""
        if self.kind != 'supercritical with fold' or not math.isfinite(self.uc):
            return math.nan
        u = self._fold()
        return u if u > self.uc else math.nan

    @property
    def fold_U(self) -> float:
        return self.params.U_from_u(self.fold_u)

    def basin(self, u: float) -> float:
        """Amplitude of the unstable cycle bounding the basin of the stable state at u
        (rest, or the stable cycle): a start above it runs away (d5 > 0) or, for a
        subcritical bridge in the bistable range, goes to a+ instead of rest. inf when
        every start reaches the stable state."""
        unstable = [c.amplitude for c in self.cycles(u) if not c.stable]
        if self.d5 > 0 or (self.d5 == 0 and self.d3 > 0):
            return max(unstable) if unstable else (math.inf if u < self.uc else 0.0)
        return min(unstable) if unstable else math.inf

    # --- the amplitude equation -------------------------------------------------------------
    def rate(self, a, u):
        """da/dt at amplitude a and wind u (dimensionless; vectorised over a). numpy
        arithmetic: an absurd a or u gives inf, never OverflowError."""
        u = aerodynamic_wind(u)
        a = np.asarray(a, dtype=float)
        if u == 0:
            return self.d0 * a
        with np.errstate(over='ignore', invalid='ignore'):
            return (self.d0 + u * self.d1) * a + self.d3 / (4 * u) * a**3 + self.d5 / (
                16 * u * u * u) * a**5

    def rate_slope(self, a, u):
        """d(da/dt)/da: negative means a cycle of amplitude a is stable."""
        u = aerodynamic_wind(u)
        a = np.asarray(a, dtype=float)
        if u == 0:
            return self.d0 + 0.0 * a
        with np.errstate(over='ignore', invalid='ignore'):
            return (self.d0 + u * self.d1 + 3 * self.d3 / (4 * u) * a**2
                    + 5 * self.d5 / (16 * u * u * u) * a**4)

    def cycles(self, u: float) -> list[LimitCycle]:
        """The limit cycles (a > 0) at wind u, largest first, with their stability. The
        last wind's answer is kept: a live run asks for the same wind every frame."""
        last = getattr(self, '_last_cycles', None)
        if last is not None and last[0] == u:
            return list(last[1])
        out = self._cycles(u)
        self._last_cycles = (u, tuple(out))
        return out

    def _cycles(self, u: float) -> list[LimitCycle]:
        u = aerodynamic_wind(u) if u == u else 0.0
        if not u > 0:
            return []
        # (d5/(16u^3)) A^2 + (d3/(4u)) A + (d0 + d1 u) = 0, A = a^2
        qa, qb, qc = self.d5 / (16 * u * u * u), self.d3 / (4 * u), self.d0 + self.d1 * u
        roots = []
        if qa == 0:
            if qb != 0:
                roots = [-qc / qb]
        else:
            disc = qb * qb - 4 * qa * qc
            if disc >= 0:
                sq = math.sqrt(disc)
                # numerically stable pair of roots
                q = -0.5 * (qb + math.copysign(sq, qb))
                roots = [q / qa] + ([qc / q] if q != 0 else [])
        out = []
        for A in roots:
            if A > 0 and math.isfinite(A):
                a = math.sqrt(A)
                # d(da/dt)/da as rate_slope, in floats (numpy costs 10 us a scalar here)
                # (products, not **: an absurd wind gives inf, never OverflowError)
                slope = (self.d0 + u * self.d1 + 3 * self.d3 / (4 * u) * A
                         + 5 * self.d5 / (16 * u * u * u) * (A * A))
                out.append(LimitCycle(a, bool(slope < 0)))
        return sorted(out, key=lambda c: -c.amplitude)

    def branches(self, u):
        """(a_plus, a_minus) at each u: the upper and lower cycle amplitudes, NaN if absent.

        With d5 < 0, a_plus is the upper, stable cycle and a_minus the lower, unstable one.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float))
        ap = np.full(u.shape, np.nan)
        am = np.full(u.shape, np.nan)
        for i, ui in enumerate(u):
            cyc = self.cycles(float(ui))
            if len(cyc) >= 1:
                ap[i] = cyc[0].amplitude
            if len(cyc) >= 2:
                am[i] = cyc[1].amplitude
        return ap, am

    def a_plus(self, u: float) -> float:
        """Upper-branch amplitude at u (NaN if no cycle)."""
        return float(self.branches(u)[0][0])

    def steady_amplitude(self, u: float) -> float:
        """Amplitude of the stable limit cycle at u, 0 where only rest is stable."""
        for c in self.cycles(u):
            if c.stable:
                return c.amplitude
        return 0.0

    def regime(self, u: float) -> str:
        """'stable' (rest is stable; for d5 > 0 only inside ``basin(u)``), 'bistable'
        (rest and a+ both stable), 'galloping' (rest unstable, a stable cycle) or
        'unbounded growth' (rest unstable and no stable cycle: past the fold, or d3, d5 >=
        0; the model's motion grows until the FD runaway limit)."""
        if u >= self.uc:
            if any(c.stable for c in self.cycles(u)):
                return 'galloping'
            return 'unbounded growth'
        if any(c.stable for c in self.cycles(u)):
            return 'bistable'
        return 'stable'

    def summary(self, u: float) -> dict:
        """What /diagnostics and the bifurcation diagram need at wind u, SI where it has
        a unit (NaN when a quantity does not exist for this kind):

        kind, regime, Uc [m/s], U_star [m/s] (turning point, subcritical only), U_fold
        [m/s] (d3 < 0 < d5), stable_amplitude_m (the stable cycle at u, 0 at rest),
        basin_m (the unstable cycle bounding the stable state's basin; inf if none).
        """
        l = self.params.span
        return {
            'kind': self.kind,
            'regime': self.regime(u),
            'Uc [m/s]': self.Uc,
            'U_star [m/s]': self.U_star,
            'U_fold [m/s]': self.fold_U,
            'stable_amplitude_m': self.steady_amplitude(u) * l,
            'basin_m': self.basin(u) * l,
        }

    # --- quasi-steady validity (Sec. 6.1) ---------------------------------------------------
    def quasi_steady(self, U: float) -> dict:
        """Vortex-shedding frequency St U / b against the structural frequency."""
        n0 = self.frequency_hz
        ns = self.params.strouhal * U / self.params.width
        ratio = ns / n0
        return {
            'structural_frequency_hz': n0,
            'shedding_frequency_hz': ns,
            'ratio': ratio,
            'valid': bool(ratio >= QUASI_STEADY_MIN_RATIO),
        }


class AmplitudeIntegrator:
    """Integrates da/dt = f(a, u) under a piecewise-constant wind, alongside the FD model.

    RK4 with the step limited to 0.5/|slope| (accurate to ~1e-5 relative against a
    tight solve_ivp run, see the tests); where the quintic term makes the equation
    extremely stiff (wind near zero) linearly implicit Euler sub-steps, stable at any step.
    """

    H_MIN = 2e-3  # below this RK4 step the implicit fallback takes over

    def __init__(self, msm: ModalMSM, a0: float, h_max: float = 0.05):
        if not (math.isfinite(a0) and a0 >= 0):
            raise ValueError(f'initial amplitude a0 must be finite and >= 0, got {a0!r}')
        self.msm = msm
        self.a = float(a0)
        self.t = 0.0
        self.h_max = h_max
        self._coefficients = None  # (u, (c1, c3, c5)) of the last advance

    def _polynomial(self, u: float) -> tuple[float, float, float]:
        """(c1, c3, c5) of da/dt = a (c1 + a^2 (c3 + a^2 c5)) at wind u."""
        m = self.msm
        u = aerodynamic_wind(u)
        if u == 0:
            return m.d0, 0.0, 0.0
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            return (float(np.float64(m.d0) + np.float64(u) * m.d1),
                    float(np.float64(m.d3) / (4 * np.float64(u))),
                    float(np.float64(m.d5) / (16 * np.float64(u) ** 3)))

    def advance(self, u: float, duration: float) -> float:
        """Advance by ``duration`` (dimensionless time) at wind u; returns the new a."""
        # the wind is constant over the call: the polynomial's coefficients once (numpy, so
        # an absurd u gives inf, never OverflowError), then plain float arithmetic, which
        # runs ~20x faster than numpy scalars and overflows to inf the same way
        # (kept for the last wind: a live run advances at the same wind tick after tick)
        if self._coefficients is not None and self._coefficients[0] == u:
            c1, c3, c5 = self._coefficients[1]
        else:
            c1, c3, c5 = self._polynomial(u)
            self._coefficients = (u, (c1, c3, c5))

        def f(a):
            a2 = a * a
            return a * (c1 + a2 * (c3 + a2 * c5))

        def slope_of(a):
            a2 = a * a
            return c1 + a2 * (3 * c3 + a2 * 5 * c5)

        remaining = float(duration)
        a = self.a
        while remaining > 1e-15:
            slope = abs(slope_of(a))
            h_rk4 = 0.5 / slope if slope > 0 else math.inf  # well inside RK4's region
            if h_rk4 >= self.H_MIN:
                h = min(self.h_max, remaining, h_rk4)
                k1 = f(a)
                k2 = f(a + 0.5 * h * k1)
                k3 = f(a + 0.5 * h * k2)
                k4 = f(a + h * k3)
                a = a + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            else:
                # extremely stiff (wind near zero, strong quintic damping): linearly
                # implicit Euler, stable at any step, until the slope is moderate again
                h = min(self.h_max, remaining)
                J = slope_of(a)
                a = a + h * f(a) / (1.0 - h * min(J, 0.0))
            a = max(a, 0.0) if a == a else math.inf  # NaN (inf - inf) -> runaway
            remaining -= h
        self.a = a
        self.t += duration
        return a


def analyse_modes(params: BridgeParams, count: int = 4) -> list[ModalMSM]:
    """MSM analysis of the first ``count`` antisymmetric and symmetric modes."""
    return [ModalMSM(params, m) for m in natural_modes(params.rho2, params.Lambda2, count)]


def critical_mode(params: BridgeParams, count: int = 4) -> ModalMSM:
    """The mode with the lowest critical wind speed (the one that gallops first)."""
    return min(analyse_modes(params, count), key=lambda a: a.uc)


def next_critical_speed(params: BridgeParams, count: int = 4) -> float:
    """Uc of the second mode to gallop [m/s]: past it, one-mode theory stops applying."""
    ucs = sorted(a.Uc for a in analyse_modes(params, count))
    return ucs[1] if len(ucs) > 1 else math.inf
