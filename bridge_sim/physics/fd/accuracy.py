"""How the FD time step's accuracy and stability follow the bridge (issues 13.2, 12.10, 30.2).

The scheme (``fd.step_reference``) is the trapezoidal rule with the aerodynamic force
f(v) = c3 v^3 + c5 v^5 averaged over each step's ends:
(f(v) + f(v + delta))/2 = f + J delta/2 + f2 delta^2/4 + f3 delta^3/12 + ...,
with J = f'(v), f2 = f''(v), f3 = f'''(v). It has two branches per step:

- explicit, where (dt/2) max|J| <= JACOBIAN_SPLIT = 0.1: the J and f2 terms use the
  increment extrapolated from the last two steps; f3 and beyond are left out;
- stiff, above it: J delta/2 is implicit (J on the matrix's diagonal) and the
  f2 delta^2/4 term is left out.

Error model of the settled limit-cycle amplitude (relative). Let x = omega dt (omega the
galloping mode's frequency) and j = (dt/2) J_c, where J_c = max|f'(v)| over the cycle's
nodal velocities (``cycle_jacobian``).

1. To first order in the damping the balance that fixes the amplitude is exact at any
   dt: the discrete energy changes by -dt v_avg f_avg per step, and the two-point
   averages scale the first harmonics of v, of the linear damping force and of f alike
   (by cos(omega dt/2)), so the balance point does not move; the linear part keeps
   |v| = omega |x| exactly (tan(theta/2) = omega dt/2). Two things move it on the
   explicit branch. (a) At second order in the damping the cancellation is not exact:
   the trapezoid's O(dt^2) error in the damped motion (its modified equation's
   h^2/12 (F'F'F + F''(F,F)) holds products of two damping terms) leaves +c2 x^2 with
   c2 = 0.04 ... 0.085 epsilon (N = 64 ... 16: the grid's higher modes, damped by the
   Kelvin-Voigt terms, take part), epsilon the damping rates over omega
   (``damping_epsilon``: 0.02 for the case study, where it hides under the next term;
   0.17 on a light deck, mass ratio 100, where it is the error at small steps: order 2
   as dt -> 0, 1.4e-5 at x = 0.03). (b) The f3 delta^3/12 left out and the
   extrapolated increment's error (~ dt^3 d3v/dt3) are odd in the phase at leading
   order and leave -c4 x^4 + cJ (j x)^2:
   c4 = 0.3 ... 1 (amplitude too small; the case study and the bridges of
   bridge_sim/config), cJ ~ 2 (too large; the light deck: +1.3e-5 at x = 0.063,
   j = 0.064), fourth order in dt, the second growing with J_c / omega.
2. On the stiff branch the f2 delta^2/4 left out is O(dt^2) per unit time: the steps
   near the cycle's velocity peaks (|J| largest) are second order and the amplitude
   comes out too large, roughly up to 0.1 j^2 (light deck: +1.5e-4 at x = 0.125,
   j = 0.13; +1.4e-3 at x = 0.176, j = 0.18; order 1.7-2.1 while steps stay stiff).
   That is what the old rule, x = 0.088 alone, gave on strongly aero-damped decks: J_c
   follows the aerodynamic coefficients over the mass (b3/u v^2, b5/u^3 v^4), not omega.

The bound, ``step_accuracy``: |error| <= 0.1 epsilon x^2 + x^4 + 2 (j x)^2 while
j <= 0.1 (no stiff step on the cycle), plus 0.1 j^2 past it (second order; a rough,
conservative estimate). The rule, ``recommended_time_step``: the largest step with
x <= 0.088 (the case study's 0.01), j <= 0.05 (half the split: the FD cycle's
velocities exceed the MSM estimate by a few per cent and carry harmonics) and the bound
<= 1e-4 (``DEFAULT_BOUND``), rounded down to two digits: the bound holds on every
bridge at the default step.
benchmarks/bench_accuracy.py prints the measured error, order and bound per bridge.

Stability: with omega the highest mode that gallops at the wind, the integration
diverged from omega dt = 0.85 on (low winds, where the quintic damping is stiff) and
never below; ``max_time_step`` refuses steps past omega dt = 0.5 (margin 1.7 to the
first divergence seen).

Which omega: the highest frequency among the modes that gallop at winds up to ``u_max``
(their uc <= u_max), and at least the critical mode's; with u_max None only the critical
mode counts (what ``validate`` integrates). For the node give u_max = max wind: a user
may start any mode, and past each uc that mode's cycle is what is integrated; pass the
initial mode in ``modes`` too: a large start in a high mode is integrated at that mode's
frequency whatever the wind (measured on the case study over one bridge hour from 0.2 m
and 3 m starts in A1, S1 and S2 at 20-78 m/s: every run finite at dt <= 0.1 s; at
0.15 s a 3 m S2 start diverges at every wind, omega_S2 dt = 1.2; at 0.227 s, the
critical-mode limit, S2 starts diverge from 20 m/s on). For the node: u_max = the
maximum wind and modes = (initial mode,) give 0.062 s for the case study.

Which J_c: the critical mode's stable cycle a+(u) of the MSM at winds from where it
exists up to ``u_max`` or, with u_max None, up to validate's highest wind
(uc + 1.2 (uc - u*), 1.3 uc for a supercritical bridge, below half-way to the next
mode's uc and 0.8 of the way to a fold, as ``analysis.validation``); the nodal velocity is
a+ omega max|phi|, and J_c the largest |f'(v)| for |v| up to it.

All time steps here are dimensionless (1/Omega units) unless the name ends in ``_s``
(seconds: dt_s = dt / Omega).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.physics.model.msm import analyse_modes

# The case study's default dt = 0.01 has omega dt = 0.0877 (error -4.5e-5 measured):
# the recommended step keeps that omega dt for every bridge.
OMEGA_DT_RECOMMENDED = 0.088
JACOBIAN_SPLIT = 0.1  # fd.simulation.JACOBIAN_SPLIT (not imported: this module stays light)
JACOBIAN_DT_RECOMMENDED = 0.05  # (dt/2) J_c of the recommended step: half the split
C2, C4, CJ, C_STIFF = 0.1, 1.0, 2.0, 0.1  # the bound's coefficients (module doc)
DEFAULT_BOUND = 1e-4  # the recommended step's bound, on every bridge
ACCURACY_WARN = 1e-3  # warn above a 0.1 % expected amplitude error
OMEGA_DT_MAX = 0.5  # refuse past this: 5 % error, and divergence seen from 0.85 on
MODE_COUNT = 4  # antisymmetric and symmetric modes considered for the highest galloping
VALIDATED_SPAN = 1.2  # validate's highest wind: uc + 1.2 (uc - u*) (analysis.validation)
CYCLE_WINDS = 24  # winds sampled for J_c


def reference_omega(params, u_max: float | None = None, count: int = MODE_COUNT,
                    modes=()) -> float:
    """Highest dimensionless omega among the modes galloping at winds <= u_max (module
    doc), and ``modes`` (e.g. the node's initial mode: a large start in a high mode is
    integrated at its own frequency even where it does not gallop); the critical mode's
    omega when u_max is None or below every uc."""
    analysed = analyse_modes(params, count)
    crit = min(analysed, key=lambda a: a.uc)
    omegas = [crit.omega] + [m.omega for m in modes]
    if u_max is not None:
        omegas += [a.omega for a in analysed if a.uc <= u_max]
    return max(omegas)


def _cycle(params, u_max: float | None):
    """(critical mode, winds where its stable cycle is integrated, up to u_max)."""
    analysed = analyse_modes(params, MODE_COUNT)
    crit = min(analysed, key=lambda a: a.uc)
    if not math.isfinite(crit.uc):
        return crit, np.zeros(0)
    lo = crit.u_star if crit.subcritical else crit.uc
    if u_max is None:  # validate's highest wind (analysis.validation.wind_range)
        u_max = (crit.uc + VALIDATED_SPAN * (crit.uc - crit.u_star) if crit.subcritical
                 else 1.3 * crit.uc)
        nxt = min((a.uc for a in analysed if a is not crit and a.uc > crit.uc),
                  default=math.inf)
        u_max = min(u_max, crit.uc + 0.5 * (nxt - crit.uc))
        if math.isfinite(crit.fold_u):
            u_max = min(u_max, crit.uc + 0.8 * (crit.fold_u - crit.uc))
    if not u_max > lo:
        return crit, np.zeros(0)
    return crit, np.linspace(lo, u_max, CYCLE_WINDS)


def cycle_jacobian(params, u_max: float | None = None) -> float:
    """J_c: the largest |f'(v)| = |3 (b3/u) v^2 + 5 (b5/u^3) v^4| over the nodal
    velocities of the critical mode's stable cycle (MSM a+, v up to a+ omega max|phi|)
    at the winds where it exists up to u_max (module doc); 0 if it exists nowhere."""
    crit, winds = _cycle(params, u_max)
    if winds.size == 0:
        return 0.0
    phi_max = float(np.max(np.abs(crit.mode.on_grid(512))))
    worst = 0.0
    for u in winds:
        a = float(crit.a_plus(float(u))) if u > 0 else math.nan
        if not (math.isfinite(a) and a > 0):
            continue
        c3, c5 = params.b3 / u, params.b5 / u**3
        s_top = (a * crit.omega * phi_max) ** 2  # v^2 at the velocity peak
        cand = [s_top]
        if c5 != 0.0 and 0.0 < -3.0 * c3 / (10.0 * c5) < s_top:  # interior extremum
            cand.append(-3.0 * c3 / (10.0 * c5))
        worst = max(worst, *(abs(3.0 * c3 * s + 5.0 * c5 * s * s) for s in cand))
    return worst


def damping_epsilon(params, u_max: float | None = None) -> float:
    """epsilon: the largest linear damping rate of the critical mode over its omega,
    structural (-d0) or aerodynamic (d1 u at the highest wind of the cycle); the MSM's
    small parameter, and the size of the scheme's second-order term (module doc)."""
    crit, winds = _cycle(params, u_max)
    top = float(winds[-1]) if winds.size else 0.0
    return max(abs(crit.d0), crit.d1 * top) / crit.omega


@dataclass(frozen=True)
class StepError:
    """The error model of one step on one bridge (module doc)."""

    omega_dt: float  # x
    jacobian_dt: float  # j = (dt/2) J_c
    second_order: float  # C2 eps x^2: the trapezoid's damping share
    bound: float  # on |relative settled-amplitude error|

    @property
    def stiff(self) -> bool:
        """The cycle takes steps on the stiff, second-order branch."""
        return self.jacobian_dt > JACOBIAN_SPLIT

    @property
    def order(self) -> int:
        """The order of convergence in dt the model expects at this step: 2 on the
        stiff branch or where the C2 eps x^2 term dominates the bound, else 4."""
        return 2 if self.stiff or 2 * self.second_order > self.bound else 4

    def describe(self) -> str:
        if self.stiff:
            branch = 'steps on the stiff branch near the velocity peaks: second order'
        else:
            branch = f'order {self.order} here'
        return (f'omega dt = {self.omega_dt:.3f}, (dt/2) J_c = {self.jacobian_dt:.3f} '
                f'({branch}): settled amplitude within +-{100 * self.bound:.2g} %')


def step_error(params, dt: float, u_max: float | None = None, modes=()) -> StepError:
    """The error model at dimensionless step dt (module doc)."""
    x = reference_omega(params, u_max, modes=modes) * float(dt)
    j = 0.5 * float(dt) * cycle_jacobian(params, u_max)
    second = C2 * damping_epsilon(params, u_max) * x * x
    bound = second + C4 * x**4 + CJ * (j * x) ** 2
    if j > JACOBIAN_SPLIT:
        bound += C_STIFF * j * j
    return StepError(x, j, second, bound)


def _nice_floor(x: float) -> float:
    """x rounded down to two significant digits (0.010034 -> 0.010)."""
    e = math.floor(math.log10(x)) - 1
    return float(f'{math.floor(x / 10.0**e + 1e-9)}e{e}')


def recommended_time_step(params, u_max: float | None = None, modes=()) -> float:
    """The largest dimensionless dt with omega dt <= 0.088, (dt/2) J_c <= 0.05 and the
    bound <= 1e-4 (module doc; the case study's 0.01), rounded down to two digits."""
    om = reference_omega(params, u_max, modes=modes)
    x = OMEGA_DT_RECOMMENDED
    jc = cycle_jacobian(params, u_max)
    if jc > 0:
        x = min(x, 2.0 * JACOBIAN_DT_RECOMMENDED * om / jc)
    # bound(x) = C2 eps x^2 + (C4 + CJ r^2) x^4 with j = r x: solved for x^2 at 1e-4
    r = 0.5 * jc / om
    qa, qb = C4 + CJ * r * r, C2 * damping_epsilon(params, u_max)
    y = 2.0 * DEFAULT_BOUND / (qb + math.sqrt(qb * qb + 4.0 * qa * DEFAULT_BOUND))
    return _nice_floor(min(x, math.sqrt(y)) / om)


def step_accuracy(params, dt: float, u_max: float | None = None, modes=()) -> float:
    """Bound on the relative settled-amplitude error at dimensionless step dt (module
    doc): x^4 + 2 (j x)^2, plus 0.1 j^2 where the cycle takes stiff steps."""
    return step_error(params, dt, u_max, modes).bound


def max_time_step(params, u_max: float | None = None, modes=()) -> float:
    """Largest dimensionless dt accepted: omega dt = 0.5 (module doc)."""
    return OMEGA_DT_MAX / reference_omega(params, u_max, modes=modes)


def check_time_step(params, dt: float, u_max: float | None = None,
                    unit: str = '', modes=()) -> str | None:
    """None if dt is fine; a warning if its expected error exceeds 0.1 %; ValueError
    (one line, with the limit and the recommended step) past ``max_time_step``.

    ``unit`` only labels the numbers in the messages ('' dimensionless, ' s' seconds:
    then dt is in seconds and converted with params.Omega).
    """
    scale = params.Omega if unit.strip() == 's' else 1.0
    d = float(dt) * scale
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f'time step must be a positive finite number, got {dt!r}')
    om = reference_omega(params, u_max, modes=modes)
    rec = recommended_time_step(params, u_max, modes) / scale
    limit = OMEGA_DT_MAX / om / scale
    if om * d > OMEGA_DT_MAX:
        raise ValueError(
            f'time step {dt:g}{unit} is too large for this bridge: omega dt = {om * d:.2f} '
            f'> {OMEGA_DT_MAX:g} (limit {limit:.3g}{unit}; the integration diverges near '
            f'omega dt = 0.85); use at most {limit:.3g}{unit}, recommended {rec:.3g}{unit}'
        )
    e = step_error(params, d, u_max, modes)
    if e.bound > ACCURACY_WARN or e.stiff:
        why = (f'(dt/2) J_c = {e.jacobian_dt:.2f} > {JACOBIAN_SPLIT:g}: the aerodynamic '
               'damping puts steps on the second-order stiff branch'
               if e.stiff else f'omega dt = {om * d:.3f}')
        return (f'time step {dt:g}{unit} is coarse for this bridge ({why}): expected '
                f'settled-amplitude error up to {100 * e.bound:.2g} %; recommended '
                f'{rec:.3g}{unit}')
    return None


def recommended_time_step_s(params, u_max_m_per_s: float | None = None, modes=()) -> float:
    """``recommended_time_step`` in seconds, u_max given in m/s."""
    u = None if u_max_m_per_s is None else params.u_from_U(u_max_m_per_s)
    return recommended_time_step(params, u, modes) / params.Omega


def max_time_step_s(params, u_max_m_per_s: float | None = None, modes=()) -> float:
    """``max_time_step`` in seconds, u_max given in m/s."""
    u = None if u_max_m_per_s is None else params.u_from_U(u_max_m_per_s)
    return max_time_step(params, u, modes) / params.Omega
