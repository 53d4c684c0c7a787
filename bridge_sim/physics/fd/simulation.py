"""Finite-difference model of Sec. 5 and its time integrator.

Space: s in [0, 1], N intervals, Delta = 1/N, unknowns at the N-1 interior nodes;
v_0 = v_N = 0 and v'' = 0 give the ghost nodes v_{-1} = -v_1, v_{N+1} = -v_{N-1}. The
semi-discrete system (dimensionless) is

    x'' + (Cs + (ce + b1 u) I) x' + K x + f(x') = 0,   f(w) = (b3/u) w^3 + (b5/u^3) w^5

with K = rho2 D4 - D2 + Lambda2 Delta 1 1^T and Cs = rho2 eta_b D4 - eta_c D2 +
eta_c Lambda2 Delta 1 1^T (the ce I term is kept apart with the aerodynamic b1 u I):
symmetric pentadiagonal bands plus one rank-one (cable-integral) term.

Time: the trapezoidal rule (Newmark average acceleration), A-stable and second order,
with the node-wise aerodynamic force linearised about the current velocity. Each step
solves (P + sigma 1 1^T) delta = r with P pentadiagonal SPD and the rank one by
Sherman-Morrison. Where the aerodynamic Jacobian J is weak ((dt/2) max|J| <= 0.1, the
galloping regime) its term (dt/2) J delta takes the previous step's delta (an O(dt^3)
change per step), so P is the wind's constant matrix, LDL^T-factored once per call:
a step is then two band mat-vecs and one banded solve, O(N), no allocation. Where J is
strong (stiff quintic damping at low wind) P includes J and is refactored, in O(N), for
that step. For the undamped, unloaded system the scheme conserves the discrete energy
exactly (to round-off).

Two implementations of the same step: ``step_reference`` (numpy/scipy, readable) and
``scheme.advance`` (numba; the one kernel of the single run here and of the shooting map
with its tangent), many steps without allocating; the tests cross-check them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solveh_banded

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.fd.scheme import (  # noqa: F401 - the scheme's names, re-exported
    DIVERGED,
    HAVE_NUMBA,
    JACOBIAN_SPLIT,
    OK,
    RUNAWAY,
    RUNAWAY_LIMIT,
    _jit,
    advance,
    coefficients,
    factors,
    no_orbit,
    numba,
    operators,
    step_work,
)
from bridge_sim.physics.model.envelope import modal_amplitudes
from bridge_sim.physics.model.modes import Mode
from bridge_sim.physics.model.params import BridgeParams, aerodynamic_wind


class IntegrationError(PhysicsError, RuntimeError):
    """The integration produced a non-finite or runaway state; the state was restored."""


@dataclass(frozen=True)
class FDSystem:
    """Bands of the FD operators on the n = N-1 interior nodes (dimensionless).

    Each symmetric pentadiagonal matrix is stored as (main, first, second) diagonals of
    lengths (n, n-1, n-2); ``k_rank1`` / ``c_rank1`` multiply 1 1^T.
    """

    n_intervals: int
    K: tuple
    Cs: tuple
    k_rank1: float
    c_rank1: float
    ce: float
    b1: float
    b3: float
    b5: float

    @property
    def n(self) -> int:
        return self.n_intervals - 1

    @property
    def delta(self) -> float:
        return 1.0 / self.n_intervals

    @property
    def s(self):
        """Interior node coordinates in [0, 1], shape (N-1,)."""
        return np.arange(1, self.n_intervals) * self.delta

    def dense(self, which: str):
        """Dense matrix 'K' or 'Cs' (tests and small-N analysis only)."""
        band, r1 = (self.K, self.k_rank1) if which == 'K' else (self.Cs, self.c_rank1)
        d, e, f = band
        A = np.diag(d) + np.diag(e, 1) + np.diag(e, -1) + np.diag(f, 2) + np.diag(f, -2)
        return A + r1 * np.ones((self.n, self.n))


def fd_bands(n_intervals: int):
    """Bands of D2 and D4 (simply supported ends) on the interior nodes."""
    if n_intervals < 4:
        raise ValueError(f'n_intervals (N) must be >= 4, got {n_intervals}')
    n = n_intervals - 1
    h = 1.0 / n_intervals
    d2 = (np.full(n, -2.0) / h**2, np.full(n - 1, 1.0) / h**2, np.zeros(n - 2))
    d4_main = np.full(n, 6.0)
    d4_main[0] = d4_main[-1] = 5.0  # ghost node v_{-1} = -v_1
    d4 = (d4_main / h**4, np.full(n - 1, -4.0) / h**4, np.full(n - 2, 1.0) / h**4)
    return d2, d4


def build_system(params: BridgeParams, n_intervals: int) -> FDSystem:
    """Assemble K and Cs once for the bridge ``params`` and N = ``n_intervals``."""
    n_intervals = int(n_intervals)
    d2, d4 = fd_bands(n_intervals)
    p = params
    h = 1.0 / n_intervals
    K = tuple(p.rho2 * a - b for a, b in zip(d4, d2))
    Cs = tuple(p.rho2 * p.eta_b_nd * a - p.eta_c_nd * b for a, b in zip(d4, d2))
    return FDSystem(
        n_intervals=n_intervals,
        K=K,
        Cs=Cs,
        k_rank1=p.Lambda2 * h,
        c_rank1=p.eta_c_nd * p.Lambda2 * h,
        ce=p.ce_nd,
        b1=p.b1,
        b3=p.b3,
        b5=p.b5,
    )


def _band_matvec(band, x):
    d, e, f = band
    y = d * x
    y[:-1] += e * x[1:]
    y[1:] += e * x[:-1]
    y[:-2] += f * x[2:]
    y[2:] += f * x[:-2]
    return y


def aero_coefficients(sys: FDSystem, u: float):
    """(linear damping ce + b1 u, cubic b3/u, quintic b5/u^3).

    No aerodynamics below the calm floor ``params.CALM_WIND`` (see there): at u = 0, -0.0,
    subnormal or tiny winds the terms are zero, never inf or NaN.
    """
    u = aerodynamic_wind(u)
    if u == 0.0:
        return sys.ce, 0.0, 0.0
    return sys.ce + sys.b1 * u, sys.b3 / u, sys.b5 / (u * u * u)  # u*u*u: inf, never OverflowError



def _p_bands(sys: FDSystem, dt: float, c_lin: float, J=None):
    """Bands of P = I + dt/2 (Cs_band + c_lin + diag J) + dt^2/4 K_band."""
    d = 1.0 + 0.5 * dt * (sys.Cs[0] + c_lin) + 0.25 * dt * dt * sys.K[0]
    if J is not None:
        d = d + 0.5 * dt * J
    e = 0.5 * dt * sys.Cs[1] + 0.25 * dt * dt * sys.K[1]
    g = 0.5 * dt * sys.Cs[2] + 0.25 * dt * dt * sys.K[2]
    ab = np.zeros((3, sys.n))
    ab[0, 2:] = g
    ab[1, 1:] = e
    ab[2] = d
    return ab


def step_reference(sys: FDSystem, x, v, dt: float, u: float, delta_prev=None, load=None,
                   damp=None):
    """One step of the scheme, plainly written with numpy/scipy.

    x, v : ndarray, shape (N-1,), dimensionless displacement and velocity.
    delta_prev : (previous, one before) velocity increments (zeros at a start).
    load, damp : optional external input at the step's two ends, each (start, end) of
    shape (N-1,): a load q on the right-hand side and an extra node-wise damping
    coefficient c (the term c v on the left), both averaged over the ends like the rest
    of the trapezoidal rule, c v with the extrapolated end velocity (turbulence).
    Returns (x_new, v_new, (delta, previous)).

    The trapezoidal rule, with the aerodynamic force averaged over the step's ends,
    (f(v) + f(v + delta))/2 = f + J delta/2 + f'' delta^2/4 + O(delta^3): solve
    (P + sigma 1 1^T) delta = r, P = I + dt/2 (Cs + c_lin) + dt^2/4 K; v_new = v + delta,
    x_new = x + dt v + dt/2 delta. Where (dt/2) max|J| is small (galloping) the J and f''
    terms use the increment extrapolated from the last two steps (an O(dt^3) change per
    step), so P is the wind's constant matrix, factored once; elsewhere (stiff quintic
    damping at low wind) J delta/2 stays implicit, with J on P's diagonal. Averaging
    the force at the ends, like the linear damping, leaves the limit-cycle amplitude
    free of the O(dt^2) error a midpoint evaluation would give.
    """
    if delta_prev is None:
        delta_prev = (np.zeros_like(v), np.zeros_like(v))
    d1, d2 = delta_prev
    c_lin, c3, c5 = aero_coefficients(sys, u)
    f = c3 * v**3 + c5 * v**5
    J = 3 * c3 * v**2 + 5 * c5 * v**4
    y = x + 0.5 * dt * v
    Kyr = _band_matvec(sys.K, y) + sys.k_rank1 * y.sum()
    Cvr = _band_matvec(sys.Cs, v) + sys.c_rank1 * v.sum()
    r = -dt * (Cvr + c_lin * v + f + Kyr)
    sigma = 0.5 * dt * sys.c_rank1 + 0.25 * dt * dt * sys.k_rank1
    if 0.5 * dt * np.max(np.abs(J)) <= JACOBIAN_SPLIT:
        ab = _p_bands(sys, dt, c_lin)
        dp = 2.0 * d1 - d2  # this step's increment, extrapolated (error O(dt^3))
        f2 = 6 * c3 * v + 20 * c5 * v**3
        r = r - dt * (0.5 * J * dp + 0.25 * f2 * dp * dp)
    else:
        ab = _p_bands(sys, dt, c_lin, J)
    if load is not None:
        dp = 2.0 * d1 - d2
        r = r + 0.5 * dt * (load[0] + load[1] - (damp[0] + damp[1]) * (v + 0.5 * dp))
    zw = solveh_banded(ab, np.column_stack([r, np.ones(sys.n)]))
    z, w = zw[:, 0], zw[:, 1]
    delta = z - w * (sigma * z.sum() / (1.0 + sigma * w.sum()))
    return x + dt * v + 0.5 * dt * delta, v + delta, (delta, d1)


class FDSimulation:
    """Stateful wrapper: state (x, v), time t, wind u, counters and status.

    Dimensionless throughout (time in 1/Omega, lengths in spans); the ``*_si`` helpers
    convert. ``backend`` is 'numba' (default when available), 'python' (the kernel's
    loops uncompiled: slow, for tests) or 'numpy' (``step_reference``).
    """

    def __init__(self, params: BridgeParams, n_intervals: int = 128, dt: float = 0.01,
                 backend: str | None = None):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f'time step dt must be a positive finite number, got {dt!r}')
        self.params = params
        self.sys = build_system(params, n_intervals)
        self.dt = float(dt)
        if backend is None:
            backend = 'numba' if HAVE_NUMBA else 'numpy'
        if backend == 'numba' and not HAVE_NUMBA:
            raise ValueError("backend 'numba' asked for but numba is not installed")
        if backend not in ('numba', 'python', 'numpy'):
            raise ValueError(f"backend must be 'numba', 'python' or 'numpy', got {backend!r}")
        self.backend = backend
        n = self.sys.n
        self.x = np.zeros(n)
        self.v = np.zeros(n)
        self._dprev = np.zeros(n)  # last two steps' velocity increments (step_reference)
        self._dprev2 = np.zeros(n)
        self._x_save = np.zeros(n)
        self._v_save = np.zeros(n)
        self._d_save = np.zeros(n)
        self._d2_save = np.zeros(n)
        self._ops = operators(self.sys)
        self._p0 = factors(n)  # the wind's step matrix, factored when the wind changes
        self._co_key: tuple | None = None  # (c_lin, c3, c5) _p0 and _co are made for
        self._co = None
        self._wk = step_work(n)
        self._orbit = no_orbit(n)
        self._no_load = np.zeros((0, n))
        self._kernel = None  # (x, v, {input kind: the kernel's machine code}): _run_kernel
        self.t = 0.0
        self.u = 0.0
        self.steps = 0
        self.status = OK
        self.message = ''

    # --- state -----------------------------------------------------------------------------
    @property
    def n_intervals(self) -> int:
        return self.sys.n_intervals

    def set_state(self, x, v=None, t: float = 0.0):
        """Arbitrary state: x, v of shape (N-1,) (interior) or (N+1,) (ends must be 0)."""
        self.x[:] = self._interior(x, 'x')
        self.v[:] = 0.0 if v is None else self._interior(v, 'v')
        self._dprev[:] = 0.0
        self._dprev2[:] = 0.0
        self.t = float(t)
        self.status, self.message = OK, ''

    def set_mode(self, mode: Mode, amplitude: float, t: float = 0.0):
        """Start at rest in ``mode`` scaled to ``amplitude`` (span fraction)."""
        if not math.isfinite(amplitude):
            raise ValueError(f'initial amplitude must be finite, got {amplitude!r}')
        self.set_state(amplitude * mode.on_grid(self.n_intervals), None, t)

    def _interior(self, a, name):
        a = np.asarray(a, dtype=float)
        n = self.sys.n
        if a.shape == (n + 2,):
            if a[0] != 0 or a[-1] != 0:
                raise ValueError(f'{name}: the end values (towers) must be 0')
            a = a[1:-1]
        if a.shape != (n,):
            raise ValueError(f'{name} must have shape ({n},) or ({n + 2},), got {a.shape}')
        if not np.all(np.isfinite(a)):
            raise ValueError(f'{name} contains non-finite values')
        return a

    def displacement(self, out=None):
        """Deck displacement at the N+1 nodes (span fraction), ends 0; shape (N+1,)."""
        if out is None:
            out = np.zeros(self.sys.n + 2)
        out[0] = out[-1] = 0.0
        out[1:-1] = self.x
        return out

    def set_wind(self, u: float):
        """Dimensionless wind u >= 0 (finite); below ``params.CALM_WIND`` it is calm (the
        aerodynamic terms vanish) but ``self.u`` keeps the value given (-0.0 becomes 0.0)."""
        u = float(u)
        if not (math.isfinite(u) and u >= 0):
            raise ValueError(f'dimensionless wind u must be finite and >= 0, got {u!r}')
        self.u = u + 0.0

    # --- time stepping ---------------------------------------------------------------------
    def advance(self, n_steps: int, load=None, damp=None) -> int:
        """Advance ``n_steps`` fixed steps at the current wind.

        load, damp : optional external input (turbulence), each shape (n_steps + 1, N-1):
        the load and extra damping coefficient at the step ends (see ``step_reference``).

        Raises IntegrationError (and restores the state before the call) if the state
        becomes non-finite or runs away; the simulation then refuses to advance until
        ``set_state``/``set_mode`` is called.
        """
        if self.status != OK:
            raise IntegrationError(f'integration stopped: {self.message}; reset the state')
        n_steps = int(n_steps)
        if n_steps <= 0:
            return 0
        if load is not None:
            load, damp = self._check_input(load, damp, n_steps)
        self._x_save[:] = self.x
        self._v_save[:] = self.v
        self._d_save[:] = self._dprev
        self._d2_save[:] = self._dprev2
        c_lin, c3, c5 = aero_coefficients(self.sys, self.u)
        if self.backend == 'numpy':
            done, status = self._advance_numpy(n_steps, load, damp)
        else:
            done, status = self._run_kernel(n_steps, self._coefficients(c_lin, c3, c5),
                                            load, damp)
        if status != OK:
            t_fail = self.t + done * self.dt
            self.x[:] = self._x_save
            self.v[:] = self._v_save
            self._dprev[:] = self._d_save
            self._dprev2[:] = self._d2_save
            self.status = status
            what = 'non-finite state' if status == DIVERGED else (
                f'runaway state (|displacement| > {RUNAWAY_LIMIT:g} span)')
            self.message = (
                f'{what} at t = {t_fail:.6g} (step {self.steps + done}, dt = {self.dt:g}, '
                f'u = {self.u:g}); the time step is probably too large for this wind'
            )
            raise IntegrationError(self.message)
        self.t += n_steps * self.dt
        self.steps += n_steps
        return n_steps

    def _coefficients(self, c_lin: float, c3: float, c5: float):
        """The wind's Coefficients, with ``_p0`` factored for them. Both depend on the
        aerodynamic coefficients only (dt and the operators are fixed) and nothing else
        writes ``_p0`` (the kernel's stiff steps refactor into their own StepWork), so
        they are made again only when the wind changes: the same bits as refactoring
        at every advance, without a kernel call per tick."""
        key = (c_lin, c3, c5)
        if key != self._co_key:
            self._co = coefficients(self._ops, self.dt, c_lin, c3, c5, self._p0)
            self._co_key = key
        return self._co

    def _run_kernel(self, n_steps: int, co, load, damp):
        """``scheme.advance`` on this run's state: (steps done, status).

        numba's dispatcher works out the type of every argument at every call, and the
        five NamedTuples of arrays here take it about 20 us (a step of N = 128 takes
        about 8): a real-time node pays it every tick, and with turbulence and 100 Hz
        sensors every step (the sensors sample between steps). The arguments are this
        run's own arrays, of one type for its whole life, and the external input
        (``_check_input``: C-contiguous float64, two dimensions) is of one type too
        while it is writeable and aligned (the monitor's slices of its own rows): the
        machine code the dispatcher chose on the first call of each kind
        (``_bound_kernel``) is called directly after it, while ``x`` and ``v`` are
        still the arrays it was bound with. The same code on the same arrays: the same
        bits."""
        if self.backend != 'numba':
            return getattr(advance, 'py_func', advance)(*self._kernel_args(n_steps, co,
                                                                           load, damp))
        kind = None if load is None else (load.flags.writeable and load.flags.aligned
                                          and damp.flags.writeable and damp.flags.aligned)
        bound = self._kernel
        args = self._kernel_args(n_steps, co, load, damp)
        if kind is False:  # another array type: the dispatcher's own resolution
            return advance(*args)
        if bound is not None and bound[0] is self.x and bound[1] is self.v and kind in bound[2]:
            return bound[2][kind](*args)
        out = advance(*args)
        if bound is None or bound[0] is not self.x or bound[1] is not self.v:
            bound = self._kernel = (self.x, self.v, {})
        bound[2][kind] = _bound_kernel(advance, args)
        return out

    def _kernel_args(self, n_steps: int, co, load, damp) -> tuple:
        return (self.x, self.v, self._dprev, self._dprev2, n_steps, self._ops, co, self._p0,
                self._wk, self._no_load if load is None else load,
                self._no_load if load is None else damp, True, RUNAWAY_LIMIT, self._orbit)

    def _check_input(self, load, damp, n_steps):
        # (non-finite input is caught like any non-finite state: status DIVERGED)
        shape = (n_steps + 1, self.sys.n)
        load = np.ascontiguousarray(load, dtype=float)
        damp = np.zeros(shape) if damp is None else np.ascontiguousarray(damp, dtype=float)
        for name, a in (('load', load), ('damp', damp)):
            if a.shape != shape:
                raise ValueError(f'{name} must have shape {shape} (step ends x interior '
                                 f'nodes), got {a.shape}')
        return load, damp

    def _advance_numpy(self, n_steps, load=None, damp=None):
        x, v = self.x.copy(), self.v.copy()
        d = (self._dprev.copy(), self._dprev2.copy())
        for k in range(n_steps):
            ext = {} if load is None else {'load': load[k:k + 2], 'damp': damp[k:k + 2]}
            x, v, d = step_reference(self.sys, x, v, self.dt, self.u, d, **ext)
            amax = np.max(np.abs(x))
            if not np.isfinite(amax):
                return k, DIVERGED
            if amax > RUNAWAY_LIMIT:
                return k + 1, RUNAWAY
        self.x[:] = x
        self.v[:] = v
        self._dprev[:], self._dprev2[:] = d
        return n_steps, OK

    def advance_time(self, duration: float) -> int:
        """Advance by ``duration`` (dimensionless), rounded to whole steps."""
        return self.advance(int(round(duration / self.dt)))

    # --- observables -----------------------------------------------------------------------
    def energy(self) -> float:
        """Discrete mechanical energy Delta (v.v + x.K x) / 2 (dimensionless)."""
        s = self.sys
        Kx = _band_matvec(s.K, self.x) + s.k_rank1 * self.x.sum()
        return 0.5 * s.delta * (self.v @ self.v + self.x @ Kx)

    def modal_amplitude(self, mode: Mode) -> float:
        """Envelope sqrt(q^2 + (q'/omega)^2) of the projection on ``mode`` (span fraction)."""
        return modal_amplitude(self.x, self.v, mode, self.n_intervals)


def _bound_kernel(dispatcher, args):
    """The compiled overload of numba ``dispatcher`` for ``args``' types, called without
    the dispatcher's per-call type resolution; the dispatcher itself where numba does not
    expose it (the call is the same either way)."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):  # pragma: no cover - another numba
        return dispatcher


def modal_amplitude(x, v, mode: Mode, n_intervals: int) -> float:
    """Instantaneous envelope sqrt(q^2 + (q'/omega)^2) of an FD state on ``mode`` [span];
    one mode of ``envelope.modal_amplitudes`` (the one implementation of the projection)."""
    return float(modal_amplitudes(x, v, [mode], n_intervals)[0])
