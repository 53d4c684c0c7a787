"""The batched FD kernel (numba): groups of LANES members in flat rows of node records.

Used by ``physics.fd.batch.FDBatch`` (the public interface: its module docstring). The
step is the scheme's, node by node: every value is computed by the functions of
``scheme`` that ``scheme.advance`` calls (``penta``, ``rhs``, ``jacobian``,
``turbulence``, ``correction``, ``stiff_pivot``, ``ldl_row``, ``forward_row``,
``back_row``, ``sherman_morrison``, ``update``, ``half_step``, ``rank_one``) with the
same operands in the same order, so a member's state is the single run's bit for bit.
Only the layout differs: a group of 8 members is one flat float64 row of node records,
one record per node, each field of a record holding the 8 lanes (one cache line); two
ghost records of zeros at each end stand for the missing neighbours (the scheme adds
or subtracts their exact zeros). The passes read and write nothing but records, at
unsigned, compile-time constant offsets from the current record, so LLVM vectorises
every lane loop without runtime alias checks (any other array would need them, and the
vectoriser declines checks for loops this short). Plain Python where numba is absent.
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.physics.fd.scheme import (
    DIVERGED,
    HAVE_NUMBA,
    JACOBIAN_SPLIT,
    OK,
    RUNAWAY,
    RUNAWAY_LIMIT,
    back_row,
    correction,
    forward_row,
    half_step,
    jacobian,
    ldl_row,
    numba,
    p_main,
    p_off,
    penta,
    rank_one,
    rank_one_sigma,
    rhs,
    sherman_morrison,
    stiff_pivot,
    turbulence,
    update,
)

_bjit = (lambda fn: numba.njit(cache=True, nogil=True, error_model='numpy')(fn)) if HAVE_NUMBA \
    else (lambda fn: fn)
_bjit_inline = (lambda fn: numba.njit(cache=True, nogil=True, error_model='numpy',
                                      inline='always')(fn)) if HAVE_NUMBA else (lambda fn: fn)


# The kernel. Members go in groups of LANES, a compile-time constant: every lane loop has
# a known trip count and every access is a constant distance from its node record.
LANES = 8
# Fields of a node record, by name. The passes read and write nothing but records, at
# constant distances from the current one: any other array would need a runtime alias
# check, and the vectoriser declines those for loops this short. So the record holds,
# after the state (x, v, the last increment d1 and the extrapolated dp = 2 d1 - d2),
# y = x + dt/2 v, z and the current factors of P, the running sums and maxima of the
# passes (each record has the value up to its node, the last one the total), the lanes'
# constants (written once per call) and the per-step lane values a pass carries from
# record to record (the rank-one term and the stiff flag forward from the ghost before
# node 0; the Sherman-Morrison coefficient likewise in the update), the step's input
# summed over its two ends, and P0's factors last (cold).
(_X, _V, _D1, _DP, _Y, _Z, _INV, _L1, _L2, _W, _JMR, _SZR, _SYR, _SVR, _AMR, _RK1R,
 _STIFFR, _COEFR, _CLINR, _C3R, _C5R, _SLR, _SDR, _INV0, _L10, _L20, _W0) = range(27)
FIELDS = 27
# per-lane scalars outside the passes: the wind's coefficients, 1 + sigma 1.w of P0 and
# of the step's P
_CLIN, _C3, _C5, _DEN0, _DEN = range(5)
SCALARS = 5
GHOSTS = 2  # zero records before and after the n nodes: no bounds checks, no edge code
SAMPLE_ROWS = 4  # q, q', sum x^2, sum v^2 at each sample
REC = FIELDS * LANES  # one node record
# Offsets are unsigned: numba then emits no negative-index wraparound, the addresses stay
# affine and the lane loops vectorise. Field f of a record is at O<f>, scalar k at O<k>.
(OX, OV, OD1, ODP, OY, OZ, OINV, OL1, OL2, OW, OJMR, OSZR, OSYR, OSVR, OAMR, ORK1R,
 OSTIFFR, OCOEFR, OCLINR, OC3R, OC5R, OSLR, OSDR, OINV0, OL10, OL20, OW0) = (
    np.uint64(f * LANES) for f in range(FIELDS))
OCLIN, OC3, OC5, ODEN0, ODEN = (np.uint64(k * LANES) for k in range(SCALARS))
UL = np.uint64(LANES)
UREC = np.uint64(REC)
U2REC = np.uint64(2 * REC)
# what a stopped member's lane is cleared of (it then stays at rest)
_CLEARED = (OX, OV, OD1, ODP, OY, OZ, OJMR, OSZR, OSYR, OSVR, OAMR, ORK1R, OCOEFR)


def records_size(n: int) -> int:
    """Length of one group's row of node records for n interior nodes."""
    return (n + 2 * GHOSTS) * REC


@_bjit
def _rec(i):
    """Offset of interior node i's record."""
    return np.uint64(i + GHOSTS) * UREC


@_bjit
def _factor_lanes(S, G, n, ops, pe, pf, dt, stiff_only):
    """Every lane's P factored as ``scheme.factor`` does (``ldl_row``), into _INV, _L1,
    _L2, then w = P^-1 1 into _W (``forward_row``, ``back_row``) and 1 + sigma 1.w into
    _DEN. P's diagonal is P0's, plus ``stiff_pivot``'s (dt/2) f'(v) in the lanes whose
    _STIFFR is set when ``stiff_only`` (the flag is carried from the ghost before node 0):
    a lane that is not stiff gets P0's factors again, bit for bit. ops: the padded bands;
    pe[i], pf[i]: P's e[i - 1], f[i - 2] (0 outside). The running sum of w goes through
    _SZR, free outside a step's backward pass."""
    hd = 0.5 * dt
    for i in range(n):
        o = _rec(i)
        o1 = o - UREC
        o2 = o - U2REC
        e1 = pe[i]
        f2 = pf[i]
        kdi = ops.kd[i + GHOSTS]
        cdi = ops.cd[i + GHOSTS]
        for m in range(UL):
            di = p_main(dt, cdi, S[o + OCLINR + m], kdi)
            if stiff_only:
                stiff = S[o1 + OSTIFFR + m]
                S[o + OSTIFFR + m] = stiff
                if stiff != 0.0:
                    di = stiff_pivot(di, hd, jacobian(S[o + OV + m], S[o + OC3R + m],
                                                      S[o + OC5R + m]))
            inv, a1, a2 = ldl_row(di, e1, f2, S[o1 + OINV + m], S[o2 + OINV + m],
                                  S[o1 + OL1 + m])
            S[o + OINV + m] = inv
            S[o + OL1 + m] = a1
            S[o + OL2 + m] = a2
    for i in range(n):  # forward substitution of 1
        o = _rec(i)
        o1 = o - UREC
        o2 = o - U2REC
        for m in range(UL):
            S[o + OW + m] = forward_row(1.0, S[o + OL1 + m], S[o + OL2 + m], S[o1 + OW + m],
                                        S[o2 + OW + m])
    for i in range(n - 1, -1, -1):  # back substitution, summed in the scheme's order
        o = _rec(i)
        p1 = o + UREC
        p2 = o + U2REC
        for m in range(UL):
            zi = back_row(S[o + OW + m], S[o + OINV + m], S[p1 + OL1 + m], S[p2 + OL2 + m],
                          S[p1 + OW + m], S[p2 + OW + m])
            S[o + OW + m] = zi
            S[o + OSZR + m] = S[p1 + OSZR + m] + zi
    sigma = rank_one_sigma(dt, ops.c_r1, ops.k_r1)
    o = _rec(0)
    for m in range(UL):
        G[ODEN + m] = 1.0 + sigma * S[o + OSZR + m]


@_bjit
def _forward(S, n, dt, ops, masked, turb):
    """Every row's right-hand side (``rhs`` on ``penta``'s stencils, the rank-one term
    carried from the ghost before node 0, ``turbulence`` with ``turb``), with the
    explicit ``correction`` in every lane or, when ``masked``, in the lanes whose _STIFFR
    is 0 (carried likewise); the forward substitution z = L^-1 r with the current factors
    (``forward_row``) and the running max |f'(v)| (_JMR)."""
    hd = 0.5 * dt
    kd, ke, kf, cd, cce, cf = ops.kd, ops.ke, ops.kf, ops.cd, ops.cce, ops.cf
    for i in range(n):
        r = i + GHOSTS
        o = _rec(i)
        om1 = o - UREC
        om2 = o - U2REC
        op1 = o + UREC
        op2 = o + U2REC
        a0, a1, a2, a3, a4 = kd[r], ke[r - 1], ke[r], kf[r - 2], kf[r]
        b0, b1, b2, b3, b4 = cd[r], cce[r - 1], cce[r], cf[r - 2], cf[r]
        for m in range(UL):
            ky = penta(a0, a1, a2, a3, a4, S[om2 + OY + m], S[om1 + OY + m], S[o + OY + m],
                       S[op1 + OY + m], S[op2 + OY + m])
            cv = penta(b0, b1, b2, b3, b4, S[om2 + OV + m], S[om1 + OV + m], S[o + OV + m],
                       S[op1 + OV + m], S[op2 + OV + m])
            rank1 = S[om1 + ORK1R + m]
            S[o + ORK1R + m] = rank1
            vi = S[o + OV + m]
            c3 = S[o + OC3R + m]
            c5 = S[o + OC5R + m]
            jv = jacobian(vi, c3, c5)
            a = abs(jv)
            jm = S[om1 + OJMR + m]
            S[o + OJMR + m] = a if a > jm else jm
            ri = rhs(dt, cv, ky, rank1, vi, S[o + OCLINR + m], c3, c5)
            dp = S[o + ODP + m]
            if turb:
                ri = turbulence(ri, hd, S[o + OSLR + m], S[o + OSDR + m], vi, dp)
            rc = correction(ri, dt, vi, jv, dp, c3, c5)
            if masked:
                stiff = S[om1 + OSTIFFR + m]
                S[o + OSTIFFR + m] = stiff
                rc = rc if stiff == 0.0 else ri
            S[o + OZ + m] = forward_row(rc, S[o + OL1 + m], S[o + OL2 + m], S[om1 + OZ + m],
                                        S[om2 + OZ + m])


@_bjit_inline
def _back_node(S, o, m, s):
    """Lane m of node record o in the backward pass: ``back_row``; returns the running
    sum of z with this row's added."""
    op1 = o + UREC
    op2 = o + U2REC
    zi = back_row(S[o + OZ + m], S[o + OINV + m], S[op1 + OL1 + m], S[op2 + OL2 + m],
                  S[op1 + OZ + m], S[op2 + OZ + m])
    S[o + OZ + m] = zi
    return s + zi


@_bjit
def _backward(S, n):
    """Rows n-1 down to 0: the back substitution (``back_row``) and the running sum of
    z = P^-1 r (_SZR; node 0's record holds the total) in the scheme's order. Four rows
    to a lane loop, the sum in a register between them: a loop this short over one row
    is unrolled whole and then not vectorised (measured: 1.6x the time)."""
    i = n - 1
    while (i + 1) % 4 != 0:
        o = _rec(i)
        for m in range(UL):
            S[o + OSZR + m] = _back_node(S, o, m, S[o + UREC + OSZR + m])
        i -= 1
    while i >= 3:
        o = _rec(i)
        low = o - U2REC - UREC
        for m in range(UL):
            s = _back_node(S, o, m, S[o + UREC + OSZR + m])
            s = _back_node(S, o - UREC, m, s)
            s = _back_node(S, o - U2REC, m, s)
            S[low + OSZR + m] = _back_node(S, low, m, s)
        i -= 4


@_bjit_inline
def _update_node(S, o, m, coef, sy, sv, am, step, dt, hd):
    """Lane m of node record o in the update pass (``_update``), the running values
    (the sums of y and v, max |x|) passed in and out."""
    xi = S[o + OX + m]
    vi = S[o + OV + m]
    if step:
        xi, vi, di = update(xi, vi, S[o + OZ + m], coef, S[o + OW + m], dt, hd)
        S[o + ODP + m] = 2.0 * di - S[o + OD1 + m]
        S[o + OD1 + m] = di
        S[o + OX + m] = xi
        S[o + OV + m] = vi
    yi = half_step(xi, vi, hd)
    S[o + OY + m] = yi
    a = abs(xi)
    return sy + yi, sv + vi, a if a > am else am


@_bjit_inline
def _update_rows(S, o, m, rows, step, dt, hd):
    """Lane m of ``rows`` (1 or 4) rows from record o on: the running values read from
    the record before, kept in registers, stored in the last row's record."""
    om1 = o - UREC
    coef = S[om1 + OCOEFR + m]
    sy = S[om1 + OSYR + m]
    sv = S[om1 + OSVR + m]
    am = S[om1 + OAMR + m]
    sy, sv, am = _update_node(S, o, m, coef, sy, sv, am, step, dt, hd)
    last = o
    if rows == 4:
        sy, sv, am = _update_node(S, o + UREC, m, coef, sy, sv, am, step, dt, hd)
        sy, sv, am = _update_node(S, o + U2REC, m, coef, sy, sv, am, step, dt, hd)
        last = o + U2REC + UREC
        sy, sv, am = _update_node(S, last, m, coef, sy, sv, am, step, dt, hd)
    S[last + OCOEFR + m] = coef
    S[last + OSYR + m] = sy
    S[last + OSVR + m] = sv
    S[last + OAMR + m] = am


@_bjit
def _update(S, n, dt, step):
    """Rows 0 to n-1: with ``step``, the step's end (``update``: delta = z - coef w, the
    coefficient carried from the ghost before node 0; the increments d1 and dp =
    2 d1 - d2); then y = x + dt/2 v (``half_step``), the running sums of y and v for the
    next step's rank-one term (in the scheme's order) and max |x| (a NaN never the max,
    as in the scheme), four rows to a lane loop (the running values in registers between
    them; the last record holds the totals)."""
    hd = 0.5 * dt
    i = 0
    while i + 4 <= n:
        o = _rec(i)
        for m in range(UL):
            _update_rows(S, o, m, 4, step, dt, hd)
        i += 4
    while i < n:
        o = _rec(i)
        for m in range(UL):
            _update_rows(S, o, m, 1, step, dt, hd)
        i += 1


@_bjit
def _copy_fields(S, n, src, dst, count):
    """Fields src..src+count-1 of every node record (ghosts too) into dst..dst+count-1."""
    so = np.uint64(src * LANES)
    do = np.uint64(dst * LANES)
    for i in range(n + 2 * GHOSTS):
        o = np.uint64(i) * UREC
        for k in range(np.uint64(count * LANES)):
            S[o + do + k] = S[o + so + k]


@_bjit
def _rank_one_ahead(S, n, ops):
    """Every lane's rank-one term of the next step (``rank_one`` of the sums that
    ``_update`` left in the last record) into the ghost before node 0."""
    head = _rec(0) - UREC
    last = _rec(n - 1)
    for m in range(UL):
        S[head + ORK1R + m] = rank_one(ops.c_r1, S[last + OSVR + m], ops.k_r1,
                                       S[last + OSYR + m])


@_bjit
def _start_group(S, G, n, dt, ops):
    """The lanes' coefficients into every record; P0 = I + dt/2 (Cs + c_lin) + dt^2/4 K
    of every lane factored in the primary fields, with their copy (_INV0 ...) and _DEN0;
    y = x + dt/2 v with its sums and the first step's rank-one term. Returns P's bands
    as _factor_lanes wants them."""
    pe = np.zeros(n)
    pf = np.zeros(n)
    for i in range(n):  # row i: P's e[i - 1] and f[i - 2] (ghost bands are 0)
        r = i + GHOSTS
        pe[i] = p_off(dt, ops.cce[r - 1], ops.ke[r - 1])
        pf[i] = p_off(dt, ops.cf[r - 2], ops.kf[r - 2])
    for r in range(n + 2 * GHOSTS):
        o = np.uint64(r) * UREC
        for m in range(UL):
            S[o + OCLINR + m] = G[OCLIN + m]
            S[o + OC3R + m] = G[OC3 + m]
            S[o + OC5R + m] = G[OC5 + m]
            S[o + OSTIFFR + m] = 0.0
            S[o + OINV + m] = 1.0  # ghosts: a unit pivot (never 0/0)
            S[o + OL1 + m] = 0.0
            S[o + OL2 + m] = 0.0
            S[o + OW + m] = 0.0
    _factor_lanes(S, G, n, ops, pe, pf, dt, False)
    for m in range(UL):
        G[ODEN0 + m] = G[ODEN + m]
    _copy_fields(S, n, _INV, _INV0, 4)
    _update(S, n, dt, False)
    _rank_one_ahead(S, n, ops)
    return pe, pf


@_bjit
def _advance_group(S, G, n, n_steps, stride, dt, ops, phi, status, fail_step, samples,
                   load, damp):
    """Advance one group of LANES members by ``n_steps`` steps, in place (module
    docstring). S: the group's node records (``records_size``); G: its lane scalars; ops:
    the Operators with the bands padded by GHOSTS zeros at both ends; status, fail_step:
    int64, shape (LANES,); samples: shape (4, n_steps // stride, LANES); load, damp: the
    turbulence input at the step ends, shape (n_steps + 1, n, LANES), or (0, n, LANES)
    for none."""
    hd = 0.5 * dt
    sigma = rank_one_sigma(dt, ops.c_r1, ops.k_r1)
    pe, pf = _start_group(S, G, n, dt, ops)
    first = _rec(0)
    last = _rec(n - 1)
    head = first - UREC  # the ghost before node 0: the carried lane values
    n_samples = samples.shape[1]
    turb = load.shape[0] > 0
    for step in range(n_steps):
        if turb:
            for i in range(n):
                o = _rec(i)
                for m in range(UL):
                    S[o + OSLR + m] = load[step, i, m] + load[step + 1, i, m]
                    S[o + OSDR + m] = damp[step, i, m] + damp[step + 1, i, m]
        _forward(S, n, dt, ops, False, turb)
        any_stiff = False
        for m in range(UL):
            stiff = not (hd * S[last + OJMR + m] <= JACOBIAN_SPLIT)
            any_stiff = any_stiff or stiff
            S[head + OSTIFFR + m] = 1.0 if stiff else 0.0
        den = ODEN0
        if any_stiff:  # J on the stiff lanes' diagonals (the others get P0's factors again)
            _factor_lanes(S, G, n, ops, pe, pf, dt, True)
            _forward(S, n, dt, ops, True, turb)
            den = ODEN
        _backward(S, n)
        failed = False
        for m in range(UL):
            coef = sherman_morrison(sigma, S[first + OSZR + m], G[den + m])
            S[head + OCOEFR + m] = coef
            if status[m] == OK and not math.isfinite(coef):
                status[m] = DIVERGED
                fail_step[m] = step
                failed = True
        _update(S, n, dt, True)
        _rank_one_ahead(S, n, ops)
        if any_stiff:  # P0's factors back in the primary fields
            _copy_fields(S, n, _INV0, _INV, 4)
        for m in range(UL):
            if status[m] == OK and not (S[last + OAMR + m] <= RUNAWAY_LIMIT):
                status[m] = RUNAWAY
                fail_step[m] = step + 1
                failed = True
        if failed:
            for m in range(UL):
                if status[m] != OK:
                    for r in range(n + 2 * GHOSTS):
                        o = np.uint64(r) * UREC
                        for f in _CLEARED:
                            S[o + f + m] = 0.0
        if (step + 1) % stride == 0:
            k = (step + 1) // stride - 1
            if k < n_samples:
                for m in range(UL):
                    for j in range(SAMPLE_ROWS):
                        samples[j, k, m] = 0.0
                for i in range(n):
                    p = phi[i]
                    o = _rec(i)
                    for m in range(UL):
                        xi = S[o + OX + m]
                        vi = S[o + OV + m]
                        samples[0, k, m] += xi * p
                        samples[1, k, m] += vi * p
                        samples[2, k, m] += xi * xi
                        samples[3, k, m] += vi * vi


@_bjit
def _advance_groups(S, G, n, n_steps, stride, dt, ops, phi, status, fail_step, samples,
                    load, damp):
    """``_advance_group`` on every group in turn (rows of S, G, status, fail_step,
    samples): one group's working set stays in cache for all its steps."""
    for g in range(S.shape[0]):
        _advance_group(S[g], G[g], n, n_steps, stride, dt, ops, phi, status[g],
                       fail_step[g], samples[g], load[g], damp[g])


def _py_groups(*args):
    """The kernel's loops uncompiled (tests of the numba-free path)."""
    names = ('_advance_group', '_start_group', '_forward', '_backward', '_back_node', '_update',
             '_update_node', '_update_rows', '_factor_lanes', '_copy_fields', '_rank_one_ahead',
             '_rec')
    g = globals()
    saved = {k: g[k] for k in names}
    try:
        for k in names:
            g[k] = getattr(saved[k], 'py_func', saved[k])
        getattr(_advance_groups, 'py_func', _advance_groups)(*args)
    finally:
        g.update(saved)
