"""One chunk of sweep members, run together with the batched FD kernel until each settles.

Amplitude (one definition, ``bridge_sim.physics.model.envelope.LockInEnvelope``): the
first-harmonic amplitude of the critical mode's coordinate q(t) over the last period
(the steady envelope), q = x.phi / phi.phi sampled 16 times a period.

Settling criterion, checked at the end of every window of 5 periods of the critical
mode (W = 5 * 2 pi / omega):

- *rest*: the state's total size sqrt(mean over the window of (x.x + v.v / omega^2) /
  phi.phi) has fallen below 1e-3 of its start;
- *stationary* window: the amplitude A and the total size E each changed by at most
  1e-4 (relative) since the previous window, and the change of A did not grow (a member
  lingering near the unstable cycle a- drifts away ever faster: it is not settled);
- *cycle*: two stationary windows in a row, with less than 5 % of the window's energy
  outside the critical mode; *two-mode*: the same with 5 % or more outside it;
- *diverged*: the state became non-finite or ran away (``fd_batch``);
- *unsettled*: none of these within the time limit (default 3000 dimensionless time
  units, 3.3 h of the case study).

The settling time is the end of the first of the two stationary windows (rest: the end
of the window that reached rest; diverged: the failing step). With a convergence rate
lambda towards a+, a relative drift of 1e-4 per window leaves the amplitude about
1e-4 / (lambda W) from its limit: 0.3 % at lambda = 0.01 (close to the fold u*), far
less elsewhere.

Every member's result depends only on its own inputs: the batched kernel couples no
members, and the per-member analysis works on that member's own samples (contiguous
copies, the same operations whatever the chunk), so results are bit-identical whatever
the chunking and the engine.
"""
from __future__ import annotations

import math

import numpy as np

from bridge_sim.ensemble.grid import bridge_from_fields, member_seeds
from bridge_sim.physics.fd.batch import FDBatch
from bridge_sim.physics.fd.simulation import OK
from bridge_sim.physics.model.envelope import LockInEnvelope
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

OUTCOMES = ('rest', 'cycle', 'two-mode', 'diverged', 'unsettled', 'missing')
REST, CYCLE, TWO_MODE, DIVERGED, UNSETTLED, MISSING = range(6)

SAMPLES_PER_PERIOD = 16
WINDOW_PERIODS = 5
SETTLE_RTOL = 1e-4
SETTLE_WINDOWS = 2
ROUNDOFF_RTOL = 1e-12  # a change this small is stationary whatever its trend
REST_FRACTION = 1e-3
TWO_MODE_FRACTION = 0.05
MAX_TIME = 3000.0  # dimensionless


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
    OUTCOMES), amplitude_m, settle_time_s, other_modes_fraction, steps.
    """
    params = bridge_from_fields(spec['variant'])
    n_int = int(spec['n_intervals'])
    dt = float(spec['dt'])
    max_time = float(spec.get('max_time', MAX_TIME))
    index = np.asarray(spec['index'], dtype=np.int64)
    winds = np.asarray(spec['wind_m_per_s'], dtype=float)
    amps = np.asarray(spec['initial_amplitude_m'], dtype=float)
    n = index.size
    res = _empty(n)
    res['index'] = index
    res['seed'] = member_seeds(int(spec.get('seed', 0)), index)

    crit = critical_mode(params)
    start_mode = resolve_mode(params, spec.get('mode', 'critical'), crit, n_int)
    omega = crit.omega
    span = params.span
    to_s = 1.0 / params.Omega
    phi = crit.mode.on_grid(n_int)[1:-1]
    norm = float(phi @ phi)
    period = 2.0 * math.pi / omega
    stride = max(1, round(period / (SAMPLES_PER_PERIOD * dt)))
    n_win = max(4, math.ceil(WINDOW_PERIODS * period / (stride * dt)))
    win_steps = n_win * stride
    max_windows = max(1, math.ceil(max_time / (win_steps * dt)))

    batch = FDBatch(params, params.u_from_U(winds), n_int, dt)
    shape = start_mode.on_grid(n_int)[1:-1]
    batch.set_mode(shape, amps / span)
    size0 = np.sqrt((shape @ shape) / norm) * amps / span  # E at t = 0 (at rest)
    locks = [LockInEnvelope(omega, stride * dt) for _ in range(n)]
    prev_a = np.full(n, np.nan)
    prev_e = np.full(n, np.nan)
    prev_d = np.full(n, np.inf)
    calm = np.zeros(n, dtype=np.int64)
    calm_since = np.zeros(n)
    alive = np.arange(n)  # batch column -> member position
    for _ in range(max_windows):
        samples, fail = batch.advance(win_steps, stride, phi)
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
            a = locks[k].update(q)
            e_crit = float(np.mean(q * q + (qd / omega) ** 2))
            e_tot = float(np.mean((col[2] + col[3] / omega**2) / norm))
            size = math.sqrt(e_tot)
            other = 1.0 - e_crit / e_tot if e_tot > 0 else 0.0
            res['amplitude_m'][k] = a * span
            res['other_modes_fraction'][k] = other
            res['steps'][k] = batch.steps
            if size <= REST_FRACTION * size0[k]:
                res['outcome'][k] = REST
                res['settle_time_s'][k] = t_end * to_s
                done[j] = True
                continue
            d = abs(a - prev_a[k])
            stationary = (d <= SETTLE_RTOL * a and abs(size - prev_e[k]) <= SETTLE_RTOL * size
                          and (d <= prev_d[k] or d <= ROUNDOFF_RTOL * a))
            prev_a[k], prev_e[k], prev_d[k] = a, size, d
            if stationary:
                if calm[k] == 0:
                    calm_since[k] = t_end
                calm[k] += 1
            else:
                calm[k] = 0
            if calm[k] >= SETTLE_WINDOWS:
                res['outcome'][k] = TWO_MODE if other >= TWO_MODE_FRACTION else CYCLE
                res['settle_time_s'][k] = calm_since[k] * to_s
                done[j] = True
        alive = batch.retire(done, alive)
        if alive is None:
            break
    return res
