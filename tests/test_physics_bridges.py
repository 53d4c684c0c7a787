"""The four test bridges of bridge_sim/config (issue 13): kinds of bifurcation, the time
step that follows the bridge, and its stated error bound."""
import math
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.io.bridge import load_params
from bridge_sim.physics.fd import accuracy
from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.envelope import LockInEnvelope
from bridge_sim.physics.model.msm import ModalMSM, analyse_modes, critical_mode
from bridge_sim.physics.model.params import BridgeParams

CONFIG = Path(__file__).parent.parent / 'bridge_sim' / 'config'
BRIDGES = ['long_span', 'stiff_deck', 'symmetric_critical', 'supercritical']


def bridge(name):
    return load_params(CONFIG / f'{name}.yaml')


def test_the_bridges_are_what_their_files_say():
    long_span = bridge('long_span')
    assert long_span.rho2 < 1e-5  # below the old solver's 1e-4 cliff
    stiff = critical_mode(bridge('stiff_deck'))
    assert stiff.omega > 30
    assert critical_mode(bridge('symmetric_critical')).mode.label == 'symmetric 1'
    sup = critical_mode(bridge('supercritical'))
    assert sup.kind == 'supercritical' and math.isnan(sup.u_star) and math.isnan(sup.fold_u)


def test_kinds_and_their_cycles():
    base = BridgeParams()
    case = critical_mode(base)
    assert case.kind == 'subcritical' and case.u_star < case.uc and math.isnan(case.fold_u)
    fold = critical_mode(base.replace(A3=200.0, A5=-2e4))
    assert fold.kind == 'supercritical with fold'
    uf = fold.fold_u
    assert uf > fold.uc
    # at the fold the stable and the unstable cycle meet (Delta = 0): just below it two
    # cycles, just above none; the regime says so
    below, above = fold.cycles(uf * (1 - 1e-6)), fold.cycles(uf * (1 + 1e-6))
    assert len(below) == 2 and [c.stable for c in below] == [False, True] and above == []
    assert below[0].amplitude == pytest.approx(below[1].amplitude, rel=1e-2)
    assert fold.regime(0.5 * (fold.uc + uf)) == 'galloping'
    assert fold.regime(1.01 * uf) == 'unbounded growth'
    # finite basin below uc: rest is stable only inside the unstable cycle
    u = 0.9 * fold.uc
    b = fold.basin(u)
    assert math.isfinite(b) and fold.rate(0.99 * b, u) < 0 < fold.rate(1.01 * b, u)
    unb = critical_mode(base.replace(A5=-44744.21))
    assert unb.kind == 'unbounded' and unb.regime(1.2 * unb.uc) == 'unbounded growth'
    assert math.isnan(unb.u_star)


@pytest.mark.parametrize('name', BRIDGES)
def test_recommended_step_meets_its_bound(name):
    # the recommended dt keeps omega dt <= 0.088 and the bound <= 1e-4 (physics/fd/accuracy;
    # tests/test_fd_accuracy.py checks it against exact FD orbits); the error at 4x that
    # step (omega dt ~ 0.35, where -x^4 dominates) is measured against a step 4x smaller
    # and must lie within the bound, and be negative
    p = bridge(name)
    crit = critical_mode(p)
    dt = accuracy.recommended_time_step(p)
    assert crit.omega * dt <= accuracy.OMEGA_DT_RECOMMENDED
    assert accuracy.step_accuracy(p, dt) <= accuracy.DEFAULT_BOUND
    u = crit.uc * 1.05 if not crit.subcritical else crit.uc + 0.2 * (crit.uc - crit.u_star)

    def settled(step):
        sim = FDSimulation(p, 32, step)
        ap = crit.steady_amplitude(u)
        sim.set_mode(crit.mode, ap)
        sim.set_wind(u)
        sim.advance_time(12.0 / abs(float(crit.rate_slope(ap, u))))
        phi = crit.mode.on_grid(32)[1:-1]
        li = LockInEnvelope(crit.omega, step)
        vals = []
        for _ in range(3 * li.window):
            sim.advance(1)
            vals.append(li.update(sim.x @ phi / (phi @ phi)))
        return np.mean(vals[li.window:])

    coarse = 4 * dt
    err = settled(coarse) / settled(dt) - 1
    assert -accuracy.step_accuracy(p, coarse) <= err < 0


def test_time_step_checks():
    p = BridgeParams()
    assert accuracy.check_time_step(p, 0.01) is None
    assert 'coarse' in accuracy.check_time_step(p, 0.04)
    with pytest.raises(ValueError, match='too large for this bridge'):
        accuracy.check_time_step(p, 0.1)
    # issue 12.10: 1 s diverges at 30 m/s today; in seconds it is refused
    with pytest.raises(ValueError, match=r'1 s is too large'):
        accuracy.check_time_step(p, 1.0, unit=' s')
    # the node's u_max brings in the highest galloping mode (S2 at 80 m/s)
    hi = accuracy.reference_omega(p, p.u_from_U(80.0))
    assert hi == pytest.approx(max(a.omega for a in analyse_modes(p, 4) if a.uc <= 1.64))
    assert accuracy.max_time_step_s(p, 80.0) < accuracy.max_time_step_s(p)


def test_paper_groups_reproduce_table1():
    from bridge_sim.io.bridge import paper_groups
    from bridge_sim.physics.model.modes import antisymmetric_mode, symmetric_modes

    p = paper_groups()
    # omega~ printed to 2 decimals: 8.77, 15.61 (tolerance half a unit of the last digit)
    assert antisymmetric_mode(p.rho2, 1).omega == pytest.approx(8.77, abs=0.005)
    assert symmetric_modes(p.rho2, p.Lambda2, 1)[0].omega == pytest.approx(15.61, abs=0.005)
    # uc 0.70 / 1.05 and Uc 34.13 / 51.3 m/s follow from ce = 0.2263 (the inputs' value),
    # to the printed digits (+-0.5 of the last one, +-0.01 m/s on 34.13); the printed
    # ce = 0.223 gives 0.69 and 33.72 m/s: the paper's inconsistency
    q = p.replace(ce_nd=0.2263)
    a1 = ModalMSM(q, antisymmetric_mode(q.rho2, 1))
    s1 = ModalMSM(q, symmetric_modes(q.rho2, q.Lambda2, 1)[0])
    assert a1.uc == pytest.approx(0.70, abs=0.005) and s1.uc == pytest.approx(1.05, abs=0.005)
    assert a1.Uc == pytest.approx(34.13, abs=0.01) and s1.Uc == pytest.approx(51.3, abs=0.05)
    assert round(critical_mode(p).uc, 2) == 0.69


def test_summary_for_diagnostics():
    base = BridgeParams()
    case = critical_mode(base)
    s = case.summary(0.6)  # bistable
    assert s['kind'] == 'subcritical' and s['regime'] == 'bistable'
    assert s['U_star [m/s]'] == pytest.approx(case.U_star) and math.isnan(s['U_fold [m/s]'])
    # in the bistable range rest's basin ends at the unstable cycle a-
    assert s['basin_m'] == pytest.approx(case.branches(0.6)[1][0] * base.span, rel=1e-12)
    fold = critical_mode(base.replace(A3=200.0, A5=-2e4))
    s = fold.summary(0.9 * fold.uc)
    assert s['regime'] == 'stable' and math.isfinite(s['basin_m']) and s['basin_m'] > 0
    assert math.isnan(s['U_star [m/s]']) and s['U_fold [m/s]'] > s['Uc [m/s]']


def test_initial_mode_enters_the_step_limit():
    # a 3 m start in S2 diverged at dt = 0.15 s at every wind (omega_S2 dt = 1.2): with
    # the initial mode passed, 0.15 s is refused and the limit is below 0.1 s, which ran
    from bridge_sim.physics.model.modes import symmetric_modes

    p = BridgeParams()
    s2 = symmetric_modes(p.rho2, p.Lambda2, 2)[1]
    assert accuracy.max_time_step_s(p, modes=(s2,)) < 0.1 < accuracy.max_time_step_s(p)
    with pytest.raises(ValueError, match='too large'):
        accuracy.check_time_step(p, 0.15, unit=' s', modes=(s2,))
