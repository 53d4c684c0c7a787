"""One chunk of sweep members, run together with the batched FD kernel until each settles.

Amplitude (one definition, ``bridge_sim.physics.model.envelope.LockInEnvelope``): the
first-harmonic amplitude of the critical mode's coordinate q(t) over the last period,
sampled 16 times a period; a window's amplitude is its Hann-weighted mean.

Settling: the one rule of ``bridge_sim.analysis.settling`` (validate's), window after
window, with the member's total size sqrt((x.x + v.v / omega^2) / phi.phi) beside its
amplitude:

- *rest*: the size has fallen below 1e-3 of its start;
- *cycle*: two stationary windows in a row (the amplitude and the size each within 1e-5,
  and the trend of the changes says the member has stopped moving on the scale of its
  own slowest rate: a member lingering near the unstable cycle a-, whose change does not
  shrink, is never stationary), with less than 5 % of the energy outside the critical
  mode; *two-mode*: the same with 5 % or more outside it;
- *diverged*: the state became non-finite or ran away (``fd.batch``);
- *unsettled*: none of these within the member's time limit: ``--max-time`` if given,
  else ``settling.time_limit`` of the MSM's rates at its start and at the state it should
  end in (30 slowest e-folding times, at least 3000 dimensionless units), so a start near
  a- is run on until it leaves.

The settling time is the end of the first of the two stationary windows (rest: the end
of the window that reached rest; diverged: the failing step).

Every member's result depends only on its own inputs: the batched kernel couples no
members, and the per-member analysis works on that member's own samples (contiguous
copies, the same operations whatever the chunk), so results are bit-identical whatever
the chunking and the engine.
"""
from __future__ import annotations

import numpy as np

from bridge_sim.analysis import settling as S
from bridge_sim.analysis.validation import run_time_limit
from bridge_sim.ensemble.grid import bridge_from_fields, member_seeds
from bridge_sim.ensemble.outcomes import (  # noqa: F401 - the codes, also read from here
    BUFFETING,
    CYCLE,
    DIVERGED,
    GALLOPING,
    MISSING,
    OUTCOMES,
    REST,
    TWO_MODE,
    UNSETTLED,
)
from bridge_sim.physics.fd.batch import FDBatch
from bridge_sim.physics.fd.simulation import OK
from bridge_sim.physics.model.envelope import LockInEnvelope
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

TWO_MODE_FRACTION = 0.05
MAX_TIME = S.MAX_TIME  # dimensionless: the floor of every member's time limit


def resolve_mode(params: BridgeParams, text: str, crit, n_intervals: int):
    from bridge_sim.sim.runtime import parse_mode

    return parse_mode(params, text, crit, n_intervals)


def _empty(n: int) -> dict:
    return {
        'outcome': np.full(n, UNSETTLED, dtype=np.int8),
        'amplitude_m': np.full(n, np.nan),
        'settle_time_s': np.full(n, np.nan),
        'other_modes_fraction': np.full(n, np.nan),
        'steps': np.zeros(n, dtype=np.int64),
    }


def run_chunk(spec: dict) -> dict:
    """Run one chunk. ``spec``: variant (BridgeParams fields), mode, n_intervals, dt,
    max_time, seed, index / wind_m_per_s / initial_amplitude_m (arrays of one length).

    Returns a dict of arrays, one entry per member: index, seed, outcome (codes into
    OUTCOMES), amplitude_m, settle_time_s, other_modes_fraction, steps; with
    ``turbulence`` > 0 in the spec (and turbulence_seed, duration_s) the members are
    turbulent (``ensemble.turbulent``): seed is then the turbulence seed, and
    time_to_gallop_s and max_amplitude_m are added.
    """
    params = bridge_from_fields(spec['variant'])
    n_int = int(spec['n_intervals'])
    dt = float(spec['dt'])
    index = np.asarray(spec['index'], dtype=np.int64)
    winds = np.asarray(spec['wind_m_per_s'], dtype=float)
    amps = np.asarray(spec['initial_amplitude_m'], dtype=float)
    n = index.size
    res = _empty(n)
    res['index'] = index
    res['seed'] = member_seeds(int(spec.get('seed', 0)), index)

    crit = critical_mode(params)
    start_mode = resolve_mode(params, spec.get('mode', 'critical'), crit, n_int)
    if float(spec.get('turbulence', 0.0)) > 0:
        from bridge_sim.ensemble.turbulent import run_turbulent_chunk

        return run_turbulent_chunk(spec, res, (params, crit, start_mode, n_int, dt, winds,
                                               amps))
    omega = crit.omega
    span = params.span
    to_s = 1.0 / params.Omega
    phi = crit.mode.on_grid(n_int)[1:-1]
    norm = float(phi @ phi)
    us = params.u_from_U(winds)
    given = spec.get('max_time')
    limits = np.array([run_time_limit(crit, float(u), float(a) / span,
                                      None if given is None else float(given))
                       for u, a in zip(us, amps)])
    wp = S.Windows.plan(omega, dt, float(limits.max()))

    batch = FDBatch(params, us, n_int, dt)
    shape = start_mode.on_grid(n_int)[1:-1]
    batch.set_mode(shape, amps / span)
    size0 = np.sqrt((shape @ shape) / norm) * amps / span  # the size at t = 0 (at rest)
    locks = [LockInEnvelope(omega, wp.stride * dt) for _ in range(n)]
    trackers = [S.Tracker(float(s0)) for s0 in size0]
    env = np.empty(wp.n_win)
    alive = np.arange(n)  # batch column -> member position
    for _ in range(wp.max_windows):
        samples, fail = batch.advance(wp.steps, wp.stride, phi)
        status = batch.status
        t_end = batch.steps * dt
        done = np.zeros(alive.size, dtype=bool)
        for j, k in enumerate(alive):
            if status[j] != OK:
                res['outcome'][k] = DIVERGED
                res['settle_time_s'][k] = fail[j] * dt * to_s
                res['steps'][k] = fail[j]
                done[j] = True
                continue
            col = np.ascontiguousarray(samples[:, :, j])
            q = col[0] / norm
            qd = col[1] / norm
            for i in range(wp.n_win):
                env[i] = locks[k].update(q[i], qd[i])
            e_crit = float(np.mean(q * q + (qd / omega) ** 2))
            e_tot_i = (col[2] + col[3] / omega**2) / norm
            e_tot = float(np.mean(e_tot_i))
            other = 1.0 - e_crit / e_tot if e_tot > 0 else 0.0
            tr = trackers[k]
            verdict = tr.update(wp.mean(env), wp.mean(np.sqrt(e_tot_i)))
            res['amplitude_m'][k] = env[-1] * span
            res['other_modes_fraction'][k] = other
            res['steps'][k] = batch.steps
            if verdict == S.Outcome.REST:
                res['outcome'][k] = REST
                res['settle_time_s'][k] = t_end * to_s
                done[j] = True
            elif verdict == S.Outcome.CYCLE:
                res['outcome'][k] = TWO_MODE if other >= TWO_MODE_FRACTION else CYCLE
                res['settle_time_s'][k] = (tr.calm_since + 1) * wp.steps * dt * to_s
                done[j] = True
            elif t_end >= limits[k] - 0.5 * wp.steps * dt:
                done[j] = True  # unsettled at its own time limit
        alive = batch.retire(done, alive)
        if alive is None:
            break
    return res
