"""``continue`` picks its time step from the orbit: where the orbit's steps reach the
scheme's stiffness bound ((dt/2) max|f'(v)| > 0.1) the steps per period are refined
instead of stopping; where refining is not allowed to go on, the message names the cause
and the option that fixes it.

Bridge: the case study with 11 times its deck Kelvin-Voigt damping (issue 24), where the
a+ branch reaches the bound at about 1.7 Uc with validate's dt. Reference for a refined
orbit: the same orbit solved afresh on a map built with the refined step count.
"""
from __future__ import annotations

from bridge_sim.physics.continuation import arclength
from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
from bridge_sim.physics.continuation.shooting import ShootingMap
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams().replace(eta_b=11 * 0.0044)
CRIT = critical_mode(P)
N = 16


def _branch(u_max=4.2):
    oc = OrbitContinuation(P, N, CRIT.mode, CRIT, dt_target=0.01)
    return oc, continue_orbits(oc, 0.0, u_max)


def test_the_branch_is_refined_past_the_stiffness_bound_and_completes():
    oc, br = _branch()
    assert br.status == 'complete', br.message
    ref = br.meta['refinements']
    assert ref and ref[0]['steps_from'] == br.meta['steps_per_period']
    assert all(r['steps_to'] > r['steps_from'] for r in ref)
    assert br.meta['steps_per_period_end'] == ref[-1]['steps_to'] == oc.sm.steps
    steps = [p.steps for p in br.points]
    assert steps[0] == ref[0]['steps_from'] and steps[-1] == ref[-1]['steps_to']
    assert max(p.u for p in br.points) >= 4.2
    assert max(p.trivial_error for p in br.points) <= 1e-6


def test_a_refined_orbit_is_the_orbit_of_the_refined_map():
    oc, br = _branch()
    last = br.points[-1]
    fresh = OrbitContinuation(P, N, CRIT.mode, CRIT, dt_target=0.01)
    fresh.sm = ShootingMap(P, N, CRIT.mode, last.steps)  # that step count from the start
    again = fresh.orbit_at(last.u, last)
    # Newton converges to a scaled update of 1e-10: the amplitude agrees far below it
    assert abs(again.amplitude / last.amplitude - 1) <= 1e-8
    assert abs(again.period / last.period - 1) <= 1e-8


def test_where_refining_stops_the_message_names_the_cause_and_the_option(monkeypatch):
    monkeypatch.setattr(arclength, 'MAX_REFINEMENTS', 0)
    oc, br = _branch()
    assert br.status == 'partial'
    assert 'needs a smaller time step' in br.message and '--dt' in br.message
    assert "(dt/2) max|f'(v)|" in br.message and 'low-wind' not in br.message
    assert 'refinements' in br.meta and br.meta['refinements'] == []
