"""Periodic orbits of the FD time-stepping map by single shooting, with its exact tangent.

The map actually iterated by ``FDSimulation`` (physics/fd/simulation.py, galloping branch
(dt/2) max|f'(v)| <= JACOBIAN_SPLIT) is, per step, with state z = (x, v, d1, d2)
(displacement, velocity, the last two velocity increments; 4 (N-1) numbers):

    y = x + dt/2 v,  dp = 2 d1 - d2  (this step's increment, extrapolated)
    r = -dt (K y + Cs v + c_lin v + f(v)) - dt (J(v) dp / 2 + f''(v) dp^2 / 4)
    delta = (P + sigma 1 1^T)^-1 r    (P pentadiagonal, LDL^T once; Sherman-Morrison)
    x' = x + dt v + dt/2 delta,  v' = v + delta,  d1' = delta,  d2' = d1

The step depends on the previous two increments, so they are part of the state and the
monodromy matrix is that of the 4 (N-1)-dimensional map (the one FDSimulation iterates),
not of the ODE. Its linearisation is exact and cheap: delta depends on (x, v, d1, d2)
through r only, and r is linear in x and d-independent except through the node-wise
terms, so

    d r = -dt (K (dx + dt/2 dv) + Cs dv + c_lin dv + g . dv + h . (2 dd1 - dd2))
    g = J + f'' dp / 2 + f''' dp^2 / 4,   h = J / 2 + f'' dp / 2

and d delta = (P + sigma 1 1^T)^-1 d r with the same factorisation. ``scheme.advance``
propagates all 4 (N-1) tangent columns alongside the state (O(N^2) per step, no
allocation), giving the dense monodromy exactly (to round-off) of the map iterated.

Period: a period is never an integer number of a given dt, so the number of steps per
period M is fixed per branch and dt = T/M is an unknown: the periodic orbit is a fixed
point of the M-step map F_dt^M. M is the odd integer nearest to T / dt_target
(``steps_for``), so dt stays within 1/M (1.4 % at M = 71) of the target along the
branch; the amplitude error of the scheme is fourth order in dt (0.004 % at
dt = 0.01), so this changes amplitudes by ~1e-6 relative, and the benchmark also
compares with validate's runs at the orbit's own dt (``same N and dt`` exactly).

Why odd: the trapezoidal rule is A-stable but not L-stable, and maps the stiff,
overdamped high-wavenumber modes of the FD grid (lambda -> -infinity) to one-step
multipliers just inside -1 (Cayley transform). Over an even M their multipliers pile up
just below +1 (27 of them within 1e-3 of 1 at N = 512, M = 72), next to the trivial
multiplier; over an odd M they sit near -1, inside the circle, and the trivial
multiplier stays isolated.

Derivatives in the two parameters (dt, u) are central finite differences of the M-step
map (4 extra plain integrations); the state block is the exact tangent.

Amplitudes of an orbit (span fraction), from the modal coordinate q = x.phi/phi.phi
sampled at the M steps of one period (exact periodic samples):

- ``first_harmonic`` (the branch's ``amplitude``): (2/M) |sum_k q_k exp(-2 pi i k / M)|,
  the first-harmonic amplitude of q over one exact period. This is the quantity the
  node publishes and validate settles (physics/envelope.LockInEnvelope: a least-squares
  fit of harmonics 1, 3, 5 over a sliding window of 2 pi / omega, omega the mode's
  linear frequency, with linear-in-time terms absorbing the small mismatch between
  omega and the cycle's frequency); on an exact period the DFT gives it without any
  window or mismatch, and the lock-in estimate agrees with it to second order in the
  mismatch (measured by the benchmark: ~1e-6 relative);
- ``envelope``: the period mean of sqrt(q^2 + (q'/omega)^2), the older instantaneous
  envelope: for q = A cos(w t) + third harmonic it ripples and differs from A by the
  frequency mismatch (w/omega)^2 - 1 over 4 and by the harmonics' share (-1e-4 on the
  case study's a+).
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.fd.scheme import (
    DIVERGED,
    JACOBIAN_SPLIT,
    OK,
    TANGENT_BLOCK,
    Orbit,
    advance,
    coefficients,
    factors,
    operators,
    step_work,
    tangent_run,
)
from bridge_sim.physics.fd.simulation import aero_coefficients, build_system


class ShootingError(PhysicsError, RuntimeError):
    """The shooting map could not be evaluated (non-finite state or stiff step)."""


def step_tangent_reference(sys, z, dt: float, u: float):
    """One step of the galloping branch and its exact Jacobian, plainly in numpy.

    z : (4n,) state (x, v, d1, d2). Returns (z_new (4n,), A (4n, 4n)) with
    A = d z_new / d z. Dense: for tests at small N.
    """
    n = sys.n
    x, v, d1, d2 = (z[k * n:(k + 1) * n] for k in range(4))
    K, C = sys.dense('K'), sys.dense('Cs')
    c_lin, c3, c5 = aero_coefficients(sys, u)
    J = 3 * c3 * v**2 + 5 * c5 * v**4
    f2 = 6 * c3 * v + 20 * c5 * v**3
    f3 = 6 * c3 + 60 * c5 * v**2
    dp = 2 * d1 - d2
    if 0.5 * dt * np.max(np.abs(J)) > JACOBIAN_SPLIT:
        raise ShootingError('the step is on the stiff branch of the scheme')
    S = np.eye(n) + 0.5 * dt * (C + c_lin * np.eye(n)) + 0.25 * dt * dt * K
    r = -dt * (K @ (x + 0.5 * dt * v) + C @ v + c_lin * v + c3 * v**3 + c5 * v**5)
    r = r - dt * (0.5 * J * dp + 0.25 * f2 * dp * dp)
    delta = np.linalg.solve(S, r)
    g = J + 0.5 * f2 * dp + 0.25 * f3 * dp * dp
    h = 0.5 * J + 0.5 * f2 * dp
    dr = np.zeros((n, 4 * n))
    dr[:, :n] = -dt * K
    dr[:, n:2 * n] = -dt * (0.5 * dt * K + C + np.diag(c_lin + g))
    dr[:, 2 * n:3 * n] = -dt * np.diag(2 * h)
    dr[:, 3 * n:] = dt * np.diag(h)
    dd = np.linalg.solve(S, dr)
    A = np.zeros((4 * n, 4 * n))
    eye = np.eye(n)
    A[:n] = 0.5 * dt * dd
    A[:n, :n] += eye
    A[:n, n:2 * n] += dt * eye
    A[n:2 * n] = dd
    A[n:2 * n, n:2 * n] += eye
    A[2 * n:3 * n] = dd
    A[3 * n:, 2 * n:3 * n] = eye
    z_new = np.concatenate([x + dt * v + 0.5 * dt * delta, v + delta, delta, d1])
    return z_new, A


class ShootingMap:
    """The M-step map of the FD scheme at wind u and step dt, for one mode's amplitude.

    params : BridgeParams; n_intervals : N; mode : Mode (amplitudes and phase condition
    are taken on its projection); steps : M, steps per period.
    """

    def __init__(self, params, n_intervals: int, mode, steps: int):
        if steps < 8:
            raise ValueError(f'steps per period must be >= 8, got {steps}')
        self.params = params
        self.sys = build_system(params, n_intervals)
        self.mode = mode
        self.steps = int(steps)
        self.n = self.sys.n
        self.dim = 4 * self.n
        self.phi = np.ascontiguousarray(mode.on_grid(n_intervals)[1:-1])
        self.phi_norm = float(self.phi @ self.phi)
        self._ops = operators(self.sys)
        self._p0 = factors(self.n)
        self._wk = step_work(self.n)
        self._no_input = np.zeros((0, self.n))
        self._no_record = np.zeros((2, 0, self.n))
        self._scratch = np.zeros((3, max(self.n, 3), TANGENT_BLOCK))
        self.q = np.zeros(self.steps)
        self.qd = np.zeros(self.steps)
        self.evaluations = 0  # M-step integrations (plain)
        self.tangent_evaluations = 0  # M-step integrations with the full tangent
        self.tangent_products = 0  # M-step integrations with one tangent column (Phi w)

    def _run(self, z, dt, u, tangent, steps=None, record=None):
        steps = self.steps if steps is None else steps
        c_lin, c3, c5 = aero_coefficients(self.sys, u)
        out = np.array(z, dtype=float, copy=True)
        n = self.n
        co = coefficients(self._ops, dt, c_lin, c3, c5, self._p0)
        orbit = Orbit(self.phi, self.q, self.qd, tangent, self._scratch,
                      self._no_record if record is None else record)
        done, status = advance(out[:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:], steps,
                               self._ops, co, self._p0, self._wk, self._no_input,
                               self._no_input, False, math.inf, orbit)
        if status != OK:
            stiff = status != DIVERGED
            what = 'non-finite state' if not stiff else (
                "a step on the stiff branch of the scheme ((dt/2) max|f'(v)| > "
                f"{JACOBIAN_SPLIT:g}: the aerodynamic damping f'(v) = 3 c3 v^2 + 5 c5 v^4 "
                "at the orbit's velocities is too stiff for this time step)")
            err = ShootingError(f'{what} at step {done} of {self.steps} '
                                f'(u = {u:.6g}, dt = {dt:.6g})')
            err.stiff = stiff  # a smaller dt (more steps per period) removes it
            raise err
        return out

    def advance(self, z, dt: float, u: float):
        """F^M(z): the state after M steps (a copy). Also fills ``self.q``, ``self.qd``."""
        self.evaluations += 1
        return self._run(z, dt, u, np.zeros((self.dim, 0)))

    def advance_steps(self, z, dt: float, u: float, steps: int):
        """The state after ``steps`` <= M steps (a copy)."""
        return self._run(z, dt, u, np.zeros((self.dim, 0)), min(int(steps), self.steps))

    def advance_tangent(self, z, dt: float, u: float):
        """(F^M(z), monodromy dF^M/dz (4n, 4n)), the exact tangent of the map iterated."""
        self.tangent_evaluations += 1
        tan = np.eye(self.dim)  # column j: the image of e_j
        out = self._run(z, dt, u, tan)
        return out, tan

    def linearisation(self, z, dt: float, u: float):
        """The tangent map of F^M at (z, dt, u), recorded once, as a function tan -> Phi tan
        (in place, tan (4n, m)): the products of ``advance_tangent`` bit for bit, at the
        cost of the tangent steps alone (Newton-Krylov's products, krylov.py)."""
        gh = np.zeros((2, self.steps, self.n))
        self._run(z, dt, u, np.zeros((self.dim, 0)), record=gh)
        c_lin, c3, c5 = aero_coefficients(self.sys, u)
        p0 = factors(self.n)
        co = coefficients(self._ops, dt, c_lin, c3, c5, p0)  # its own: _run reuses _p0
        ops, scratch = self._ops, self._scratch

        def apply(tan):
            self.tangent_products += 1
            tangent_run(ops, p0, co, gh, tan, scratch)
            return tan

        return apply

    def modal(self, z):
        """(q, q') of a state on the mode (span fraction, its rate)."""
        n = self.n
        return (float(z[:n] @ self.phi) / self.phi_norm,
                float(z[n:2 * n] @ self.phi) / self.phi_norm)

    def amplitudes(self):
        """(first harmonic, envelope mean) of the last advance's q samples (module doc)."""
        q, qd = self.q, self.qd
        env = np.sqrt(q * q + (qd / self.mode.omega) ** 2)
        k = np.arange(self.steps)
        h1 = 2.0 / self.steps * abs(np.sum(q * np.exp(-2j * np.pi * k / self.steps)))
        return float(h1), float(env.mean())


def steps_for(period: float, dt_target: float) -> int:
    """Steps per period M for a target step: the odd integer nearest T / dt_target (>= 9)."""
    return max(9, 2 * int(math.floor(period / dt_target / 2.0)) + 1)


def harmonic_start(sm: ShootingMap, shape, omega: float, amplitude: float, dt: float):
    """A state on q = amplitude cos(omega t) at t = 0 in ``shape`` (complex, (n,)).

    The increments d1, d2 are those of the harmonic motion over the two previous steps,
    so that the start is already close to the map's own periodic state.
    """
    shape = np.asarray(shape, dtype=complex)
    q0 = (shape.real @ sm.phi) / sm.phi_norm
    shape = shape * (amplitude / q0) if q0 != 0 else shape

    def vel(t):
        return (1j * omega * shape * np.exp(1j * omega * t)).real

    x = shape.real
    v = vel(0.0)
    d1 = v - vel(-dt)
    d2 = vel(-dt) - vel(-2 * dt)
    return np.concatenate([x, v, d1, d2])
