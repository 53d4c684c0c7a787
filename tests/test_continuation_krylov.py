"""The matrix-free continuation (physics/continuation/krylov.py: Newton-Krylov on the
bordered shooting system, Floquet multipliers by Arnoldi) against the dense method
(the monodromy whole, all its eigenvalues) on the whole diagram at small N, where the
dense one is cheap. Issue 30 item 5: the branch, the fold and the Floquet flags agree.

Tolerances, and where they come from:
- the fold's wind: 1e-9 relative. Both localise it by the same secant on the tangent's
  u-component, to |t_u| < 1e-9; measured 4e-13 (N = 32) and 1.4e-12 (N = 128);
- the fold's amplitude: 1e-5 relative. At a fold u - u* is quadratic in the amplitude,
  so a fold located to a wind error delta fixes its amplitude only to about
  sqrt(delta): both methods' secants stop at |t_u| < 1e-9 (or after 5 iterations) at
  slightly different arclengths; measured 3.4e-6;
- an orbit at a fixed wind, corrected from the same start: 1e-9 relative amplitude
  (both Newton iterations stop at a scaled update of 1e-10);
- every Ritz value kept is an eigenvalue of the dense monodromy at the same orbit to
  1e-6 (kept where its Arnoldi residual is below 1e-8 |mu|; eigenvalue error is at most
  residual / separation, and the dense eigenvalues themselves carry ~1e-12);
- the stability flag of every point and the kinds of special points: exactly.
"""
import numpy as np
import pytest

from bridge_sim.io.bridge import load_params
from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
from bridge_sim.physics.continuation.krylov import MatrixFreeJacobian
from bridge_sim.physics.continuation.shooting import ShootingMap
from bridge_sim.physics.model.msm import critical_mode, next_critical_speed

pytestmark = pytest.mark.slow  # whole diagrams, both methods, two bridges

N = 32


def _diagram(p, crit, method):
    oc = OrbitContinuation(p, N, crit.mode, crit, dt_target=0.01, method=method)
    u_max = 1.01 * p.u_from_U(next_critical_speed(p))
    return oc, continue_orbits(oc, 0.0, u_max)


@pytest.fixture(scope='module', params=['case_study', 'stiff_deck'])
def both(request):
    p = load_params(f'bridge_sim/config/{request.param}.yaml')
    crit = critical_mode(p)
    return p, crit, _diagram(p, crit, 'dense'), _diagram(p, crit, 'krylov')


def test_krylov_never_forms_the_monodromy(both):
    _, _, (ocd, brd), (ock, brk) = both
    assert brd.status == brk.status == 'complete', (brd.message, brk.message)
    assert brk.meta['method'] == 'krylov' and brd.meta['method'] == 'dense'
    assert ock.tangent_evaluations == 0  # no dense tangent pass at all
    assert ock.tangent_products > 0 and ocd.tangent_products == 0
    assert isinstance(ock._last[1], MatrixFreeJacobian)


def test_same_hopf_and_fold(both):
    _, _, (_, brd), (_, brk) = both
    kinds_d = [s.kind for s in brd.special]
    kinds_k = [s.kind for s in brk.special]
    assert kinds_d == kinds_k
    assert brd.hopf['u'] == brk.hopf['u']  # the same linear analysis
    fd = [s for s in brd.special if s.kind == 'fold']
    fk = [s for s in brk.special if s.kind == 'fold']
    for a, b in zip(fd, fk):
        assert abs(b.u - a.u) <= 1e-9 * a.u
        assert abs(b.amplitude - a.amplitude) <= 1e-5 * a.amplitude


def test_floquet_flags_and_multipliers_agree_point_by_point(both):
    """At every orbit of the Krylov branch: the dense monodromy's eigenvalues there
    (one tangent pass, eigvals) give the same stability flag and the same number of
    unstable multipliers, and each Ritz value kept is one of them."""
    params, crit, _, (ock, brk) = both
    maps = {}  # steps per period -> ShootingMap (a refinement changes them on the way)
    m = 4 * ock.n
    for p in brk.points:
        sm = maps.setdefault(p.steps, ShootingMap(params, N, crit.mode, p.steps))
        _, Phi = sm.advance_tangent(p.X[:m], p.X[m], p.X[m + 1])
        dense = np.linalg.eigvals(Phi)
        ti = int(np.argmin(np.abs(dense - 1.0)))
        nontrivial = np.delete(dense, ti)
        assert int(np.sum(np.abs(nontrivial) > 1.0)) == p.n_unstable, p.u
        gap = np.min(np.abs(p.multipliers[:, None] - dense[None, :]), axis=1)
        assert np.all(gap <= 1e-6), (p.u, gap.max())
        assert p.trivial_error <= 1e-8


def test_orbit_at_a_fixed_wind_agrees(both):
    p, crit, (ocd, brd), (ock, brk) = both
    assert ocd.sm.steps == ock.sm.steps  # refined alike (or not at all)
    stable = [q for q in brd.points if q.stable and q.steps == ocd.sm.steps]
    start = stable[len(stable) // 2]
    u = start.u * 1.01
    a = ocd.orbit_at(u, start)
    b = ock.orbit_at(u, start)
    assert abs(b.amplitude - a.amplitude) <= 1e-9 * a.amplitude
    assert a.stable == b.stable


def test_method_is_checked():
    p = load_params('bridge_sim/config/case_study.yaml')
    crit = critical_mode(p)
    with pytest.raises(ValueError, match='method must be one of auto, dense, krylov'):
        OrbitContinuation(p, N, crit.mode, crit, method='sparse')
    assert OrbitContinuation(p, 128, crit.mode, crit).method == 'dense'
    assert OrbitContinuation(p, 160, crit.mode, crit).method == 'krylov'
