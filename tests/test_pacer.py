"""Real-time pacing (bridge_sim.sim.pacer) on an injected clock: what each tick asks for
and how many steps fit. The node tests pin their ticks on time, so no assertion there
depends on how loaded the machine is; the catch-up of late ticks is proven here."""
from __future__ import annotations

import pytest

from bridge_sim.sim.pacer import RealTimePacer


def test_the_pacer_asks_for_the_wall_time_that_passed_within_its_step_budget():
    """What a late tick does (the node tests pin ticks on time):
    it asks for the wall time since the last tick times the factor, the budget caps the
    steps at 80 % of a tick by the measured cost per step, and a tick that wanted more
    than fit counts as an overrun. Exact arithmetic on an injected clock."""
    t = [0.0]
    p = RealTimePacer(50.0, 100.0, clock=lambda: t[0], perf=lambda: t[0])
    assert p.plan()[0] == pytest.approx(2.0, rel=1e-12)  # the first tick: one period
    t[0] += 0.02
    assert p.plan()[0] == pytest.approx(2.0, rel=1e-12)  # on time
    t[0] += 0.05
    assert p.plan()[0] == pytest.approx(5.0, rel=1e-12)  # 2.5 periods late: catches up
    p.resume()
    t[0] += 0.02
    assert p.plan()[0] == pytest.approx(2.0, rel=1e-12)  # a pause is not simulated
    before = p.step_cost_s
    assert not p.done(10, 10, 0.01, 0.0)  # 1 ms a step, measured
    assert p.step_cost_s == pytest.approx(before + 0.1 * (1e-3 - before), rel=1e-12)
    assert p.max_steps == int(0.8 * 0.02 / p.step_cost_s)
    assert p.done(3, 5, 0.003, 1.0) and p.overruns == 1
