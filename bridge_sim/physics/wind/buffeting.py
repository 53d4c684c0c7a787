"""The turbulence input of the FD scheme: load and extra damping rows at the step ends.

Linearised quasi-steady buffeting (``bridge_sim.sim.monitoring``'s module doc has the
derivation): with the along-wind and vertical gusts u', w' [m/s] at the interior nodes,
dimensionless through the velocity scale V = Omega l,

    load  q = b1 (u + u'/V) w'/V        damp  c = b1 u'/V

at the travelled distances x_k = x0 + U dt_s k, k = 0 .. n_steps (frozen turbulence),
U the mean wind [m/s] (zero below the calm floor: no aerodynamic force). The same
arithmetic as the monitor's, so the single-run kernel (``FDSimulation.advance(load=,
damp=)``) and the batched one (``FDBatch.advance(load=, damp=)``) get bit-identical input
for the same seed, mean wind and start.
"""
from __future__ import annotations

import numpy as np

from bridge_sim.physics.model.params import aerodynamic_wind


def buffeting_input(wind, u: float, x0_m: float, n_steps: int, time_step_s: float,
                    velocity_scale: float, b1: float):
    """(load, damp), each shape (n_steps + 1, N - 1), dimensionless.

    wind : a ``TurbulentWind`` (its seed and spectrum); u : the dimensionless mean wind;
    x0_m : the distance the air has travelled at the first step end [m].
    """
    V = float(velocity_scale)
    U = aerodynamic_wind(u) * V  # calm: no aerodynamic force at all
    xs = x0_m + U * time_step_s * np.arange(int(n_steps) + 1)
    up, wp = wind.field(xs, U)
    up = up[:, 1:-1] / V
    wp = wp[:, 1:-1] / V
    return b1 * (U / V + up) * wp, b1 * up
