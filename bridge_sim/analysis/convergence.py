"""validate's discretisation check: the FD model against its own dt -> 0 limit.

At a wind u the settled FD amplitude is the amplitude of the periodic orbit of the FD
map (M steps of the scheme per period). That orbit is solved exactly (the shooting
Newton of ``physics.continuation``, converged to ~1e-10, no settling noise) at the run's
step dt and at dt/2 and dt/4, on the run's grid (at most N = 128: ``check_grid``). The
measured order of convergence

    p = log2((a(dt) - a(dt/2)) / (a(dt/2) - a(dt/4)))

gives the dt -> 0 limit a0 = a(dt/4) + (a(dt/4) - a(dt/2)) / (2^p - 1), and the step's
own error a(dt)/a0 - 1, which is compared with the bound the error model states
(``physics.fd.accuracy.step_error``). Where the differences are below round-off (or
change sign, so that no order can be read), the model's order is used instead.

The check blames the step, never the MSM: it involves no MSM number at all.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.analysis.verdict import Verdict

DT_TOLERANCE = 1e-3  # the FD's own time-step error at which validate fails (0.1 %)
MAX_GRID = 128  # the check's grid at most: the orbit's dense monodromy costs N^3
ORDER_RANGE = (1.0, 8.0)  # a measured order outside this is not trusted


@dataclass
class Convergence:
    """The discretisation check at one wind."""

    u: float
    dt: float  # the orbit's step at the run's dt (T / M)
    amplitudes: tuple = ()  # a(dt), a(dt/2), a(dt/4): exact FD orbits
    order: float = math.nan  # measured
    order_used: float = math.nan  # measured, or the model's where none can be read
    limit: float = math.nan  # dt -> 0
    bound: float = math.nan  # the model's bound at dt
    model_order: int = 4
    message: str = ''  # why there is no result

    @property
    def error(self) -> float:
        """The FD's own time-step error at dt, relative (NaN without a result)."""
        return self.amplitudes[0] / self.limit - 1 if self.amplitudes else math.nan

    @property
    def verdict(self) -> Verdict:
        """OK, WARN (beyond the model's bound, within DT_TOLERANCE) or FAIL."""
        if not self.amplitudes:
            return Verdict.FAIL
        e = abs(self.error)
        if e > DT_TOLERANCE:
            return Verdict.FAIL
        return Verdict.WARN if e > self.bound else Verdict.OK

    def describe(self, U=None) -> str:
        where = f'u = {self.u:.4f}' + (f' ({U:.2f} m/s)' if U is not None else '')
        if not self.amplitudes:
            return f'{where}: {self.message}'
        how = (f'measured order {self.order:.2f}' if math.isfinite(self.order)
               else f'order {self.order_used:g} from the error model (no order readable)')
        return (f'{where}: FD step error {100 * self.error:+.4f} % at dt = {self.dt:.4g} '
                f'against its dt -> 0 limit ({how}; the model bounds it by '
                f'{100 * self.bound:.2g} %)')


def orbit_amplitude(params, crit, n_intervals: int, u: float, steps: int,
                    a_guess: float):
    """(amplitude, dt) of the FD map's periodic orbit at wind u with ``steps`` per
    period (odd, as the continuation's), from a harmonic start of a_guess."""
    from bridge_sim.physics.continuation.arclength import OrbitContinuation
    from bridge_sim.physics.continuation.shooting import harmonic_start

    T = 2 * math.pi / crit.omega
    oc = OrbitContinuation(params, n_intervals, crit.mode, crit, dt_target=T / steps)
    h = oc.hopf
    dt = 2 * math.pi / h.omega / oc.sm.steps
    X = np.concatenate([harmonic_start(oc.sm, h.shape, h.omega, a_guess, dt), [dt, u]])
    row = np.zeros(X.size)
    row[-1] = 1.0
    X, A, Phi, it = oc.correct(X, row, u)
    pt = oc.make_point(X, A, Phi, it, row)
    return pt.amplitude, pt.dt


def check(params, crit, n_intervals: int, dt: float, u: float, a_guess: float) -> Convergence:
    """The discretisation check at wind u for the run's step dt (module doc)."""
    from bridge_sim.physics.continuation.arclength import NewtonFailure, StiffStep
    from bridge_sim.physics.fd.accuracy import step_error

    T = 2 * math.pi / crit.omega
    m = max(9, 2 * int(math.ceil((T / dt - 1.0) / 2.0)) + 1)  # odd, T / m <= dt
    out = Convergence(u, T / m)
    amps = []
    try:
        for k in (1, 2, 4):
            a, step = orbit_amplitude(params, crit, n_intervals, u, k * m, a_guess)
            if k == 1:
                out.dt = step
            amps.append(a)
    except StiffStep:
        which = ('dt', 'dt/2', 'dt/4')[len(amps)]
        out.message = (f"at {which} the FD cycle takes steps on the scheme's stiff, "
                       "second-order branch ((dt/2) max|f'(v)| > 0.1: strong aerodynamic "
                       'damping): the step is too coarse for this bridge; leave --dt out '
                       'for the recommended one')
        return out
    except NewtonFailure as exc:
        out.message = f'the FD orbit was not found ({exc})'
        return out
    e = step_error(params, out.dt)
    out.bound, out.model_order = e.bound, e.order
    a1, a2, a4 = amps
    d1, d2 = a1 - a2, a2 - a4
    p = math.nan
    if d1 * d2 > 0 and abs(d2) > 1e-12 * abs(a4):
        p = math.log2(d1 / d2)
        if not ORDER_RANGE[0] <= p <= ORDER_RANGE[1]:
            p = math.nan
    out.order = p
    out.order_used = p if math.isfinite(p) else float(e.order)
    out.amplitudes = (a1, a2, a4)
    out.limit = a4 + (a4 - a2) / (2.0**out.order_used - 1.0)
    return out


def check_grid(n_intervals: int) -> int:
    """The grid of the check: the run's, at most MAX_GRID (the step's error is a
    property of the galloping mode's cycle: the x^4 term the same to 1 % from N = 32 on,
    the eps x^2 term within a factor 2 from N = 16 to 64 and converging)."""
    return min(int(n_intervals), MAX_GRID)


def check_winds(winds) -> list[float]:
    """The winds of the check: the table's first, middle and last."""
    w = [float(x) for x in winds]
    return sorted({w[0], w[len(w) // 2], w[-1]})


def error_at(checks: list[Convergence], u: float) -> float:
    """The FD's time-step error at wind u, interpolated linearly between the checked
    winds (held constant outside them); NaN without a result."""
    good = [c for c in checks if c.amplitudes]
    if not good:
        return math.nan
    us = np.array([c.u for c in good])
    es = np.array([c.error for c in good])
    order = np.argsort(us)
    return float(np.interp(u, us[order], es[order]))
