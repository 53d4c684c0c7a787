"""Issue 12.1: every float wind, down to subnormals and -0.0, in the FD model and the MSM.

Below params.CALM_WIND the aerodynamic terms are zero (calm, as at u = 0): the state
must stay finite, no exception, and the motion must be the structure's own damped one,
identical (to round-off) to u = 0. Tolerances: exact equality for the calm winds (the
same arithmetic runs), finiteness elsewhere.
"""
import math
import sys

import numpy as np
import pytest

from bridge_sim.physics.fd.simulation import FDSimulation, aero_coefficients, build_system
from bridge_sim.physics.model.msm import AmplitudeIntegrator, critical_mode
from bridge_sim.physics.model.params import CALM_WIND, BridgeParams, aerodynamic_wind

P = BridgeParams()
CRIT = critical_mode(P)
TINY = [0.0, -0.0, 5e-324, sys.float_info.min, 1e-300, 1e-200, 1e-100, 1e-50, 1e-10,
        1e-5, 0.999 * CALM_WIND]
ABOVE = [CALM_WIND, 1.001 * CALM_WIND, 0.01, 0.1, 0.7, 1.5]


@pytest.mark.parametrize('u', TINY)
def test_calm_winds_are_calm(u):
    assert aerodynamic_wind(u) == 0.0
    sys_ = build_system(P, 16)
    assert aero_coefficients(sys_, u) == (sys_.ce, 0.0, 0.0)
    assert CRIT.rate(0.01, u) == CRIT.d0 * 0.01 and CRIT.cycles(u) == []
    assert CRIT.regime(u) == 'stable'


@pytest.mark.parametrize('backend', ['numba', 'numpy'])
def test_fd_at_every_small_wind_matches_calm(backend):
    ref = FDSimulation(P, 32, 0.01, backend=backend)
    ref.set_mode(CRIT.mode, 0.01)
    ref.set_wind(0.0)
    ref.advance(300)
    for u in TINY:
        sim = FDSimulation(P, 32, 0.01, backend=backend)
        sim.set_mode(CRIT.mode, 0.01)
        sim.set_wind(u)
        sim.advance(300)
        assert sim.status == 0 and np.array_equal(sim.x, ref.x), u
        assert math.copysign(1.0, sim.u) == 1.0  # -0.0 stored as 0.0


@pytest.mark.parametrize('u', ABOVE)
def test_fd_and_msm_just_above_the_floor_stay_finite(u):
    # the quintic damping b5/u^3 is huge just above the floor (stiff path): finite, and
    # the motion decays (no false divergence), from a galloping-size start
    sim = FDSimulation(P, 32, 0.01)
    sim.set_mode(CRIT.mode, 0.012)
    sim.set_wind(u)
    sim.advance(2000)
    assert sim.status == 0 and np.all(np.isfinite(sim.x)) and np.all(np.isfinite(sim.v))
    amp = AmplitudeIntegrator(CRIT, 0.012)
    a = amp.advance(u, 20.0)
    assert math.isfinite(a) and a >= 0


def test_non_finite_and_negative_winds_are_refused():
    sim = FDSimulation(P, 16, 0.01)
    for u in (math.nan, math.inf, -math.inf, -1e-300, -1.0):
        with pytest.raises(ValueError, match='finite and >= 0'):
            sim.set_wind(u)


@pytest.mark.parametrize('u', [1e3, 1e100, 1e308, sys.float_info.max])
def test_absurdly_large_winds_raise_nothing_but_integration_errors(u):
    # the runtime refuses winds above max_wind_speed; the physics itself must still not
    # raise OverflowError (Python's float ** does): the MSM gives finite or inf numbers,
    # the FD model either runs or reports divergence as IntegrationError
    from bridge_sim.physics.fd.simulation import IntegrationError

    assert not math.isnan(float(CRIT.rate(0.01, u)))
    CRIT.cycles(u)
    CRIT.regime(u)
    AmplitudeIntegrator(CRIT, 0.01).advance(u, 0.01)
    sim = FDSimulation(P, 16, 0.01)
    sim.set_mode(CRIT.mode, 0.01)
    sim.set_wind(u)
    try:
        sim.advance(10)
    except IntegrationError:
        pass
    assert np.all(np.isfinite(sim.x))
