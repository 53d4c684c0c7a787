"""The node's simulation core without ROS: wind validation, pacing in whole steps,
reset, and the regime beyond single-mode theory."""
import math

import pytest

from bridge_sim.errors import BridgeSimError
from bridge_sim.physics.params import BridgeParams
from bridge_sim.sim.runtime import BEYOND, BridgeRuntime, RuntimeConfig, WindRejected

P = BridgeParams()


def test_wind_validation_keeps_the_last_valid_wind():
    rt = BridgeRuntime(P, RuntimeConfig(initial_wind_speed=30.0, max_wind_speed=80.0))
    for bad, why in ((float('nan'), 'not finite'), (float('inf'), 'not finite'),
                     (-1.0, 'negative'), (81.0, 'exceeds max_wind_speed'), ('x', 'number')):
        with pytest.raises(WindRejected, match=why):
            rt.set_wind(bad)
    assert rt.rejected == 5 and rt.wind == 30.0
    assert rt.sim.u == pytest.approx(P.u_from_U(30.0))
    rt.set_max_wind_speed(100.0)
    assert rt.set_wind(90.0) == 90.0


def test_advance_in_whole_steps_with_carry_and_a_step_budget():
    rt = BridgeRuntime(P, RuntimeConfig(time_step=0.04, initial_wind_speed=39.0))
    assert rt.advance(0.1) == (2, 2)  # 0.02 s carried over
    assert rt.advance(0.02) == (1, 1)
    assert rt.sim_time_s == pytest.approx(0.12)
    n, wanted = rt.advance(4.0, max_steps=10)  # cannot keep up: simulated time lags
    assert (n, wanted) == (10, 100) and rt.sim_time_s == pytest.approx(0.52)
    assert rt.sim.dt == pytest.approx(0.04 * P.Omega)  # the physics is unchanged


def test_reset_and_frames_in_si_units():
    rt = BridgeRuntime(P, RuntimeConfig(initial_amplitude=0.5, initial_wind_speed=39.0))
    rt.advance(200.0)
    f = rt.frame(1_800_000_000_000_000_000)
    assert f.x_m[0] == 0.0 and f.x_m[-1] == pytest.approx(195.0) and len(f.z_m) == 129
    assert f.z_m[0] == 0.0 == f.z_m[-1] and f.regime == 'galloping'
    assert f.steady_amplitude_m == pytest.approx(rt.msm.a_plus(rt.sim.u) * 195.0)
    rt.reset()
    assert rt.modal_amplitude() * 195.0 == pytest.approx(0.5, rel=1e-12)
    assert rt.amp.a * 195.0 == pytest.approx(0.5, rel=1e-12)
    assert rt.sim_time_s == pytest.approx(200.0)  # the clock never goes back


def test_regime_beyond_the_next_critical_speed():
    rt = BridgeRuntime(P, RuntimeConfig(initial_wind_speed=55.0))
    assert rt.next_uc == pytest.approx(51.5, abs=0.05)
    assert rt.regime() == BEYOND


@pytest.mark.parametrize('mode, label', [('critical', 'antisymmetric 1'),
                                         ('symmetric 1', 'symmetric 1'),
                                         ('a2', 'antisymmetric 2')])
def test_initial_modes(mode, label):
    rt = BridgeRuntime(P, RuntimeConfig(initial_mode=mode, n_intervals=64))
    assert rt.init_mode.label == label
    if label != 'antisymmetric 1':  # orthogonal to the critical mode: no MSM amplitude
        assert rt.amp.a < 1e-12
    assert math.isfinite(rt.modal_amplitude())


def test_bad_initial_mode():
    with pytest.raises(BridgeSimError, match="expected 'critical'"):
        BridgeRuntime(P, RuntimeConfig(initial_mode='torsional'))
