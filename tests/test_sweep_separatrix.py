"""The sweep's separatrix against the FD a- of ``bridge-sim continue`` on the light
footbridge of issue 24 (tests/data/light_footbridge.yaml: 120 m, Uc 31.3 m/s, MSM
a- = 0.300 m at 28.8 m/s), where the sweep's old 5-period drift rule called a start just
below a- a settled cycle. Members are judged by the shared rule (analysis.settling).

Reference: the FD a- of the continuation (the unstable periodic orbit of the same FD
scheme at the same N and dt, found by Newton; independent of any settling rule). Starts
0.1 and 0.3 mm either side of it must not be called cycles near a-, and every grid
bracket must contain it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge_sim.ensemble import execute, outputs
from bridge_sim.ensemble.grid import Plan, variants_from_vary
from bridge_sim.ensemble.members import CYCLE, REST, UNSETTLED
from bridge_sim.io.branch import Branch
from bridge_sim.io.bridge import load_params
from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
from bridge_sim.physics.model.msm import critical_mode

pytestmark = pytest.mark.slow

BRIDGE = Path(__file__).parent / 'data' / 'light_footbridge.yaml'
N, DT = 32, 0.01
WINDS = (27.0, 28.8, 30.0)


@pytest.fixture(scope='module')
def footbridge():
    p = load_params(BRIDGE)
    crit = critical_mode(p)
    oc = OrbitContinuation(p, N, crit.mode, crit, dt_target=DT)
    br = continue_orbits(oc, 0.0, oc.hopf.u * 1.0001)
    assert br.fold is not None
    u = np.array([q.u for q in br.points])
    a = np.array([q.amplitude for q in br.points]) * p.span
    stable = np.array([q.stable for q in br.points])
    branch = Branch(np.asarray(p.U_from_u(u), dtype=float), np.asarray(a, dtype=float),
                    np.asarray(stable, dtype=bool))
    return p, crit, branch


def test_the_bridge_file_is_the_issues_footbridge(footbridge):
    p, crit, _ = footbridge
    assert abs(crit.Uc - 31.3) <= 0.01
    a_minus = float(crit.branches(p.u_from_U(28.8))[1][0]) * p.span
    assert abs(a_minus - 0.300) <= 1e-3


def _run(plan, tmp):
    cache = execute.Cache(tmp, plan, 64)
    results, failed = execute.run_plan(plan, 64, cache, progress=False)
    assert not failed
    return execute.assemble(plan, 64, results)


def test_no_false_cycle_next_to_fd_a_minus(footbridge, tmp_path):
    """Starts 0.1 and 0.3 mm either side of the FD a-: the ones below end at rest (or
    unsettled at their time limit), and a member called a cycle sits on a+, not near
    a- (the old rule called the start 0.1 mm above a- a cycle at 0.2982 m; it decays to
    rest after 3400 s)."""
    p, crit, branch = footbridge
    a_fd = outputs._branch_at(branch, False, 28.8)
    a_plus = outputs._branch_at(branch, True, 28.8)
    assert abs(a_fd / 0.300 - 1) <= 0.01  # FD (N = 32) vs MSM
    offsets = (-3e-4, -1e-4, 1e-4, 3e-4)
    plan = Plan((28.8,), tuple(a_fd + d for d in offsets), tuple(variants_from_vary(p, [])),
                'critical', N, DT, None)
    cols = _run(plan, tmp_path)
    for d, out, amp in zip(offsets, cols['outcome'], cols['amplitude_m']):
        if d < 0:
            assert out in (REST, UNSETTLED), f'a start {d:+g} m from a- is a {out}'
        if out == CYCLE:
            # the settled amplitude against the FD a+ (linear interpolation between
            # branch points: 1e-3 of a+ here), not within 30 % of a-
            assert abs(amp / a_plus - 1) <= 5e-3, (d, amp, a_plus)
    assert cols['outcome'][-1] == CYCLE  # 0.3 mm above: a+


def test_separatrix_brackets_contain_the_fd_a_minus(footbridge, tmp_path):
    p, crit, branch = footbridge
    amps = tuple(np.round(np.linspace(0.16, 0.44, 15), 4))  # 0.02 m cells
    plan = Plan(WINDS, amps, tuple(variants_from_vary(p, [])), 'critical', N, DT, None)
    cols = _run(plan, tmp_path)
    rows = outputs.separatrix(plan, cols, branch)
    checked = 0
    for r in rows:
        a_fd = r['continue_a_minus_m']
        assert np.isfinite(a_fd), r
        if np.isfinite(r['a_minus_lo_m']):
            assert r['a_minus_lo_m'] <= a_fd <= r['a_minus_hi_m'], r
            checked += 1
        # every cycle on a+ (the issue's false cycle spread a+ by 0.67 m)
        assert r['a_plus_spread_m'] <= 5e-3 * r['continue_a_plus_m'], r
        assert abs(r['a_plus_m'] / r['continue_a_plus_m'] - 1) <= 5e-3, r
    assert checked == len(WINDS)  # the grid resolves a- at every wind here
