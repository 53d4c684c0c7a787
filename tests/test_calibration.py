"""Appendix A: damping coefficients from beam and cable modal damping ratios."""
import pytest

from bridge_sim.physics.calibration import CalibrationError, calibrate_damping
from bridge_sim.physics.params import BridgeParams


def test_appendix_a_coefficients():
    fit = calibrate_damping(BridgeParams(), (0.02, 0.015), (0.002, 0.0015))
    # Paper: eta_b = 0.0011, ce_b = 0.20, eta_c = 0.000056, ce_c = 0.023 (dimensionless,
    # printed to 2 significant digits)
    assert round(fit.eta_b, 4) == 0.0011
    assert round(fit.ce_b, 2) == 0.20
    assert round(fit.eta_c, 6) == 0.000056
    assert round(fit.ce_c, 3) == 0.023
    # and the SI values of Sec. 6 (0.0044 s, 55.88, 0.00022 s, 6.29 N s/m^2): within 1 %
    p = fit.params
    assert p.eta_b == pytest.approx(0.0044, rel=0.01)
    assert p.ce_b == pytest.approx(55.88, rel=0.01)
    assert p.eta_c == pytest.approx(0.00022, rel=0.02)
    assert p.ce_c == pytest.approx(6.29, rel=0.01)
    # check step (e): bridge ratios 1.5 % and 1.3 %
    assert round(100 * fit.bridge_ratios[0], 1) == 1.5
    assert round(100 * fit.bridge_ratios[1], 1) == 1.3


def test_round_trip_recovers_targets():
    base = BridgeParams()
    fit = calibrate_damping(base, (0.03, 0.02), (0.001, 0.001))
    fit2 = calibrate_damping(fit.params, (0.03, 0.02), (0.001, 0.001))
    assert fit2.params.eta_b == pytest.approx(fit.params.eta_b, rel=1e-12)


def test_unphysical_targets():
    with pytest.raises(CalibrationError, match='negative'):
        calibrate_damping(BridgeParams(), (0.02, 0.001), (0.002, 0.0015))
    with pytest.raises(CalibrationError, match='xi_beam'):
        calibrate_damping(BridgeParams(), (0.02, float('nan')), (0.002, 0.0015))
