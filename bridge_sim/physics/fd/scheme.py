"""The FD time step, defined once (numba; plain Python where numba is absent: slow, same
results): the operators, the step matrix and its factors, the explicit stage with the
aerodynamic correction, the solve and the update, and the step's exact linearisation.

One kernel, ``advance``, steps the single run (``simulation.FDSimulation``: every wind,
turbulence input, the stiff branch) and the shooting map (``continuation.shooting``:
the galloping branch only, the modal samples, and the tangent columns through
``tangent_step``); the batched kernel (``batch_kernel``: SIMD lanes, module docstring
of ``batch``) computes every value of its step with the node functions here (``penta``,
``rhs``, ``correction``, ``ldl_row``, ``forward_row``, ``back_row``, ``update`` ...),
which ``advance`` calls too, in the same order: a batch member is the single run bit for
bit. The scheme itself is described in
``simulation``'s module docstring and written plainly in ``simulation.step_reference``.

Data travel as named struct-of-arrays (NamedTuples, which numba passes as tuples and
reads by attribute), never as rows of a scratch array read back by number:

- ``Operators``: the bands of K and Cs and their rank-one (cable-integral) coefficients;
- ``Factors``: the step matrix P = I + dt/2 (Cs + c_lin) + dt^2/4 K (its bands), its
  LDL^T (1/D and L) and w = P^-1 1 for the Sherman-Morrison rank-one update;
- ``Coefficients``: the scalars of one wind's steps (dt, the aerodynamic c_lin, c3, c5 and
  the Sherman-Morrison sigma, denominator);
- ``StepWork``: the step's vectors (y = x + dt/2 v, the right-hand side r, f'(v), the
  solve's z, the tangent's g and h) and the factors of a stiff step's own P.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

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


def _jit_inline(fn):
    if HAVE_NUMBA:
        return numba.njit(cache=True, nogil=True, inline='always')(fn)
    return fn  # pragma: no cover


# Below this value of (dt/2) max|f'(v)| the aerodynamic Jacobian term (dt/2) J delta is
# evaluated with the previous step's delta (error O(dt^3) per step: the scheme stays
# second order) and the wind's constant matrix is used; above it (stiff quintic damping
# at low wind) the matrix is refactored with J on its diagonal for that step.
JACOBIAN_SPLIT = 0.1
# A state beyond this many spans of displacement is a runaway, never physics.
RUNAWAY_LIMIT = 1.0
# Step outcomes: OK; DIVERGED (non-finite); RUNAWAY (|x| > RUNAWAY_LIMIT, the single run
# and the batch); STIFF (a step off the galloping branch where the caller allows none:
# the shooting map).
OK, DIVERGED, RUNAWAY, STIFF = 0, 1, 2, 3
TANGENT_BLOCK = 32  # tangent columns advanced together (inner loops run over them)


class Operators(NamedTuple):
    """K's and Cs's symmetric pentadiagonal bands (main, first, second diagonal) and
    the coefficients of their rank-one term 1 1^T."""

    kd: np.ndarray
    ke: np.ndarray
    kf: np.ndarray
    cd: np.ndarray
    cce: np.ndarray
    cf: np.ndarray
    k_r1: float
    c_r1: float


class Factors(NamedTuple):
    """A step matrix P: its bands (d, e, f), its LDL^T (inv = 1/D, L's l1, l2) and
    w = P^-1 1."""

    d: np.ndarray
    e: np.ndarray
    f: np.ndarray
    inv: np.ndarray
    l1: np.ndarray
    l2: np.ndarray
    w: np.ndarray


class Coefficients(NamedTuple):
    """The scalars of one wind's steps: dt, the aerodynamic c_lin, c3, c5 (of
    ``simulation.aero_coefficients``) and Sherman-Morrison's sigma and 1 + sigma 1.w."""

    dt: float
    c_lin: float
    c3: float
    c5: float
    sigma: float
    denom0: float


class StepWork(NamedTuple):
    """A step's vectors: y = x + dt/2 v, r (right-hand side), J = f'(v), z = P^-1 r, the
    tangent's coefficients g, h, and ``stiff``: the factors of a stiff step's own P."""

    y: np.ndarray
    r: np.ndarray
    J: np.ndarray
    z: np.ndarray
    g: np.ndarray
    h: np.ndarray
    stiff: Factors


def operators(sys, pad: int = 0) -> Operators:
    """The bands of ``sys`` (an FDSystem), each with ``pad`` zeros at both ends (the
    batched kernel's ghost nodes), contiguous float64."""
    bands = []
    for band in (*sys.K, *sys.Cs):
        a = np.zeros(band.shape[0] + 2 * pad)
        a[pad:pad + band.shape[0]] = band
        bands.append(a)
    return Operators(*bands, float(sys.k_rank1), float(sys.c_rank1))


def _rows(count: int, n: int):
    # one block, a row per vector: the kernels' working set stays together in cache
    return np.zeros((count, n))


def factors(n: int) -> Factors:
    """Room for one step matrix's factors on n interior nodes."""
    a = _rows(7, n)
    return Factors(a[0], a[1, :max(n - 1, 0)], a[2, :max(n - 2, 0)], a[3], a[4], a[5], a[6])


def step_work(n: int) -> StepWork:
    """Room for a step's vectors on n interior nodes (nothing is allocated per step)."""
    a = _rows(6, n)
    return StepWork(a[0], a[1], a[2], a[3], a[4], a[5], factors(n))


@_jit
def _ldl_factor(d, e, f, invd, l1, l2):
    """LDL^T of the symmetric pentadiagonal (d, e, f): 1/D into invd, L into (l1, l2)."""
    n = d.shape[0]
    for i in range(n):
        e1 = e[i - 1] if i >= 1 else 0.0
        f2 = f[i - 2] if i >= 2 else 0.0
        inv1 = invd[i - 1] if i >= 1 else 1.0
        inv2 = invd[i - 2] if i >= 2 else 1.0
        l1_1 = l1[i - 1] if i >= 1 else 0.0
        invd[i], l1[i], l2[i] = ldl_row(d[i], e1, f2, inv1, inv2, l1_1)


@_jit
def _ldl_solve(invd, l1, l2, b, out):
    """out = (L D L^T)^-1 b (out may be b), row by row (``forward_row``, ``back_row``;
    the rows without two neighbours get zeros); returns sum(out), summed as the back
    substitution goes."""
    n = b.shape[0]
    for i in range(min(n, 2)):
        out[i] = forward_row(b[i], l1[i], l2[i], out[i - 1] if i >= 1 else 0.0, 0.0)
    for i in range(2, n):
        out[i] = forward_row(b[i], l1[i], l2[i], out[i - 1], out[i - 2])
    s = 0.0
    if n >= 1:
        zi = back_row(out[n - 1], invd[n - 1], 0.0, 0.0, 0.0, 0.0)
        out[n - 1] = zi
        s += zi
    if n >= 2:
        zi = back_row(out[n - 2], invd[n - 2], l1[n - 1], 0.0, out[n - 1], 0.0)
        out[n - 2] = zi
        s += zi
    for i in range(n - 3, -1, -1):
        zi = back_row(out[i], invd[i], l1[i + 1], l2[i + 2], out[i + 1], out[i + 2])
        out[i] = zi
        s += zi
    return s


@_jit
def _penta_at(i, n, d, e, f, y):
    """(band y)_i with bounds checks, for the first and last two rows: ``penta``'s sum,
    in its order, with the absent neighbours' terms left out (the batch adds their exact
    zeros instead; the same bits: measured 6 % faster at N = 128 than passing zeros)."""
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


@_jit_inline
def p_main(dt, cd, c_lin, kd):
    """The step matrix's main diagonal at a node: 1 + dt/2 (cd + c_lin) + dt^2/4 kd."""
    return 1.0 + (0.5 * dt) * (cd + c_lin) + (0.25 * dt * dt) * kd


@_jit_inline
def p_off(dt, c, k):
    """The step matrix's off-diagonal from Cs's c and K's k: dt/2 c + dt^2/4 k."""
    return (0.5 * dt) * c + (0.25 * dt * dt) * k


@_jit_inline
def rank_one_sigma(dt, c_r1, k_r1):
    """The rank-one coefficient of the step matrix: dt/2 c_r1 + dt^2/4 k_r1."""
    return (0.5 * dt) * c_r1 + (0.25 * dt * dt) * k_r1


# The scheme node by node. Both layouts of the step (``advance`` here: one member, a
# vector per quantity; ``batch_kernel``: LANES members interleaved in node records) call
# these for every node, so the arithmetic of a step is written once and a batch member
# is the single run bit for bit. Missing neighbours (the first and last two rows) come
# as zeros: adding or subtracting an exact zero changes nothing.


@_jit_inline
def penta(d, em, ep, fm, fp, am2, am1, a, ap1, ap2):
    """Row i of a symmetric pentadiagonal band times a: d_i a_i + e_{i-1} a_{i-1} +
    e_i a_{i+1} + f_{i-2} a_{i-2} + f_i a_{i+2} (em = e_{i-1}, ep = e_i, fm, fp)."""
    return d * a + em * am1 + ep * ap1 + fm * am2 + fp * ap2


@_jit_inline
def half_step(x, v, hd):
    """y = x + dt/2 v, where K acts."""
    return x + hd * v


@_jit_inline
def rank_one(c_r1, sv, k_r1, sy):
    """The cable integral's term of every row: c_r1 sum(v) + k_r1 sum(y)."""
    return c_r1 * sv + k_r1 * sy


@_jit_inline
def jacobian(vi, c3, c5):
    """J = f'(v) = (3 c3 + 5 c5 v^2) v^2."""
    v2 = vi * vi
    return (3.0 * c3 + 5.0 * c5 * v2) * v2


@_jit_inline
def rhs(dt, cv, ky, rank1, vi, c_lin, c3, c5):
    """A row of the right-hand side, r = -dt (Cs v + c_lin v + f(v) + K y + rank one),
    f(v) = (c3 + c5 v^2) v^3, from the row's cv = (Cs v)_i and ky = (K y)_i."""
    v2 = vi * vi
    return -dt * (cv + c_lin * vi + (c3 + c5 * v2) * v2 * vi + ky + rank1)


@_jit_inline
def turbulence(r, hd, load2, damp2, vi, dp):
    """r plus the external input dt/2 (q0 + q1 - (c0 + c1) (v + dp/2)); load2 = q0 + q1,
    damp2 = c0 + c1 (the step's two ends)."""
    return r + hd * (load2 - damp2 * (vi + 0.5 * dp))


@_jit_inline
def curvature(vi, c3, c5):
    """f''(v) = (6 c3 + 20 c5 v^2) v."""
    return (6.0 * c3 + 20.0 * c5 * vi * vi) * vi


@_jit_inline
def correction(r, dt, vi, jv, dp, c3, c5):
    """r with the galloping branch's explicit correction, -dt dp (J/2 + f''(v) dp/4): the
    aerodynamic force averaged over the step's ends, dp = 2 d1 - d2 extrapolated."""
    return r - dt * dp * (0.5 * jv + 0.25 * curvature(vi, c3, c5) * dp)


@_jit_inline
def stiff_pivot(d0, hd, jv):
    """A stiff step's diagonal of P: P0's plus (dt/2) J."""
    return d0 + hd * jv


@_jit_inline
def ldl_row(d, e, f, inv1, inv2, l1_1):
    """Row i of the LDL^T of a symmetric pentadiagonal matrix: (1/D_i, L_i,i-1, L_i,i-2)
    from its d_i, e_{i-1}, f_{i-2} and rows i-1, i-2 (1/D: inv1, inv2; L_i-1,i-2: l1_1;
    rows before the first: inv 1, the rest 0)."""
    a2 = f * inv2
    off1 = e - a2 * l1_1 / inv2
    a1 = off1 * inv1
    return 1.0 / (d - a1 * a1 / inv1 - a2 * a2 / inv2), a1, a2


@_jit_inline
def forward_row(b, l1, l2, z1, z2):
    """Forward substitution's row: b_i - L_i,i-1 z_{i-1} - L_i,i-2 z_{i-2}."""
    return b - l1 * z1 - l2 * z2


@_jit_inline
def back_row(z, inv, l1n, l2n, z1, z2):
    """Back substitution's row: z_i / D_i - L_i+1,i z_{i+1} - L_i+2,i z_{i+2}."""
    return z * inv - l1n * z1 - l2n * z2


@_jit_inline
def sherman_morrison(sigma, s, denom):
    """The rank-one update's coefficient: sigma 1.(P^-1 r) / (1 + sigma 1.w)."""
    return sigma * s / denom


@_jit_inline
def update(x, v, z, coef, w, dt, hd):
    """The step's end at a node: delta = z - coef w (z = P^-1 r), x' = x + dt v + dt/2
    delta, v' = v + delta. Returns (x', v', delta)."""
    di = z - coef * w
    return x + (dt * v + hd * di), v + di, di


@_jit
def factor(ops, dt, c_lin, p):
    """The wind's constant step matrix P = I + dt/2 (Cs + c_lin) + dt^2/4 K into ``p``
    (Factors): bands, LDL^T, w = P^-1 1. Returns (sigma, 1 + sigma 1.w) of the
    Sherman-Morrison rank-one update."""
    n = p.d.shape[0]
    for i in range(n):
        p.d[i] = p_main(dt, ops.cd[i], c_lin, ops.kd[i])
    for i in range(n - 1):
        p.e[i] = p_off(dt, ops.cce[i], ops.ke[i])
    for i in range(n - 2):
        p.f[i] = p_off(dt, ops.cf[i], ops.kf[i])
    _ldl_factor(p.d, p.e, p.f, p.inv, p.l1, p.l2)
    for i in range(n):
        p.w[i] = 1.0
    sigma = rank_one_sigma(dt, ops.c_r1, ops.k_r1)
    return sigma, 1.0 + sigma * _ldl_solve(p.inv, p.l1, p.l2, p.w, p.w)


@_jit
def coefficients(ops, dt, c_lin, c3, c5, p):
    """P factored into ``p`` and the Coefficients of the wind's steps."""
    sigma, denom0 = factor(ops, dt, c_lin, p)
    return Coefficients(dt, c_lin, c3, c5, sigma, denom0)


class Orbit(NamedTuple):
    """What the shooting map asks of ``advance`` besides the state (zero-size arrays for
    none): the mode shape phi (n,) and, per step, q and q' (its modal coordinate and
    rate at the step's start); tangent columns (4n, m) propagated with the state and the
    tangent's scratch (3, n, TANGENT_BLOCK); gh (2, steps, n): the linearisation's g, h
    of every step recorded (for ``tangent_run``), or shape (2, 0, n)."""

    phi: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tangent: np.ndarray
    scratch: np.ndarray
    gh: np.ndarray


def no_orbit(n: int) -> Orbit:
    """The single run's Orbit: nothing sampled, no tangent."""
    return Orbit(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((4 * n, 0)),
                 np.zeros((3, 0, TANGENT_BLOCK)), np.zeros((2, 0, n)))


@_jit
def advance(x, v, d1, d2, n_steps, ops, co, p0, wk, load, damp, stiff_ok, limit, orbit):
    """The scheme's steps, in place on the state (x, v, d1, d2): displacement, velocity
    and the last two velocity increments. The one kernel of the single run
    (``simulation.FDSimulation``) and the shooting map (``continuation.shooting``).

    ops, co, p0, wk : the Operators, the wind's Coefficients and factored step matrix
    (``coefficients``), the StepWork. load, damp : the external input at the step ends,
    shape (n_steps + 1, n) (shape (0, n): none), added as dt/2 (q0 + q1 - (c0 + c1)
    (v + dp/2)). A step on the galloping branch ((dt/2) max|J| <= JACOBIAN_SPLIT)
    averages the aerodynamic force over its ends with the increment extrapolated,
    dp = 2 d1 - d2, as the explicit correction -dt dp (J/2 + f''(v) dp/4), on P0's
    factors; a stiff step puts J on P's diagonal and refactors it, when ``stiff_ok``.
    limit : the largest |x| allowed (RUNAWAY past it). orbit : the shooting map's
    samples and tangent columns (``Orbit``); where it samples, x is also tested for
    non-finite values (DIVERGED).

    Returns (steps done, status): OK, DIVERGED (non-finite), RUNAWAY or STIFF (a stiff
    step where ``stiff_ok`` is False; the state is left at that step's start).
    """
    n = x.shape[0]
    dt = co.dt
    hd = 0.5 * dt
    c_lin, c3, c5, sigma, denom0 = co.c_lin, co.c3, co.c5, co.sigma, co.denom0
    kd, ke, kf, cd, cce, cf = ops.kd, ops.ke, ops.kf, ops.cd, ops.cce, ops.cf
    k_r1, c_r1 = ops.k_r1, ops.c_r1
    y, r, J, z, g, h = wk.y, wk.r, wk.J, wk.z, wk.g, wk.h
    inv0, l10, l20, w0 = p0.inv, p0.l1, p0.l2, p0.w
    ps = wk.stiff
    pd, pe, pf, inv, l1, l2, w = ps.d, p0.e, p0.f, ps.inv, ps.l1, ps.l2, ps.w
    phi, q, qd = orbit.phi, orbit.q, orbit.qd
    sampled = phi.shape[0] > 0
    tangent = orbit.tangent.shape[1] > 0
    gh = orbit.gh
    record = gh.shape[1] > 0
    turbulent = load.shape[0] > 0
    pn = 0.0
    for i in range(phi.shape[0]):
        pn += phi[i] * phi[i]
    for k in range(n_steps):
        if sampled:
            sq = 0.0
            sqd = 0.0
            for i in range(n):
                sq += x[i] * phi[i]
                sqd += v[i] * phi[i]
            q[k] = sq / pn
            qd[k] = sqd / pn
        # y = x + dt/2 v; r = -dt (Cs v + c_lin v + f(v) + K y); J = f'(v)
        jmax = _stage(x, v, y, r, J, kd, ke, kf, cd, cce, cf, k_r1, c_r1, dt, c_lin, c3, c5)
        if turbulent:
            for i in range(n):
                r[i] = turbulence(r[i], hd, load[k, i] + load[k + 1, i],
                                  damp[k, i] + damp[k + 1, i], v[i], 2.0 * d1[i] - d2[i])
        if hd * jmax <= JACOBIAN_SPLIT:  # constant matrix, force averaged explicitly
            for i in range(n):
                r[i] = correction(r[i], dt, v[i], J[i], 2.0 * d1[i] - d2[i], c3, c5)
            if tangent or record:  # the linearisation's node-wise terms, at the step's start
                for i in range(n):
                    dp = 2.0 * d1[i] - d2[i]
                    vi = v[i]
                    f2 = curvature(vi, c3, c5)
                    f3 = 6.0 * c3 + 60.0 * c5 * vi * vi
                    g[i] = J[i] + 0.5 * f2 * dp + 0.25 * f3 * dp * dp
                    h[i] = 0.5 * J[i] + 0.5 * f2 * dp
                if record:
                    for i in range(n):
                        gh[0, k, i] = g[i]
                        gh[1, k, i] = h[i]
            coef = sherman_morrison(sigma, _ldl_solve(inv0, l10, l20, r, z), denom0)
            wv = w0
        elif not stiff_ok:
            return k, STIFF
        else:  # stiff: J on the diagonal, refactor for this step
            for i in range(n):
                pd[i] = stiff_pivot(p0.d[i], hd, J[i])
            _ldl_factor(pd, pe, pf, inv, l1, l2)
            for i in range(n):
                w[i] = 1.0
            sw = _ldl_solve(inv, l1, l2, w, w)
            coef = sherman_morrison(sigma, _ldl_solve(inv, l1, l2, r, z), 1.0 + sigma * sw)
            wv = w
        if not math.isfinite(coef):
            return k, DIVERGED
        if tangent:  # (g, h and the factors are the step's: the state may move after)
            tangent_step(ops, p0, co, g, h, orbit.tangent, orbit.scratch)
        amax = 0.0
        for i in range(n):
            x[i], v[i], di = update(x[i], v[i], z[i], coef, wv[i], dt, hd)
            d2[i] = d1[i]
            d1[i] = di
            ax = abs(x[i])
            if ax > amax:
                amax = ax
        if not (amax <= limit):  # NaN fails this test too
            return k + 1, RUNAWAY
        if sampled:
            for i in range(n):
                if not math.isfinite(x[i]):
                    return k + 1, DIVERGED
    return n_steps, OK


@_jit
def _stage(x, v, y, r, J, kd, ke, kf, cd, cce, cf, k_r1, c_r1, dt, c_lin, c3, c5):
    """The step's explicit part: y = x + dt/2 v; r = -dt (Cs v + c_lin v + f(v) + K y +
    rank one), f(v) = (c3 + c5 v^2) v^3; J = f'(v). Returns max |J|. (The arrays come
    one by one: numba optimises loops over argument arrays better than over the fields
    of a tuple, by 8-25 % on a step, measured.)"""
    n = x.shape[0]
    hd = 0.5 * dt
    sy = 0.0
    sv = 0.0
    for i in range(n):
        y[i] = half_step(x[i], v[i], hd)
        sy += y[i]
        sv += v[i]
    rank1 = rank_one(c_r1, sv, k_r1, sy)
    jmax = 0.0
    for i in range(n):
        if 2 <= i < n - 2:  # interior rows: no bounds checks
            ky = penta(kd[i], ke[i - 1], ke[i], kf[i - 2], kf[i],
                       y[i - 2], y[i - 1], y[i], y[i + 1], y[i + 2])
            cv = penta(cd[i], cce[i - 1], cce[i], cf[i - 2], cf[i],
                       v[i - 2], v[i - 1], v[i], v[i + 1], v[i + 2])
        else:
            ky = _penta_at(i, n, kd, ke, kf, y)
            cv = _penta_at(i, n, cd, cce, cf, v)
        vi = v[i]
        jv = jacobian(vi, c3, c5)
        J[i] = jv
        if abs(jv) > jmax:
            jmax = abs(jv)
        r[i] = rhs(dt, cv, ky, rank1, vi, c_lin, c3, c5)
    return jmax


@_jit
def tangent_step(ops, p0, co, g, h, tan, scratch):
    """One step of the tangent map (the galloping branch's exact linearisation, about the
    step's start: g, h of ``advance``) on all columns of tan (4n, m), in blocks of columns.

    Row blocks of tan: dx, dv, dd1, dd2. Row-major, so a block's columns are contiguous
    and the inner loops (over the block's columns) vectorise. scratch: (3, n,
    TANGENT_BLOCK).
    """
    n = g.shape[0]
    m = tan.shape[1]
    dt = co.dt
    hd = 0.5 * dt
    c_lin = co.c_lin
    kd, ke, kf, cd, cce, cf = ops.kd, ops.ke, ops.kf, ops.cd, ops.cce, ops.cf
    k_r1, c_r1 = ops.k_r1, ops.c_r1
    inv0, l10, l20, w0 = p0.inv, p0.l1, p0.l2, p0.w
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
            tc[b] = co.sigma * tc[b] / co.denom0
        for i in range(n):
            for b in range(nb):
                di = DR[i, b] - tc[b] * w0[i]
                j = j0 + b
                tan[3 * n + i, j] = tan[2 * n + i, j]
                tan[2 * n + i, j] = di
                tan[i, j] += dt * tan[n + i, j] + hd * di
                tan[n + i, j] += di


@_jit
def tangent_run(ops, p0, co, gh, tan, scratch):
    """The tangent columns tan (4n, m) through the steps whose g, h ``advance`` recorded
    in gh (2, steps, n), in place: the same products as propagating them with the state,
    without integrating the state again."""
    for k in range(gh.shape[1]):
        tangent_step(ops, p0, co, gh[0, k], gh[1, k], tan, scratch)
