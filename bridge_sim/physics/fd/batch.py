"""Batched FD integrator: M members of one FD system advanced together.

The scheme of ``scheme.advance`` (trapezoidal rule, pentadiagonal LDL^T plus
Sherman-Morrison for the cable's rank-one term, aerodynamic force averaged over the
step's ends with the explicit correction, J on P's diagonal where the quintic damping
is stiff), laid out for SIMD and computed by the scheme's own node functions
(``scheme.penta``, ``rhs``, ``correction``, ``ldl_row``, ``forward_row``, ``back_row``,
``update`` ...), the operands in the single-run kernel's order: a member's state is the
single run's bit for bit (tests/test_fd_batch.py, stiff steps and turbulence included).

Members go in groups of ``LANES`` (8), interleaved: a group is one flat float64 row of
node records, each record holding every field of one node for the 8 lanes (the state
x, v and the increments, y = x + dt/2 v, z, the factors, running sums and lane
constants: 8 doubles, one cache line, per field), with two ghost records of zeros at
each end (the stencils need no bounds checks and no edge code). Every inner loop runs
over the 8 lanes at unsigned offsets that are compile-time constants from the record,
so LLVM vectorises it (AVX2: two 4-wide vectors) without runtime alias checks. A group
runs all its steps before the next (its ~220 kB at N = 128 stay in L2). 8 lanes were as
fast per member as 16 and waste less on a chunk's last unsettled members
(benchmarks/bench_sweep.py). A step is three passes, as the scheme's order of
operations asks: forward (right-hand side, correction, forward substitution), backward
(back substitution and the sum of z, whose Sherman-Morrison coefficient the update
needs) and update (the state and the increments, y and the sums of the next step's
rank-one term).

Members share the FD system (N, K and Cs bands, dt); each has its own wind (c_lin, c3,
c5 of ``fd.aero_coefficients``), state, increments and factors of P. No operation
couples two lanes and nothing uses fast-math (no reassociation, no FMA contraction), so
a member's result is bit for bit the same whatever the batch size, its lane or its
neighbours, on any IEEE 754 machine.

Stiff steps: when any member's (dt/2) max|J| exceeds ``fd.JACOBIAN_SPLIT`` the step is
redone with P refactored in every lane of the group, J on the diagonal of the stiff
ones only: the others get P0's factors again, bit for bit, and keep the explicit
correction, so their results do not change. A member that becomes non-finite
or runs away is stopped (status ``fd.DIVERGED`` / ``fd.RUNAWAY``, state zeroed, step
recorded); the others go on.
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.physics.fd.batch_kernel import (  # noqa: F401 (LANES: public)
    _C3,
    _C5,
    _CLIN,
    _D1,
    _DP,
    _V,
    _X,
    FIELDS,
    GHOSTS,
    LANES,
    SAMPLE_ROWS,
    SCALARS,
    _advance_groups,
    _py_groups,
    records_size,
)
from bridge_sim.physics.fd.scheme import OK, operators
from bridge_sim.physics.fd.simulation import FDSystem, aero_coefficients, build_system
from bridge_sim.physics.model.bridge import Bridge


class FDBatch:
    """M members of one FD system, dimensionless; ``x``/``v`` are shape (n, M), n = N-1.

    ``winds``: shape (M,), each member's dimensionless wind u. Members are stored in
    groups of ``LANES`` (the last padded with zero-wind members at rest, which stay at
    rest). ``backend``: 'numba' or 'python' (the kernel uncompiled: slow, for tests).
    """

    def __init__(self, params_or_system, winds, n_intervals: int = 128, dt: float = 0.01,
                 backend: str = 'numba'):
        if isinstance(params_or_system, FDSystem):
            self.sys = params_or_system
        elif isinstance(params_or_system, Bridge):  # BridgeParams or the groups
            self.sys = build_system(params_or_system, n_intervals)
        else:
            raise TypeError('expected BridgeParams, DimensionlessParams or FDSystem, got '
                            f'{type(params_or_system).__name__}')
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'time step dt must be a positive finite number, got {dt!r}')
        if backend not in ('numba', 'python'):
            raise ValueError(f"backend must be 'numba' or 'python', got {backend!r}")
        self.dt = float(dt)
        self.backend = backend
        winds = np.asarray(winds, dtype=float).reshape(-1)
        M = winds.shape[0]
        if M < 1:
            raise ValueError('a batch needs at least one member')
        if not np.all(np.isfinite(winds) & (winds >= 0)):
            raise ValueError('every dimensionless wind must be finite and >= 0')
        self.winds = winds
        self._coefs = np.array([aero_coefficients(self.sys, float(u)) for u in winds]).T
        self._ops = operators(self.sys, pad=GHOSTS)  # band[i] at i + GHOSTS
        self._alloc(M)
        self.steps = 0

    def _alloc(self, M):
        n = self.sys.n
        ng = -(-M // LANES)
        self._M = M
        self._S = np.zeros((ng, records_size(n)))
        self._G = np.zeros((ng, SCALARS * LANES))
        c = np.zeros((3, ng * LANES))
        c[0] = self.sys.ce  # padding lanes: zero wind, at rest for ever
        c[:, :M] = self._coefs
        lanes = self._G.reshape(ng, SCALARS, LANES)
        lanes[:, _CLIN] = c[0].reshape(ng, LANES)
        lanes[:, _C3] = c[1].reshape(ng, LANES)
        lanes[:, _C5] = c[2].reshape(ng, LANES)
        self._status = np.zeros((ng, LANES), dtype=np.int64)

    def _field(self, f):
        """A writable view of field f: shape (groups, n, LANES)."""
        n = self.sys.n
        recs = self._S.reshape(-1, n + 2 * GHOSTS, FIELDS, LANES)
        return recs[:, GHOSTS:GHOSTS + n, f, :]

    def _get(self, f):
        """Field f of every member, shape (n, M) (a copy)."""
        a = self._field(f)
        return a.transpose(1, 0, 2).reshape(a.shape[1], -1)[:, : self._M].copy()

    def _put(self, f, values):
        a = self._field(f)
        ng, n = a.shape[:2]
        full = np.zeros((n, ng * LANES))
        full[:, : self._M] = values
        a[:] = full.reshape(n, ng, LANES).transpose(1, 0, 2)

    @property
    def size(self) -> int:
        return self._M

    @property
    def t(self) -> float:
        return self.steps * self.dt

    @property
    def x(self):
        """Displacements of the interior nodes, shape (n, M) (a copy)."""
        return self._get(_X)

    @property
    def v(self):
        return self._get(_V)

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
        for f in (_D1, _DP):
            self._field(f)[:] = 0.0
        self._put(_X, x)
        self._put(_V, v)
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

    def advance(self, n_steps: int, stride: int = 0, phi=None, load=None, damp=None):
        """Advance ``n_steps``; returns (samples, fail_step).

        load, damp : optional turbulence input, the single-run kernel's
            (``FDSimulation.advance(load=, damp=)``) for every member: shape
            (n_steps + 1, n, M), the load and extra damping at the step ends (damp None:
            zero). The scheme adds them as scheme.advance does.

        samples : with ``stride`` > 0, shape (4, n_steps // stride, M): sum(x phi),
            sum(v phi), sum(x^2), sum(v^2) after every ``stride`` steps (else empty).
        fail_step : shape (M,), the step (counted from the start) a member failed at in
            this call, 0 where none did.
        """
        n_steps = int(n_steps)
        ng = self._status.shape[0]
        if stride > 0:
            k = n_steps // stride
            phi = np.ascontiguousarray(phi, dtype=float)
        else:
            stride, k = max(n_steps, 1), 0
            phi = np.zeros(self.sys.n)
        samples = np.zeros((ng, SAMPLE_ROWS, k, LANES))
        fail = np.zeros((ng, LANES), dtype=np.int64)
        before = self._status.copy()
        kern = _py_groups if self.backend == 'python' else _advance_groups
        ld, dm = self._input(load, damp, n_steps, ng)
        kern(self._S, self._G, self.sys.n, n_steps, int(stride), self.dt, self._ops,
             phi, self._status, fail, samples, ld, dm)
        new = (before == OK) & (self._status != OK)
        fail = np.where(new, self.steps + fail, 0).reshape(-1)[: self._M]
        self.steps += n_steps
        samples = samples.transpose(1, 2, 0, 3).reshape(SAMPLE_ROWS, k, ng * LANES)
        return np.ascontiguousarray(samples[..., : self._M]), fail

    def _input(self, load, damp, n_steps, ng):
        """Turbulence input as the kernel wants it: (groups, n_steps + 1, n, LANES)."""
        n = self.sys.n
        if load is None:
            if damp is not None:
                raise ValueError('damp needs load (give zeros for no load)')
            empty = np.zeros((ng, 0, n, LANES))
            return empty, empty
        shape = (n_steps + 1, n, self._M)
        out = []
        for name, a in (('load', load), ('damp', damp)):
            a = np.zeros(shape) if a is None else np.asarray(a, dtype=float)
            if a.shape != shape:
                raise ValueError(f'{name} must have shape {shape} (step ends x interior '
                                 f'nodes x members), got {a.shape}')
            full = np.zeros((n_steps + 1, n, ng * LANES))
            full[..., : self._M] = a
            out.append(np.ascontiguousarray(
                full.reshape(n_steps + 1, n, ng, LANES).transpose(2, 0, 1, 3)))
        return out[0], out[1]

    def retire(self, done, ids):
        """Drop the members where ``done`` is True; ``ids``: the caller's label of each
        member (same length). Returns the labels of the members left, or None when none
        is."""
        done = np.asarray(done, dtype=bool)
        if done.all():
            return None
        if done.any():
            self.keep(~done)
            return np.asarray(ids)[~done]
        return ids

    def keep(self, mask):
        """Keep only the members where ``mask`` is True (drop finished ones); the others'
        results are unchanged (no arithmetic couples lanes)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self._M,):
            raise ValueError(f'mask must have shape ({self._M},)')
        kept = {f: self._get(f)[:, mask] for f in (_X, _V, _D1, _DP)}
        status = self.status[mask]
        self.winds = self.winds[mask]
        self._coefs = self._coefs[:, mask]
        self._alloc(int(mask.sum()))
        for f, values in kept.items():
            self._put(f, values)
        st = np.zeros(self._status.size, dtype=np.int64)
        st[: self._M] = status
        self._status[:] = st.reshape(self._status.shape)
