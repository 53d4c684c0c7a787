"""Appendix A: damping coefficients from beam and cable modal damping ratios."""
import pytest

from bridge_sim.physics.model.calibration import CalibrationError, calibrate_damping
from bridge_sim.physics.model.params import BridgeParams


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


def _fd_ratio(params, mode, part, n_intervals=256):
    """Modal damping ratio of beam or cable alone in ``mode``, from the FD matrices (an
    independent discretisation of the operators the calibration integrates in closed
    form): xi = phi.C phi / (2 omega phi.phi), omega^2 = phi.K phi / phi.phi."""
    import numpy as np

    from bridge_sim.physics.fd.simulation import fd_bands

    d2, d4 = fd_bands(n_intervals)
    h = 1.0 / n_intervals
    phi = mode.on_grid(n_intervals)[1:-1]

    def band(b, x):
        y = b[0] * x
        y[:-1] += b[1] * x[1:]
        y[1:] += b[1] * x[:-1]
        y[:-2] += b[2] * x[2:]
        y[2:] += b[2] * x[:-2]
        return y

    pp = phi @ phi
    if part == 'beam':
        k = params.rho2 * (phi @ band(d4, phi))
        c = params.eta_b_nd * k + params.ce_b_nd * pp
    else:
        k = -(phi @ band(d2, phi)) + params.Lambda2 * h * phi.sum() ** 2
        c = params.eta_c_nd * k + params.ce_c_nd * pp
    return c / (2 * pp * np.sqrt(k / pp))


@pytest.mark.parametrize('targets', [((0.03, 0.02), (0.001, 0.001)),
                                     ((0.02, 0.015), (0.002, 0.0015))])
def test_fitted_coefficients_give_the_target_ratios(targets):
    # The fit is checked against what it was asked for, with its coefficients put into
    # the bridge and the ratios recomputed from the FD operators at N = 256 (O(h^2)
    # discretisation error ~1e-4 relative on these smooth modes: tolerance 2e-3).
    from bridge_sim.physics.model.modes import antisymmetric_mode, symmetric_modes

    base = BridgeParams()
    fit = calibrate_damping(base, *targets)
    p = fit.params
    modes = [antisymmetric_mode(p.rho2, 1), symmetric_modes(p.rho2, p.Lambda2, 1)[0]]
    for j, mode in enumerate(modes):
        assert _fd_ratio(p, mode, 'beam') == pytest.approx(targets[0][j], rel=2e-3)
        assert _fd_ratio(p, mode, 'cable') == pytest.approx(targets[1][j], rel=2e-3)
    # and the fit moved the damping: the case study's own coefficients miss these targets
    if targets[0] != (0.02, 0.015):
        assert _fd_ratio(base, modes[0], 'beam') != pytest.approx(targets[0][0], rel=0.05)


def test_unphysical_targets():
    with pytest.raises(CalibrationError, match='negative'):
        calibrate_damping(BridgeParams(), (0.02, 0.001), (0.002, 0.0015))
    with pytest.raises(CalibrationError, match='xi_beam'):
        calibrate_damping(BridgeParams(), (0.02, float('nan')), (0.002, 0.0015))
