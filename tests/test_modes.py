"""Natural modes: closed forms and the characteristic equation against an independent
sine-series Galerkin eigen-solve of the same integro-differential operator."""
import math

import numpy as np
import pytest

from bridge_sim.physics.model.modes import (
    ModeError,
    antisymmetric_mode,
    characteristic,
    galerkin_frequencies,
    get_mode,
    natural_modes,
    symmetric_modes,
)
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()


def test_table1_frequencies_with_papers_groups():
    # With the paper's printed rho2, Lambda2 the closed forms give Table 1 exactly
    # (printed to 2 decimals: tolerance 0.005).
    assert antisymmetric_mode(0.023997, 1).omega == pytest.approx(8.77, abs=0.005)
    assert symmetric_modes(0.023997, 1161.79, 1)[0].omega == pytest.approx(15.61, abs=0.005)


def test_frequencies_against_galerkin():
    om_a, om_s = galerkin_frequencies(P.rho2, P.Lambda2, n_terms=800)
    for n in range(1, 5):
        assert antisymmetric_mode(P.rho2, n).omega == pytest.approx(om_a[n - 1], rel=1e-12)
    sym = symmetric_modes(P.rho2, P.Lambda2, 6)
    # The rank-one cable term makes the Galerkin series converge like k^-3 on the
    # symmetric modes; with 800 terms it is good to ~1e-7 relative.
    for m, w in zip(sym, om_s[:6]):
        assert m.omega == pytest.approx(w, rel=1e-6)
        assert abs(characteristic(P.rho2, P.Lambda2, m.omega)) < 1e-6 * abs(
            characteristic(P.rho2, P.Lambda2, m.omega * 1.01))


def test_symmetric_shape_against_galerkin_eigenvector():
    n_terms = 400
    k = np.arange(1, n_terms + 1, 2)  # odd sines: symmetric about midspan
    kp = k * np.pi
    integ = 2.0 / kp
    K = np.diag(0.5 * (P.rho2 * kp**4 + kp**2)) + P.Lambda2 * np.outer(integ, integ)
    w2, vec = np.linalg.eigh(K / 0.5)
    s = np.linspace(-0.5, 0.5, 201)
    basis = np.sin(np.outer(s + 0.5, kp))
    mode = symmetric_modes(P.rho2, P.Lambda2, 1)[0]
    g = basis @ vec[:, 0]
    g /= g[100]  # phi(0) = 1 as in the paper
    assert mode.shape(0.0) == pytest.approx(1.0, abs=1e-14)
    assert np.max(np.abs(mode.shape(s) - g)) < 1e-5
    # boundary conditions phi = phi'' = 0 at the towers
    assert abs(mode.shape(0.5)) < 1e-12 and abs(mode.shape(0.5, 2)) <= 1e-9 * abs(mode.shape(0, 2))


def test_eigen_equation_residual_and_integrals():
    m = symmetric_modes(P.rho2, P.Lambda2, 1)[0]
    s = np.linspace(-0.45, 0.45, 50)
    lhs = P.rho2 * m.shape(s, 4) - m.shape(s, 2) - m.omega**2 * m.shape(s)
    rhs = -P.Lambda2 * m.integrals['phi']
    assert np.max(np.abs(lhs - rhs)) < 1e-8 * np.max(np.abs(P.rho2 * m.shape(s, 4)))
    a = antisymmetric_mode(P.rho2, 1).integrals
    assert a['phi2'] == pytest.approx(0.5, rel=1e-12)
    assert a['phi4'] == pytest.approx(3 / 8, rel=1e-12)
    assert a['phi6'] == pytest.approx(5 / 16, rel=1e-12)
    assert a['phi_d4'] == pytest.approx((2 * math.pi) ** 4 / 2, rel=1e-12)


def test_sorted_modes_and_errors():
    ms = natural_modes(P.rho2, P.Lambda2, 3)
    assert [m.label for m in ms[:3]] == ['antisymmetric 1', 'symmetric 1', 'antisymmetric 2']
    assert all(a.omega < b.omega for a, b in zip(ms, ms[1:]))
    assert get_mode(P.rho2, P.Lambda2, 's', 2).n == 2
    with pytest.raises(ModeError, match='kind must be'):
        get_mode(P.rho2, P.Lambda2, 'torsional')
    with pytest.raises(ModeError, match='>= 1'):
        antisymmetric_mode(P.rho2, 0)


@pytest.mark.parametrize('rho2', [1e-4, 1e-5, 1e-6, 1e-7, np.float64(1e-7)])
@pytest.mark.parametrize('Lambda2', [10.0, 1161.79])
def test_cable_dominated_spans_against_galerkin(rho2, Lambda2):
    # Issue 13.1: for rho2 below ~1e-4, r = sqrt(1 + 4 rho2 omega^2) rounded to 1 at the
    # scan start and that artificial zero was taken as a root (ZeroDivisionError, or with
    # numpy inputs a NaN shape and every symmetric index shifted by one). With rho2 this
    # small the sine series converges fast (the string limit): 1500 terms give ~1e-9, so
    # rel=1e-7 leaves a margin of 100.
    om_a, om_s = galerkin_frequencies(rho2, Lambda2, n_terms=1500)
    sym = symmetric_modes(rho2, Lambda2, 4)
    assert [m.n for m in sym] == [1, 2, 3, 4]
    for m, w in zip(sym, om_s[:4]):
        assert m.omega == pytest.approx(w, rel=1e-7)
        assert all(math.isfinite(c) for c in m.coef)
        s = np.linspace(-0.5, 0.5, 101)
        assert np.all(np.isfinite(m.shape(s))) and m.shape(0.0) == pytest.approx(1.0, abs=1e-12)
        assert abs(m.shape(0.5)) < 1e-9
        assert m.integrals['phi2'] > 0
    # and the mode order, by the same independent solve
    ms = natural_modes(rho2, Lambda2, 4)
    both = np.sort(np.concatenate([om_a[:4], om_s[:4]]))
    assert [m.omega for m in ms] == pytest.approx(both, rel=1e-7)


def test_characteristic_keeps_precision_near_zero():
    # r - 1 = 4 rho2 omega^2 / (1 + r): beta1 -> omega (string limit) instead of 0
    from bridge_sim.physics.model.modes import _betas

    b1, _ = _betas(1e-9, 1e-6)
    assert b1 == pytest.approx(1e-6, rel=1e-9)


def test_one_mode_name_grammar_for_the_node_the_sweep_and_continue():
    """Issue 28.3: initial_mode (and sweep --mode) and continue --mode read mode names by
    one grammar: every spelling either names the same mode for both or is refused by
    both (they accepted different spellings: 'anti 1' only by the node, 'symmetric-2'
    only by continue)."""
    from bridge_sim.cli.continuation.plan import ContinueError
    from bridge_sim.cli.continuation.plan import parse_mode as continue_mode
    from bridge_sim.errors import BridgeSimError
    from bridge_sim.physics.model.modes import parse_mode_name
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.sim.runtime import parse_mode as node_mode

    crit = critical_mode(P)
    s2 = get_mode(P.rho2, P.Lambda2, 'symmetric', 2)
    for text in ('symmetric 2', 'S2', 's2', 'sym 2', 'symmetric-2', 'SYMMETRIC_2',
                 ' s 2 ', 'sym-2', 'symmetric2'):
        assert parse_mode_name(text) == ('symmetric', 2), text
        assert node_mode(P, text, crit).label == s2.label, text
        assert continue_mode(P, text).label == s2.label, text
    for text in ('critical', '', ' Critical '):
        assert node_mode(P, text, crit) is crit.mode and continue_mode(P, text) is None
    for text in ('torsional 1', 'X9', 's', '2', 'a 1 b', 'symmetric 2.5', 's+1'):
        with pytest.raises(BridgeSimError):
            node_mode(P, text, crit)
        with pytest.raises(ContinueError):
            continue_mode(P, text)
    with pytest.raises(BridgeSimError, match='mode index must be'):
        node_mode(P, 's' + '9' * 5000, crit)  # no int() of 5000 digits
