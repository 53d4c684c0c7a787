"""The numba building blocks of the FD kernels: the pentadiagonal LDL^T factorisation and
solve, the banded mat-vec at one row, the step matrix's factorisation with its
Sherman-Morrison constants, and the step's explicit residual stage. One copy, used by the
time-stepping kernel (``fd``), the batched one's reference and the shooting kernel
(``shooting``). Plain Python where numba is absent (slow, same results).
"""
from __future__ import annotations

try:  # numba is the fast path; the physics still works (slowly) without it
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None
    HAVE_NUMBA = False


def _jit(fn):
    if HAVE_NUMBA:
        return numba.njit(cache=True, nogil=True)(fn)
    return fn  # pragma: no cover


@_jit
def _ldl_factor(d, e, f, invd, l1, l2):
    """LDL^T of the symmetric pentadiagonal (d, e, f): 1/D into invd, L into (l1, l2)."""
    n = d.shape[0]
    for i in range(n):
        a2 = 0.0
        a1 = 0.0
        if i >= 2:
            a2 = f[i - 2] * invd[i - 2]
        if i >= 1:
            off1 = e[i - 1]
            if i >= 2:
                off1 -= a2 * l1[i - 1] / invd[i - 2]
            a1 = off1 * invd[i - 1]
        di = d[i]
        if i >= 1:
            di -= a1 * a1 / invd[i - 1]
        if i >= 2:
            di -= a2 * a2 / invd[i - 2]
        invd[i] = 1.0 / di
        l1[i] = a1
        l2[i] = a2


@_jit
def _ldl_solve(invd, l1, l2, b, out):
    """out = (L D L^T)^-1 b (out may be b); returns sum(out)."""
    n = b.shape[0]
    for i in range(n):
        zi = b[i]
        if i >= 1:
            zi -= l1[i] * out[i - 1]
        if i >= 2:
            zi -= l2[i] * out[i - 2]
        out[i] = zi
    s = 0.0
    for i in range(n - 1, -1, -1):
        zi = out[i] * invd[i]
        if i + 1 < n:
            zi -= l1[i + 1] * out[i + 1]
        if i + 2 < n:
            zi -= l2[i + 2] * out[i + 2]
        out[i] = zi
        s += zi
    return s


@_jit
def _penta_at(i, n, d, e, f, y):
    """(band y)_i with bounds checks, for the first and last two rows."""
    acc = d[i] * y[i]
    if i >= 1:
        acc += e[i - 1] * y[i - 1]
    if i + 1 < n:
        acc += e[i] * y[i + 1]
    if i >= 2:
        acc += f[i - 2] * y[i - 2]
    if i + 2 < n:
        acc += f[i] * y[i + 2]
    return acc


@_jit
def _factor(n, dt, c_lin, kd, ke, kf, cd, cce, cf, k_r1, c_r1, work):
    """The wind's constant step matrix P = I + dt/2 (Cs + c_lin) + dt^2/4 K: its LDL^T
    into work[8:11] (band rows in work[5:8]), w0 = P^-1 1 into work[4]; returns
    (sigma, denom0) of the Sherman-Morrison rank-one update. Shared by the time-stepping
    and the shooting kernels."""
    hd = 0.5 * dt
    qd = 0.25 * dt * dt
    pd = work[5]
    pe = work[6][: n - 1]
    pf = work[7][: n - 2]
    for i in range(n):
        pd[i] = 1.0 + hd * (cd[i] + c_lin) + qd * kd[i]
    for i in range(n - 1):
        pe[i] = hd * cce[i] + qd * ke[i]
    for i in range(n - 2):
        pf[i] = hd * cf[i] + qd * kf[i]
    _ldl_factor(pd, pe, pf, work[8], work[9], work[10])
    w0 = work[4]
    for i in range(n):
        w0[i] = 1.0
    sigma = hd * c_r1 + qd * k_r1
    denom0 = 1.0 + sigma * _ldl_solve(work[8], work[9], work[10], w0, w0)
    return sigma, denom0


@_jit
def _stage_residual(x, v, y, r, J, n, hd, dt, c_lin, c3, c5, kd, ke, kf, cd, cce, cf,
                    c_r1, k_r1):
    """The step's explicit part, shared by the time-stepping and the shooting kernels:
    y = x + dt/2 v; r = -dt (Cs v + c_lin v + f(v) + K y + rank one); J = f'(v).
    Returns max |J|."""
    sy = 0.0
    sv = 0.0
    for i in range(n):
        y[i] = x[i] + hd * v[i]
        sy += y[i]
        sv += v[i]
    rank1 = c_r1 * sv + k_r1 * sy
    jmax = 0.0
    for i in range(n):
        if 2 <= i < n - 2:  # interior rows: no bounds checks
            ky = (kd[i] * y[i] + ke[i - 1] * y[i - 1] + ke[i] * y[i + 1]
                  + kf[i - 2] * y[i - 2] + kf[i] * y[i + 2])
            cv = (cd[i] * v[i] + cce[i - 1] * v[i - 1] + cce[i] * v[i + 1]
                  + cf[i - 2] * v[i - 2] + cf[i] * v[i + 2])
        else:
            ky = _penta_at(i, n, kd, ke, kf, y)
            cv = _penta_at(i, n, cd, cce, cf, v)
        vi = v[i]
        v2 = vi * vi
        jv = (3.0 * c3 + 5.0 * c5 * v2) * v2
        J[i] = jv
        if abs(jv) > jmax:
            jmax = abs(jv)
        r[i] = -dt * (cv + c_lin * vi + (c3 + c5 * v2) * v2 * vi + ky + rank1)
    return jmax
