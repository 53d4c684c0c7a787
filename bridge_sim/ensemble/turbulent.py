"""Turbulent sweep members: K seeded members per mean wind, each run for a fixed duration.

Each member starts from rest (or from ``--amplitude`` in the starting mode) at its mean
wind U and is driven by the linearised buffeting load of a frozen turbulent field
(``physics.wind.buffeting``: the single-run kernel's input for the same seed, bit for
bit) for ``duration_s`` of bridge time on the batched kernel. Members of one chunk share
one seed (``execute.chunk_specs``), so the field's blocks are generated once and read by
every mean wind at its own travelled distance x = U t; a block is dropped once the
slowest member has passed it.

Galloping: the member's lock-in amplitude of the critical mode (sampled as the settling
rule samples it, 16 times a period) reaches half-way between the MSM's unstable cycle
a- and its stable cycle a+ at that mean wind (above Uc, where there is no a-: half of
a+). Past a- the motion is drawn to a+, and the midpoint is well clear of both the
buffeting response (far below a-) and a-; below U* (no a+) a member never gallops.
``time_to_gallop_s`` is the first sample at or above that level, NaN if it never got
there; ``max_amplitude_m`` the largest lock-in amplitude over the run.
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.analysis import settling as S
from bridge_sim.physics.fd.batch import FDBatch
from bridge_sim.physics.fd.simulation import OK
from bridge_sim.physics.model.envelope import LockInEnvelope
from bridge_sim.physics.model.params import aerodynamic_wind
from bridge_sim.physics.wind.buffeting import buffeting_input
from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulenceStream, TurbulentWind


class _KeptStream(TurbulenceStream):
    """A stream that keeps its blocks until ``forget_below``: members of one seed at
    different mean winds read it at different distances (the base class keeps two). It
    keeps them as contiguous (samples, nodes) rows, which the base class's ``samples``
    reads (``_rows``): the values are the base class's, operation for operation."""

    def __init__(self, *args):
        super().__init__(*args)
        self._kept: dict[int, np.ndarray] = {}

    def _rows(self, k: int) -> np.ndarray:
        r = self._kept.get(k)
        if r is None:
            r = self._kept[k] = np.ascontiguousarray(self._block(k).T)
        return r

    def forget_below(self, x_m: float) -> None:
        """Drop the blocks that no distance >= x_m [m] reads any more."""
        k = int(x_m / self.p.dx) // self.hop - 1
        for key in [key for key in self._kept if key < k]:
            del self._kept[key]


class _Amplitudes:
    """LockInEnvelope's estimate at every sample of a window at once (the same fit: the
    first harmonic of the last period's samples), per member; before a whole period has
    been seen, the instantaneous envelope hypot(q, q'/omega), as LockInEnvelope."""

    def __init__(self, omega: float, sample_dt: float):
        lock = LockInEnvelope(omega, sample_dt)
        self.m = lock.window
        self.rows = lock._rows  # (2, m): c_1 and s_1 of the fit
        self.omega = omega
        self.hist = np.zeros(0)

    def update(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        m = self.m
        seen = self.hist.size
        full = np.concatenate([self.hist, q])
        out = np.hypot(q, qd / self.omega)
        if full.size >= m:
            W = np.lib.stride_tricks.sliding_window_view(full, m)  # ends at each sample
            c0 = (W * self.rows[0]).sum(axis=1)
            c1 = (W * self.rows[1]).sum(axis=1)
            amp = np.hypot(c0, c1)  # amp[r]: the window ending at full[r + m - 1]
            first = max(0, m - 1 - seen)  # q's first sample with a whole window
            out[first:] = amp[seen + first - (m - 1):]
        self.hist = full[-(m - 1):].copy() if m > 1 else np.zeros(0)
        return out


def shared_wind(params: TurbulenceParams, n_intervals: int, span: float) -> TurbulentWind:
    """A ``TurbulentWind`` whose streams keep their blocks (same values, bit for bit)."""
    w = TurbulentWind(params, n_intervals, span)
    ds = float(span) / int(n_intervals)
    w.u = _KeptStream(params, 'u', w.n_nodes, ds)
    w.w = _KeptStream(params, 'w', w.n_nodes, ds)
    return w


def gallop_level(crit, u: float) -> float:
    """The amplitude (span fraction) past which a member gallops (module doc); inf where
    the MSM has no stable cycle."""
    ap, am = (float(b[0]) for b in crit.branches(u))
    if not (math.isfinite(ap) and ap > 0):
        return math.inf
    am = am if math.isfinite(am) and am > 0 else 0.0
    return 0.5 * (am + ap)


def run_turbulent_chunk(spec: dict, res: dict, ctx) -> dict:
    """Fill ``res`` (members._empty plus the turbulent columns) for ``spec``; ``ctx``:
    (params, crit, start_mode, n_int, dt, winds, amps) from members.run_chunk."""
    from bridge_sim.ensemble.outcomes import BUFFETING, DIVERGED, GALLOPING

    params, crit, start_mode, n_int, dt, winds, amps = ctx
    n = winds.size
    seeds = np.asarray(spec['turbulence_seed'], dtype=np.int64)
    intensity = float(spec['turbulence'])
    res['seed'] = seeds.copy()
    res['time_to_gallop_s'] = np.full(n, np.nan)
    res['max_amplitude_m'] = np.zeros(n)
    omega = crit.omega
    span = params.span
    to_s = 1.0 / params.Omega
    dt_s = dt * to_s
    V = params.velocity_scale
    phi = crit.mode.on_grid(n_int)[1:-1]
    norm = float(phi @ phi)
    us = params.u_from_U(winds)
    duration = float(spec['duration_s']) * params.Omega  # dimensionless
    wp = S.Windows.plan(omega, dt, duration)
    n_windows = max(1, math.ceil(duration / (wp.steps * dt) - 1e-9))
    levels = np.array([gallop_level(crit, float(u)) for u in us])
    winds_of = {int(s): shared_wind(TurbulenceParams(intensity=intensity, seed=int(s)),
                                    n_int, span) for s in np.unique(seeds)}
    air = np.array([aerodynamic_wind(float(u)) * V for u in us])  # [m/s] as the monitor

    batch = FDBatch(params, us, n_int, dt)
    batch.set_mode(start_mode.on_grid(n_int)[1:-1], amps / span)
    locks = [_Amplitudes(omega, wp.stride * dt) for _ in range(n)]
    alive = np.arange(n)
    nn = batch.sys.n
    for w in range(n_windows):
        steps0 = w * wp.steps
        load = np.empty((alive.size, wp.steps + 1, nn))
        damp = np.empty_like(load)
        for j, k in enumerate(alive):
            load[j], damp[j] = buffeting_input(
                winds_of[int(seeds[k])], float(us[k]), air[k] * dt_s * steps0, wp.steps,
                dt_s, V, params.b1)
        samples, fail = batch.advance(wp.steps, wp.stride, phi, load=np.moveaxis(load, 0, 2),
                                      damp=np.moveaxis(damp, 0, 2))
        status = batch.status
        done = np.zeros(alive.size, dtype=bool)
        for j, k in enumerate(alive):
            if status[j] != OK:
                res['outcome'][k] = DIVERGED
                res['steps'][k] = fail[j]
                done[j] = True
                continue
            q = samples[0, :, j] / norm
            qd = samples[1, :, j] / norm
            env = locks[k].update(q, qd)
            res['max_amplitude_m'][k] = max(res['max_amplitude_m'][k], float(env.max()) * span)
            res['amplitude_m'][k] = env[-1] * span
            res['steps'][k] = batch.steps
            if math.isnan(res['time_to_gallop_s'][k]):
                hit = np.flatnonzero(env >= levels[k])
                if hit.size:
                    res['time_to_gallop_s'][k] = (steps0 + (hit[0] + 1) * wp.stride) * dt_s
        alive = batch.retire(done, alive)
        if alive is None:
            break
        for s, field in winds_of.items():  # blocks behind every member of this seed
            mine = [k for k in alive if seeds[k] == s]
            if mine:
                x_next = min(air[k] for k in mine) * dt_s * (steps0 + wp.steps)
                field.u.forget_below(x_next)
                field.w.forget_below(x_next)
    for k in range(n):
        if res['outcome'][k] != DIVERGED:
            res['outcome'][k] = GALLOPING if np.isfinite(res['time_to_gallop_s'][k]) \
                else BUFFETING
    return res
