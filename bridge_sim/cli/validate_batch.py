"""validate's amplitude sweep on the batched FD kernel (``physics.fd.batch``).

The sweep's runs are independent (one wind, one start each), so they advance together,
8 members to a group of SIMD lanes, about 3x the single-run kernel's member-steps per
second (benchmarks/bench_sweep.py). Each member is judged by ``validate.settle``'s
criterion, window for window: the lock-in envelope of its critical-mode coordinate,
sampled and judged as ``validate.Windows`` and ``validate.judge_window`` say (the same
code as the single-run ``settle``), unsettled at MAX_TIME. A member that settles leaves the
batch; the others' arithmetic does not change (no operation couples members). The
batched and single-run kernels differ by round-off only (~1e-11 of the amplitude), far
below the 0.5 % tolerance. The regime runs, which record their whole time history, stay
on the single-run kernel.
"""
from __future__ import annotations

import time

import numpy as np

from bridge_sim.cli import validate as v


def settle_all(params, crit, n_intervals: int, dt: float, starts, on_done=None) -> list:
    """``validate.settle`` for every (u, a0, name) of ``starts`` at once; returns their
    ``validate.Run`` in the same order. ``on_done(index, run)`` is called as each member
    finishes (progress). Run.wall is the batch's elapsed time when the member finished."""
    from bridge_sim.physics.fd.batch import FDBatch
    from bridge_sim.physics.fd.simulation import OK
    from bridge_sim.physics.model.envelope import LockInEnvelope

    mode = crit.mode
    wp = v.Windows.plan(mode, dt, n_intervals)
    stride, n_win, phi, norm = wp.stride, wp.n_win, wp.phi, wp.norm
    runs = [v.Run(name, u, a0) for u, a0, name in starts]
    if not runs:
        return runs
    batch = FDBatch(params, [u for u, _, _ in starts], n_intervals, dt)
    batch.set_mode(mode.on_grid(n_intervals), [a0 for _, a0, _ in starts])
    locks = [LockInEnvelope(mode.omega, stride * dt) for _ in runs]
    calm = [0] * len(runs)
    alive = np.arange(len(runs))  # batch column -> run
    env = np.empty(n_win)
    start = time.perf_counter()

    def finish(k, outcome, message='', t_end=None):
        run = runs[k]
        run.outcome = outcome
        run.message = message
        run.t_end = batch.t if t_end is None else t_end
        run.wall = time.perf_counter() - start
        if on_done is not None:
            on_done(k, run)

    for w in range(wp.max_windows):
        samples, fail = batch.advance(n_win * stride, stride, phi)
        status = batch.status
        done = np.zeros(alive.size, dtype=bool)
        for j, k in enumerate(alive):
            run = runs[k]
            if status[j] != OK:
                finish(k, 'diverged', 'the FD state became non-finite or ran away at '
                       f't = {fail[j] * dt:g}', fail[j] * dt)
                done[j] = True
                continue
            q = samples[0, :, j] / norm
            qd = samples[1, :, j] / norm
            for i in range(n_win):
                env[i] = locks[k].update(q[i], qd[i])
            verdict, calm[k] = v.judge_window(run, float(wp.weights @ env), w == 0, calm[k])
            if verdict:
                finish(k, verdict)
                done[j] = True
            elif w == wp.max_windows - 1:
                finish(k, 'unsettled', f'not settled after t = {batch.t:g} '
                                       f'(drift {run.drift:.2g})')
                done[j] = True
        alive = batch.retire(done, alive)
        if alive is None:
            break
    return runs
