"""The batched FD kernel (numba): groups of LANES members in flat rows of node records.

Used by ``physics.fd.batch.FDBatch`` (the public interface, and the scheme's description:
its module docstring). Layout: a group of 8 members is one flat float64 row of node
records, one record per node, each field of a record holding the 8 lanes (one cache line);
two ghost records of zeros at each end. The passes read and write nothing but records, at
unsigned, compile-time constant offsets from the current record, so LLVM vectorises every
lane loop without runtime alias checks (any other array would need them, and the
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
    numba,
    p_main,
    p_off,
    rank_one_sigma,
)

_bjit = (lambda fn: numba.njit(cache=True, nogil=True, error_model='numpy')(fn)) if HAVE_NUMBA \
    else (lambda fn: fn)
_bjit_inline = (lambda fn: numba.njit(cache=True, nogil=True, error_model='numpy',
                                      inline='always')(fn)) if HAVE_NUMBA else (lambda fn: fn)


# The kernel. Members go in groups of LANES, a compile-time constant: every lane loop has
# a known trip count and every access is a constant distance from its node record.
LANES = 8
# Fields of a node record. The passes read and write nothing but records, at constant
# distances from the current one: any other array would need a runtime alias check, and
# the vectoriser declines those for loops this short. So the record holds, after the
# state and the factors, the running sums and maxima of the passes (each record has the
# value up to its node), the lanes' aerodynamic coefficients (written once per call) and
# the per-step lane constants, which a pass carries from record to record (the stiff
# flag forward from the ghost before node 0 in the masked redo, the Sherman-Morrison
# coefficient backward from the ghost after node n-1); P0's factors last (cold). The
# state is y = x + dt/2 v and v (x = y - dt/2 v where it is wanted).
# The turbulence input of the step (_TLR, _TDR: the load and damping at the step's two
# ends, summed and times dt/2) is copied into the records before each step's passes.
(_Y, _V, _DP, _EXT, _S1R, _Z, _INV, _L1, _L2, _W, _DOTR, _JMR, _AMR, _GLR, _AR, _BR,
 _H3R, _H5R, _K5R, _STIFFR, _COEFR, _CLINR, _INV0, _L10, _L20, _W0, _TLR, _TDR) = range(28)
FIELDS = 28
# per-lane scalars outside the passes
_CLIN, _C3, _C5, _DEN0, _DEN, _SUMW0, _SUMW, _RANK1 = range(8)
SCALARS = 8
GHOSTS = 2  # zero records before and after the n nodes: no bounds checks, no edge code
SAMPLE_ROWS = 4  # q, q', sum x^2, sum v^2 at each sample
REC = FIELDS * LANES  # one node record
# Offsets are unsigned: numba then emits no negative-index wraparound, the addresses stay
# affine and the lane loops vectorise. Field f of a record is at O<f>, scalar k at O<k>.
(OY, OV, ODP, OEXT, OS1R, OZ, OINV, OL1, OL2, OW, ODOTR, OJMR, OAMR, OGLR, OAR, OBR,
 OH3R, OH5R, OK5R, OSTIFFR, OCOEFR, OCLINR, OINV0, OL10, OL20, OW0, OTLR, OTDR) = (
    np.uint64(f * LANES) for f in range(FIELDS))
OCLIN, OC3, OC5, ODEN0, ODEN, OSUMW0, OSUMW, ORANK1 = (np.uint64(k * LANES)
                                                       for k in range(SCALARS))
UL = np.uint64(LANES)
UREC = np.uint64(REC)
U2REC = np.uint64(2 * REC)


def records_size(n: int) -> int:
    """Length of one group's row of node records for n interior nodes."""
    return (n + 2 * GHOSTS) * REC


@_bjit
def _rec(i):
    """Offset of interior node i's record."""
    return np.uint64(i + GHOSTS) * UREC


@_bjit
def _factor_lanes(S, G, n, ops, pe, pf, dt, stiff_only):
    """LDL^T of every lane's P (diagonal 1 + dt/2 (cd + c_lin) + dt^2/4 kd, plus (dt/2)
    f'(v) in the lanes whose _STIFFR is set when ``stiff_only``; the flag is carried from
    the ghost before node 0) into _INV, _L1, _L2, then w = P^-1 1 into _W and
    1 + sigma sum(w)'s sum(w) into _DEN: fd's _ldl_factor and _ldl_solve, operation for
    operation, in every lane (ops: the padded bands). pe[i], pf[i]: P's e[i - 1],
    f[i - 2] (0 outside). A lane
    that is not stiff gets P0's factors again, bit for bit. The running sum goes through
    _S1R, free between a step's forward and backward passes."""
    for i in range(n):
        o = _rec(i)
        o1 = o - UREC
        o2 = o - U2REC
        f2 = pf[i]
        e1 = pe[i]
        kdi = ops.kd[i + GHOSTS]
        cdi = ops.cd[i + GHOSTS]
        for m in range(UL):
            a2 = f2 * S[o2 + OINV + m]
            off1 = e1 - a2 * S[o1 + OL1 + m] / S[o2 + OINV + m]
            a1 = off1 * S[o1 + OINV + m]
            di = p_main(dt, cdi, S[o + OCLINR + m], kdi)
            if stiff_only:
                vi = S[o + OV + m]
                s2 = vi * vi
                jj = (S[o + OH3R + m] + S[o + OH5R + m] * s2) * s2  # -(dt/2) f'(v)
                stiff = S[o1 + OSTIFFR + m]
                S[o + OSTIFFR + m] = stiff
                di = di - (jj if stiff != 0.0 else 0.0)
            di = di - a1 * a1 / S[o1 + OINV + m] - a2 * a2 / S[o2 + OINV + m]
            S[o + OINV + m] = 1.0 / di
            S[o + OL1 + m] = a1
            S[o + OL2 + m] = a2
    for i in range(n):  # forward substitution of 1
        o = _rec(i)
        o1 = o - UREC
        o2 = o - U2REC
        for m in range(UL):
            S[o + OW + m] = (1.0 - S[o + OL1 + m] * S[o1 + OW + m]
                             - S[o + OL2 + m] * S[o2 + OW + m])
    for i in range(n - 1, -1, -1):  # back substitution, summed as fd._ldl_solve does
        o = _rec(i)
        p1 = o + UREC
        p2 = o + U2REC
        for m in range(UL):
            zi = (S[o + OW + m] * S[o + OINV + m] - S[p1 + OL1 + m] * S[p1 + OW + m]
                  - S[p2 + OL2 + m] * S[p2 + OW + m])
            S[o + OW + m] = zi
            S[o + OS1R + m] = S[p1 + OS1R + m] + zi
    o = _rec(0)
    for m in range(UL):
        G[ODEN + m] = S[o + OS1R + m]


@_bjit_inline
def _rhs_tail(S, o, om1, om2, m, st, masked, turb):
    """One lane of one row of _forward, from the stencils' st = -dt (K y + Cs v) on;
    with ``turb`` the turbulence term dt/2 (q0 + q1 - (c0 + c1) (v + dp/2)) of
    scheme.advance added to r before the explicit correction (so also where stiff)."""
    vi = S[o + OV + m]
    s2 = vi * vi
    h3 = S[o + OH3R + m]
    jj = (h3 + S[o + OH5R + m] * s2) * s2  # -(dt/2) f'(v)
    a = abs(jj)
    jm = S[om1 + OJMR + m]
    S[o + OJMR + m] = a if a > jm else jm
    # -dt (c_lin v + f(v)), f(v) = (c3 + c5 v^2) v^3
    ri = st + (S[o + OGLR + m] + (S[o + OAR + m] + S[o + OBR + m] * s2) * s2) * vi
    dp = S[o + OEXT + m]  # 2 delta_{n-1} - delta_{n-2}, formed by _backward
    if turb:
        ri += S[o + OTLR + m] - S[o + OTDR + m] * (vi + 0.5 * dp)
    # -dt dp (f'(v)/2 + f''(v) dp/4), f''(v) = (6 c3 + 20 c5 v^2) v
    rc = ri + dp * (jj + (h3 + S[o + OK5R + m] * s2) * vi * dp)
    if masked:
        stiff = S[om1 + OSTIFFR + m]
        S[o + OSTIFFR + m] = stiff
        rc = rc if stiff == 0.0 else ri
    S[o + ODOTR + m] = S[om1 + ODOTR + m] + S[o + OW + m] * rc
    S[o + OZ + m] = (rc - S[o + OL1 + m] * S[om1 + OZ + m]
                     - S[o + OL2 + m] * S[om2 + OZ + m])


@_bjit
def _forward(S, n, nops, masked, sym, turb):
    """Every row's right-hand side r (scheme.advance's, the rank-one term left out:
    the caller adds it by linearity), with the explicit correction in every lane or, when
    ``masked``, in the lanes whose _STIFFR is 0 (carried from the ghost before node 0);
    the forward substitution z = L^-1 r with the current factors, the running w.r (_DOTR)
    and max (dt/2)|f'(v)| (_JMR). nops: the bands scaled by -dt and padded (band[i] at
    i + GHOSTS).
    The lane constants (_GLR ... _K5R) fold -dt and the scheme's factors into c_lin, c3
    and c5, so the force, its Jacobian and the correction share their terms. Rows
    sym[0] .. sym[1]-1 have symmetric stencils (the uniform grid's interior): there
    a1 (y[i-1] + y[i+1]) + a3 (y[i-2] + y[i+2]) takes half the products."""
    kd, ke, kf, cd, cce, cf = nops.kd, nops.ke, nops.kf, nops.cd, nops.cce, nops.cf
    sym_lo = sym[0]
    sym_hi = sym[1]
    for i in range(n):
        r = i + GHOSTS
        o = _rec(i)
        om1 = o - UREC
        om2 = o - U2REC
        op1 = o + UREC
        op2 = o + U2REC
        a0 = kd[r]
        a1 = ke[r - 1]
        a2 = ke[r]
        a3 = kf[r - 2]
        a4 = kf[r]
        b0 = cd[r]
        b1 = cce[r - 1]
        b2 = cce[r]
        b3 = cf[r - 2]
        b4 = cf[r]
        if sym_lo <= i < sym_hi:
            for m in range(UL):
                st = (a0 * S[o + OY + m] + (a1 * (S[om1 + OY + m] + S[op1 + OY + m])
                                            + a3 * (S[om2 + OY + m] + S[op2 + OY + m]))) + (
                    b0 * S[o + OV + m] + (b1 * (S[om1 + OV + m] + S[op1 + OV + m])
                                          + b3 * (S[om2 + OV + m] + S[op2 + OV + m])))
                _rhs_tail(S, o, om1, om2, m, st, masked, turb)
        else:
            for m in range(UL):
                st = ((a0 * S[o + OY + m] + a1 * S[om1 + OY + m]) + (
                    a2 * S[op1 + OY + m] + (a3 * S[om2 + OY + m] + a4 * S[op2 + OY + m]))) + (
                    (b0 * S[o + OV + m] + b1 * S[om1 + OV + m]) + (
                        b2 * S[op1 + OV + m] + (b3 * S[om2 + OV + m] + b4 * S[op2 + OV + m])))
                _rhs_tail(S, o, om1, om2, m, st, masked, turb)


@_bjit
def _backward(S, n, dt, c_r1, k_r1):
    """Rows n-1 down to 0: the back substitution, delta = z - coef w, the update of the
    state (y = x + dt/2 v and v: then v' = v + delta, y' = y + dt v', the trapezoidal
    x' = x + dt v + dt/2 delta rewritten) and of the increments, the running sum of the
    rank-one term c_r1 v + k_r1 y (_S1R, this order) and max |x| (_AMR; a NaN shows as a
    NaN sum)."""
    hd = 0.5 * dt
    for i in range(n - 1, -1, -1):
        o = _rec(i)
        op1 = o + UREC
        op2 = o + U2REC
        for m in range(UL):
            zi = (S[o + OZ + m] * S[o + OINV + m] - S[op1 + OL1 + m] * S[op1 + OZ + m]
                  - S[op2 + OL2 + m] * S[op2 + OZ + m])
            S[o + OZ + m] = zi
            coef = S[op1 + OCOEFR + m]  # carried down from the ghost after node n-1
            S[o + OCOEFR + m] = coef
            di = zi - coef * S[o + OW + m]
            S[o + OEXT + m] = 2.0 * di - S[o + ODP + m]
            S[o + ODP + m] = di
            vi = S[o + OV + m] + di
            yi = S[o + OY + m] + dt * vi
            S[o + OV + m] = vi
            S[o + OY + m] = yi
            a = abs(yi - hd * vi)
            am = S[op1 + OAMR + m]
            S[o + OAMR + m] = a if a > am else am
            S[o + OS1R + m] = S[op1 + OS1R + m] + (c_r1 * vi + k_r1 * yi)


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
def _start_group(S, G, n, dt, ops):
    """The lanes' coefficients into every record; P0 = I + dt/2 (Cs + c_lin) + dt^2/4 K
    of every lane factored in the primary fields, with their copy (_INV0 ...), _DEN0 and
    sum(w) (_SUMW0);
    y = x + dt/2 v with its sums. Returns P's bands as _factor_lanes wants them."""
    k_r1, c_r1 = ops.k_r1, ops.c_r1
    sigma = rank_one_sigma(dt, c_r1, k_r1)
    pe = np.zeros(n)
    pf = np.zeros(n)
    for i in range(n):  # row i: P's e[i - 1] and f[i - 2] (ghost bands are 0)
        r = i + GHOSTS
        pe[i] = p_off(dt, ops.cce[r - 1], ops.ke[r - 1])
        pf[i] = p_off(dt, ops.cf[r - 2], ops.kf[r - 2])
    for r in range(n + 2 * GHOSTS):
        o = np.uint64(r) * UREC
        for m in range(UL):
            c3 = G[OC3 + m]
            c5 = G[OC5 + m]
            S[o + OCLINR + m] = G[OCLIN + m]
            S[o + OGLR + m] = -dt * G[OCLIN + m]
            S[o + OAR + m] = -dt * c3
            S[o + OBR + m] = -dt * c5
            S[o + OH3R + m] = (-1.5 * dt) * c3
            S[o + OH5R + m] = (-2.5 * dt) * c5
            S[o + OK5R + m] = (-5.0 * dt) * c5
            S[o + OSTIFFR + m] = 0.0
            S[o + OINV + m] = 1.0  # ghosts: a unit pivot (never 0/0)
            S[o + OL1 + m] = 0.0
            S[o + OL2 + m] = 0.0
            S[o + OW + m] = 0.0
    _factor_lanes(S, G, n, ops, pe, pf, dt, False)
    for m in range(UL):
        G[OSUMW0 + m] = G[ODEN + m]
        G[ODEN0 + m] = 1.0 + sigma * G[ODEN + m]
    _copy_fields(S, n, _INV, _INV0, 4)
    for i in range(n - 1, -1, -1):  # the order of _backward's sum: calls split anywhere
        o = _rec(i)
        p1 = o + UREC
        for m in range(UL):
            S[o + OS1R + m] = S[p1 + OS1R + m] + (c_r1 * S[o + OV + m] + k_r1 * S[o + OY + m])
    return pe, pf


@_bjit
def _advance_group(S, G, n, n_steps, stride, dt, ops, nops, sym, phi, status, fail_step,
                   samples, load, damp):
    """Advance one group of LANES members by ``n_steps`` steps, in place (module
    docstring). S: the group's node records (``records_size``); G: its lane scalars; ops:
    the Operators with the bands padded by GHOSTS zeros at both ends, and nops: the same
    times -dt; sym: the first and past-the-last row whose stencils are symmetric;
    status, fail_step: int64, shape (LANES,); samples: shape (4, n_steps // stride,
    LANES); load, damp: the turbulence input at the step ends, shape (n_steps + 1, n,
    LANES), or (0, n, LANES) for none."""
    hd = 0.5 * dt
    k_r1, c_r1 = ops.k_r1, ops.c_r1
    sigma = rank_one_sigma(dt, c_r1, k_r1)
    pe, pf = _start_group(S, G, n, dt, ops)
    first = _rec(0)
    last = _rec(n - 1)
    head = first - UREC  # the ghost before node 0: the masked forward pass's stiff flags
    tail = last + UREC  # the ghost after node n-1: the backward pass's coefficient
    n_samples = samples.shape[1]
    turb = load.shape[0] > 0
    for step in range(n_steps):
        for m in range(UL):
            G[ORANK1 + m] = S[first + OS1R + m]
        if turb:
            for i in range(n):
                o = _rec(i)
                for m in range(UL):
                    S[o + OTLR + m] = hd * (load[step, i, m] + load[step + 1, i, m])
                    S[o + OTDR + m] = hd * (damp[step, i, m] + damp[step + 1, i, m])
        _forward(S, n, nops, False, sym, turb)
        any_stiff = False
        for m in range(UL):
            stiff = not (S[last + OJMR + m] <= JACOBIAN_SPLIT)
            any_stiff = any_stiff or stiff
            S[head + OSTIFFR + m] = 1.0 if stiff else 0.0
        den = ODEN0
        sumw = OSUMW0
        if any_stiff:  # J on the stiff lanes' diagonals (the others get P0's factors again)
            _factor_lanes(S, G, n, ops, pe, pf, dt, True)
            for m in range(UL):
                G[OSUMW + m] = G[ODEN + m]
                G[ODEN + m] = 1.0 + sigma * G[ODEN + m]
            _forward(S, n, nops, True, sym, turb)
            den = ODEN
            sumw = OSUMW
        failed = False
        for m in range(UL):
            # r = r' - dt rank1 1 (r': the passes' right-hand side): w.r = w.r' - dt rank1
            # sum(w), and P^-1 r - coef w = P^-1 r' - (coef + dt rank1) w.
            # Sherman-Morrison: sum(P^-1 r) = w . r (P symmetric), known before the solve
            rk = dt * G[ORANK1 + m]
            coef = sigma * (S[last + ODOTR + m] - rk * G[sumw + m]) / G[den + m]
            S[tail + OCOEFR + m] = coef + rk
            if status[m] == OK and not math.isfinite(coef):
                status[m] = DIVERGED
                fail_step[m] = step
                failed = True
        _backward(S, n, dt, c_r1, k_r1)
        if any_stiff:  # P0's factors back in the primary fields
            _copy_fields(S, n, _INV0, _INV, 4)
        for m in range(UL):
            s1 = S[first + OS1R + m]
            if status[m] == OK and not (S[first + OAMR + m] <= RUNAWAY_LIMIT and s1 == s1):
                status[m] = RUNAWAY  # a NaN x makes its y and the sum of y NaN
                fail_step[m] = step + 1
                failed = True
        if failed:
            for m in range(UL):
                if status[m] != OK:
                    for r in range(n + 2 * GHOSTS):
                        o = np.uint64(r) * UREC
                        for f in (OY, OV, ODP, OEXT, OS1R, OAMR, ODOTR, OJMR):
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
                        vi = S[o + OV + m]
                        xi = S[o + OY + m] - hd * vi
                        samples[0, k, m] += xi * p
                        samples[1, k, m] += vi * p
                        samples[2, k, m] += xi * xi
                        samples[3, k, m] += vi * vi


@_bjit
def _advance_groups(S, G, n, n_steps, stride, dt, ops, nops, sym, phi, status, fail_step,
                    samples, load, damp):
    """``_advance_group`` on every group in turn (rows of S, G, status, fail_step,
    samples): one group's working set stays in cache for all its steps."""
    for g in range(S.shape[0]):
        _advance_group(S[g], G[g], n, n_steps, stride, dt, ops, nops, sym, phi, status[g],
                       fail_step[g], samples[g], load[g], damp[g])


def _py_groups(*args):
    """The kernel's loops uncompiled (tests of the numba-free path)."""
    names = ('_advance_group', '_start_group', '_forward', '_backward', '_factor_lanes',
             '_copy_fields', '_rec', '_rhs_tail')
    g = globals()
    saved = {k: g[k] for k in names}
    try:
        for k in names:
            g[k] = getattr(saved[k], 'py_func', saved[k])
        getattr(_advance_groups, 'py_func', _advance_groups)(*args)
    finally:
        g.update(saved)
