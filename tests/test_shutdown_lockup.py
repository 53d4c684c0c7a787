"""The Fast DDS 2.14 lock-up itself, not a stand-in (issue 31.8; docs/hardening.md,
"Signals"). CI saw it once: `bridge-sim wind` given SIGINT while its node was SIGTERMed
never exited. Its interleaving (a participant-listener callback running when rmw's
destroy_participant calls set_listener(nullptr)) is rare on its own, so
benchmarks/force_listener_race.c, compiled here and LD_PRELOADed into the wind, forces
it with the real Fast DDS and rmw libraries: the wind's set_listener(nullptr) waits for
the node's first endpoint removal and starts while that callback runs. Fast DDS then
never returns from it (its deadline overflows: docs/hardening.md); the hard deadline
(signals.TEARDOWN_S) ends the wind with 130 and its one line, after its own output."""
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from support.ros import Listener, spin_until, wait_until

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent
SHIM = ROOT / 'benchmarks' / 'force_listener_race.c'
BIN = Path(sys.prefix) / 'bin'
HANG_S = 120  # a guard against a hang only: the wind ends about TEARDOWN_S after its signal


@pytest.fixture(scope='module')
def shim(tmp_path_factory) -> Path:
    cc = shutil.which('cc') or shutil.which('gcc')
    if cc is None:
        pytest.skip('no C compiler (cc, gcc) to build benchmarks/force_listener_race.c')
    out = tmp_path_factory.mktemp('shim') / 'force_listener_race.so'
    subprocess.run([cc, '-O2', '-shared', '-fPIC', str(SHIM), '-o', str(out), '-ldl'],
                   check=True, timeout=HANG_S)
    return out


def test_a_real_lockup_in_the_participant_teardown_ends_with_130(subprocess_env, ros_context,
                                                                  shim, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from bridge_sim.signals import TEARDOWN_S
    from msgs_adapter.ros_msgs import diagnostics_values

    node = subprocess.Popen(
        [str(BIN / 'bridge-sim'), 'run', '--ros-args', '-p', 'real_time_factor:=20.0'],
        env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    err = tmp_path / 'wind.err'
    wind = subprocess.Popen(
        [str(BIN / 'bridge-sim'), 'wind', 'constant', '37.5', '--rate', '100', '--quiet'],
        env=dict(subprocess_env, LD_PRELOAD=str(shim), FORCE_RACE_WAIT_MS=str(HANG_S * 1000)),
        stdout=subprocess.DEVNULL, stderr=err.open('w'))
    try:
        lis = Listener(Node('listener', context=ros_context), {'/diagnostics': DiagnosticArray})
        ex = SingleThreadedExecutor(context=ros_context)
        ex.add_node(lis.node)

        def wind_arrived():  # the node and the wind know each other's endpoints
            diags = lis.messages('/diagnostics')
            return bool(diags) and next(iter(diagnostics_values(diags[-1]).values())).get(
                'wind_speed [m/s]') == '37.5'

        assert spin_until(ex, wind_arrived, timeout=HANG_S)
        ex.remove_node(lis.node)
        lis.node.destroy_node()  # no endpoint of this test's goes away during the wind's end
        wind.send_signal(signal.SIGINT)
        assert wait_until(lambda: 'waits for a removal' in err.read_text(), timeout=HANG_S)
        node.send_signal(signal.SIGTERM)  # its endpoints go away: the wind's callbacks run
        node.communicate(timeout=HANG_S)
        wind.wait(timeout=HANG_S)
    finally:
        for p in (wind, node):
            if p.poll() is None:
                p.kill()
                p.communicate()
    text = err.read_text()
    assert '[force-race] set_listener(nullptr) with 1 callback(s) in flight' in text, text
    assert wind.returncode == 130, text  # the signal rule, through the lock-up
    assert text.strip().splitlines()[-1].endswith(
        f'DDS did not finish its shutdown within {TEARDOWN_S:g} s (a Fast DDS 2.14 lock-up: '
        'docs/hardening.md, "Signals"); exiting without it with status 130, everything '
        'written'), text
    assert 'Traceback' not in text
