"""Modal amplitudes of an FD state and the steady envelope of a modal coordinate.

One definition of amplitude, used by validate, the benchmark and (via the runtime) the
node, demo and view:

    the amplitude of a mode is the first-harmonic amplitude of its modal coordinate q(t)
    over the last period 2 pi / omega (``LockInEnvelope``),

which is what the MSM's a means (v ~ a phi cos(omega t + theta)). The instantaneous
envelope sqrt(q^2 + (q'/omega)^2) (``modal_amplitudes``) equals it for a pure
a phi cos state, but on a limit cycle the third harmonic makes it ripple by 0.3-1 % peak
to peak and biases it by -1e-4 ... -3e-4 (issue 13.4); the lock-in estimate fits the
harmonics 1, 3, 5 (and a constant) by least squares over one period, so a periodic
cycle gives a constant value.

Modal coordinates: the FD state x (interior nodes) is projected on the modes by least
squares, q = G^-1 Phi^T x with G = Phi^T Phi (Phi: mode shapes on the grid, one column
per mode), so modes that are not exactly orthogonal on the grid do not leak into each
other. Which mode dominates: the largest modal energy
E_k = (q'_k^2 + omega_k^2 q_k^2) / 2 * (phi_k . phi_k) Delta, i.e. the largest
omega_k^2 a_k^2 I2_k (``dominant_mode``).
"""
from __future__ import annotations

import math

import numpy as np


class ModalProjector:
    """Projects FD states on ``modes`` (a sequence of Mode) on a grid of N intervals.

    Build once per grid and mode set (the shapes are evaluated here); ``coordinates``
    and ``amplitudes`` then cost O(N K) for K modes.
    """

    def __init__(self, modes, n_intervals: int):
        self.modes = tuple(modes)
        if not self.modes:
            raise ValueError('modes must contain at least one Mode')
        self.n_intervals = int(n_intervals)
        self.phi = np.column_stack([m.on_grid(self.n_intervals)[1:-1] for m in self.modes])
        self.omega = np.array([m.omega for m in self.modes])
        gram = self.phi.T @ self.phi
        self._solve = np.linalg.inv(gram) @ self.phi.T  # (K, N-1)
        self._i2 = np.diag(gram) / self.n_intervals  # ~ int phi^2

    def _interior(self, a):
        a = np.asarray(a, dtype=float)
        n = self.n_intervals - 1
        if a.shape == (n + 2,):
            return a[1:-1]
        if a.shape != (n,):
            raise ValueError(f'state must have shape ({n},) or ({n + 2},), got {a.shape}')
        return a

    def coordinates(self, x, v=None):
        """(q, q') of every mode, each shape (K,), span fractions (per time unit of v)."""
        q = self._solve @ self._interior(x)
        qd = np.zeros_like(q) if v is None else self._solve @ self._interior(v)
        return q, qd

    def amplitudes(self, x, v):
        """Instantaneous envelopes sqrt(q^2 + (q'/omega)^2), shape (K,), span fractions."""
        q, qd = self.coordinates(x, v)
        return np.hypot(q, qd / self.omega)

    def energies(self, amplitudes):
        """Modal energies omega^2 a^2 I2 / 2 (dimensionless) from amplitudes, shape (K,)."""
        a = np.asarray(amplitudes, dtype=float)
        return 0.5 * self.omega**2 * a**2 * self._i2


def modal_amplitudes(x, v, modes, n_intervals: int) -> np.ndarray:
    """Envelope sqrt(q^2 + (q'/omega)^2) of each mode's coordinate, shape (len(modes),).

    x, v : ndarray, shape (N-1,) (interior nodes) or (N+1,) (ends 0), dimensionless FD
        state (span fractions; velocity per dimensionless time).
    modes : sequence of Mode; n_intervals : N.
    Returns span fractions (times the span for metres). For repeated calls on one grid
    build a ``ModalProjector`` once.
    """
    return ModalProjector(modes, n_intervals).amplitudes(x, v)


def dominant_mode(amplitudes, modes) -> int:
    """Index of the mode with the largest modal energy omega^2 a^2 I2 (module doc)."""
    a = np.asarray(amplitudes, dtype=float)
    e = np.array([m.omega**2 * m.integrals['phi2'] for m in modes]) * a**2
    return int(np.argmax(e))


class LockInEnvelope:
    """Sliding one-period first-harmonic amplitude of a sampled signal q(t).

    omega : circular frequency of the mode (any time unit); dt : sampling interval in
    the same unit (the integrator step, or a multiple of it when q is sampled every few
    steps). The window holds the last M = ceil(2 pi / (omega dt)) samples; q is fitted by
    least squares with c0 + sum_h ((c_h + c'_h t) cos h omega t + (s_h + s'_h t) sin h
    omega t) for h = 1, 3, 5 (t from the window's centre; harmonics at or above 0.8 of the
    Nyquist frequency, or beyond what M samples determine, dropped) and the amplitude is
    hypot(c_1, s_1), the first harmonic at the window's centre. The t terms absorb a
    small mismatch between omega and the cycle's actual frequency (the FD grid's and the
    damping's shift, ~1e-4) and a slow drift of the amplitude, to first order: a periodic
    cycle gives a constant value to second order in the mismatch. The estimate lags the
    signal by half a period. Cost per sample: one dot product of length 2M (the fit's
    pseudo-inverse is computed once).
    """

    HARMONICS = (1, 3, 5)

    def __init__(self, omega: float, dt: float, harmonics=HARMONICS):
        if not (math.isfinite(omega) and omega > 0 and math.isfinite(dt) and dt > 0):
            raise ValueError(f'omega and dt must be finite and > 0, got {omega!r}, {dt!r}')
        self.omega = float(omega)
        self.dt = float(dt)
        m = max(3, math.ceil(2 * math.pi / (omega * dt) - 1e-9))
        hs = [h for h in harmonics if h * omega * dt < 0.8 * math.pi]
        if 1 not in hs:
            raise ValueError(f'sampling interval {dt:g} too coarse for omega = {omega:g}: '
                             'need more than 2.5 samples per period')
        while 1 + 4 * len(hs) > m // 2 and len(hs) > 1:  # keep the fit well determined
            hs.pop()
        self.harmonics = tuple(hs)
        self.window = m
        # time from the window's centre, where the amplitude is evaluated
        t = (np.arange(m) - 0.5 * (m - 1)) * self.dt
        cols = [np.ones(m)]
        for h in hs:
            c, sn = np.cos(h * omega * t), np.sin(h * omega * t)
            cols += [c, sn, t * c, t * sn]
        pinv = np.linalg.pinv(np.column_stack(cols))
        self._rows = np.ascontiguousarray(pinv[1:3])  # (2, M): c_1, s_1 at the centre
        self._buf = np.zeros(2 * m)
        self._i = 0
        self.count = 0
        self.value = math.nan

    @property
    def ready(self) -> bool:
        """True once a whole window (one period) of samples has been seen."""
        return self.count >= self.window

    def reset(self):
        self._buf[:] = 0.0
        self._i = 0
        self.count = 0
        self.value = math.nan

    def update(self, q, qdot=None) -> float:
        """Add one sample or a 1-D block of samples (oldest first); return the amplitude
        over the last window. Until a whole window has been seen, returns the
        instantaneous envelope hypot(q, qdot/omega) of the last sample if ``qdot`` is
        given, else NaN."""
        q = np.atleast_1d(np.asarray(q, dtype=float))
        m, buf = self.window, self._buf
        for val in q[-m:] if q.size > m else q:
            buf[self._i] = val
            buf[self._i + m] = val
            self._i = (self._i + 1) % m
        self.count += q.size
        if self.ready:
            w = buf[self._i:self._i + m]
            c = self._rows @ w
            self.value = math.hypot(c[0], c[1])
        elif qdot is not None:
            qd = float(np.atleast_1d(qdot)[-1])
            self.value = math.hypot(float(q[-1]), qd / self.omega)
        return self.value


def labelled_modes(params, count: int = 2) -> list:
    """[A1, S1, A2, S2, ...] (``count`` of each kind, in that fixed label order, not
    sorted by omega) for publishing labelled amplitudes."""
    from bridge_sim.physics.model.modes import antisymmetric_mode, symmetric_modes

    sym = symmetric_modes(params.rho2, params.Lambda2, count)
    out = []
    for n in range(1, count + 1):
        out += [antisymmetric_mode(params.rho2, n), sym[n - 1]]
    return out


def short_label(mode) -> str:
    """'A1', 'S2', ... for a Mode."""
    return f'{mode.kind[0].upper()}{mode.n}'


class ModalEnvelopes:
    """Steady amplitudes of several modes of an FD state, for the node.

    ``update(x, v)`` with a state sampled every ``sample_dt`` (dimensionless: a multiple
    of the integrator step) projects it on ``modes`` and feeds one LockInEnvelope per
    mode; returns the amplitudes (span fractions, shape (K,)): lock-in values once a
    period of that mode has been seen, the instantaneous envelope before. ``dominant``
    is the index of the largest modal energy. Sample at least ~8 times per period of the
    highest mode (sample_dt <= 0.8 / max omega); coarser sampling drops the 3rd and 5th
    harmonics from the fit (see LockInEnvelope).
    """

    def __init__(self, modes, n_intervals: int, sample_dt: float):
        self.projector = ModalProjector(modes, n_intervals)
        self.modes = self.projector.modes
        self.labels = [short_label(m) for m in self.modes]
        self.locks = [LockInEnvelope(m.omega, sample_dt) for m in self.modes]
        self.values = np.full(len(self.modes), np.nan)

    def reset(self):
        for lock in self.locks:
            lock.reset()
        self.values[:] = np.nan

    def update(self, x, v) -> np.ndarray:
        q, qd = self.projector.coordinates(x, v)
        for k, lock in enumerate(self.locks):
            self.values[k] = lock.update(q[k], qd[k])
        return self.values

    @property
    def dominant(self) -> int:
        return dominant_mode(np.nan_to_num(self.values), self.modes)
