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

and d delta = (P + sigma 1 1^T)^-1 d r with the same factorisation. ``orbit_kernel``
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
from bridge_sim.physics.fd.simulation import (
    JACOBIAN_SPLIT,
    _factor,
    _jit,
    _ldl_solve,
    _stage_residual,
    aero_coefficients,
    build_system,
)

OK, DIVERGED, STIFF = 0, 1, 3


class ShootingError(PhysicsError, RuntimeError):
    """The shooting map could not be evaluated (non-finite state or stiff step)."""


TANGENT_BLOCK = 32  # tangent columns advanced together (inner loops run over them)


@_jit
def _tangent_step(tan, n, dt, c_lin, g, h, kd, ke, kf, cd, cce, cf, k_r1, c_r1, inv0, l10,
                  l20, w0, sigma, denom0, scratch):
    """One step of the tangent map on all columns of tan (4n, m), in blocks of columns.

    Row blocks of tan: dx, dv, dd1, dd2. Row-major, so a block's columns are contiguous
    and the inner loops (over the block's columns) vectorise.
    """
    m = tan.shape[1]
    hd = 0.5 * dt
    Y = scratch[0]
    DR = scratch[1]
    sy = scratch[2][0]
    sv = scratch[2][1]
    tc = scratch[2][2]
    for j0 in range(0, m, TANGENT_BLOCK):
        nb = min(TANGENT_BLOCK, m - j0)
        for b in range(nb):
            sy[b] = 0.0
            sv[b] = 0.0
        for i in range(n):
            for b in range(nb):
                yv = tan[i, j0 + b] + hd * tan[n + i, j0 + b]
                Y[i, b] = yv
                sy[b] += yv
                sv[b] += tan[n + i, j0 + b]
        for i in range(n):
            gi = c_lin + g[i]
            hi = h[i]
            if 2 <= i < n - 2:  # interior rows: no bounds checks, the inner loop vectorises
                for b in range(nb):
                    j = j0 + b
                    ky = (kd[i] * Y[i, b] + ke[i - 1] * Y[i - 1, b] + ke[i] * Y[i + 1, b]
                          + kf[i - 2] * Y[i - 2, b] + kf[i] * Y[i + 2, b])
                    cv = (cd[i] * tan[n + i, j] + cce[i - 1] * tan[n + i - 1, j]
                          + cce[i] * tan[n + i + 1, j] + cf[i - 2] * tan[n + i - 2, j]
                          + cf[i] * tan[n + i + 2, j])
                    DR[i, b] = -dt * (cv + gi * tan[n + i, j] + ky + c_r1 * sv[b]
                                      + k_r1 * sy[b] + hi * (2.0 * tan[2 * n + i, j]
                                                             - tan[3 * n + i, j]))
                continue
            for b in range(nb):
                j = j0 + b
                tv = tan[n + i, j]
                ky = kd[i] * Y[i, b]
                cv = cd[i] * tv
                if i >= 1:
                    ky += ke[i - 1] * Y[i - 1, b]
                    cv += cce[i - 1] * tan[n + i - 1, j]
                if i + 1 < n:
                    ky += ke[i] * Y[i + 1, b]
                    cv += cce[i] * tan[n + i + 1, j]
                if i >= 2:
                    ky += kf[i - 2] * Y[i - 2, b]
                    cv += cf[i - 2] * tan[n + i - 2, j]
                if i + 2 < n:
                    ky += kf[i] * Y[i + 2, b]
                    cv += cf[i] * tan[n + i + 2, j]
                DR[i, b] = -dt * (cv + gi * tv + ky + c_r1 * sv[b] + k_r1 * sy[b]
                                  + hi * (2.0 * tan[2 * n + i, j] - tan[3 * n + i, j]))
        # (L D L^T)^-1 in place, as _ldl_solve, column by column of the block
        for b in range(nb):
            DR[1, b] -= l10[1] * DR[0, b]
        for i in range(2, n):
            a1 = l10[i]
            a2 = l20[i]
            for b in range(nb):
                DR[i, b] -= a1 * DR[i - 1, b] + a2 * DR[i - 2, b]
        for b in range(nb):
            DR[n - 1, b] *= inv0[n - 1]
            DR[n - 2, b] = DR[n - 2, b] * inv0[n - 2] - l10[n - 1] * DR[n - 1, b]
            tc[b] = DR[n - 1, b] + DR[n - 2, b]
        for i in range(n - 3, -1, -1):
            di = inv0[i]
            a1 = l10[i + 1]
            a2 = l20[i + 2]
            for b in range(nb):
                zi = DR[i, b] * di - a1 * DR[i + 1, b] - a2 * DR[i + 2, b]
                DR[i, b] = zi
                tc[b] += zi
        for b in range(nb):
            tc[b] = sigma * tc[b] / denom0
        for i in range(n):
            for b in range(nb):
                di = DR[i, b] - tc[b] * w0[i]
                j = j0 + b
                tan[3 * n + i, j] = tan[2 * n + i, j]
                tan[2 * n + i, j] = di
                tan[i, j] += dt * tan[n + i, j] + hd * di
                tan[n + i, j] += di


@_jit
def orbit_kernel(z, n_steps, dt, c_lin, c3, c5, kd, ke, kf, cd, cce, cf, k_r1, c_r1, phi,
                 q, qd, tangent, work, scratch):
    """Advance z = (x, v, d1, d2) in place by ``n_steps`` steps of the galloping branch.

    z : (4n,) state, updated in place. phi : (n,) mode shape; q, qd : (n_steps,) filled
    with the modal coordinate and its rate at the start of each step. tangent : (4n, m)
    columns = tangent vectors propagated in place (m = 0 for none). work : (16, n) and
    scratch : (3, n, TANGENT_BLOCK) scratch arrays.
    Returns (steps_done, status): OK, DIVERGED (non-finite) or STIFF (a step left the
    galloping branch (dt/2) max|J| <= JACOBIAN_SPLIT, where the scheme differs).
    """
    n = phi.shape[0]
    x = z[0:n]
    v = z[n:2 * n]
    d1 = z[2 * n:3 * n]
    d2 = z[3 * n:4 * n]
    y = work[0]
    r = work[1]
    J = work[2]
    zz = work[3]
    g = work[11]
    h = work[12]
    hd = 0.5 * dt
    sigma, denom0 = _factor(n, dt, c_lin, kd, ke, kf, cd, cce, cf, k_r1, c_r1, work)
    inv0 = work[8]
    l10 = work[9]
    l20 = work[10]
    w0 = work[4]
    pn = 0.0
    for i in range(n):
        pn += phi[i] * phi[i]
    m = tangent.shape[1]
    for step in range(n_steps):
        sq = 0.0
        sqd = 0.0
        for i in range(n):
            sq += x[i] * phi[i]
            sqd += v[i] * phi[i]
        q[step] = sq / pn
        qd[step] = sqd / pn
        jmax = _stage_residual(x, v, y, r, J, n, hd, dt, c_lin, c3, c5, kd, ke, kf, cd, cce,
                               cf, c_r1, k_r1)
        if not (hd * jmax <= JACOBIAN_SPLIT):
            return step, 3
        for i in range(n):
            dp = 2.0 * d1[i] - d2[i]
            vi = v[i]
            f2 = (6.0 * c3 + 20.0 * c5 * vi * vi) * vi
            f3 = 6.0 * c3 + 60.0 * c5 * vi * vi
            r[i] -= dt * dp * (0.5 * J[i] + 0.25 * f2 * dp)
            g[i] = J[i] + 0.5 * f2 * dp + 0.25 * f3 * dp * dp
            h[i] = 0.5 * J[i] + 0.5 * f2 * dp
        coef = sigma * _ldl_solve(inv0, l10, l20, r, zz) / denom0
        if not math.isfinite(coef):
            return step, 1
        # tangent columns, before the state moves (g, h are at the step's start)
        if m > 0:
            _tangent_step(tangent, n, dt, c_lin, g, h, kd, ke, kf, cd, cce, cf, k_r1, c_r1,
                          inv0, l10, l20, w0, sigma, denom0, scratch)
        for i in range(n):
            di = zz[i] - coef * w0[i]
            d2[i] = d1[i]
            d1[i] = di
            x[i] += dt * v[i] + hd * di
            v[i] += di
            if not math.isfinite(x[i]):
                return step + 1, 1
    return n_steps, 0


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
        self._work = np.zeros((16, self.n))
        self._scratch = np.zeros((3, max(self.n, 3), TANGENT_BLOCK))
        self.q = np.zeros(self.steps)
        self.qd = np.zeros(self.steps)
        self.evaluations = 0  # M-step integrations (plain)
        self.tangent_evaluations = 0  # M-step integrations with the full tangent

    def _run(self, z, dt, u, tangent, steps=None):
        steps = self.steps if steps is None else steps
        c_lin, c3, c5 = aero_coefficients(self.sys, u)
        K, C = self.sys.K, self.sys.Cs
        out = np.array(z, dtype=float, copy=True)
        done, status = orbit_kernel(out, steps, dt, c_lin, c3, c5, K[0], K[1], K[2],
                                    C[0], C[1], C[2], self.sys.k_rank1, self.sys.c_rank1,
                                    self.phi, self.q, self.qd, tangent, self._work,
                                    self._scratch)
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
