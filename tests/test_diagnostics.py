"""The node's /diagnostics composed in one pure place (bridge_sim.sim.diagnostics), tried
without ROS on real runtimes: the values the view reads back (Diag keys), the level and
its message, across the regimes and the node states that change them."""
from __future__ import annotations

import pytest

from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.diagnostics import NodeState, compose
from bridge_sim.sim.frame import Diag
from bridge_sim.sim.pacer import RealTimePacer
from bridge_sim.sim.runtime import BridgeRuntime
from bridge_sim.sim.severity import Severity

P = BridgeParams()


def _pacer():
    t = [0.0]
    return RealTimePacer(50.0, 1.0, clock=lambda: t[0], perf=lambda: t[0])


@pytest.mark.slow
def test_rest_is_ok_and_carries_the_numbers_the_view_reads():
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_wind_speed=20.0))
    d = compose(rt, _pacer(), NodeState())
    assert d.level == Severity.OK and d.message == 'stable at 20.00 m/s'
    assert d.values[Diag.UC] == rt.msm.Uc  # the float itself: the writer uses repr
    assert d.values[Diag.WIND] == 20.0 and d.values[Diag.STATUS] == 'running'
    assert d.values['recording'] == 'off' and d.values['clock'] == 'none'


def test_galloping_warns_and_node_state_changes_level():
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_wind_speed=39.0))
    d = compose(rt, _pacer(), NodeState())
    assert d.level == Severity.WARN and d.message.startswith('galloping at 39.00 m/s')
    d = compose(rt, _pacer(), NodeState(recording='stopped', recording_error='disk full'))
    assert (d.level, d.message, d.values[Diag.ERROR]) == (Severity.ERROR, 'disk full', 'disk full')
    calm = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_wind_speed=10.0))
    d = compose(calm, _pacer(), NodeState(publish_clock=True, clock_publishers=2))
    assert d.level == Severity.WARN and d.message == '2 publishers on /clock'
    assert compose(calm, _pacer(), NodeState(paused=True)).values[Diag.STATUS] == 'paused'

