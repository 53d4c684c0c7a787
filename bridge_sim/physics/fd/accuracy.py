"""How the FD time step's accuracy and stability follow the bridge (issues 13.2, 12.10).

The scheme (``fd.step_reference``) averages the aerodynamic force over each step with an
explicit, extrapolated correction. Its settled limit-cycle amplitude is too small by a
relative error that depends on omega dt alone, omega the (dimensionless) frequency of
the galloping mode; measured on the case study and the four test bridges of
``bridge_sim/config`` (benchmarks/bench_integrator.py prints the table):

    omega dt        0.05     0.1      0.2      0.3      0.4      0.5      0.7
    error (worst) -5.7e-6  -9.6e-5  -1.5e-3  -7.5e-3  -2.2e-2  -4.8e-2  -0.14
    (omega dt)^4   6.3e-6   1.0e-4   1.6e-3   8.1e-3   2.6e-2   6.3e-2   0.24

so ``step_accuracy`` states the bound |error| <= (omega dt)^4 (the measured ratio
error / (omega dt)^4 is 0.3 ... 0.96). Stability: with omega the highest mode that gallops
at the wind, the integration diverged from omega dt = 0.85 on (low winds, where the
quintic damping is stiff) and never below; ``max_time_step`` refuses steps past
omega dt = 0.5 (a 5 % amplitude error, margin 1.7 to the first divergence seen).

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

All time steps here are dimensionless (1/Omega units) unless the name ends in ``_s``
(seconds: dt_s = dt / Omega).
"""
from __future__ import annotations

import math

from bridge_sim.physics.model.msm import analyse_modes

# The case study's default dt = 0.01 has omega dt = 0.0877 (error -4.5e-5 measured):
# the recommended step keeps that omega dt for every bridge.
OMEGA_DT_RECOMMENDED = 0.088
ACCURACY_WARN = 1e-3  # warn above a 0.1 % expected amplitude error (omega dt > 0.178)
OMEGA_DT_MAX = 0.5  # refuse past this: 5 % error, and divergence seen from 0.85 on
MODE_COUNT = 4  # antisymmetric and symmetric modes considered for the highest galloping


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


def _nice_floor(x: float) -> float:
    """x rounded down to two significant digits (0.010034 -> 0.010)."""
    e = math.floor(math.log10(x)) - 1
    return float(f'{math.floor(x / 10.0**e + 1e-9)}e{e}')


def recommended_time_step(params, u_max: float | None = None, modes=()) -> float:
    """Dimensionless dt with omega dt <= 0.088 (expected amplitude error <= 6e-5; the case
    study's 0.01), rounded down to two significant digits."""
    return _nice_floor(OMEGA_DT_RECOMMENDED / reference_omega(params, u_max, modes=modes))


def step_accuracy(params, dt: float, u_max: float | None = None, modes=()) -> float:
    """Bound on the relative settled-amplitude error at dimensionless step dt: (omega dt)^4
    (the FD amplitude is too small by at most this; module doc)."""
    return (reference_omega(params, u_max, modes=modes) * float(dt)) ** 4


def max_time_step(params, u_max: float | None = None, modes=()) -> float:
    """Largest dimensionless dt accepted: omega dt = 0.5 (module doc)."""
    return OMEGA_DT_MAX / reference_omega(params, u_max, modes=modes)


def max_stable_time_step(params, u_max: float | None = None, modes=()) -> float:
    """Alias of ``max_time_step``: the refusal limit, which also keeps a margin of 1.7 to
    the smallest omega dt at which the integration was seen to diverge (0.85)."""
    return max_time_step(params, u_max, modes)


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
    rec = _nice_floor(OMEGA_DT_RECOMMENDED / om) / scale
    limit = OMEGA_DT_MAX / om / scale
    err = (om * d) ** 4
    if om * d > OMEGA_DT_MAX:
        raise ValueError(
            f'time step {dt:g}{unit} is too large for this bridge: omega dt = {om * d:.2f} '
            f'> {OMEGA_DT_MAX:g} (limit {limit:.3g}{unit}; the integration diverges near '
            f'omega dt = 0.85); use at most {limit:.3g}{unit}, recommended {rec:.3g}{unit}'
        )
    if err > ACCURACY_WARN:
        return (f'time step {dt:g}{unit} is coarse for this bridge (omega dt = {om * d:.3f}): '
                f'expected settled-amplitude error up to -{100 * err:.2g} %; recommended '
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
