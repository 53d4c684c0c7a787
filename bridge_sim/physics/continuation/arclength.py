"""Pseudo-arclength continuation of the FD model's periodic orbits in the wind u.

Problem (physics/continuation/shooting.py): unknowns X = (z, dt, u), z = (x, v, d1, d2) the 4 (N-1)
state of the map FDSimulation iterates, dt = T/M with the step count M per period
fixed along the branch; equations

    F_dt^M(z; u) - z = 0                    (4 (N-1) rows: periodicity of the M-step map)
    q'(z) = v . phi / phi . phi = 0         (phase: the orbit starts where q is extremal)
    c . (X - X_pred) = 0                    (pseudo-arclength in the (u, q) plane)

Two methods for the Newton steps and the multipliers (``method``; 'auto': dense up to
N = AUTO_DENSE_MAX_N, krylov above):

- 'dense': Newton on the dense monodromy built from the step's exact linearisation. At
  N = 128 the full tangent pass (508 columns through 71 steps, blocked so the inner
  loops vectorise) costs 0.06 s of CPU, a dense eigvals 0.05 s, a solve of 510
  unknowns 0.01 s; at N = 512 0.9 s, 1.8 s and 0.3 s per orbit. The exact Jacobian is
  evaluated once per continuation point: the corrector starts with chord iterations on
  the previous point's Jacobian (each one plain M-step integration and a
  back-substitution), then builds the exact monodromy at the converged orbit (needed
  there for the multipliers and the next tangent) and takes one exact Newton step.
  Where the chord stalls (near the Hopf point, at the fold), plain Newton takes over.
- 'krylov' (krylov.py): the monodromy is never formed; Newton-Krylov (GMRES on the
  bordered system, products Phi w from one tangent column each) and the multipliers
  from an Arnoldi factorisation (the converged Ritz values). GMRES converges in a few
  tens of products although the stiff, overdamped grid modes keep hundreds of
  multipliers near the unit circle (64 of 508 above 0.5 in modulus at N = 128, 354
  above 0.98 at N = 512): with M odd they sit just inside -1, so Phi - I has them near
  -2, away from 0 (krylov.py's docstring).

Continuation: the branch starts at the FD Hopf point (physics/fd/linear.py) with a
small orbit (amplitude ``a_start``; wind from the normal form), is continued with the
tangent (bordered null vector) as predictor and the pseudo-arclength hyperplane in the
scaled plane (u/u_ref, q/a_ref) as corrector constraint (so the fold of cycles is passed:
there u turns back while q keeps growing). Step control: ds grows x1.4 after <= 2
Newton iterations and shrinks on failures (x0.5, down to ds_min), or when the tangent
turns by more than ~37 degrees.

Detection between consecutive points, then localisation by secant on the test function
along the predictor's arclength (each evaluation is one corrected orbit):

- fold of cycles: the u-component of the tangent changes sign;
- a real nontrivial multiplier crossing +1 without a fold: branch point;
- a real multiplier crossing -1: period doubling;
- a complex pair leaving the unit circle: Neimark-Sacker (torus), where the one-mode
  cycle goes two-mode.

The trivial multiplier is the one closest to 1 (if two lie within 1e-3 of 1, e.g. at a
fold, the one whose eigenvector is along the orbit's one-step increment); its distance
to 1 is reported at each point (the map has no exact time-shift symmetry, but its
period-M orbits lie on an invariant circle to round-off).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from bridge_sim.physics.continuation.branch import Branch, OrbitPoint, SpecialPoint
from bridge_sim.physics.continuation.krylov import (
    GMRES_RTOL,
    NEWTON_RTOL,
    KrylovFailure,
    MatrixFreeJacobian,
    matrix_free_system,
    trivial_index,
)
from bridge_sim.physics.continuation.shooting import (
    ShootingError,
    ShootingMap,
    harmonic_start,
    steps_for,
)
from bridge_sim.physics.fd.linear import fd_hopf

NEWTON_TOL = 1e-10  # scaled Newton update at convergence
FLOOR_TOL = 1e-7  # accepted when the update stops shrinking below this (round-off floor)
CHORD_TOL = 1e-9  # chord iterations stop here; one exact Newton step follows
MAX_NEWTON = 8
MAX_CHORD = 20
FD_REL = 1e-6  # relative step of the central differences in dt and u
MIN_COS = 0.8  # smallest accepted cosine between successive tangents
TRIVIAL_NEAR = 1e-3


class NewtonFailure(Exception):
    pass


class StiffStep(NewtonFailure):
    """The orbit's steps reach the scheme's stiffness bound: more steps per period help."""


METHODS = ('auto', 'dense', 'krylov')
AUTO_DENSE_MAX_N = 128  # 'auto': the dense monodromy up to this N, matrix-free above
REFINE = 1.5  # steps per period x this at each refinement
MAX_REFINEMENTS = 6  # 1.5^6 = 11x the starting steps per period


def _failure(exc):
    return (StiffStep if getattr(exc, 'stiff', False) else NewtonFailure)(str(exc))


class OrbitContinuation:
    """Periodic orbits of ``mode`` for the bridge ``params`` at N = ``n_intervals``.

    dt_target : the time step the steps-per-period count is chosen from (validate's dt).
    method : 'dense' (the monodromy whole, its eigenvalues all: chord and Newton),
    'krylov' (never formed: Newton-Krylov and Arnoldi, physics/continuation/krylov.py)
    or 'auto' (dense up to N = AUTO_DENSE_MAX_N, krylov above).
    """

    def __init__(self, params, n_intervals: int, mode, msm, dt_target: float = 0.01,
                 u_hopf_guess: float | None = None, method: str = 'auto'):
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if method == 'auto':
            method = 'dense' if n_intervals <= AUTO_DENSE_MAX_N else 'krylov'
        self.method = method
        self.params = params
        self.mode = mode
        self.msm = msm
        self.hopf = fd_hopf(params, n_intervals, mode, msm.uc if u_hopf_guess is None
                            else u_hopf_guess)
        T = 2 * math.pi / self.hopf.omega
        self.sm = ShootingMap(params, n_intervals, mode, steps_for(T, dt_target))
        self.n = self.sm.n
        self.u_ref = self.hopf.u
        a = msm.a_plus(msm.uc * 1.0001) if msm.subcritical else msm.a_plus(1.2 * msm.uc)
        self.a_ref = a if math.isfinite(a) and a > 0 else 0.01
        self._evaluations = (0, 0, 0)  # (plain, tangent, product) integrations of maps
        # replaced by refine
        self.newton_iterations = 0  # exact Jacobian evaluations (one tangent pass each)
        self.chord_iterations = 0  # plain M-step integrations with a reused Jacobian
        self.corrections = 0
        self._last = (None, None)  # (point, its Jacobian) for the next chord start
        self.last_chord = None  # chord iterations of the last correction (None: Newton)
        self._phase_row = np.zeros(4 * self.n + 2)
        self._phase_row[self.n:2 * self.n] = self.sm.phi / self.sm.phi_norm
        self._q_row = np.zeros(4 * self.n + 2)
        self._q_row[:self.n] = self.sm.phi / self.sm.phi_norm

    # --- the shooting problem -------------------------------------------------------------
    def _system(self, X):
        """(residual (4n+1,), Jacobian (4n+1, 4n+2), monodromy) at X = (z, dt, u)."""
        m = 4 * self.n
        z, dt, u = X[:m], X[m], X[m + 1]
        if not (dt > 0 and u > 0):
            raise NewtonFailure(f'dt = {dt:.3g}, u = {u:.3g} left the physical range')
        sm = self.sm
        try:
            zM, Phi = sm.advance_tangent(z, dt, u)
            hdt, hu = FD_REL * dt, FD_REL * u
            gdt = (sm.advance(z, dt + hdt, u) - sm.advance(z, dt - hdt, u)) / (2 * hdt)
            gu = (sm.advance(z, dt, u + hu) - sm.advance(z, dt, u - hu)) / (2 * hu)
        except ShootingError as exc:
            raise _failure(exc) from None
        res = np.empty(m + 1)
        res[:m] = zM - z
        res[m] = self._phase_row @ X
        A = np.empty((m + 1, m + 2))
        A[:m, :m] = Phi
        A[np.arange(m), np.arange(m)] -= 1.0
        A[:m, m] = gdt
        A[:m, m + 1] = gu
        A[m] = self._phase_row
        return res, A, Phi

    def _scale(self, X):
        m = 4 * self.n
        zs = max(float(np.max(np.abs(X[:m]))), 1e-3 * self.a_ref)
        s = np.full(m + 2, zs)
        s[m], s[m + 1] = X[m], X[m + 1]
        return s

    def _residual(self, X):
        m = 4 * self.n
        z, dt, u = X[:m], X[m], X[m + 1]
        if not (dt > 0 and u > 0):
            raise NewtonFailure(f'dt = {dt:.3g}, u = {u:.3g} left the physical range')
        try:
            zM = self.sm.advance(z, dt, u)
        except ShootingError as exc:
            raise _failure(exc) from None
        return np.concatenate([zM - z, [self._phase_row @ X]])

    def _update(self, X, dX):
        if not np.all(np.isfinite(dX)):
            raise NewtonFailure('non-finite Newton update')
        X = X + dX
        return X, float(np.max(np.abs(dX) / self._scale(X)))

    def correct(self, X, c_row, c_rhs, A0=None):
        """Solve the shooting system bordered by c_row . X = c_rhs, from X.

        With A0 (the previous point's Jacobian) chord iterations come first: each costs
        one plain M-step integration and a solve with one LU of [A0; c_row]; the exact
        Jacobian is then built once at the converged orbit (it is needed there anyway
        for the multipliers and the tangent) and one exact Newton step finishes. Without
        A0, or if the chord stalls, plain Newton on the exact Jacobian. Returns
        (X, A, Phi, exact Jacobian evaluations) with A, Phi at (or 1e-10 from) X.
        """
        X0 = np.array(X, dtype=float)
        self.last_chord = None
        if self.method == 'krylov':
            return self._newton_krylov(X0, c_row, c_rhs)
        if A0 is not None:
            try:
                return self._chord(X0, c_row, c_rhs, A0)
            except NewtonFailure:
                pass
        return self._newton(X0, c_row, c_rhs)

    def _chord(self, X, c_row, c_rhs, A0):
        lu = lu_factor(np.vstack([A0, c_row]))
        prev = math.inf
        for it in range(1, MAX_CHORD + 1):
            res = self._residual(X)
            X, err = self._update(X, lu_solve(lu, -np.concatenate([res, [c_row @ X - c_rhs]])))
            self.chord_iterations += 1
            if err <= CHORD_TOL:
                break
            if it > 2 and err > 0.7 * prev:
                if err <= FLOOR_TOL:
                    break  # the round-off floor (fine grids): the exact step polishes it
                raise NewtonFailure(f'chord iterations stalled (scaled update {err:.2g})')
            prev = err
        else:
            raise NewtonFailure('chord iterations did not converge')
        res, A, Phi = self._system(X)
        full = np.vstack([A, c_row])
        X, err = self._update(X, np.linalg.solve(full, -np.concatenate(
            [res, [c_row @ X - c_rhs]])))
        self.newton_iterations += 1
        self.corrections += 1
        self.last_chord = it
        return X, A, Phi, 1

    def _newton(self, X, c_row, c_rhs):
        prev = math.inf
        for it in range(1, MAX_NEWTON + 1):
            res, A, Phi = self._system(X)
            full = np.vstack([A, c_row])
            rhs = -np.concatenate([res, [c_row @ X - c_rhs]])
            try:
                dX = np.linalg.solve(full, rhs)
            except np.linalg.LinAlgError:
                raise NewtonFailure('singular Newton system') from None
            X, err = self._update(X, dX)
            self.newton_iterations += 1
            # converged, or at the round-off floor (the update stopped shrinking)
            if err <= NEWTON_TOL or (err <= FLOOR_TOL and err > 0.3 * prev):
                self.corrections += 1
                return X, A, Phi, it
            if err > 0.5 and it > 2:
                raise NewtonFailure(f'Newton diverging (scaled update {err:.2g})')
            prev = err
        raise NewtonFailure(f'no convergence in {MAX_NEWTON} Newton iterations '
                            f'(scaled update {err:.2g})')

    def _matrix_free(self, X):
        """(residual (4n+1,), the MatrixFreeJacobian at X)."""
        m = 4 * self.n
        if not (X[m] > 0 and X[m + 1] > 0):
            raise NewtonFailure(f'dt = {X[m]:.3g}, u = {X[m + 1]:.3g} left the physical range')
        try:
            return matrix_free_system(self.sm, X, self._phase_row, FD_REL)
        except ShootingError as exc:
            raise _failure(exc) from None

    def _newton_krylov(self, X, c_row, c_rhs):
        """Newton on the bordered system, each step by GMRES (krylov.py); the same
        convergence rules as ``_newton``. Returns (X, Jacobian, None, iterations)."""
        prev = math.inf
        rtol = NEWTON_RTOL
        for it in range(1, MAX_NEWTON + 1):
            res, jac = self._matrix_free(X)
            try:
                dX = jac.solve(c_row, -np.concatenate([res, [c_row @ X - c_rhs]]),
                               self._scale(X), rtol)
            except KrylovFailure as exc:
                raise NewtonFailure(str(exc)) from None
            except ShootingError as exc:
                raise _failure(exc) from None
            X, err = self._update(X, dX)
            self.newton_iterations += 1
            if err <= NEWTON_TOL or (err <= FLOOR_TOL and err > 0.3 * prev):
                self.corrections += 1
                return X, jac, None, it
            if err > 0.5 and it > 2:
                raise NewtonFailure(f'Newton diverging (scaled update {err:.2g})')
            prev = err
            # inexact Newton: the next solve as accurate as the convergence needs
            rtol = min(NEWTON_RTOL, max(GMRES_RTOL, 1e-2 * err))
        raise NewtonFailure(f'no convergence in {MAX_NEWTON} Newton iterations '
                            f'(scaled update {err:.2g})')

    # --- tangent, multipliers, points -----------------------------------------------------
    def weights(self):
        return 1.0 / self.u_ref**2, 1.0 / self.a_ref**2

    def arclength_row(self, tau):
        wu, wq = self.weights()
        m = 4 * self.n
        c = wq * (self._q_row @ tau) * self._q_row
        c[m + 1] = wu * tau[m + 1]
        return c

    def tangent(self, A, c_prev):
        """Null vector of A (4n+1, 4n+2; dense or a MatrixFreeJacobian), normalised in the
        (u, q) norm, c_prev . t > 0."""
        if isinstance(A, MatrixFreeJacobian):
            try:
                t = A.null_vector(c_prev, self._scale(A.X))
            except KrylovFailure as exc:
                raise NewtonFailure(str(exc)) from None
        else:
            full = np.vstack([A, c_prev])
            rhs = np.zeros(full.shape[0])
            rhs[-1] = 1.0
            t = np.linalg.solve(full, rhs)
        wu, wq = self.weights()
        norm = math.sqrt(wu * t[-1] ** 2 + wq * (self._q_row @ t) ** 2)
        return t / norm

    def _trivial(self, Phi, mults, X):
        d = np.abs(mults - 1.0)
        order = np.argsort(d)
        if len(order) > 1 and d[order[1]] < TRIVIAL_NEAR:
            w, V = np.linalg.eig(Phi)
            m = 4 * self.n
            z = X[:m]
            flow = self.sm.advance_steps(z, X[m], X[m + 1], 1) - z
            cand = [i for i in range(len(w)) if abs(w[i] - 1.0) < TRIVIAL_NEAR]
            cos = [abs(np.vdot(V[:, i], flow)) / np.linalg.norm(flow) for i in cand]
            return int(cand[int(np.argmax(cos))]), w
        return int(order[0]), mults

    def make_point(self, X, A, Phi, iterations, c_prev):
        m = 4 * self.n
        z, dt, u = X[:m], float(X[m]), float(X[m + 1])
        self.sm.advance(z, dt, u)  # fills q samples at the converged orbit
        h1, env = self.sm.amplitudes()
        if isinstance(A, MatrixFreeJacobian):
            mults, vecs = A.ritz()
            if mults.size == 0:
                raise NewtonFailure('no Floquet multiplier converged in the Arnoldi '
                                    'factorisation')
            flow = self.sm.advance_steps(z, dt, u, 1) - z
            ti = trivial_index(mults, vecs, flow, TRIVIAL_NEAR)
        else:
            mults = np.linalg.eigvals(Phi)
            ti, mults = self._trivial(Phi, mults, X)
        tau = self.tangent(A, c_prev)
        pt = OrbitPoint(u=u, dt=dt, steps=self.sm.steps, amplitude=h1, amplitude_envelope=env,
                          q0=float(self._q_row @ X), multipliers=mults, trivial_index=ti,
                          newton_iterations=iterations, X=X, tangent=tau)
        self._last = (pt, A)
        return pt

    def first_point(self, a_start: float):
        """The small orbit of amplitude ``a_start`` (q at the section) near the Hopf point."""
        h, msm = self.hopf, self.msm
        omega = h.omega
        dt = 2 * math.pi / omega / self.sm.steps
        # wind from the normal form with the FD Hopf point: d1 (u - u_H) + d3/(4u) a^2 = 0
        u = h.u - msm.d3 * a_start**2 / (4 * h.u * msm.d1)
        z = harmonic_start(self.sm, h.shape, omega, a_start, dt)
        X = np.concatenate([z, [dt, u]])
        X, A, Phi, it = self.correct(X, self._q_row, a_start)
        return self.make_point(X, A, Phi, it, self._q_row)

    def orbit_at(self, u: float, start: OrbitPoint) -> OrbitPoint:
        """The orbit at the fixed wind u, by Newton from the branch point ``start``."""
        X = np.array(start.X, dtype=float)
        X[-1] = u
        row = np.zeros(X.size)
        row[-1] = 1.0
        X, A, Phi, it = self.correct(X, row, u)
        return self.make_point(X, A, Phi, it, row)

    def refine(self, P: OrbitPoint) -> OrbitPoint:
        """P again with REFINE x the steps per period (dt / REFINE), corrected at P's wind:
        the way past the scheme's stiffness bound (a smaller dt keeps (dt/2) max|f'(v)|
        below it). The increments d1, d2 of the state scale with dt."""
        old = self.sm.steps
        new = steps_for(P.period, P.period / (old * REFINE))
        done = (self.sm.evaluations, self.sm.tangent_evaluations, self.sm.tangent_products)
        self._evaluations = tuple(a + b for a, b in zip(self._evaluations, done))
        self.sm = ShootingMap(self.params, self.sm.sys.n_intervals, self.mode, new)
        n, m = self.n, 4 * self.n
        X = np.array(P.X, dtype=float)
        X[2 * n:4 * n] *= old / new
        X[m] = P.period / new
        row = np.zeros(X.size)
        row[-1] = 1.0
        self._last = (None, None)  # the old map's Jacobian is no chord for the new one
        X, A, Phi, it = self.correct(X, row, X[-1])
        return self.make_point(X, A, Phi, it, self.arclength_row(P.tangent))

    @property
    def tangent_evaluations(self) -> int:
        return self._evaluations[1] + self.sm.tangent_evaluations

    @property
    def tangent_products(self) -> int:
        return self._evaluations[2] + self.sm.tangent_products

    def step(self, P: OrbitPoint, ds: float):
        """Predict along P's tangent by ds and correct; returns the new point."""
        c = self.arclength_row(P.tangent)
        Xp = P.X + ds * P.tangent
        A0 = self._last[1] if self._last[0] is P else None
        X, A, Phi, it = self.correct(Xp, c, c @ Xp, A0)
        return self.make_point(X, A, Phi, it, c)


def _tangent_cos(oc, a: OrbitPoint, b: OrbitPoint) -> float:
    return float(oc.arclength_row(a.tangent) @ b.tangent)


def _crossing(a: OrbitPoint, b: OrbitPoint):
    """(kind, multiplier) if a nontrivial multiplier crossed the unit circle from a to b."""
    if a.n_unstable == b.n_unstable:
        return None
    outside = a if a.n_unstable > b.n_unstable else b
    nt = outside.nontrivial
    i = int(np.argmin(np.abs(np.abs(nt) - 1.0) + (np.abs(nt) <= 1.0) * 1e9))
    mu = complex(nt[i])
    if abs(mu.imag) > 1e-6 * abs(mu):
        return 'neimark-sacker', mu
    return ('period-doubling' if mu.real < 0 else 'real+1'), mu


def _test_value(kind, p: OrbitPoint, mu_ref):
    if kind == 'fold':
        return float(p.tangent[-1])
    nt = p.nontrivial
    i = int(np.argmin(np.abs(nt - mu_ref)))
    return float(abs(nt[i]) - 1.0)


def locate(oc, a: OrbitPoint, b: OrbitPoint, ds: float, kind: str, mu_ref=0j, iters=5):
    """Secant (Illinois) along a's predictor for the zero of the test function."""
    c = oc.arclength_row(a.tangent)
    s0, f0 = 0.0, _test_value(kind, a, mu_ref)
    s1, f1 = ds, _test_value(kind, b, mu_ref)
    best = b if abs(f1) < abs(f0) else a
    if f0 * f1 > 0:
        return best
    for _ in range(iters):
        s = s1 - f1 * (s1 - s0) / (f1 - f0)
        Xp = a.X + s * a.tangent
        try:  # chord from the last Jacobian built (a neighbour's), then one exact step
            X, A, Phi, it = oc.correct(Xp, c, c @ Xp, oc._last[1])
        except NewtonFailure:
            return best
        p = oc.make_point(X, A, Phi, it, c)
        f = _test_value(kind, p, mu_ref)
        best = p
        if abs(f) < 1e-9:
            break
        if f * f1 < 0:
            s0, f0 = s1, f1
        else:
            f0 *= 0.5
        s1, f1 = s, f
    return best


def continue_orbits(oc: OrbitContinuation, u_min: float, u_max: float, ds: float = 0.05,
                    ds_min: float = 1e-4, ds_max: float = 0.2, max_points: int = 400,
                    a_start: float | None = None, progress=None) -> Branch:
    """Hopf -> a- -> fold -> a+ up to u_max (or down to u_min). Never raises on a
    numerical failure after the start: the branch is returned 'partial' with a message."""
    h = oc.hopf
    br = Branch()
    br.hopf = {'u': h.u, 'U_m_per_s': oc.params.U_from_u(h.u), 'omega': h.omega,
               'frequency_hz': h.omega * oc.params.Omega / (2 * math.pi),
               'crossing_speed': h.crossing_speed, 'msm_uc': oc.msm.uc,
               'msm_Uc_m_per_s': oc.msm.Uc, 'mode': oc.mode.label}
    br.special.append(SpecialPoint('hopf', h.u, 0.0, complex(1.0), 2 * math.pi / h.omega))
    br.meta = {'n_intervals': oc.sm.sys.n_intervals, 'steps_per_period': oc.sm.steps,
               'mode': oc.mode.label, 'u_min': u_min, 'u_max': u_max}
    a_start = 0.03 * oc.a_ref if a_start is None else a_start
    try:
        p = oc.first_point(a_start)
    except NewtonFailure as exc:
        br.status, br.message = 'partial', (
            f'no periodic orbit found near the FD Hopf point u = {h.u:.6g} (first orbit of '
            f'amplitude {a_start:.3g}): {exc}')
        return _finish(br, oc)
    br.points.append(p)
    while True:
        if len(br.points) >= max_points:
            br.status, br.message = 'partial', f'stopped after {max_points} points'
            break
        if not (u_min <= p.u <= u_max):
            br.status = 'complete'
            br.message = f'left the wind range [{u_min:.4g}, {u_max:.4g}] at u = {p.u:.5g}'
            break
        if p.q0 < 0.5 * a_start and len(br.points) > 3:
            br.status, br.message = 'complete', f'branch returned to rest at u = {p.u:.5g}'
            break
        try:
            q = oc.step(p, ds)
            chord = oc.last_chord
            cos = _tangent_cos(oc, p, q)
            if cos < MIN_COS:
                raise NewtonFailure(f'tangent turned too fast (cos {cos:.2f})')
        except StiffStep as exc:
            refined = br.meta.setdefault('refinements', [])
            why = _refine_failure(oc, p, exc) if len(refined) >= MAX_REFINEMENTS else ''
            if not why:
                try:
                    steps = oc.sm.steps
                    p = oc.refine(p)
                    refined.append({'u': p.u, 'steps_from': steps, 'steps_to': oc.sm.steps,
                                    'dt': p.dt})
                    continue
                except NewtonFailure as exc2:
                    why = _refine_failure(oc, p, exc2)
            br.status, br.message = 'partial', why
            break
        except NewtonFailure as exc:
            ds *= 0.5
            if ds < ds_min:
                br.status = 'partial'
                br.message = (f'no convergence past u = {p.u:.6g} (U = '
                              f'{oc.params.U_from_u(p.u):.3f} m/s, amplitude {p.amplitude:.4g}'
                              f') with step ds >= {ds_min:g}: {exc}')
                break
            continue
        _detect(oc, br, p, q, ds)
        br.points.append(q)
        if progress is not None:
            progress(br, q)
        p = q
        # step control on the work of the correction: chord iterations (each one plain
        # integration), or exact Newton iterations where the chord was not used
        # (Newton-Krylov counts its inexact first step too: one more each way)
        slack = 1 if oc.method == 'krylov' else 0
        easy = q.newton_iterations <= 2 + slack if chord is None else chord <= 5
        hard = q.newton_iterations >= 5 + slack if chord is None else chord >= 10
        if easy:
            ds = min(ds * 1.4, ds_max)
        elif hard:
            ds = max(ds * 0.7, ds_min)
    return _finish(br, oc)


def _refine_failure(oc, p: OrbitPoint, exc) -> str:
    """The message where refining the time step cannot carry the branch on."""
    return (f'the orbit past u = {p.u:.6g} (U = {oc.params.U_from_u(p.u):.3f} m/s, amplitude '
            f"{p.amplitude:.4g}) needs a smaller time step: the aerodynamic damping's "
            f"stiffness (dt/2) max|f'(v)| passes the scheme's bound with {oc.sm.steps} steps "
            f'per period (dt = {p.dt:.4g}), up to {MAX_REFINEMENTS} refinements ({exc}); '
            f'rerun with --dt {0.5 * p.dt:.2g} or smaller, or stop below with --u-max')


def _detect(oc, br: Branch, p: OrbitPoint, q: OrbitPoint, ds: float):
    fold = p.tangent[-1] * q.tangent[-1] < 0
    if fold:
        f = locate(oc, p, q, ds, 'fold')
        nt = f.nontrivial
        mu = complex(nt[int(np.argmin(np.abs(nt - 1.0)))])  # the fold's own, at +1
        br.special.append(SpecialPoint('fold', f.u, f.amplitude, mu, f.period,
                                       'fold of cycles (the FD u*)'))
    cr = _crossing(p, q)
    if cr is None:
        return
    kind, mu = cr
    if kind == 'real+1':
        if fold:
            return  # the fold's own multiplier
        kind = 'branch-point'
    f = locate(oc, p, q, ds, kind, mu)
    nt = f.nontrivial
    mu = complex(nt[int(np.argmin(np.abs(nt - mu)))])  # the crossing multiplier there
    note = {'neimark-sacker': 'a complex pair leaves the unit circle: torus, two-mode motion',
            'period-doubling': 'a multiplier leaves the unit circle at -1',
            'branch-point': 'a real multiplier crosses +1 without a fold'}[kind]
    br.special.append(SpecialPoint(kind, f.u, f.amplitude, mu, f.period, note))


def _finish(br: Branch, oc):
    br.meta.update({'newton_iterations': oc.newton_iterations,
                    'chord_iterations': oc.chord_iterations,
                    'orbits_corrected': oc.corrections,
                    'tangent_integrations': oc.tangent_evaluations,
                    'tangent_products': oc.tangent_products, 'method': oc.method,
                    'steps_per_period_end': oc.sm.steps})
    return br
