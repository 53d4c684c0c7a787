"""Compile the FD kernels into numba's cache once, when run.sh sets up the development
environment (bootstrap_dev: a fresh clone's first `./run.sh test`), before any test runs.

Without it, on an empty cache, each xdist worker and every bridge-sim process started
before one of them had finished compiled the same kernels at once (27 s of a core each,
measured cold at load 30: the first FD test took 42 s on a loaded worker, a later one
0.2 s). Started from the xdist controller instead (788b50a), it held both workers idle
until it was done; in the set-up nothing waits for it but the set-up. What it runs is
small: the single run, the shooting map (its residual and tangent) and a batch, on the
case study at N = 32, the calls test_fd's one-kernel test makes.

    ./run.sh python -m tests.support.warm
"""
from __future__ import annotations

import time


def main() -> None:
    t0 = time.perf_counter()
    import numpy as np

    from bridge_sim.physics.continuation.shooting import ShootingMap
    from bridge_sim.physics.fd.batch import FDBatch
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.model.params import BridgeParams

    p = BridgeParams.case_study()
    crit = critical_mode(p)
    n_int, steps, dt = 32, 20, 0.01
    u = 1.2 * crit.uc
    sim = FDSimulation(p, n_int, dt)
    sim.set_wind(u)
    sim.set_mode(crit.mode, 0.3 * crit.a_plus(u))
    sim.advance(steps)
    z0 = np.concatenate([sim.x, sim.v, sim._dprev, sim._dprev2])
    sm = ShootingMap(p, n_int, crit.mode, steps)
    sm.advance(z0, dt, u)
    sm.linearisation(z0, dt, u)(np.zeros((z0.size, 1)))
    n = n_int - 1
    b = FDBatch(p, [u, 0.5 * u], n_int, dt)
    b.set_state(np.tile(z0[:n, None], 2), np.tile(z0[n:2 * n, None], 2))
    b.advance(steps)
    print(f'numba kernels ready in {time.perf_counter() - t0:.1f} s')


if __name__ == '__main__':
    main()
