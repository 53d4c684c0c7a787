"""Batched FD integrator: M members of one FD system advanced together.

The scheme of ``fd._advance_kernel`` (trapezoidal rule, pentadiagonal LDL^T plus
Sherman-Morrison for the cable's rank-one term, aerodynamic force averaged over the
step's ends with the explicit correction, J on P's diagonal where the quintic damping
is stiff), laid out for SIMD: per-node arrays have shape (n, B) for a block of B
members (interleaved, structure of arrays), inner loops run over members, and a block
runs all its steps before the next (its working set stays in cache). A step is two
passes: forward (right-hand side, correction, forward substitution, and the
Sherman-Morrison numerator sum(P^-1 r) = w.r with w = P^-1 1, P being symmetric) and
backward (back substitution, update, the next y = x + dt/2 v and its sums).

Members share the FD system (N, K and Cs bands, dt); each has its own wind (c_lin, c3,
c5 of ``fd.aero_coefficients``), state, increments and factors of P.
This kernel and the single-run one differ by round-off (w.r, sums in another order).
No operation couples two members and nothing uses fast-math (no reassociation, no FMA
contraction), so a member's result is bit for bit the same whatever the batch size,
block size or neighbours, on any IEEE 754 machine.

Stiff steps: when any member's (dt/2) max|J| exceeds ``fd.JACOBIAN_SPLIT`` the step is
redone with P refactored for the stiff members; the others keep P0's factors and the
explicit correction, so their results do not change. A member that becomes non-finite
or runs away is stopped (status ``fd.DIVERGED`` / ``fd.RUNAWAY``, state zeroed, step
recorded); the others go on.
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.physics.fd import (
    DIVERGED,
    JACOBIAN_SPLIT,
    OK,
    RUNAWAY,
    RUNAWAY_LIMIT,
    FDSystem,
    aero_coefficients,
    build_system,
)
from bridge_sim.physics.params import BridgeParams

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

_bjit = (lambda fn: numba.njit(cache=True, nogil=True, error_model='numpy')(fn)) if HAVE_NUMBA \
    else (lambda fn: fn)


@_bjit
def _factor_column(m, d, e, f, invd, l1, l2):
    """LDL^T of member m's pentadiagonal (d[:, m], shared e, f), as fd._ldl_factor."""
    n = d.shape[0]
    for i in range(n):
        a2 = 0.0
        a1 = 0.0
        if i >= 2:
            a2 = f[i - 2] * invd[i - 2, m]
        if i >= 1:
            off1 = e[i - 1]
            if i >= 2:
                off1 -= a2 * l1[i - 1, m] / invd[i - 2, m]
            a1 = off1 * invd[i - 1, m]
        di = d[i, m]
        if i >= 1:
            di -= a1 * a1 / invd[i - 1, m]
        if i >= 2:
            di -= a2 * a2 / invd[i - 2, m]
        invd[i, m] = 1.0 / di
        l1[i, m] = a1
        l2[i, m] = a2


@_bjit
def _solve_column(m, invd, l1, l2, out):
    """out[:, m] = (L D L^T)^-1 out[:, m], in place; returns its sum (fd._ldl_solve)."""
    n = out.shape[0]
    for i in range(n):
        zi = out[i, m]
        if i >= 1:
            zi -= l1[i, m] * out[i - 1, m]
        if i >= 2:
            zi -= l2[i, m] * out[i - 2, m]
        out[i, m] = zi
    s = 0.0
    for i in range(n - 1, -1, -1):
        zi = out[i, m] * invd[i, m]
        if i + 1 < n:
            zi -= l1[i + 1, m] * out[i + 1, m]
        if i + 2 < n:
            zi -= l2[i + 2, m] * out[i + 2, m]
        out[i, m] = zi
        s += zi
    return s


@_bjit
def _penta_col(i, n, d, e, f, y, m):
    """(band y)_i of member m with bounds checks (fd._penta_at's order of operations)."""
    acc = d[i] * y[i, m]
    if i >= 1:
        acc += e[i - 1] * y[i - 1, m]
    if i + 1 < n:
        acc += e[i] * y[i + 1, m]
    if i >= 2:
        acc += f[i - 2] * y[i - 2, m]
    if i + 2 < n:
        acc += f[i] * y[i + 2, m]
    return acc


@_bjit
def _forward(lo, hi, edge, y, v, dprev, dprev2, kd, ke, kf, cd, cce, cf, c_lin, c3, c5,
             rank1, dt, l1, l2, w, stiff, z, dot, jmax, jrow):
    """Rows lo..hi-1 of: the right-hand side r (fd._advance_kernel's, with the explicit
    correction where stiff[m] == 0), the forward substitution z = L^-1 r, dot += w.r and
    jmax = max |f'(v)| (edge rows; interior rows store f'(v) in ``jrow`` for _jmax).
    ``edge``: rows near the ends (bounds-checked stencils)."""
    n, M = y.shape
    for i in range(lo, hi):
        if edge:
            for m in range(M):
                kyi = _penta_col(i, n, kd, ke, kf, y, m)
                cvi = _penta_col(i, n, cd, cce, cf, v, m)
                vi = v[i, m]
                v2 = vi * vi
                jv = (3.0 * c3[m] + 5.0 * c5[m] * v2) * v2
                a = abs(jv)
                if a > jmax[m]:
                    jmax[m] = a
                ri = -dt * (cvi + c_lin[m] * vi + (c3[m] + c5[m] * v2) * v2 * vi + kyi
                            + rank1[m])
                if stiff[m] == 0.0:
                    dp = 2.0 * dprev[i, m] - dprev2[i, m]
                    f2 = (6.0 * c3[m] + 20.0 * c5[m] * vi * vi) * vi
                    ri -= dt * dp * (0.5 * jv + 0.25 * f2 * dp)
                dot[m] += w[i, m] * ri
                if i >= 1:
                    ri -= l1[i, m] * z[i - 1, m]
                if i >= 2:
                    ri -= l2[i, m] * z[i - 2, m]
                z[i, m] = ri
        else:
            a0 = kd[i]
            a1 = ke[i - 1]
            a2 = ke[i]
            a3 = kf[i - 2]
            a4 = kf[i]
            b0 = cd[i]
            b1 = cce[i - 1]
            b2 = cce[i]
            b3 = cf[i - 2]
            b4 = cf[i]
            for m in range(M):
                kyi = (a0 * y[i, m] + a1 * y[i - 1, m] + a2 * y[i + 1, m]
                       + a3 * y[i - 2, m] + a4 * y[i + 2, m])
                cvi = (b0 * v[i, m] + b1 * v[i - 1, m] + b2 * v[i + 1, m]
                       + b3 * v[i - 2, m] + b4 * v[i + 2, m])
                vi = v[i, m]
                v2 = vi * vi
                jv = (3.0 * c3[m] + 5.0 * c5[m] * v2) * v2
                jrow[i, m] = jv  # max |J| taken by _jmax in one tight pass
                ri = -dt * (cvi + c_lin[m] * vi + (c3[m] + c5[m] * v2) * v2 * vi + kyi
                            + rank1[m])
                dp = 2.0 * dprev[i, m] - dprev2[i, m]
                f2 = (6.0 * c3[m] + 20.0 * c5[m] * vi * vi) * vi
                rc = ri - dt * dp * (0.5 * jv + 0.25 * f2 * dp)
                ri = rc if stiff[m] == 0.0 else ri
                dot[m] += w[i, m] * ri
                z[i, m] = ri - l1[i, m] * z[i - 1, m] - l2[i, m] * z[i - 2, m]


@_bjit
def _jmax(lo, hi, jrow, jmax):
    """jmax[m] = max(jmax[m], max |jrow[lo:hi, m]|)."""
    M = jrow.shape[1]
    for i in range(lo, hi):
        for m in range(M):
            a = abs(jrow[i, m])
            jmax[m] = a if a > jmax[m] else jmax[m]


@_bjit
def _amax(lo, hi, x, amax):
    """amax[m] = max(amax[m], max |x[lo:hi, m]|), NaN if any of them is NaN."""
    M = x.shape[1]
    for i in range(lo, hi):
        for m in range(M):
            a = abs(x[i, m])
            amax[m] = a if (a > amax[m] or a != a) else amax[m]


@_bjit
def _backward(lo, hi, edge, x, v, y, dprev, dprev2, invd, l1, l2, w, z, coef, dt, sy, sv,
              amax):
    """Rows hi-1 down to lo: the back substitution, delta = z - coef w, the update of
    x, v and the increments, y = x + dt/2 v and the sums of y and v; amax = max |x| (NaN
    if any is) on the edge rows (_amax does the interior ones)."""
    n, M = x.shape
    hd = 0.5 * dt
    for i in range(hi - 1, lo - 1, -1):
        if edge:
            for m in range(M):
                zi = z[i, m] * invd[i, m]
                if i + 1 < n:
                    zi -= l1[i + 1, m] * z[i + 1, m]
                if i + 2 < n:
                    zi -= l2[i + 2, m] * z[i + 2, m]
                z[i, m] = zi
                di = zi - coef[m] * w[i, m]
                dprev2[i, m] = dprev[i, m]
                dprev[i, m] = di
                xi = x[i, m] + (dt * v[i, m] + hd * di)
                vi = v[i, m] + di
                x[i, m] = xi
                v[i, m] = vi
                a = abs(xi)
                if a > amax[m] or a != a:
                    amax[m] = a
                yi = xi + hd * vi
                y[i, m] = yi
                sy[m] += yi
                sv[m] += vi
        else:
            for m in range(M):
                zi = z[i, m] * invd[i, m] - l1[i + 1, m] * z[i + 1, m] - l2[i + 2, m] * z[
                    i + 2, m]
                z[i, m] = zi
                di = zi - coef[m] * w[i, m]
                dprev2[i, m] = dprev[i, m]
                dprev[i, m] = di
                xi = x[i, m] + (dt * v[i, m] + hd * di)
                vi = v[i, m] + di
                x[i, m] = xi
                v[i, m] = vi
                yi = xi + hd * vi
                y[i, m] = yi
                sy[m] += yi
                sv[m] += vi


# rows of the (12, n, M) work array and of the (12, M) per-member one
_Z, _W0, _PD, _INV0, _L10, _L20, _INV, _L1, _L2, _W, _DS, _JR = range(12)
_SY, _SV, _RANK1, _JMAX, _COEF, _DEN0, _DEN, _AMAX, _DOT, _STIFF, _C3, _C5 = range(12)
SAMPLE_ROWS = 4  # q, q', sum x^2, sum v^2 at each sample


@_bjit
def _advance_block(x, v, dprev, dprev2, y, n_steps, stride, dt, c_lin, c3, c5,
                   kd, ke, kf, cd, cce, cf, k_r1, c_r1, phi, status, fail_step,
                   samples, work, mwork):
    """Advance one block of B members by ``n_steps`` steps, in place (module docstring).

    x, v, dprev, dprev2, y : ndarray, shape (n, B): state, the last two velocity
        increments and scratch for y = x + dt/2 v.
    c_lin, c3, c5 : ndarray, shape (B,), each member's aerodynamic coefficients.
    phi : ndarray, shape (n,), the mode projected on at the samples.
    status, fail_step : int64 arrays, shape (B,): a member that fails gets its status and
        the (1-based, in this call) step it failed at, and its state is zeroed.
    samples : ndarray, shape (4, n_steps // stride, B): after every ``stride`` steps,
        sum(x phi), sum(v phi), sum(x^2), sum(v^2).
    work : (12, n, B), mwork : (12, B) scratch; nothing is allocated per step.
    """
    n, M = x.shape
    z = work[_Z]
    w0 = work[_W0]
    pd = work[_PD]
    inv0 = work[_INV0]
    l10 = work[_L10]
    l20 = work[_L20]
    inv = work[_INV]
    l1 = work[_L1]
    l2 = work[_L2]
    w = work[_W]
    ds = work[_DS]
    jrow = work[_JR]
    sy = mwork[_SY]
    sv = mwork[_SV]
    rank1 = mwork[_RANK1]
    jmax = mwork[_JMAX]
    coef = mwork[_COEF]
    den0 = mwork[_DEN0]
    den = mwork[_DEN]
    amax = mwork[_AMAX]
    dot = mwork[_DOT]
    stiff = mwork[_STIFF]
    hd = 0.5 * dt
    qd = 0.25 * dt * dt
    sigma = hd * c_r1 + qd * k_r1
    pe = np.empty(max(n - 1, 0))
    pf = np.empty(max(n - 2, 0))
    for i in range(n - 1):
        pe[i] = hd * cce[i] + qd * ke[i]
    for i in range(n - 2):
        pf[i] = hd * cf[i] + qd * kf[i]
    for i in range(n):
        for m in range(M):
            pd[i, m] = 1.0 + hd * (cd[i] + c_lin[m]) + qd * kd[i]
            w0[i, m] = 1.0
    for m in range(M):
        _factor_column(m, pd, pe, pf, inv0, l10, l20)
        den0[m] = 1.0 + sigma * _solve_column(m, inv0, l10, l20, w0)
        sy[m] = 0.0
        sv[m] = 0.0
    for i in range(n - 1, -1, -1):  # the order of _backward's sums: calls split anywhere
        for m in range(M):
            yi = x[i, m] + hd * v[i, m]
            y[i, m] = yi
            sy[m] += yi
            sv[m] += v[i, m]
    n_samples = samples.shape[1]
    e_lo = min(2, n)
    e_hi = max(n - 2, e_lo)
    for step in range(n_steps):
        for m in range(M):
            rank1[m] = c_r1 * sv[m] + k_r1 * sy[m]
            stiff[m] = 0.0
            jmax[m] = 0.0
            dot[m] = 0.0
        args = (y, v, dprev, dprev2, kd, ke, kf, cd, cce, cf, c_lin, c3, c5, rank1, dt)
        _forward(0, e_lo, True, *args, l10, l20, w0, stiff, z, dot, jmax, jrow)
        _forward(e_lo, e_hi, False, *args, l10, l20, w0, stiff, z, dot, jmax, jrow)
        _forward(e_hi, n, True, *args, l10, l20, w0, stiff, z, dot, jmax, jrow)
        _jmax(e_lo, e_hi, jrow, jmax)
        any_stiff = False
        for m in range(M):
            if not (hd * jmax[m] <= JACOBIAN_SPLIT):
                any_stiff = True
        if any_stiff:  # J on the stiff members' diagonals; P0's factors for the others
            for i in range(n):
                for m in range(M):
                    inv[i, m] = inv0[i, m]
                    l1[i, m] = l10[i, m]
                    l2[i, m] = l20[i, m]
                    w[i, m] = w0[i, m]
            for m in range(M):
                den[m] = den0[m]
                if hd * jmax[m] <= JACOBIAN_SPLIT:
                    continue
                stiff[m] = 1.0
                for i in range(n):
                    vi = v[i, m]
                    v2 = vi * vi
                    ds[i, m] = pd[i, m] + hd * ((3.0 * c3[m] + 5.0 * c5[m] * v2) * v2)
                    w[i, m] = 1.0
                _factor_column(m, ds, pe, pf, inv, l1, l2)
                den[m] = 1.0 + sigma * _solve_column(m, inv, l1, l2, w)
            for m in range(M):
                jmax[m] = 0.0
                dot[m] = 0.0
            _forward(0, e_lo, True, *args, l1, l2, w, stiff, z, dot, jmax, jrow)
            _forward(e_lo, e_hi, False, *args, l1, l2, w, stiff, z, dot, jmax, jrow)
            _forward(e_hi, n, True, *args, l1, l2, w, stiff, z, dot, jmax, jrow)
            cinv, cl1, cl2, cw, cden = inv, l1, l2, w, den
        else:
            cinv, cl1, cl2, cw, cden = inv0, l10, l20, w0, den0
        failed = False
        for m in range(M):
            # Sherman-Morrison: sum(P^-1 r) = w . r (P symmetric), known before the solve
            coef[m] = sigma * dot[m] / cden[m]
            if status[m] == OK and not math.isfinite(coef[m]):
                status[m] = DIVERGED
                fail_step[m] = step
                failed = True
            sy[m] = 0.0
            sv[m] = 0.0
            amax[m] = 0.0
        bargs = (x, v, y, dprev, dprev2, cinv, cl1, cl2, cw, z, coef, dt, sy, sv, amax)
        _backward(e_hi, n, True, *bargs)
        _backward(e_lo, e_hi, False, *bargs)
        _backward(0, e_lo, True, *bargs)
        _amax(e_lo, e_hi, x, amax)
        for m in range(M):
            if status[m] == OK and not (amax[m] <= RUNAWAY_LIMIT):  # NaN fails this too
                status[m] = RUNAWAY
                fail_step[m] = step + 1
                failed = True
        if failed:
            for m in range(M):
                if status[m] != OK:
                    sy[m] = 0.0
                    sv[m] = 0.0
                    for i in range(n):
                        x[i, m] = 0.0
                        v[i, m] = 0.0
                        y[i, m] = 0.0
                        dprev[i, m] = 0.0
                        dprev2[i, m] = 0.0
        if (step + 1) % stride == 0:
            k = (step + 1) // stride - 1
            if k < n_samples:
                for m in range(M):
                    samples[0, k, m] = 0.0
                    samples[1, k, m] = 0.0
                    samples[2, k, m] = 0.0
                    samples[3, k, m] = 0.0
                for i in range(n):
                    p = phi[i]
                    for m in range(M):
                        xi = x[i, m]
                        vi = v[i, m]
                        samples[0, k, m] += xi * p
                        samples[1, k, m] += vi * p
                        samples[2, k, m] += xi * xi
                        samples[3, k, m] += vi * vi


@_bjit
def _advance_blocks(x, v, dprev, dprev2, y, n_steps, stride, dt, c_lin, c3, c5,
                    kd, ke, kf, cd, cce, cf, k_r1, c_r1, phi, status, fail_step,
                    samples, work, mwork):
    """``_advance_block`` on every block in turn: arrays of shape (n_blocks, ...) (one
    block's working set stays in cache for all its steps)."""
    for b in range(x.shape[0]):
        _advance_block(x[b], v[b], dprev[b], dprev2[b], y[b], n_steps, stride, dt, c_lin[b],
                       c3[b], c5[b], kd, ke, kf, cd, cce, cf, k_r1, c_r1, phi, status[b],
                       fail_step[b], samples[b], work, mwork)


# Members per block (fewer when the batch has fewer members): B = 64 was the fastest of
# 8, 16, 32, 64 at N = 128 on the development machine (benchmarks/bench_sweep.py).
BLOCK = 64


class FDBatch:
    """M members of one FD system, dimensionless; ``x``/``v`` are shape (n, M), n = N-1.

    ``winds``: shape (M,), each member's dimensionless wind u. Members are stored in
    blocks of ``block`` (the last padded with zero-wind members at rest, which stay at
    rest). ``backend``: 'numba' or 'python' (the kernel uncompiled: slow, for tests).
    """

    def __init__(self, params_or_system, winds, n_intervals: int = 128, dt: float = 0.01,
                 backend: str = 'numba', block: int = BLOCK):
        if isinstance(params_or_system, BridgeParams):
            self.sys = build_system(params_or_system, n_intervals)
        elif isinstance(params_or_system, FDSystem):
            self.sys = params_or_system
        else:
            raise TypeError('expected BridgeParams or FDSystem')
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'time step dt must be a positive finite number, got {dt!r}')
        if backend not in ('numba', 'python') or not (isinstance(block, int) and block >= 1):
            raise ValueError(f"backend must be 'numba' or 'python' and block an int >= 1, got "
                             f'{backend!r}, {block!r}')
        self.dt = float(dt)
        self.backend = backend
        self.block = block
        winds = np.asarray(winds, dtype=float).reshape(-1)
        M = winds.shape[0]
        if M < 1:
            raise ValueError('a batch needs at least one member')
        if not np.all(np.isfinite(winds) & (winds >= 0)):
            raise ValueError('every dimensionless wind must be finite and >= 0')
        self.winds = winds
        self._coefs = np.array([aero_coefficients(self.sys, float(u)) for u in winds]).T
        self._alloc(M)
        self.steps = 0

    def _alloc(self, M):
        B = min(self.block, M)  # no padding lanes for a small (or shrinking) batch
        nb = -(-M // B)
        n = self.sys.n
        self._M = M
        self._state = np.zeros((5, nb, n, B))  # x, v, dprev, dprev2, y
        self._c = np.zeros((3, nb * B))
        self._c[0] = self.sys.ce  # padding: zero wind, at rest for ever
        self._c[:, :M] = self._coefs
        self._c = self._c.reshape(3, nb, B).copy()
        self._status = np.zeros((nb, B), dtype=np.int64)
        self._work = np.zeros((12, n, B))
        self._mwork = np.zeros((12, B))

    def _flat(self, a):
        """(nb, n, B) -> (n, M)."""
        nb, n, B = a.shape
        return a.transpose(1, 0, 2).reshape(n, nb * B)[:, : self._M]

    def _blocked(self, a):
        """(n, M) -> (nb, n, B) with zero padding."""
        nb, n, B = self._state.shape[1:]
        out = np.zeros((n, nb * B))
        out[:, : self._M] = a
        return np.ascontiguousarray(out.reshape(n, nb, B).transpose(1, 0, 2))

    @property
    def size(self) -> int:
        return self._M

    @property
    def t(self) -> float:
        return self.steps * self.dt

    @property
    def x(self):
        """Displacements of the interior nodes, shape (n, M) (a copy)."""
        return self._flat(self._state[0])

    @property
    def v(self):
        return self._flat(self._state[1])

    @property
    def status(self):
        """Per member: fd.OK, fd.DIVERGED or fd.RUNAWAY, shape (M,)."""
        return self._status.reshape(-1)[: self._M].copy()

    def set_state(self, x, v=None):
        """Every member's state: x, v of shape (n, M) (interior nodes)."""
        n, M = self.sys.n, self._M
        x = np.asarray(x, dtype=float)
        v = np.zeros_like(x) if v is None else np.asarray(v, dtype=float)
        if x.shape != (n, M) or v.shape != (n, M):
            raise ValueError(f'x and v must have shape ({n}, {M})')
        self._state[:] = 0.0
        self._state[0] = self._blocked(x)
        self._state[1] = self._blocked(v)
        self._status[:] = OK
        self.steps = 0

    def set_mode(self, shape, amplitudes):
        """Start every member at rest in ``shape`` (N+1 nodes or n interior) times its
        amplitude (shape (M,), span fractions)."""
        shape = np.asarray(shape, dtype=float)
        if shape.shape == (self.sys.n + 2,):
            shape = shape[1:-1]
        amplitudes = np.broadcast_to(np.asarray(amplitudes, dtype=float), (self._M,))
        self.set_state(shape[:, None] * amplitudes[None, :])

    def advance(self, n_steps: int, stride: int = 0, phi=None):
        """Advance ``n_steps``; returns (samples, fail_step).

        samples : with ``stride`` > 0, shape (4, n_steps // stride, M): sum(x phi),
            sum(v phi), sum(x^2), sum(v^2) after every ``stride`` steps (else empty).
        fail_step : shape (M,), the step (counted from the start) a member failed at in
            this call, 0 where none did.
        """
        n_steps = int(n_steps)
        nb, B = self._status.shape
        if stride > 0:
            k = n_steps // stride
            phi = np.ascontiguousarray(phi, dtype=float)
        else:
            stride, k = max(n_steps, 1), 0
            phi = np.zeros(self.sys.n)
        samples = np.zeros((nb, SAMPLE_ROWS, k, B))
        fail = np.zeros((nb, B), dtype=np.int64)
        before = self._status.copy()
        kern = _advance_blocks
        if self.backend == 'python':
            kern = _py_blocks
        K, C = self.sys.K, self.sys.Cs
        st = self._state
        kern(st[0], st[1], st[2], st[3], st[4], n_steps, int(stride), self.dt, self._c[0],
             self._c[1], self._c[2], K[0], K[1], K[2], C[0], C[1], C[2], self.sys.k_rank1,
             self.sys.c_rank1, phi, self._status, fail, samples, self._work, self._mwork)
        new = (before == OK) & (self._status != OK)
        fail = np.where(new, self.steps + fail, 0).reshape(-1)[: self._M]
        self.steps += n_steps
        samples = samples.transpose(1, 2, 0, 3).reshape(SAMPLE_ROWS, k, nb * B)[..., : self._M]
        return np.ascontiguousarray(samples), fail

    def keep(self, mask):
        """Keep only the members where ``mask`` is True (drop finished ones); the others'
        results are unchanged (no arithmetic couples members)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self._M,):
            raise ValueError(f'mask must have shape ({self._M},)')
        flat = [self._flat(self._state[j])[:, mask] for j in range(5)]
        status = self.status[mask]
        self.winds = self.winds[mask]
        self._coefs = self._coefs[:, mask]
        self._alloc(int(mask.sum()))
        for j in range(5):
            self._state[j] = self._blocked(flat[j])
        st = np.zeros(self._status.size, dtype=np.int64)
        st[: self._M] = status
        self._status[:] = st.reshape(self._status.shape)


def _py_blocks(*args):
    """The kernel's loops uncompiled (tests of the numba-free path)."""
    names = ('_advance_block', '_forward', '_backward', '_factor_column', '_solve_column',
             '_penta_col', '_jmax', '_amax')
    g = globals()
    saved = {k: g[k] for k in names}
    try:
        for k in names:
            g[k] = getattr(saved[k], 'py_func', saved[k])
        getattr(_advance_blocks, 'py_func', _advance_blocks)(*args)
    finally:
        g.update(saved)
