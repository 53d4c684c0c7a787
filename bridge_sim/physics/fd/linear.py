"""Linearisation of the FD model about rest: its own Hopf points.

At rest (v = 0) the aerodynamic Jacobian and its derivatives vanish, so the FD step is
exactly the trapezoidal rule of the linear system x'' + (Cs + c(u) I) x' + K x = 0,
c(u) = ce + b1 u; the trapezoidal rule maps the imaginary axis onto the unit circle
(Cayley transform), so the map's eigenvalues cross the unit circle exactly where the
semi-discrete system's cross the imaginary axis, for every dt. The Hopf point of a mode
is therefore the solution (phi, omega, u) of

    Q(i omega, u) phi = (-omega^2 I + i omega (Cs + c(u) I) + K) phi = 0,  e^H phi = 1

(phi complex (N-1,), omega and u real), solved by Newton from the MSM's (mode shape,
omega, uc): a dense (2n+2) real system per iteration, O(n^3), 3-5 iterations to the
round-off floor (1e-12 at N = 128, larger at finer grids: K grows like N^4). The
crossing speed d Re(lambda)/du = -Re(phi^T (lambda b1) phi / phi^T (2 lambda + Cs + c I)
phi) (Q is complex symmetric, so phi^T is the left eigenvector) is returned too: the
eigenvalue crosses transversally when it is nonzero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.fd.simulation import build_system

FLOOR = 1e-8  # accepted update once it stops shrinking (round-off floor)


class HopfError(PhysicsError, RuntimeError):
    """No Hopf point of the FD model near the MSM's prediction."""


@dataclass(frozen=True)
class FDHopf:
    u: float  # dimensionless wind
    omega: float  # dimensionless circular frequency at the crossing
    shape: np.ndarray  # complex (N-1,) eigenvector, normalised e^H phi = 1
    crossing_speed: float  # d Re(lambda) / du at the crossing (> 0: loses stability)
    iterations: int


def fd_hopf(params, n_intervals: int, mode, u_guess: float, tol: float = 1e-10,
            max_iter: int = 30) -> FDHopf:
    """The Hopf point of the FD model's ``mode`` branch (module doc)."""
    sys = build_system(params, n_intervals)
    n = sys.n
    K, C = sys.dense('K'), sys.dense('Cs')
    eye = np.eye(n)
    e = mode.on_grid(n_intervals)[1:-1].astype(complex)
    e /= e @ e.conj()
    phi = mode.on_grid(n_intervals)[1:-1].astype(complex)
    phi /= e.conj() @ phi
    om, u = float(mode.omega), float(u_guess)
    b1, ce = sys.b1, sys.ce
    if not (math.isfinite(u) and u > 0):
        raise HopfError(f'the {mode.label} mode cannot gallop (b1 = {b1:g}): no Hopf point')
    prev = math.inf
    for it in range(1, max_iter + 1):
        c = ce + b1 * u
        Q = -om * om * eye + 1j * om * (C + c * eye) + K
        res = np.concatenate([Q @ phi, [e.conj() @ phi - 1.0]])
        dom = (-2.0 * om * eye + 1j * (C + c * eye)) @ phi
        du = 1j * om * b1 * phi
        # complex unknown phi, real unknowns om, u: split into real and imaginary parts
        A = np.zeros((2 * n + 2, 2 * n + 2))
        top = np.zeros((n + 1, n), dtype=complex)
        top[:n] = Q
        top[n] = e.conj()
        A[:, :n] = np.concatenate([top.real, top.imag])
        A[:, n:2 * n] = np.concatenate([-top.imag, top.real])
        col_om = np.concatenate([dom, [0.0]])
        col_u = np.concatenate([du, [0.0]])
        A[:, 2 * n] = np.concatenate([col_om.real, col_om.imag])
        A[:, 2 * n + 1] = np.concatenate([col_u.real, col_u.imag])
        rhs = -np.concatenate([res.real, res.imag])
        try:
            step = np.linalg.solve(A, rhs)
        except np.linalg.LinAlgError as exc:
            raise HopfError(f'singular Hopf system at u = {u:.6g}: {exc}') from None
        phi = phi + step[:n] + 1j * step[n:2 * n]
        om += step[2 * n]
        u += step[2 * n + 1]
        if not (math.isfinite(u) and math.isfinite(om)):
            break
        err = max(abs(step[2 * n + 1]) / max(1.0, abs(u)), abs(step[2 * n]) / om)
        # converged, or at the round-off floor (K ~ N^4: the update stops shrinking)
        if err <= tol or (err <= FLOOR and err > 0.3 * prev):
            lam = 1j * om
            c = ce + b1 * u
            num = phi @ (lam * b1 * phi)
            den = phi @ ((2 * lam * eye + C + c * eye) @ phi)
            speed = float(-(num / den).real)
            if not (u > 0):
                break
            return FDHopf(u=u, omega=om, shape=phi, crossing_speed=speed, iterations=it)
        prev = err
    raise HopfError(
        f'no Hopf point of the FD model near the {mode.label} mode (started from the MSM '
        f'uc = {u_guess:.6g}, omega = {mode.omega:.6g}); Newton did not converge')


def rest_eigenvalues(params, n_intervals: int, u: float):
    """Eigenvalues of the linearised FD ODE at rest and wind u (dense, small N)."""
    sys = build_system(params, n_intervals)
    n = sys.n
    K, C = sys.dense('K'), sys.dense('Cs')
    c = sys.ce + sys.b1 * u
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -(C + c * np.eye(n))]])
    return np.linalg.eigvals(A)
