"""The time step's error model (``physics.fd.accuracy``, issue 30.2) against the FD map.

Reference: the exact periodic orbit of the M-step FD map (``continuation``'s shooting
Newton, converged to ~1e-10) at the step under test and at 4x, 8x and 16x as many steps
per period, Richardson-extrapolated twice (Romberg: the x^2 and then the x^4 term of
the model eliminated, whichever dominates; what is left is O(x^6) at 1/4 of the step,
below 1e-3 of the step's error); a
cycle that takes a stiff step cannot be solved by the shooting (StiffStep), so solving
it also checks that the step keeps the cycle on the explicit branch. N = 16: the time
step's error is a property of the galloping mode's cycle, not of the grid (the same to
1 % at N = 32 and 64 on the case study).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.analysis.validation import wind_range
from bridge_sim.io.bridge import load_params
from bridge_sim.physics.continuation.arclength import OrbitContinuation
from bridge_sim.physics.continuation.shooting import harmonic_start
from bridge_sim.physics.fd import accuracy
from bridge_sim.physics.model.msm import critical_mode

ROOT = Path(__file__).resolve().parent.parent
BRIDGES = [ROOT / 'bridge_sim' / 'config' / f'{n}.yaml' for n in (
    'case_study', 'long_span', 'stiff_deck', 'symmetric_critical', 'supercritical')] + [
    ROOT / 'tests' / 'data' / f'{n}.yaml' for n in (
        'light_footbridge', 'light_deck', 'short_stiff_span')]
N = 16


def orbit_amplitude(p, crit, u, steps):
    """First-harmonic amplitude of the FD map's periodic orbit at wind u, M = steps."""
    T = 2 * math.pi / crit.omega
    oc = OrbitContinuation(p, N, crit.mode, crit, dt_target=T / steps)
    h = oc.hopf
    dt = 2 * math.pi / h.omega / oc.sm.steps
    X = np.concatenate([harmonic_start(oc.sm, h.shape, h.omega, crit.a_plus(u), dt),
                        [dt, u]])
    row = np.zeros(X.size)
    row[-1] = 1.0
    X, A, Phi, it = oc.correct(X, row, u)
    pt = oc.make_point(X, A, Phi, it, oc._q_row)
    return pt.amplitude, pt.dt, pt.steps


def winds(p, crit):
    lo, hi = wind_range(p, crit)
    return (lo, 0.5 * (lo + hi), hi)


@pytest.mark.parametrize('path', BRIDGES, ids=lambda f: f.stem)
def test_default_step_meets_its_bound(path):
    p = load_params(path)
    crit = critical_mode(p)
    dt = accuracy.recommended_time_step(p)
    e = accuracy.step_error(p, dt)
    assert not e.stiff and e.bound <= accuracy.DEFAULT_BOUND * (1 + 1e-12)
    assert crit.omega * dt <= accuracy.OMEGA_DT_RECOMMENDED
    for u in winds(p, crit):
        a, dt_orbit, m = orbit_amplitude(p, crit, u, round(2 * math.pi / crit.omega / dt))
        a4, a8, a16 = (orbit_amplitude(p, crit, u, k * m)[0] for k in (4, 8, 16))
        r1, r2 = (4 * a8 - a4) / 3, (4 * a16 - a8) / 3
        a0 = (16 * r2 - r1) / 15
        err = a / a0 - 1
        assert abs(err) <= accuracy.step_accuracy(p, dt_orbit), (path.stem, u, err)


@pytest.mark.parametrize('name', ['case_study', 'short_stiff_span'])
def test_fourth_order_where_the_damping_is_weak(name):
    # J_c dt small: the -c4 x^4 term dominates; successive differences of the orbits at
    # omega dt = 0.18, 0.09, 0.045 halve and halve again: order 4 (3.5 ... 4.7, the
    # measured 3.9-4.5 with the x^6 term's share at the coarsest step)
    path = next(b for b in BRIDGES if b.stem == name)
    p = load_params(path)
    crit = critical_mode(p)
    for u in winds(p, crit):
        m = 35
        a1, a2, a3 = (orbit_amplitude(p, crit, u, k * m)[0] for k in (1, 2, 4))
        order = math.log2((a1 - a2) / (a2 - a3))
        assert 3.5 <= order <= 4.7, (u, order)
        assert a1 < a2 < a3  # the amplitude too small, as the model says


def test_old_step_was_second_order_on_the_light_deck():
    # the issue: with omega dt = 0.088 alone the light deck's cycle takes steps on the
    # stiff branch at validate's highest wind ((dt/2) J_c = 0.145 by the model), and its
    # amplitude comes out too large (measured +2.3e-4 at N = 64 by settled runs); the
    # model flags it, its bound covers it, and the rule's step is 3x finer
    path = next(b for b in BRIDGES if b.stem == 'light_deck')
    p = load_params(path)
    crit = critical_mode(p)
    old = accuracy._nice_floor(accuracy.OMEGA_DT_RECOMMENDED / crit.omega)
    e = accuracy.step_error(p, old)
    assert e.stiff and e.order == 2
    assert 'stiff branch' in accuracy.check_time_step(p, old)
    assert accuracy.recommended_time_step(p) <= old / 2.5
    from bridge_sim.physics.continuation.arclength import StiffStep

    u = winds(p, crit)[2]
    with pytest.raises(StiffStep):  # the FD cycle at that step does take stiff steps
        orbit_amplitude(p, crit, u, round(2 * math.pi / crit.omega / old))


def test_the_light_decks_cycle_jacobian_is_the_fds():
    # J_c from the MSM cycle (a+ omega max|phi|) against the FD orbit's own velocities at
    # validate's highest wind: within 5 % (the FD cycle's amplitude is 0.5 % above the
    # MSM's, and its harmonics add to the peak velocity)
    path = next(b for b in BRIDGES if b.stem == 'light_deck')
    p = load_params(path)
    crit = critical_mode(p)
    u = winds(p, crit)[2]
    T = 2 * math.pi / crit.omega
    oc = OrbitContinuation(p, 64, crit.mode, crit, dt_target=T / 201)
    h = oc.hopf
    dt = T / oc.sm.steps
    X = np.concatenate([harmonic_start(oc.sm, h.shape, h.omega, crit.a_plus(u), dt),
                        [dt, u]])
    row = np.zeros(X.size)
    row[-1] = 1.0
    X, *_ = oc.correct(X, row, u)
    n = oc.n
    z = X[:4 * n]
    from bridge_sim.physics.fd.simulation import FDSimulation

    sim = FDSimulation(p, 64, float(X[4 * n]))
    sim.set_wind(u)
    sim.x[:], sim.v[:] = z[:n], z[n:2 * n]
    sim._dprev[:], sim._dprev2[:] = z[2 * n:3 * n], z[3 * n:]
    c3, c5 = p.b3 / u, p.b5 / u**3
    jmax = 0.0
    for _ in range(oc.sm.steps):
        sim.advance(1)
        jmax = max(jmax, float(np.max(np.abs(3 * c3 * sim.v**2 + 5 * c5 * sim.v**4))))
    model = accuracy.cycle_jacobian(p)
    assert abs(model / jmax - 1) <= 0.05, (model, jmax)
