"""validate's two checks as data (issue 30.3): the discretisation check blames the
time step (the FD against its own dt -> 0 limit, exact FD orbits), the model check the
MSM (its a+ against the converged FD, with the first-order theory's O(eps^2) allowance).

References: the FD orbits at 8x and 16x the steps per period, Romberg-extrapolated (as in
tests/test_fd_accuracy.py); the MSM's closed forms for eps. N = 16 keeps it quick: the
time step's error does not depend on the grid (1 % between N = 32 and 64).
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from bridge_sim.analysis import convergence as K
from bridge_sim.analysis import validation as V
from bridge_sim.analysis.verdict import Verdict
from bridge_sim.io.bridge import load_params
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()
CRIT = critical_mode(P)
LIGHT = Path(__file__).resolve().parent / 'data' / 'light_deck.yaml'


def reference(p, crit, u, dt):
    """The orbit at dt's steps per period, and the Romberg dt -> 0 limit from 4x, 8x, 16x."""
    T = 2 * math.pi / crit.omega
    m = max(9, 2 * int(math.ceil((T / dt - 1.0) / 2.0)) + 1)
    a4, a8, a16 = (K.orbit_amplitude(p, crit, 16, u, k * m, crit.a_plus(u))[0]
                   for k in (4, 8, 16))
    r1, r2 = (4 * a8 - a4) / 3, (4 * a16 - a8) / 3
    return (16 * r2 - r1) / 15


@pytest.mark.parametrize('dt, verdict', [(0.01, Verdict.OK), (0.04, Verdict.FAIL)])
def test_discretisation_check_measures_the_steps_own_error(dt, verdict):
    # at dt = 0.04 (omega dt = 0.35) the FD's own error is about -1 %: the check fails,
    # blaming the step; at 0.01 it is -5e-5, inside the model's bound. The limit it
    # extrapolates with its measured order agrees with the independent Romberg limit to
    # 3 % of the step's error (the measured order carries the x^6 term's share)
    u = 0.8
    c = K.check(P, CRIT, 16, dt, u, CRIT.a_plus(u))
    assert c.verdict is verdict and math.isfinite(c.order) and 3.5 <= c.order <= 5.0
    ref = reference(P, CRIT, u, dt)
    err = c.amplitudes[0] / ref - 1
    assert err < 0 and abs(c.error / err - 1) <= 0.03, (c.error, err)
    assert 'FD step error' in c.describe()


def test_discretisation_check_names_stiff_steps():
    # the light deck at the old step (omega dt = 0.088 alone): its cycle takes steps on
    # the scheme's second-order branch at the highest wind; the check says so and fails
    p = load_params(LIGHT)
    crit = critical_mode(p)
    lo, hi = V.wind_range(p, crit)
    c = K.check(p, crit, 16, 0.01, hi, crit.a_plus(hi))
    assert c.verdict is Verdict.FAIL and not c.amplitudes
    assert 'stiff' in c.message and '--dt' in c.message


def test_model_check_warns_where_the_msm_is_off_by_its_own_order():
    # the light deck (mass ratio 100): at validate's highest wind eps = 0.22 and the
    # converged FD sits +0.52 % above the first-order MSM (N = 128; tests/test_cli_physics
    # runs validate on it): beyond the 0.5 % tolerance, far inside 0.5 eps^2 = 2.4 %: WARN
    p = load_params(LIGHT)
    crit = critical_mode(p)
    lo, hi = V.wind_range(p, crit)
    eps = V.msm_epsilon(crit, hi)
    assert 0.2 <= eps <= 0.24
    assert V.model_verdict(0.0052, eps) is Verdict.WARN
    assert V.model_verdict(0.0049, eps) is Verdict.OK
    assert V.model_verdict(0.03, eps) is Verdict.FAIL  # beyond what O(eps^2) explains
    text = V.msm_warning(0.0052, eps)
    assert 'first-order MSM a+ is 0.520 % below' in text and f'eps = {eps:.3f}' in text
    # the case study's eps is 0.015-0.033: 0.5 eps^2 < 0.5 %, so no allowance there
    for u in V.sweep_winds(P, CRIT, quick=True):
        e = V.msm_epsilon(CRIT, u)
        assert 0.01 <= e <= 0.035 and V.msm_allowance(e) < V.TOLERANCE
        assert V.model_verdict(0.0051, e) is Verdict.FAIL


def test_point_uses_the_converged_amplitude():
    run = V.Run('x', 0.8, 0.01, outcome='cycle', amplitude=1.0052)
    pt = V.Point(run, a_plus=1.0, eps=0.02, dt_error=0.004)
    assert pt.converged == pytest.approx(1.0052 / 1.004, rel=1e-15)
    assert pt.model_rel == pytest.approx(1.0052 / 1.004 - 1, rel=1e-12)
    assert pt.verdict is Verdict.OK  # the settled +0.52 % is mostly the step's +0.4 %
    assert V.Point(run, a_plus=1.0, eps=0.02).verdict is Verdict.FAIL  # without the check
    assert V.Point(V.Run('x', 0.8, 0.01, outcome='unsettled', amplitude=1.0), 1.0,
                   0.02).verdict is Verdict.FAIL


def test_error_at_interpolates_between_checked_winds():
    a = K.Convergence(0.5, 0.01, (1.0, 1.0, 1.0), limit=1.0 / (1 - 1e-4))
    b = K.Convergence(0.9, 0.01, (1.0, 1.0, 1.0), limit=1.0 / (1 - 3e-4))
    assert K.error_at([a, b], 0.7) == pytest.approx(-2e-4, rel=1e-6)
    assert K.error_at([a, b], 1.0) == pytest.approx(b.error, rel=1e-12)
    assert math.isnan(K.error_at([K.Convergence(0.5, 0.01, message='no')], 0.5))
