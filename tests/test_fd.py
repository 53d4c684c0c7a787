"""Finite-difference model (Sec. 5) against closed forms, a tight solve_ivp run and
the MSM prediction (Fig. 5)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bridge_sim.physics.fd.simulation import (
    HAVE_NUMBA,
    FDSimulation,
    IntegrationError,
    aero_coefficients,
    build_system,
)
from bridge_sim.physics.model.modes import natural_modes
from bridge_sim.physics.model.msm import ModalMSM, critical_mode
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()
CRIT = critical_mode(P)
MODE = CRIT.mode


def test_fd_frequencies_converge_at_second_order():
    exact = [m.omega for m in natural_modes(P.rho2, P.Lambda2, 2)[:4]]
    errs = []
    for N in (16, 32, 64, 128):
        K = build_system(P, N).dense('K')
        w = np.sqrt(np.sort(np.linalg.eigvalsh(K))[:4])
        errs.append(np.abs(w - exact) / exact)
    errs = np.array(errs)
    order = np.log2(errs[:-1] / errs[1:])
    # second order in Delta: observed orders within 0.1 of 2 once N >= 32
    assert np.all(np.abs(order[1:] - 2.0) < 0.1), order
    assert errs[-1].max() < 2e-3


def _fd_rhs(sys, u):
    K, C = sys.dense('K'), sys.dense('Cs')
    c_lin, c3, c5 = aero_coefficients(sys, u)
    n = sys.n
    C = C + c_lin * np.eye(n)

    def rhs(t, y):
        x, v = y[:n], y[n:]
        return np.concatenate([v, -(C @ v + K @ x + c3 * v**3 + c5 * v**5)])

    def jac(t, y):
        v = y[n:]
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -K
        J[n:, n:] = -(C + np.diag(3 * c3 * v**2 + 5 * c5 * v**4))
        return J

    return rhs, jac


@pytest.mark.slow
def test_time_integration_second_order_against_solve_ivp():
    N, u, T = 16, 0.85, 2.0
    sim0 = FDSimulation(P, N, 0.01, backend='numpy')
    sim0.set_mode(MODE, 0.012)
    rhs, jac = _fd_rhs(sim0.sys, u)
    y0 = np.concatenate([sim0.x, sim0.v])
    ref = solve_ivp(rhs, (0, T), y0, method='Radau', jac=jac, rtol=1e-12, atol=1e-15)
    x_ref = ref.y[:sim0.sys.n, -1]
    errs = []
    dts = (0.02, 0.01, 0.005, 0.0025)
    for dt in dts:
        sim = FDSimulation(P, N, dt, backend='numpy')
        sim.set_mode(MODE, 0.012)
        sim.set_wind(u)
        sim.advance_time(T)
        errs.append(np.max(np.abs(sim.x - x_ref)) / np.max(np.abs(y0)))
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # second order once the stiffest FD modes are resolved (dt * omega_max < 1 at N = 16
    # needs dt < 0.006): observed orders within 0.1 of 2 there
    assert np.all(np.abs(order[1:] - 2.0) < 0.1), (errs, order)
    assert errs[-1] < 2e-3, errs


@pytest.mark.skipif(not HAVE_NUMBA, reason='numba not installed')
def test_fast_kernel_matches_reference():
    sims = {}
    for backend in ('numpy', 'python', 'numba'):  # python: the kernel uncompiled
        s = FDSimulation(P, 32, 0.01, backend=backend)
        s.set_mode(MODE, 0.012)
        s.set_wind(0.8)
        s.advance(150)
        s.set_wind(0.0)  # wind may change between steps, including to none
        s.advance(50)
        sims[backend] = s
    ref = sims['numpy']
    for b in ('python', 'numba'):
        # same algorithm, different summation order: agreement to round-off
        np.testing.assert_allclose(sims[b].x, ref.x, rtol=0, atol=1e-10 * np.abs(ref.x).max())
        np.testing.assert_allclose(sims[b].v, ref.v, rtol=0, atol=1e-10 * np.abs(ref.v).max())


def test_undamped_unloaded_energy_is_conserved():
    p = P.replace(eta_b=0.0, eta_c=0.0, ce_b=0.0, ce_c=0.0, A1=0.0, A3=0.0, A5=0.0)
    modes = natural_modes(p.rho2, p.Lambda2, 2)
    sim = FDSimulation(p, 64, 0.01)
    x0 = 0.01 * modes[0].on_grid(64) + 0.004 * modes[1].on_grid(64) + 0.001 * modes[3].on_grid(64)
    sim.set_state(x0)
    e0 = sim.energy()
    drift = []
    for _ in range(20):
        sim.advance(500)
        drift.append(abs(sim.energy() / e0 - 1))
    # the trapezoidal rule conserves the quadratic energy of a linear system exactly:
    # what is left is round-off (1e-16 per step over 1e4 steps)
    assert max(drift) < 1e-11, max(drift)


def test_no_wind_decays_at_the_modal_damping_rate():
    sim = FDSimulation(P, 128, 0.01)
    sim.set_mode(MODE, 0.01)
    sim.set_wind(0.0)
    a = []
    for _ in range(5):
        sim.advance_time(20.0)
        a.append(sim.modal_amplitude(MODE))
    rate = np.polyfit(np.arange(1, 6) * 20.0, np.log(a), 1)[0]
    # MSM: da/dt = d0 a at u = 0; the FD (N = 128) damping differs by O(Delta^2)
    assert rate == pytest.approx(CRIT.d0, rel=0.01)
    assert np.all(np.isfinite(sim.x))


def _settled_amplitude(u, a0, N=128, t_end=1500.0):
    sim = FDSimulation(P, N, 0.01)
    sim.set_mode(MODE, a0)
    sim.set_wind(u)
    sim.advance_time(t_end - 2 * math.tau / MODE.omega)
    env = []
    for _ in range(int(2 * math.tau / MODE.omega / 0.01)):
        sim.advance(1)
        env.append(sim.modal_amplitude(MODE))
    return float(np.mean(env)), sim


@pytest.mark.parametrize('u', [0.6, 0.7, 0.8, 0.9])
def test_fd_settles_on_msm_branch(u):
    a_plus = CRIT.a_plus(u)
    a_fd, sim = _settled_amplitude(u, 1.1 * a_plus)
    # Fig. 5d: FD (N = 128) on the MSM upper branch; issue target 0.5 %, measured +0.02 %
    assert a_fd == pytest.approx(a_plus, rel=5e-3), (u, a_fd, a_plus)


def test_decays_below_u_star_and_bistability():
    u_low = 0.9 * CRIT.u_star
    a_fd, _ = _settled_amplitude(u_low, 0.012, t_end=600.0)
    assert a_fd < 1e-4  # from a large start, the deck comes to rest
    u = 0.62
    am = CRIT.branches(u)[1][0]
    small, _ = _settled_amplitude(u, 0.7 * am, t_end=800.0)
    large, _ = _settled_amplitude(u, 1.3 * am, t_end=1500.0)
    assert small < 0.2 * am  # below the unstable cycle: back to rest
    assert large == pytest.approx(CRIT.a_plus(u), rel=5e-3)  # above: on to a+


def test_modal_amplitude_of_a_mode_state():
    sim = FDSimulation(P, 128, 0.01)
    sim.set_mode(MODE, 0.0123)
    assert sim.modal_amplitude(MODE) == pytest.approx(0.0123, rel=1e-12)
    other = ModalMSM(P, natural_modes(P.rho2, P.Lambda2, 1)[1]).mode  # symmetric 1
    assert sim.modal_amplitude(other) < 1e-14


def test_divergence_is_reported_and_state_kept():
    sim = FDSimulation(P, 128, 1.0)  # a time step 100x the default
    sim.set_mode(MODE, 0.05)
    sim.set_wind(0.9)
    before = sim.x.copy()
    with pytest.raises(IntegrationError, match='time step is probably too large'):
        sim.advance(1000)
    assert np.all(np.isfinite(sim.x)) and np.array_equal(sim.x, before)
    with pytest.raises(IntegrationError, match='reset the state'):
        sim.advance(1)
    sim.set_mode(MODE, 0.01)  # a reset makes it usable again
    sim.advance(1)


def test_bad_inputs():
    sim = FDSimulation(P, 16, 0.01)
    with pytest.raises(ValueError, match='shape'):
        sim.set_state(np.zeros(3))
    with pytest.raises(ValueError, match='non-finite'):
        sim.set_state(np.full(15, np.nan))
    with pytest.raises(ValueError, match='towers'):
        sim.set_state(np.ones(17))
    with pytest.raises(ValueError, match='wind'):
        sim.set_wind(float('nan'))
    with pytest.raises(ValueError, match='wind'):
        sim.set_wind(-1.0)
    with pytest.raises(ValueError, match='time step'):
        FDSimulation(P, 16, 0.0)
    with pytest.raises(ValueError, match='n_intervals'):
        FDSimulation(P, 2, 0.01)


@pytest.mark.slow
@pytest.mark.parametrize('bridge', ['case_study', 'stiff_deck'])
def test_single_run_and_shooting_residual_are_one_step(bridge):
    """Issue 28.4: the single run and the shooting map iterate the same kernel
    (scheme.advance), so from the same state (x, v, d1, d2) on the galloping branch they
    give the same bits after M steps, and so does a batch member (the batch computes
    the step with the scheme's node functions, in SIMD lanes)."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.continuation.shooting import ShootingMap
    from bridge_sim.physics.fd.batch import FDBatch

    p = load_params(f'bridge_sim/config/{bridge}.yaml')
    crit = critical_mode(p)
    N, M, dt = 32, 101, 0.01
    u = 1.2 * crit.uc
    sim = FDSimulation(p, N, dt)
    sim.set_wind(u)
    sim.set_mode(crit.mode, 0.3 * crit.a_plus(u))
    sim.advance(40)  # increments of a running state, not zeros
    z0 = np.concatenate([sim.x, sim.v, sim._dprev, sim._dprev2])
    sim.advance(M)
    zs = np.concatenate([sim.x, sim.v, sim._dprev, sim._dprev2])
    zm = ShootingMap(p, N, crit.mode, M).advance(z0, dt, u)
    assert np.array_equal(zs, zm)  # bit for bit: one kernel, no tolerance
    n = N - 1
    b = FDBatch(p, [u], N, dt)
    b.set_state(z0[:n, None], z0[n:2 * n, None])
    b.advance(M + 40)  # the batch starts from zero increments, as set_state does
    sim2 = FDSimulation(p, N, dt)
    sim2.set_wind(u)
    sim2.set_state(z0[:n], z0[n:2 * n])
    sim2.advance(M + 40)
    assert np.array_equal(b.x[:, 0], sim2.x) and np.array_equal(b.v[:, 0], sim2.v)


@pytest.mark.skipif(not HAVE_NUMBA, reason='numba not installed')
def test_the_bound_kernel_and_kept_factors_give_the_same_bits():
    """The single run refactors the step matrix only when the wind changes and calls the
    kernel's machine code without numba's per-call type resolution (issue 29.1: a 200 Hz
    node pays both every tick). Against a run that refactors and dispatches at every
    advance, as before: bit for bit, through one-step advances, wind changes (to calm and
    back), stiff low-wind steps (the matrix refactored in the kernel's own work arrays),
    turbulent input (the dispatcher's path) and a reset after divergence."""
    from bridge_sim.physics.fd.scheme import JACOBIAN_SPLIT, advance

    def plan(sim, old):
        rng = np.random.default_rng(7)
        sim.set_mode(MODE, 0.04)
        for k, (u, steps) in enumerate([(0.9, 1), (0.9, 1), (0.9, 7), (0.0, 3), (0.9, 1),
                                        (0.02, 40), (0.02, 1), (0.8, 25)]):
            sim.set_wind(u)
            if old:  # the old path: refactor and dispatch every time
                sim._co_key = sim._kernel = None
            if k == 5:  # low wind and a large state: stiff steps
                c_lin, c3, c5 = aero_coefficients(sim.sys, u)
                J = 3 * c3 * sim.v**2 + 5 * c5 * sim.v**4
                assert 0.5 * sim.dt * np.max(np.abs(J)) > JACOBIAN_SPLIT
            sim.advance(steps)
            load = rng.normal(scale=1e-4, size=(4, sim.sys.n))
            sim.advance(3, load=load, damp=np.zeros_like(load))
        with pytest.raises(IntegrationError):
            sim.advance(5, load=np.full((6, sim.sys.n), np.inf))
        sim.set_mode(MODE, 0.01)
        sim.set_wind(0.9)
        if old:
            sim._co_key = sim._kernel = None
        sim.advance(2)
        return sim

    new = plan(FDSimulation(P, 64, 0.05), old=False)
    ref = plan(FDSimulation(P, 64, 0.05), old=True)
    assert new._kernel is not None and new._kernel[2] is not advance  # the bound code ran
    for a, b in ((new.x, ref.x), (new.v, ref.v), (new._dprev, ref._dprev)):
        assert np.array_equal(a, b)
    assert new.steps == ref.steps and new.t == ref.t
