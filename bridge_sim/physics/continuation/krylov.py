"""The shooting Jacobian without the dense monodromy: Newton-Krylov and Arnoldi.

The dense method (arclength.py) builds the monodromy Phi = dF^M/dz whole, 4 (N-1)
tangent columns through M steps (O(N^2 M)), and takes all its eigenvalues (O(N^3)): at
N = 512, 2044 columns and a 2044 x 2044 eigenproblem per orbit. Here Phi is never
formed: a product Phi w is one tangent column through the same M steps
(``ShootingMap.advance_tangent`` on that column: the exact linearisation of the step
that the map iterates, ``scheme.tangent_step``), O(N M), and

- the Newton step, the predictor's tangent and the bordered solves are GMRES on the
  bordered system [[Phi - I, dF/ddt, dF/du]; phase row; constraint row] (scipy's gmres,
  the same equations and the same central differences in (dt, u) as the dense method);
- the Floquet multipliers are the Ritz values of an Arnoldi factorisation of Phi
  (modified Gram-Schmidt, reorthogonalised; a fixed start, so runs repeat bit for bit),
  kept where converged (residual |h_{k+1,k} e_k^T y| <= RITZ_TOL |mu|).

Why GMRES converges in a few tens of products although hundreds of multipliers lie near
the unit circle (arclength.py's docstring): with an odd number of steps per period the
overdamped grid modes' multipliers sit just inside -1 (the trapezoidal rule's Cayley
transform), so Phi - I has them clustered near -2, far from 0; the multipliers of the
extrapolated increments lie near 0 (Phi - I near -1); only the few lightly damped
modes' multipliers (the trivial one at 1 among them, which the phase row removes) are
spread out, and GMRES resolves those one by one.

What Arnoldi resolves: the exterior multipliers (largest distance from the rest of the
spectrum), which are the ones that decide stability: the trivial one, the lightly
damped modes' pairs, any multiplier outside the unit circle. The cluster of overdamped
modes just inside -1 is not resolved member by member (hundreds of near-equal values);
its converged members are reported, the rest omitted. A multiplier that leaves the
circle is exterior to all the others, so it converges first: the stability flags and
the special points agree with the dense method (tests/test_continuation_krylov.py, at
small N where both run; tolerances there).
"""
from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

GMRES_RTOL = 1e-12  # relative residual of the bordered solves (the last Newton steps)
NEWTON_RTOL = 1e-4  # the loosest one (inexact Newton: the first steps of a correction)
TANGENT_RTOL = 1e-8  # the predictor's tangent (a direction)
STALLED = 1e-2  # GMRES that ends above this relative residual has failed
GMRES_RESTART = 200
GMRES_MAXITER = 4  # restarts
ARNOLDI_STEPS = 48  # Krylov dimension for the multipliers
RITZ_TOL = 1e-8  # a Ritz value is kept when its residual is below this (times |mu|)


class KrylovFailure(Exception):
    """A bordered solve did not converge (the caller treats it as a Newton failure)."""


class MatrixFreeJacobian:
    """The bordered shooting Jacobian at X = (z, dt, u), applied without forming Phi.

    sm : the ShootingMap; gdt, gu : dF^M/ddt, dF^M/du (central differences); phase :
    the phase row (4n + 2,). Counts its products in ``products``.
    """

    def __init__(self, sm, X, gdt, gu, phase):
        self.sm = sm
        self.X = np.array(X, dtype=float)
        self.m = sm.dim
        self.gdt = gdt
        self.gu = gu
        self.phase = phase
        self.products = 0
        self._ritz = None
        m = self.m
        self._apply = sm.linearisation(self.X[:m], self.X[m], self.X[m + 1])

    def phi(self, w):
        """Phi w, one tangent column through the M steps (the orbit's recorded
        linearisation: ShootingMap.linearisation)."""
        tan = np.array(w, dtype=float).reshape(self.m, 1)  # a copy: propagated in place
        self.products += 1
        return self._apply(tan)[:, 0]

    def apply(self, w):
        """A w for A = [[Phi - I, gdt, gu]; phase] ((4n + 1) x (4n + 2))."""
        m = self.m
        out = np.empty(m + 1)
        out[:m] = self.phi(w[:m]) - w[:m] + self.gdt * w[m] + self.gu * w[m + 1]
        out[m] = self.phase @ w
        return out

    def solve(self, c_row, rhs, scale, rtol: float = GMRES_RTOL):
        """x with [A; c_row] x = rhs, by GMRES (restarted) on the equilibrated system:
        unknowns in units of ``scale`` (the Newton update's: max |z|, dt, u), the
        periodicity rows in units of max |z|, the phase and constraint rows to unit norm.
        KrylovFailure if GMRES makes no progress (relative residual above STALLED)."""
        m = self.m
        size = m + 2
        rows = np.full(size, 1.0 / scale[0])
        rows[m] = 1.0 / max(float(np.linalg.norm(self.phase * scale)), 1e-300)
        rows[m + 1] = 1.0 / max(float(np.linalg.norm(c_row * scale)), 1e-300)

        def mv(y):
            w = y * scale
            return rows * np.concatenate([self.apply(w), [c_row @ w]])

        b = rows * rhs
        norm = float(np.linalg.norm(b))
        if norm == 0.0:
            return np.zeros(size)
        op = LinearOperator((size, size), matvec=mv, dtype=float)
        y, info = gmres(op, b, rtol=rtol, atol=0.0, restart=GMRES_RESTART,
                        maxiter=GMRES_MAXITER)
        if info != 0 or not np.all(np.isfinite(y)):
            res = float(np.linalg.norm(mv(y) - b)) / norm if np.all(np.isfinite(y)) else 1.0
            if not (res <= STALLED):
                raise KrylovFailure(f'GMRES on the bordered shooting system stopped at '
                                    f'relative residual {res:.2g}')
        return y * scale

    def null_vector(self, c_prev, scale):
        """t with A t = 0, c_prev . t = 1 (the predictor's tangent, unnormalised)."""
        rhs = np.zeros(self.m + 2)
        rhs[-1] = 1.0
        return self.solve(c_prev, rhs, scale, TANGENT_RTOL)

    def ritz(self):
        """(values, vectors) of the converged Ritz pairs of Phi (Arnoldi, module doc)."""
        if self._ritz is not None:
            return self._ritz
        m = self.m
        k = min(ARNOLDI_STEPS, m)
        V = np.zeros((m, k + 1))
        H = np.zeros((k + 1, k))
        start = np.random.default_rng(20200310).standard_normal(m)  # fixed: repeatable
        V[:, 0] = start / np.linalg.norm(start)
        steps = k
        for j in range(k):
            w = self.phi(V[:, j])
            for _ in range(2):  # Gram-Schmidt twice: orthogonal to round-off
                c = V[:, :j + 1].T @ w
                w -= V[:, :j + 1] @ c
                H[:j + 1, j] += c
            H[j + 1, j] = np.linalg.norm(w)
            if H[j + 1, j] <= 1e-14 * max(1.0, float(np.abs(H[:j + 2, j]).max())):
                steps = j + 1  # an invariant subspace: its Ritz values are exact
                break
            V[:, j + 1] = w / H[j + 1, j]
        Hk = H[:steps, :steps]
        vals, Y = np.linalg.eig(Hk)
        beta = H[steps, steps - 1] if steps < H.shape[0] else 0.0
        resid = np.abs(beta * Y[-1, :])
        ok = resid <= RITZ_TOL * np.maximum(np.abs(vals), 1e-3)
        vals, Y = vals[ok], Y[:, ok]
        order = np.argsort(-np.abs(vals))
        self._ritz = (vals[order], V[:, :steps] @ Y[:, order])
        return self._ritz


def matrix_free_system(sm, X, phase, fd_rel: float):
    """(residual (4n+1,), MatrixFreeJacobian) of the shooting problem at X = (z, dt, u):
    F^M once, the (dt, u) columns by central differences of relative step ``fd_rel``
    (the dense method's). Raises the ShootingMap's ShootingError."""
    m = sm.dim
    z, dt, u = X[:m], X[m], X[m + 1]
    zM = sm.advance(z, dt, u)
    hdt, hu = fd_rel * dt, fd_rel * u
    gdt = (sm.advance(z, dt + hdt, u) - sm.advance(z, dt - hdt, u)) / (2 * hdt)
    gu = (sm.advance(z, dt, u + hu) - sm.advance(z, dt, u - hu)) / (2 * hu)
    res = np.concatenate([zM - z, [phase @ X]])
    return res, MatrixFreeJacobian(sm, X, gdt, gu, phase)


def trivial_index(mults, vectors, flow, near: float) -> int:
    """The trivial multiplier: the one closest to 1, or where two lie within ``near`` of
    1 (a fold), the one whose vector is along the orbit's one-step increment ``flow``."""
    d = np.abs(mults - 1.0)
    order = np.argsort(d)
    if len(order) > 1 and d[order[1]] < near:
        cand = [i for i in range(len(mults)) if d[i] < near]
        fn = float(np.linalg.norm(flow))
        cos = [abs(np.vdot(vectors[:, i], flow)) / (np.linalg.norm(vectors[:, i]) * fn)
               for i in cand]
        return int(cand[int(np.argmax(cos))])
    return int(order[0]) if len(order) else 0

