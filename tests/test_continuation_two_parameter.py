"""Two-parameter continuation (``continue --vary``): Hopf and fold curves, target wind,
mode change and Bautin detection.

References, each independent of the code under test: ``fd_hopf`` solved afresh at each
value (the Hopf curve must equal the FD Hopf point), a one-parameter ``continue_orbits``
diagram at one value (its fold must equal the curve's), the MSM's closed forms (u*, uc)
solved with scipy's brentq for the target and the crossings.
"""
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
from bridge_sim.physics.continuation.two_parameter import TwoParameter
from bridge_sim.physics.fd.linear import fd_hopf
from bridge_sim.physics.model.msm import analyse_modes, critical_mode
from bridge_sim.physics.model.params import BridgeParams
from support.cli import run_cli

pytestmark = pytest.mark.slow

P = BridgeParams()
N = 64  # FD vs MSM at N = 64: 0.03 % (the issue's bound 0.3 % holds with margin)
MSM_RTOL = 3e-3  # the issue's figure: curves within 0.3 % of the MSM where it holds


@pytest.fixture(scope='module')
def damping():
    tp = TwoParameter(P, 'ce_b', N, 0.01)
    return tp, tp.run(np.linspace(40.0, 80.0, 3), target_wind=30.0)


def test_hopf_curve_is_the_fd_hopf_point(damping):
    tp, cv = damping
    assert len(cv.points) == 3 and not cv.message
    for p in cv.points:
        pa = P.replace(ce_b=p.value)
        msm = critical_mode(pa)
        h = fd_hopf(pa, N, msm.mode, msm.uc)  # afresh, from the MSM guess
        # both converge to fd_hopf's tolerance 1e-10 (relative update)
        assert abs(p.hopf_u / h.u - 1) <= 1e-9
        assert abs(p.hopf_u / msm.uc - 1) <= MSM_RTOL


def test_fold_curve_matches_msm_and_the_one_parameter_diagram(damping):
    tp, cv = damping
    for p in cv.points:
        assert p.has_fold, p.note
        assert abs(p.fold_u / p.msm_u_star - 1) <= MSM_RTOL
        assert abs(p.fold_amplitude / p.msm_fold_amplitude - 1) <= 1e-2  # MSM vs FD: 0.1 %
    # the middle value's fold by a full one-parameter diagram (pseudo-arclength, located
    # by secant on the tangent's u-component): the same orbit family, another algorithm
    mid = cv.points[1]
    pa = P.replace(ce_b=mid.value)
    msm = critical_mode(pa)
    oc = OrbitContinuation(pa, N, msm.mode, msm)
    br = continue_orbits(oc, 0.0, oc.hopf.u * 1.001)
    assert br.fold is not None
    # locate's secant stops at |du/ds| < 1e-9 or 5 steps; fold_at at a 1e-7 step in q:
    # u is quadratic in q at a fold, so both sit within ~1e-8 of the true u*
    assert abs(br.fold.u / mid.fold_u - 1) <= 1e-6
    assert abs(br.fold.amplitude / mid.fold_amplitude - 1) <= 1e-2


def test_target_wind_matches_msm(damping):
    tp, cv = damping
    t = cv.target
    assert t is not None and t['name'] == 'ce_b' and t['wind_m_per_s'] == 30.0
    assert abs(t['U_star_m_per_s'] / 30.0 - 1) <= 1e-5

    def msm_gap(ce_b):
        m = critical_mode(P.replace(ce_b=ce_b))
        return P.replace(ce_b=ce_b).U_from_u(m.u_star) - 30.0
    ref = brentq(msm_gap, 40.0, 80.0, xtol=1e-10)
    assert abs(t['value'] / ref - 1) <= 1e-2  # the issue's figure: 1 % of the MSM value
    assert 40.0 < t['value'] < 80.0


def test_mode_change_is_located_where_the_hopf_winds_cross():
    # cable axial stiffness: the first symmetric mode is critical below ~9e8 N, A1 above
    tp = TwoParameter(P, 'EcAc', 32, 0.01)
    cv = tp.run([6e8, 1.2e9])
    assert [p.mode for p in cv.points] == ['symmetric 1', 'antisymmetric 1']
    assert [s.kind for s in cv.special] == ['mode-change']
    s = cv.special[0]
    assert 6e8 < s.value < 1.2e9
    pa = P.replace(EcAc=s.value)
    ms = {m.mode.label: m for m in analyse_modes(pa, 4)}
    ha = fd_hopf(pa, 32, ms['symmetric 1'].mode, ms['symmetric 1'].uc)
    hb = fd_hopf(pa, 32, ms['antisymmetric 1'].mode, ms['antisymmetric 1'].uc)
    assert abs(ha.u / hb.u - 1) <= 1e-8  # secant stopped at |gap| 1e-10 or a 1e-9 bracket

    def msm_gap(E):
        m = {a.mode.label: a.uc for a in analyse_modes(P.replace(EcAc=E), 4)}
        return m['symmetric 1'] - m['antisymmetric 1']
    assert abs(s.msm_value / brentq(msm_gap, 6e8, 1.2e9) - 1) <= 1e-9
    # FD vs MSM (N = 32): the crossing moves with the two modes' 0.1 % errors
    assert abs(s.value / s.msm_value - 1) <= 2e-2


def test_bautin_point_where_the_hopf_turns_supercritical():
    tp = TwoParameter(P, 'A3', 32, 0.01)
    cv = tp.run([-60.0, -20.0, 20.0])
    assert [p.has_fold for p in cv.points] == [True, True, False]
    assert [s.kind for s in cv.special] == ['bautin']
    s = cv.special[0]
    assert abs(s.msm_value) <= 1e-9  # the MSM's d3 is proportional to A3: zero at A3 = 0
    # FD: (a/u)^2 linear in A3 extrapolated from -60 and -20; within a few of 0 (the
    # linear law's curvature over this bracket, measured 0.06 at N = 32)
    assert abs(s.value) <= 2.0
    assert math.isclose(s.U_m_per_s, cv.points[-1].hopf_U, rel_tol=1e-12)


def _cli(*args):
    return run_cli('continue', *args)  # in this process: tests/support/cli.py


def test_cli_json_png(tmp_path):
    j, g = tmp_path / 'c.json', tmp_path / 'c.png'
    res = _cli('--n-intervals', '32', '--vary', 'ce_b=50:70:3', '--target-wind', '27',
               '--json', str(j), '--png', str(g))
    assert res.returncode == 0, res.stderr
    doc = json.loads(j.read_text())
    assert len(doc['curves']) == 3
    for c in doc['curves']:
        assert set(c['hopf']) >= {'u', 'U_m_per_s'}
        assert set(c['fold']) >= {'u', 'U_m_per_s', 'amplitude_m'}
        assert 50.0 <= c['ce_b'] <= 70.0
        assert c['fold']['U_m_per_s'] < c['hopf']['U_m_per_s']
    t = doc['target']
    assert t['name'] == 'ce_b' and t['wind_m_per_s'] == 27.0 and 50 < t['value'] < 70
    assert g.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'target: U* = 27 m/s' in res.stdout


@pytest.mark.parametrize('args, words', [
    (['--vary', 'nope=1:2:3'], 'unknown bridge parameter'),
    (['--vary', 'ce_b=-20:60:5'], 'outside its range'),
    (['--vary', 'ce_b=40:80:5', '--target-wind', '60'], 'no value of ce_b'),
    (['--vary', 'ce_b=40:80:1'], 'COUNT'),
    (['--vary', 'ce_b=40:80:0'], 'COUNT'),
    (['--target-wind', '30'], 'needs --vary'),
    (['--vary', 'ce_b=40:80:3', '--bautin'], 'give one'),
    (['--vary', 'A1=1:2:3'], 'no mode of this bridge can gallop'),
    (['--vary', 'ce_b=40:80:3', '--target-wind', 'nan'], '--target-wind'),
])
def test_cli_bad_input_one_line_before_work(args, words):
    res = _cli(*args)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith('bridge-sim continue')]
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert res.stdout == ''  # nothing ran
