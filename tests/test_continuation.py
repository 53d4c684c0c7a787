"""Continuation of the FD model's limit cycles: shooting map, Floquet multipliers, branch.

Small grids (N = 16 or 32) keep this file fast; every reference is independent of the
code under test: FDSimulation's own kernel for the map, a dense numpy step for its
tangent, central differences for the monodromy, scipy's root for the orbit, plain FD
runs bisected for the separatrix a-, and a dense eigen-solve for the Hopf point.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import root

from bridge_sim.io.branch import load_branch
from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
from bridge_sim.physics.continuation.shooting import (
    ShootingMap,
    harmonic_start,
    step_tangent_reference,
)
from bridge_sim.physics.fd.linear import fd_hopf, rest_eigenvalues
from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams
from support.cli import run_cli

pytestmark = pytest.mark.slow

P = BridgeParams()
CRIT = critical_mode(P)
N = 32


@pytest.fixture(scope='module')
def oc():
    return OrbitContinuation(P, N, CRIT.mode, CRIT)


def _orbit_at(oc, u, a_guess):
    """The orbit at fixed wind u (Newton bordered by u = const) from a harmonic guess."""
    h = oc.hopf
    dt = 2 * math.pi / h.omega / oc.sm.steps
    z = harmonic_start(oc.sm, h.shape, h.omega, a_guess, dt)
    X = np.concatenate([z, [dt, u]])
    row = np.zeros(X.size)
    row[-1] = 1.0
    X, A, Phi, it = oc.correct(X, row, u)
    return oc.make_point(X, A, Phi, it, oc._q_row)


def _state(sm, amplitude=0.006, dt=0.01):
    return harmonic_start(sm, CRIT.mode.on_grid(sm.sys.n_intervals)[1:-1], CRIT.mode.omega,
                          amplitude, dt)


def test_map_is_fdsimulation_step():
    # the orbit kernel must iterate exactly FDSimulation's scheme: same arithmetic, so
    # the tolerance is round-off of the state (1e-15 of its size)
    sm = ShootingMap(P, N, CRIT.mode, 72)
    n = sm.n
    z = _state(sm)
    sim = FDSimulation(P, N, 0.01)
    sim.set_wind(0.6)
    sim.x[:], sim.v[:] = z[:n], z[n:2 * n]
    sim._dprev[:], sim._dprev2[:] = z[2 * n:3 * n], z[3 * n:]
    sim.advance(72)
    out = sm.advance(z, 0.01, 0.6)
    scale = np.max(np.abs(z))
    assert np.max(np.abs(out[:n] - sim.x)) <= 1e-15 * scale
    assert np.max(np.abs(out[n:2 * n] - sim.v)) <= 1e-15 * scale
    assert np.max(np.abs(out[2 * n:3 * n] - sim._dprev)) <= 1e-15 * scale


def test_tangent_is_exact_linearisation():
    # the numba tangent against the product of dense numpy step Jacobians: round-off of
    # 72 products of matrices with entries O(1), 1e-10 of the largest entry
    sm = ShootingMap(P, 16, CRIT.mode, 72)
    z = _state(sm)
    zr, A = z.copy(), np.eye(sm.dim)
    for _ in range(72):
        zr, Ak = step_tangent_reference(sm.sys, zr, 0.01, 0.6)
        A = Ak @ A
    z2, Phi = sm.advance_tangent(z, 0.01, 0.6)
    assert np.max(np.abs(z2 - zr)) <= 1e-12 * np.max(np.abs(z))
    assert np.max(np.abs(Phi - A)) <= 1e-10 * np.max(np.abs(A))


def test_floquet_against_dense_finite_difference_monodromy(oc):
    # exact monodromy vs central differences of the M-step map (eps = 1e-6 of the state:
    # truncation ~ eps^2 and round-off ~ 1e-16/eps both below 1e-7; the leading
    # multipliers are well separated, so they agree to 1e-6)
    p = _orbit_at(oc, 0.6, CRIT.branches(0.6)[1][0])
    m = 4 * oc.n
    z, dt, u = p.X[:m], p.X[m], p.X[m + 1]
    eps = 1e-6 * np.max(np.abs(z))
    D = np.empty((m, m))
    for j in range(m):
        e = np.zeros(m)
        e[j] = eps
        D[:, j] = (oc.sm.advance(z + e, dt, u) - oc.sm.advance(z - e, dt, u)) / (2 * eps)
    mu_fd = np.linalg.eigvals(D)
    lead = p.multipliers[np.argsort(-np.abs(p.multipliers))[:6]]
    for mu in lead:
        assert np.min(np.abs(mu_fd - mu)) <= 1e-6
    # on a-: one multiplier outside the unit circle, the trivial one at 1 (issue: 1e-6)
    assert p.n_unstable == 1 and not p.stable
    assert p.trivial_error <= 1e-6


def test_orbit_against_scipy_root(oc):
    # the same orbit found by scipy's root (MINPACK hybrd, its own finite-difference
    # Jacobian) on the shooting function F^M(z) - z, q'(0) = 0 at fixed u; hybrd stops at
    # a relative step of 1e-11, Newton at 1e-10 (scaled), so they agree to 1e-9
    u = 0.6
    mine = _orbit_at(oc, u, CRIT.branches(u)[1][0])
    m = 4 * oc.n
    sm = oc.sm
    h = oc.hopf
    dt0 = 2 * math.pi / h.omega / sm.steps
    z0 = harmonic_start(sm, CRIT.mode.on_grid(N)[1:-1].astype(complex), h.omega,
                        CRIT.branches(u)[1][0], dt0)
    scale = np.max(np.abs(z0))

    def fun(y):
        z, dt = y[:m] * scale, y[m] * dt0
        res = (sm.advance(z, dt, u) - z) / scale
        return np.concatenate([res, [sm.modal(z)[1] / (scale * h.omega)]])

    sol = root(fun, np.concatenate([z0 / scale, [1.0]]), method='hybr',
               options={'xtol': 1e-11})
    assert sol.success, sol.message
    z_ref, dt_ref = sol.x[:m] * scale, sol.x[m] * dt0
    assert abs(dt_ref - mine.dt) <= 1e-9 * dt_ref
    assert np.max(np.abs(z_ref - mine.X[:m])) <= 1e-9 * np.max(np.abs(z_ref))


def _grows(u, a0, a_lo, a_hi):
    """Plain FD run from a0 times the mode shape at rest: True if it reaches a_hi."""
    sim = FDSimulation(P, N, 0.01)
    sim.set_wind(u)
    sim.set_mode(CRIT.mode, a0)
    for _ in range(4000):
        sim.advance(72)
        a = sim.modal_amplitude(CRIT.mode)
        if a > a_hi:
            return True
        if a < a_lo:
            return False
    raise AssertionError(f'undecided after t = {sim.t} at a0 = {a0}')


@pytest.mark.parametrize('u', [0.56, 0.62])
def test_unstable_cycle_is_the_separatrix(oc, u):
    # issue 14: a- within 1 % of the separatrix found by bisection of plain FD runs
    # started at rest in the mode shape (at dt = 0.01, the orbit's dt within 0.7 %)
    ap, am = (float(b[0]) for b in CRIT.branches(u))
    p = _orbit_at(oc, u, am)
    lo, hi = 0.7 * am, 1.3 * am
    assert not _grows(u, lo, 0.5 * lo, 0.5 * (am + ap))
    assert _grows(u, hi, 0.5 * lo, 0.5 * (am + ap))
    while hi - lo > 1e-4 * am:
        mid = 0.5 * (lo + hi)
        if _grows(u, mid, 0.5 * lo, 0.5 * (am + ap)):
            hi = mid
        else:
            lo = mid
    sep = 0.5 * (lo + hi)
    assert abs(p.q0 / sep - 1) <= 0.01
    assert abs(p.amplitude / sep - 1) <= 0.01


def test_hopf_is_the_eigenvalue_crossing():
    # dense eigenvalues of the linearised FD ODE: at u_H a pair sits on the imaginary
    # axis (|Re| at round-off of |lambda| ~ 1e3, so 1e-9) at the Hopf frequency; just
    # above u_H it has moved to Re > 0 (transversal crossing)
    h = fd_hopf(P, N, CRIT.mode, CRIT.uc)
    ev = rest_eigenvalues(P, N, h.u)
    i = np.argmin(np.abs(ev - 1j * h.omega))
    assert abs(ev[i].real) <= 1e-9 and abs(ev[i].imag - h.omega) <= 1e-9 * h.omega
    assert np.max(ev.real) <= 1e-9  # the critical mode is the first to cross
    ev2 = rest_eigenvalues(P, N, h.u * 1.001)
    j = np.argmin(np.abs(ev2 - 1j * h.omega))
    assert ev2[j].real > 0
    assert math.isclose(h.crossing_speed, (ev2[j].real - ev[i].real) / (h.u * 0.001),
                        rel_tol=1e-3)


@pytest.fixture(scope='module')
def branch(oc):
    return continue_orbits(oc, 0.0, 0.8)


def test_branch_hopf_fold_and_stability(oc, branch):
    # the whole diagram on a coarse grid: starts unstable, one fold, then stable; the
    # fold and Hopf sit near the MSM (0.3 %: the figure; at N = 32 the FD grid's
    # own share is 0.1 %), trivial multiplier at 1 within 1e-6 everywhere
    br = branch
    assert br.status == 'complete', br.message
    st = [p.stable for p in br.points]
    k = st.index(True)
    assert not any(st[:k]) and all(st[k:])
    assert br.fold is not None and [s.kind for s in br.special] == ['hopf', 'fold']
    assert abs(br.fold.u / CRIT.u_star - 1) <= 3e-3
    assert abs(oc.hopf.u / CRIT.uc - 1) <= 3e-3
    assert max(p.trivial_error for p in br.points) <= 1e-6
    assert min(p.u for p in br.points) >= br.fold.u - 1e-9


def _cli(*args):
    return run_cli('continue', *args)  # in this process: tests/support/cli.py


def test_cli_outputs(tmp_path):
    j, c, g = tmp_path / 'b.json', tmp_path / 'b.csv', tmp_path / 'b.png'
    res = _cli('--n-intervals', '16', '--u-max', '0.75', '--json', str(j), '--csv', str(c),
               '--png', str(g))
    assert res.returncode == 0, res.stderr
    doc = json.loads(j.read_text())
    assert set(doc) >= {'hopf', 'fold', 'bifurcations', 'branch'}
    assert doc['fold']['u'] < doc['hopf']['u']
    pt = doc['branch'][0]
    assert {'u', 'U_m_per_s', 'amplitude', 'amplitude_m', 'period_s', 'stable',
            'floquet'} <= set(pt)
    b = load_branch(j)
    U, a, stable = b.wind_m_per_s, b.amplitude_m, b.stable
    assert len(U) == len(doc['branch']) == len(c.read_text().splitlines()) - 1
    assert math.isclose(a[-1], doc['branch'][-1]['amplitude'] * P.span, rel_tol=1e-12)
    assert not stable[0] and stable[-1]
    assert g.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'fold (FD)' in res.stdout and 'Hopf (FD)' in res.stdout


def test_cli_partial_branch_is_written(tmp_path):
    j = tmp_path / 'p.json'
    res = _cli('--n-intervals', '16', '--max-points', '4', '--json', str(j))
    assert res.returncode == 1
    assert 'stopped after 4 points' in res.stderr
    doc = json.loads(j.read_text())
    assert len(doc['branch']) == 4 and doc['meta']['status'] == 'partial'


@pytest.mark.parametrize('args, words', [
    (['--u-max', '0.3'], 'no limit cycle'),
    (['--mode', 'X9'], '--mode'),
    (['--u-min', '0.8', '--u-max', '0.9'], 'outside'),
    (['--json', '/nonexistent/dir/b.json'], 'does not exist'),
    (['--n-intervals', '3'], '--n-intervals'),
    (['--json', '/tmp'], 'is a directory'),
    (['--mode', 'x' * 5000], "'xxxxxxxxxx"),
])
def test_cli_bad_input(args, words):
    res = _cli('--n-intervals', '16', *args) if args[0] != '--n-intervals' else _cli(*args)
    assert res.returncode == 2
    last = res.stderr.strip().splitlines()[-1]  # argparse prints its usage above
    assert words in last and last.startswith('bridge-sim continue: error:')
    assert 'Traceback' not in res.stderr
    assert len(res.stderr) < 2000  # bad input is echoed bounded


def test_load_branch_errors(tmp_path):
    from bridge_sim.io.branch import BranchFileError

    with pytest.raises(BranchFileError, match='does not exist'):
        load_branch(tmp_path / 'none.json')
    (tmp_path / 'bad.json').write_text('{"branch": 3}')
    with pytest.raises(BranchFileError, match='not a branch file'):
        load_branch(tmp_path / 'bad.json')


def test_bautin_fold_curve_meets_the_hopf_line():
    # two-parameter continuation in (u, A3) on the test grid (N = 32):
    # - the Hopf curve does not depend on A3 (the linearisation has no A3): round-off;
    # - each fold agrees with the MSM u* to 0.3 % (the figure for the fold; the
    #   N = 32 grid's own share is 0.1 %);
    # - u_H - u_fold follows c A3^2 near A3 = 0: the MSM's exact gap is
    #   uc d3^2 / (d3^2 + 4 |d5| d1), whose departure from the d3^2 law is 0.3 % at
    #   A3 = 0.1 A3_case (the largest in the fit), so 1 %;
    # - the fitted meeting point is at A3 = 0 within 1e-3 of the case study's |A3|
    #   (the cubic normal-form coefficient is proportional to A3 in the FD map too).
    from bridge_sim.physics.continuation.bautin import bautin_fit, fold_curve

    A3s = [P.A3 * f for f in (1.0, 0.1, 0.05, 0.025, 0.0125)]
    pts, msg = fold_curve(P, N, CRIT.mode, A3s)
    assert msg == '' and len(pts) == len(A3s)
    uh = [f.u_hopf for f in pts]
    assert max(uh) - min(uh) <= 1e-10 * uh[0]
    for f in pts:
        assert abs(f.u_fold / f.msm_u_star - 1) <= 3e-3
        assert f.u_fold < f.u_hopf
    fit = bautin_fit(pts)
    assert fit['rel_residual_u'] <= 0.01
    assert abs(fit['A3_bautin']) <= 1e-3 * abs(P.A3)


def test_bautin_on_a_dimensionless_bridge_is_the_si_bridges():
    # continue --bautin goes through Bridge.cubic_coefficient: A3 on an SI bridge, b3 on
    # a dimensionless one. The case study given by its own groups (b3 = A3 times a
    # constant) must give the same fold curve at the same factors: the same numbers up
    # to the one multiplication that makes b3 (fold 1e-12, amplitude 1e-10 relative:
    # Newton to ~1e-9 on the amplitude from a start that differs by round-off), and the
    # Bautin point at 0 in both.
    from bridge_sim.physics.continuation.bautin import bautin_fit, fold_curve
    from bridge_sim.physics.model.dimensionless import DimensionlessParams

    groups = {k: v for k, v in P.dimensionless().items() if k not in ('ce_b', 'ce_c')}
    D = DimensionlessParams.from_inputs({**groups, 'span': P.span, 'Omega': P.Omega,
                                         'strouhal': P.strouhal, 'width': P.width,
                                         'sag': P.sag})
    assert P.cubic_coefficient() == ('A3', P.A3) and D.cubic_coefficient() == ('b3', D.b3)
    factors = (1.0, 0.1, 0.05, 0.025)
    si, msg_si = fold_curve(P, 16, CRIT.mode, [P.A3 * f for f in factors])
    nd, msg_nd = fold_curve(D, 16, critical_mode(D).mode, [D.b3 * f for f in factors])
    assert msg_si == msg_nd == '' and len(si) == len(nd) == len(factors)
    for a, b in zip(si, nd):
        assert math.isclose(b.A3, D.b3 * a.A3 / P.A3, rel_tol=1e-14)
        assert math.isclose(a.u_fold, b.u_fold, rel_tol=1e-12)
        assert math.isclose(a.amplitude, b.amplitude, rel_tol=1e-10)
    assert abs(bautin_fit(nd)['A3_bautin']) <= 1e-3 * abs(D.b3)


def test_cli_bautin_on_the_papers_dimensionless_file(tmp_path):
    # the traceback ('DimensionlessParams' object has no attribute 'A3'): the
    # curves in (u, b3), keyed by b3 in the JSON, from the file's own b3 down to 0.015 of
    # it, the Bautin point at b3 = 0 (1e-3 of |b3|, as for A3 above), the PNG written
    cfg = Path(__file__).resolve().parent.parent / 'bridge_sim' / 'config' / \
        'paper_dimensionless.yaml'
    j, g = tmp_path / 'b.json', tmp_path / 'b.png'
    res = _cli('--config', str(cfg), '--bautin', '--n-intervals', '16', '--json', str(j),
               '--png', str(g))
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[0] == 'b3' and 'Bautin point (FD): b3 =' in res.stdout
    doc = json.loads(j.read_text())
    assert doc['coefficient'] == 'b3' and doc['message'] == ''
    b3 = [f['b3'] for f in doc['fold_curve']]
    assert b3[0] == -54.5443 and len(b3) == 10 and math.isclose(b3[-1], 0.015 * b3[0])
    assert abs(doc['bautin']['b3_bautin']) <= 1e-3 * 54.5443
    assert all(f['u'] < h['u'] for f, h in zip(doc['fold_curve'], doc['hopf_curve']))
    assert g.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_fold_solver_agrees_with_the_branch(branch):
    # the fold solved directly (secant on du/dq = 0) and the fold located on the
    # pseudo-arclength branch (secant on the tangent's u-component): two routes to the
    # same point, both converged to ~1e-9, so 1e-7 relative
    from bridge_sim.physics.continuation.bautin import fold_curve

    br = branch
    pts, _ = fold_curve(P, N, CRIT.mode, [P.A3])
    assert abs(pts[0].u_fold / br.fold.u - 1) <= 1e-7
    assert abs(pts[0].amplitude / br.fold.amplitude - 1) <= 1e-4


def test_cli_supercritical_bridge(tmp_path):
    # a bridge whose Hopf point is supercritical (d3 < 0): said on stderr, the branch is
    # born stable and has no fold
    from bridge_sim.io.branch import load_branch as load

    cfg = Path(__file__).resolve().parent.parent / 'bridge_sim' / 'config' / 'supercritical.yaml'
    j = tmp_path / 's.json'
    res = _cli('--config', str(cfg), '--n-intervals', '16', '--u-max', '0.8', '--json', str(j))
    assert res.returncode == 0, res.stderr
    assert 'supercritical' in res.stderr
    doc = json.loads(j.read_text())
    assert doc['fold'] is None
    assert load(j).stable.all()


def test_json_is_strict_for_a_supercritical_bridge(tmp_path):
    # u* is NaN for a supercritical bridge: the file must still be standard JSON
    from bridge_sim.io.branch import write_json

    pa = P.replace(A3=-P.A3)
    msm = critical_mode(pa)
    oc16 = OrbitContinuation(pa, 16, msm.mode, msm)
    br = continue_orbits(oc16, 0.0, 0.75)
    br.meta['msm_u_star'] = msm.u_star
    j = tmp_path / 'b.json'
    write_json(br, pa, j)

    def no_constant(name):
        raise ValueError(f'non-standard JSON constant {name}')

    doc = json.loads(j.read_text(), parse_constant=no_constant)
    assert doc['meta']['msm_u_star'] is None and doc['fold'] is None


def test_neimark_sacker_on_the_symmetric_branch():
    # the first symmetric mode's cycles (N = 32): a saddle throughout (the A1 pair is
    # outside the unit circle), and on the upper branch the second symmetric mode's
    # complex pair leaves the circle: a Neimark-Sacker point, located where |mu| = 1
    # (secant to 1e-9 on |mu| - 1, so within 1e-6 of the circle)
    from bridge_sim.physics.model.modes import get_mode
    from bridge_sim.physics.model.msm import ModalMSM

    mode = get_mode(P.rho2, P.Lambda2, 'symmetric', 1)
    msm = ModalMSM(P, mode)
    br = continue_orbits(OrbitContinuation(P, N, mode, msm), 0.0, 1.1)
    assert all(not p.stable for p in br.points)
    kinds = [s.kind for s in br.special]
    assert kinds[:2] == ['hopf', 'fold'] and 'neimark-sacker' in kinds
    ns = next(s for s in br.special if s.kind == 'neimark-sacker')
    assert abs(abs(ns.multiplier) - 1) <= 1e-6 and abs(ns.multiplier.imag) > 0.1
    assert br.fold.u < ns.u < msm.uc
