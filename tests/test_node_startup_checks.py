"""At node start-up, every parameter is checked the same way as a live change (issue 22),
including those of a feature that is off: a dormant bad value is refused when the node
starts, not when the feature is switched on. Real rclpy nodes on a private context."""
from __future__ import annotations

import pytest

from bridge_sim.errors import BridgeSimError
from support.ros import bridge_node


@pytest.mark.parametrize('name, value, match', [
    ('turbulence_spectrum', 'bogus', "'kaimal' or 'von_karman'"),
    ('sensor_stations', [0.5, 1.5], 'strictly between 0 and 1'),
    # nearer a support than STATION_MARGIN: its name (a topic) would need 320 digits
    ('sensor_stations', [1e-320], 'from a support'),
    # a list of strings for a list of floats (YAML's reading of 1e-5) was a KeyError
    ('sensor_stations', ['1e-5'], 'not a list of floats'),
    ('alarm_accel_error', 0.1, 'must be above'),
])
def test_dormant_monitoring_values_are_refused_at_start_up(ros_context, name, value, match):
    """Sensors and turbulence are off (the defaults); the bad value is refused anyway,
    with the message a live change gets (tests/test_node_monitoring.py)."""
    with pytest.raises(BridgeSimError, match=match):
        bridge_node(ros_context, **{name: value})


@pytest.mark.slow
def test_an_empty_station_list_is_refused_in_one_line(subprocess_env):
    import subprocess
    import sys
    from pathlib import Path

    exe = str(Path(sys.prefix) / 'bin' / 'bridge-sim')
    res = subprocess.run([exe, 'run', '--ros-args', '-p', 'sensors:=true', '-p',
                          'sensor_stations:=[]'], env=subprocess_env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2, res.stderr[-2000:]
    assert 'Traceback' not in res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
    assert len(errors) == 1 and 'sensor_stations' in errors[0], res.stderr[-2000:]
