"""Modal amplitudes, the lock-in envelope and the dominant mode (issues 13.3, 13.4)."""
import math

import numpy as np
import pytest

from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.envelope import (
    LockInEnvelope,
    ModalProjector,
    dominant_mode,
    modal_amplitudes,
)
from bridge_sim.physics.model.modes import natural_modes
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()
CRIT = critical_mode(P)
MODES = natural_modes(P.rho2, P.Lambda2, 2)  # A1, S1, A2, S2


def test_projection_recovers_a_combination_of_modes():
    # a state built from the four modes is decomposed exactly (least squares on the
    # grid: round-off, tolerance 1e-12)
    N = 128
    a = np.array([0.01, -0.004, 0.002, 0.0007])
    x = sum(ai * m.on_grid(N) for ai, m in zip(a, MODES))
    pr = ModalProjector(MODES, N)
    q, qd = pr.coordinates(x, 0 * x)
    assert q == pytest.approx(a, abs=1e-12 * 0.01)
    assert modal_amplitudes(x, 0 * x, MODES, N) == pytest.approx(np.abs(a), abs=1e-14)
    # dominant = largest modal energy omega^2 a^2 int phi^2 (the integral here from the
    # grid, independently of the modes' Gauss-Legendre integrals)
    for amps in (np.abs(a), [0.01, 0.004, 0.002, 1e-5], [0, 0.004, 0, 0]):
        e = [m.omega**2 * ai**2 * (m.on_grid(N) @ m.on_grid(N)) / N
             for m, ai in zip(MODES, amps)]
        assert dominant_mode(amps, MODES) == int(np.argmax(e))
    assert dominant_mode([0, 0.004, 0, 0], MODES) == 1


def test_started_in_symmetric_1_the_projection_sees_it():
    # issue 13.3: started in S1, the critical-mode projection said 0.000
    sim = FDSimulation(P, 128, 0.01)
    s1 = MODES[1]
    assert s1.label == 'symmetric 1'
    sim.set_mode(s1, 0.007)
    amps = modal_amplitudes(sim.x, sim.v, MODES, 128)
    assert amps[1] == pytest.approx(0.007, rel=1e-12) and amps[0] < 1e-15
    assert dominant_mode(amps, MODES) == 1


def test_lock_in_is_exact_on_harmonics_and_steady_on_a_limit_cycle():
    w, dt = 8.77, 0.01
    li = LockInEnvelope(w, dt)
    t = np.arange(2000) * dt
    # first harmonic 0.01 with a 1 % third and a 1e-4 fifth harmonic, a 1e-4 frequency
    # mismatch (the FD cycle's): exact to 1e-8 relative (second order in the mismatch)
    q = (0.01 * np.cos(1.0001 * w * t + 0.3) + 1e-4 * np.cos(3 * 1.0001 * w * t)
         + 1e-6 * np.sin(5 * w * t))
    vals = [li.update(x) for x in q]
    assert li.ready and math.isnan(LockInEnvelope(w, dt).update(0.1))
    assert np.max(np.abs(np.array(vals[li.window:]) / 0.01 - 1)) < 1e-6
    # block updates give the same value as sample by sample
    li2 = LockInEnvelope(w, dt)
    assert li2.update(q) == pytest.approx(vals[-1], rel=1e-12)


def test_lock_in_ripple_on_the_fd_limit_cycle():
    # issue 13.4: at 38 m/s the instantaneous envelope ripples by 0.3-1 % peak to peak;
    # the lock-in estimate must be at least 100 times steadier (measured: 3000 times)
    u = P.u_from_U(38.0)
    dt = 0.01
    sim = FDSimulation(P, 64, dt)
    sim.set_mode(CRIT.mode, CRIT.a_plus(u))
    sim.set_wind(u)
    sim.advance(100000)
    pr = ModalProjector([CRIT.mode], 64)
    li = LockInEnvelope(CRIT.omega, dt)
    inst, lock = [], []
    for _ in range(6 * li.window):
        sim.advance(1)
        q, qd = pr.coordinates(sim.x, sim.v)
        inst.append(pr.amplitudes(sim.x, sim.v)[0])
        lock.append(li.update(q[0]))
    inst, lock = np.array(inst[li.window:]), np.array(lock[li.window:])
    assert np.ptp(inst) / inst.mean() > 3e-3
    assert np.ptp(lock) < 1e-2 * np.ptp(inst)


def test_lock_in_refuses_coarse_sampling():
    with pytest.raises(ValueError, match='too coarse'):
        LockInEnvelope(8.77, 0.3)


def test_modal_envelopes_follow_a_symmetric_1_cycle():
    # issue 13.3: started in S1 above its uc, the labelled amplitudes see S1 (and not
    # A1), S1 dominates, and its lock-in amplitude settles to the MSM's S1 cycle within
    # 0.5 % (the validate tolerance). N = 128: at N = 64 the S1-S2 coupling is stronger
    # (S2 at 2-3 % of S1, the S1 amplitude -0.3 ... -1.8 % off; measured)
    from bridge_sim.physics.model.envelope import ModalEnvelopes, labelled_modes
    from bridge_sim.physics.model.msm import ModalMSM

    modes = labelled_modes(P, 2)
    assert [m.label for m in modes] == ['antisymmetric 1', 'symmetric 1',
                                        'antisymmetric 2', 'symmetric 2']
    s1 = ModalMSM(P, modes[1])
    u = 1.055
    dt, stride = 0.005, 4
    sim = FDSimulation(P, 128, dt)
    sim.set_mode(s1.mode, s1.a_plus(u))
    sim.set_wind(u)
    sim.advance(40000)
    env = ModalEnvelopes(modes, 128, stride * dt)
    assert env.labels == ['A1', 'S1', 'A2', 'S2']
    for _ in range(200):
        sim.advance(stride)
        amps = env.update(sim.x, sim.v)
    # A1 is not excited by the symmetric start except through round-off, but its rest
    # state is unstable at this wind (uc(A1) = 0.70): it grows from ~1e-16 (5 % here)
    assert env.dominant == 1 and amps[0] < 0.2 * amps[1]
    assert amps[1] == pytest.approx(s1.a_plus(u), rel=5e-3)
