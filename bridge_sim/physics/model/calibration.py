"""Damping calibration of Appendix A (Di Nino & Luongo 2020).

Beam and cable are taken independently, each vibrating in the bridge's first two modes
(antisymmetric 1 and symmetric 1). For mode j with I2 = int phi^2:

    beam:  c_bj = rho2 eta_b int(phi phi'''') + ce_b I2,
           omega_bj^2 = rho2 int(phi phi'''') / I2
    cable: c_cj = ce_c I2 + eta_c (Lambda2 int(phi)^2 - int(phi phi'')),
           omega_cj^2 = (Lambda2 int(phi)^2 - int(phi phi'')) / I2

and xi_aj = c_aj / (2 I2 omega_aj). Four target ratios give two 2x2 linear systems in
(eta_b, ce_b) and (eta_c, ce_c), all dimensionless; they are converted back to SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.model.modes import antisymmetric_mode, symmetric_modes
from bridge_sim.physics.model.msm import ModalMSM
from bridge_sim.physics.model.params import BridgeParams


class CalibrationError(PhysicsError, ValueError):
    """The target damping ratios admit no physical (non-negative) coefficients."""


@dataclass(frozen=True)
class DampingFit:
    eta_b: float  # dimensionless
    ce_b: float
    eta_c: float
    ce_c: float
    params: BridgeParams  # the bridge with the fitted coefficients (SI for BridgeParams)
    bridge_ratios: tuple  # assembled-bridge modal damping ratios of the two modes


def calibrate_damping(params: BridgeParams, xi_beam=(0.02, 0.015),
                      xi_cable=(0.002, 0.0015)) -> DampingFit:
    """Fit eta_b, ce_b, eta_c, ce_c to the beam and cable modal damping ratios.

    xi_beam, xi_cable : (mode 1, mode 2) targets, dimensionless (0.02 = 2 %).
    """
    for name, pair in (('xi_beam', xi_beam), ('xi_cable', xi_cable)):
        if len(pair) != 2 or not all(math.isfinite(x) and x >= 0 for x in pair):
            raise CalibrationError(f'{name} must be two finite ratios >= 0, got {pair!r}')
    modes = [antisymmetric_mode(params.rho2, 1), symmetric_modes(params.rho2, params.Lambda2,
                                                                 1)[0]]
    Ab, rb, Ac, rc = [], [], [], []
    for mode, xb, xc in zip(modes, xi_beam, xi_cable):
        I = mode.integrals
        wb = math.sqrt(params.rho2 * I['phi_d4'] / I['phi2'])
        Ab.append([params.rho2 * I['phi_d4'], I['phi2']])
        rb.append(2 * I['phi2'] * wb * xb)
        kc = params.Lambda2 * I['phi'] ** 2 - I['phi_d2']
        wc = math.sqrt(kc / I['phi2'])
        Ac.append([kc, I['phi2']])
        rc.append(2 * I['phi2'] * wc * xc)
    eta_b, ce_b = np.linalg.solve(np.array(Ab), np.array(rb))
    eta_c, ce_c = np.linalg.solve(np.array(Ac), np.array(rc))
    for name, val in (('eta_b', eta_b), ('ce_b', ce_b), ('eta_c', eta_c), ('ce_c', ce_c)):
        if val < 0:
            raise CalibrationError(
                f'the targets give a negative {name} ({val:.3g}); mode 2 cannot be less '
                'damped than this relative to mode 1: choose other ratios'
            )
    fitted = params.with_damping_nd(eta_b, ce_b, eta_c, ce_c)
    ratios = tuple(ModalMSM(fitted, m).damping_ratio for m in modes)
    return DampingFit(float(eta_b), float(ce_b), float(eta_c), float(ce_c), fitted, ratios)
