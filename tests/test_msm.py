"""Multiple-scale analysis: Table 1, the branches, their stability, the amplitude
equation (paper Sec. 4, 6.1-6.3)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bridge_sim.physics.model.msm import (
    AmplitudeIntegrator,
    ModalMSM,
    analyse_modes,
    critical_mode,
)
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()


@pytest.fixture(scope='module')
def modes():
    ms = analyse_modes(P, 2)
    return {m.mode.label: m for m in ms}


def test_table1(modes):
    a, s = modes['antisymmetric 1'], modes['symmetric 1']
    # uc printed to 2 decimals: 0.70, 1.05
    assert round(a.uc, 2) == 0.70
    assert round(s.uc, 2) == 1.05
    # damping ratios printed 1.5 %, 1.3 %
    assert round(100 * a.damping_ratio, 1) == 1.5
    assert round(100 * s.damping_ratio, 1) == 1.3
    # Closed form for the antisymmetric mode (model.md Sec. 4)
    uc_closed = -(P.ce_nd + 16 * math.pi**4 * P.eta_b_nd * P.rho2
                  + 4 * math.pi**2 * P.eta_c_nd) / P.b1
    assert a.uc == pytest.approx(uc_closed, rel=1e-12)
    # Uc: the paper prints 34.13 m/s. Its inputs give ce = 0.2263 and Uc = 34.19 m/s;
    # with its rounded ce = 0.223 the same formula gives 33.77 m/s, so 34.13 sits
    # between the two. We assert the equations' value and that it is within 0.25 % of
    # the paper's.
    assert a.Uc == pytest.approx(34.19, abs=0.01)
    assert a.Uc == pytest.approx(34.13, rel=2.5e-3)
    # Symmetric: paper 51.3 m/s, ours 51.50 (0.4 %: the paper's rho2 rounding moves
    # omega_s from 15.63 to 15.61).
    assert s.Uc == pytest.approx(51.3, rel=5e-3)
    # omega in rad/s: the paper prints 2.12 and 3.91 but omega~ * Omega gives 2.20 and
    # 3.92; 2.12 does not follow from its own inputs. We assert omega~ Omega.
    assert a.omega_dim == pytest.approx(8.7768 * P.Omega, rel=1e-4)
    assert a.omega_dim == pytest.approx(2.20, abs=0.005)
    assert s.omega_dim == pytest.approx(3.91, abs=0.015)


def test_critical_mode_and_amplitude_past_uc():
    c = critical_mode(P)
    assert c.mode.label == 'antisymmetric 1'
    # Sec. 6.2: past uc the amplitude jumps to about 1 % of the span (~2 m)
    a = c.a_plus(c.uc * 1.001)
    assert a == pytest.approx(0.01, rel=0.02)
    assert a * P.span == pytest.approx(1.95, rel=0.02)


def test_turning_point_and_branches(modes):
    m = modes['antisymmetric 1']
    us = m.u_star
    assert 0 < us < m.uc
    delta = m.d3**2 - 4 * m.d5 * (m.d1 * us + m.d0) / us
    assert abs(delta) < 1e-9 * m.d3**2
    ap, am = m.branches([us * (1 + 1e-8)])
    assert ap[0] == pytest.approx(am[0], rel=1e-3)  # they meet at u* (a+-a- ~ sqrt(u-u*))
    ap, am = m.branches([us * 0.999])
    assert np.isnan(ap[0]) and np.isnan(am[0])
    # Explicit formula of model.md: a^2 = (2u^2/d5)(-d3 -+ sqrt(Delta)); with d5 < 0
    # the '-sqrt' root is the larger one (the paper's eq. 30 labels are swapped).
    u = 0.6
    D = m.d3**2 - 4 * m.d5 * (m.d1 * u + m.d0) / u
    big = math.sqrt(2 * u * u / m.d5 * (-m.d3 - math.sqrt(D)))
    small = math.sqrt(2 * u * u / m.d5 * (-m.d3 + math.sqrt(D)))
    ap, am = m.branches([u])
    assert ap[0] == pytest.approx(big, rel=1e-12)
    assert am[0] == pytest.approx(small, rel=1e-12)
    # each is a zero of the rate
    assert abs(m.rate(big, u)) < 1e-12 and abs(m.rate(small, u)) < 1e-12


def test_stability_and_regimes(modes):
    m = modes['antisymmetric 1']
    cyc = m.cycles(0.6)
    assert [c.stable for c in cyc] == [True, False]
    # stability by a finite-difference slope of the rate, independent of rate_slope
    for c in cyc:
        h = 1e-7
        slope = (m.rate(c.amplitude + h, 0.6) - m.rate(c.amplitude - h, 0.6)) / (2 * h)
        assert (slope < 0) == c.stable
    assert m.regime(0.3) == 'stable'
    assert m.regime(0.6) == 'bistable'
    assert m.regime(0.8) == 'galloping'
    assert m.steady_amplitude(0.3) == 0.0
    assert m.steady_amplitude(0.6) == pytest.approx(cyc[0].amplitude)
    assert m.regime(0.0) == 'stable' and m.cycles(0.0) == []


def test_no_wind_rate_is_structural_damping(modes):
    m = modes['antisymmetric 1']
    assert m.rate(0.01, 0.0) == pytest.approx(m.d0 * 0.01, rel=1e-14)


def test_amplitude_integrator_against_solve_ivp(modes):
    m = modes['antisymmetric 1']

    def wind(t):  # piecewise constant, as the node feeds it
        return 0.72 if t < 40 else (0.9 if t < 80 else 0.3)

    ai = AmplitudeIntegrator(m, 0.002)
    a_ours = []
    for k in range(120):
        a_ours.append(ai.advance(wind(k + 0.5), 1.0))
    with np.errstate(over='ignore'):  # solve_ivp's first trial steps overshoot
        sol = solve_ivp(lambda t, a: m.rate(a, wind(t)), (0, 120), [0.002], rtol=1e-11,
                        atol=1e-14, t_eval=np.arange(1, 121), max_step=0.25)
    # RK4 at h = 0.05 on a rate with slope O(1): error ~ h^4 ~ 1e-5 relative at most
    np.testing.assert_allclose(a_ours, sol.y[0], rtol=2e-5, atol=1e-9)
    # Near zero wind the quintic term is stiff; the integrator stays finite and damps.
    ai = AmplitudeIntegrator(m, 0.01)
    assert 0 <= ai.advance(1e-3, 10.0) < 0.01


def test_quasi_steady_check():
    c = critical_mode(P)
    q = c.quasi_steady(c.Uc)
    # Sec. 6.1: ns = St U / b = 1.02 Hz at Uc (ours 1.026 at 34.19 m/s)
    assert q['shedding_frequency_hz'] == pytest.approx(1.02, abs=0.01)
    # n0 = omega/2pi: paper 0.33 Hz (from its 2.12 rad/s); omega~ Omega gives 0.350 Hz
    assert q['structural_frequency_hz'] == pytest.approx(0.350, abs=0.001)
    assert q['ratio'] > 2.5


def test_modal_msm_coefficients_closed_form():
    m = ModalMSM(P, critical_mode(P).mode)
    w = m.omega
    assert m.d1 == pytest.approx(-P.b1 / 2)
    assert m.d3 == pytest.approx(-1.5 * P.b3 * w**2 * 0.75, rel=1e-12)
    assert m.d5 == pytest.approx(-5 * P.b5 * w**4 * 0.625, rel=1e-12)
