"""The one settling rule (bridge_sim.analysis.settling) on amplitude sequences whose
answer is known: geometric convergence, a slow approach, a run leaving the unstable
cycle, ripple about a settled value, decay to rest. Exact arithmetic on the sequences,
so the verdicts are exact (no tolerance)."""
from __future__ import annotations

import math

import pytest

from bridge_sim.analysis import settling as S


def _feed(seq, start=1.0):
    tr = S.Tracker(start)
    for k, a in enumerate(seq):
        verdict = tr.update(a)
        if verdict:
            return verdict, k
    return '', len(seq)


def test_geometric_convergence_is_a_cycle_once_the_projected_change_is_within_rtol():
    limit, rho = 0.01, 0.5
    seq = [limit * (1 + 0.1 * rho**k) for k in range(60)]
    verdict, k = _feed(seq)
    assert verdict == 'cycle'
    # the first stationary window is the first whose projected remaining change
    # d rho / (1 - rho) = d (rho = 0.5) is within RTOL: the verdict comes REPEATS later
    first = next(j for j in range(2, 60)
                 if abs(seq[j] - seq[j - 1]) <= S.RTOL * seq[j])
    assert k == first + S.REPEATS - 1


def test_a_slow_approach_is_not_taken_for_arrival():
    # one window's change is 5e-6 (below RTOL = 1e-5) but at rho = 0.99 the run still
    # has 100 times that to go: the old drift-only test would have called it a cycle
    limit, rho, c = 0.3, 0.99, 5e-6 / 0.01
    seq = [limit * (1 + c * rho**k) for k in range(30)]
    assert all(abs(b - a) < S.RTOL * b for a, b in zip(seq, seq[1:]))
    assert _feed(seq)[0] == ''


def test_a_run_leaving_the_unstable_cycle_is_never_a_cycle():
    # just below a-: the distance from a- grows by 1.2 a window, starting far below RTOL
    a_minus = 0.3
    seq = [a_minus * (1 - 1e-9 * 1.2**k) for k in range(80)]
    verdict, _ = _feed(seq, start=a_minus)
    changes = [abs(b - a) / b for a, b in zip(seq, seq[1:])]
    assert min(changes) < S.RTOL  # many windows pass a plain drift threshold...
    assert verdict == ''  # ...but it is leaving, and the rule sees it
    # it ends at rest once it has decayed
    tail = seq + [a_minus * 0.5**k for k in range(1, 40)]
    assert _feed(tail, start=a_minus)[0] == 'rest'


def test_ripple_about_a_settled_value_is_a_cycle():
    seq = [0.02 * (1 + 2e-6 * (-1) ** k) for k in range(10)]
    assert _feed(seq) == ('cycle', 1 + S.REPEATS)


def test_rest_is_judged_against_the_start_and_a_cycle_needs_a_trend():
    assert _feed([0.5, 1e-3 * 0.9], start=1.0) == ('rest', 1)
    # constant from the first window: the change is zero (round-off rule), two in a row
    assert _feed([0.1] * 5)[0] == 'cycle'
    tr = S.Tracker(1.0)
    assert tr.update(0.1) == '' and math.isnan(tr.drift)


def test_a_size_that_still_moves_blocks_a_cycle():
    tr = S.Tracker(1.0)
    verdicts = [tr.update(0.1, size=0.2 * (1 + 0.01 * k)) for k in range(10)]
    assert set(verdicts) == {''}


@pytest.mark.parametrize('rates, expected', [
    ([0.1, 0.2], S.MAX_TIME),  # fast: the floor
    ([1e-3, 0.5], S.E_FOLDS / 1e-3),  # slow: 30 e-folds of the slowest rate
    ([0.0, 0.5], math.inf),  # on a fold or a Hopf point: no finite limit
])
def test_time_limit_follows_the_slowest_rate(rates, expected):
    assert S.time_limit(rates) == expected


def test_windows_plan_covers_the_limit():
    wp = S.Windows.plan(omega=0.11, dt=0.01, max_time=5000.0)
    assert wp.max_windows * wp.steps * 0.01 >= 5000.0
    assert abs(wp.weights.sum() - 1) < 1e-12  # Hann weights normalised (round-off)
