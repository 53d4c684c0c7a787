"""What a ROS user's own nodes and tools see of the bridge node (issue 11), on real DDS:
unique stamps, best-effort wind, diagnostics levels, namespaced params files, markers,
labelled mode amplitudes, clock publishers, start-up errors and loopback-only sockets."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.sim.severity import Severity
from support.ros import bridge_node, spin_until, ticks_on_time

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.ros
BIN = Path(sys.prefix) / 'bin'


_node = bridge_node


def _listener(ctx, ex, ns='/'):
    from rclpy.node import Node

    lis = Node('interop_listener', namespace=ns, context=ctx)
    ex.add_node(lis)
    return lis


def _byte(lv) -> int:
    """rclpy gives `byte` fields as 1-length bytes (DiagnosticStatus.WARN == b'\\x01')."""
    return int.from_bytes(lv, 'little') if isinstance(lv, bytes) else int(lv)


def _level(msg) -> int:
    return _byte(msg.status[0].level)


def test_no_two_deck_messages_share_a_stamp_at_the_defaults(ros_context):
    """Issue 11.2: at the defaults (50 Hz, factor 1) the automatic step divides the tick
    (0.02 s: one step a tick), so deck messages carry a new state every tick; a tick with
    no new step (a user step coarser than the tick) publishes nothing: stamps are unique
    and advance by whole steps."""
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64MultiArray

    from msgs_adapter.ros_msgs import ns_from_time

    node, ex = _node(ros_context, initial_wind_speed=30.0)
    ticks_on_time(node)
    lis = _listener(ros_context, ex)
    stamps, disp = [], []
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)), 100)
    lis.create_subscription(Float64MultiArray, 'deck/displacement',
                            lambda m: disp.append(1), 100)
    assert spin_until(ex, lambda: len(stamps) >= 40, timeout=20)
    node.timer.cancel()
    assert spin_until(ex, lambda: len(disp) >= len(stamps), timeout=5)
    assert len(set(stamps)) == len(stamps)
    steps = np.diff(stamps) / (node.rt.time_step * 1e9)
    assert node.rt.time_step == pytest.approx(0.02, rel=1e-12)  # 1 / 50 Hz of bridge time
    # every on-time tick brings exactly one new integrator step (round-off: 1e-6 of a
    # step); a message lost in DDS would show as a gap of two
    assert np.allclose(steps, 1, atol=1e-6), np.round(steps, 6)
    node.close()


def test_a_user_step_coarser_than_the_tick_publishes_each_state_once(ros_context):
    from sensor_msgs.msg import PointCloud2

    from msgs_adapter.ros_msgs import ns_from_time

    node, ex = _node(ros_context, initial_wind_speed=30.0, time_step=0.04)
    lis = _listener(ros_context, ex)
    stamps = []
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)), 100)
    ticks = node.ticks
    assert spin_until(ex, lambda: len(stamps) >= 20, timeout=20)
    assert len(set(stamps)) == len(stamps)
    # 0.04 s steps at 0.02 s ticks: about one message every other tick
    assert len(stamps) < 0.75 * (node.ticks - ticks)
    node.close()


def test_best_effort_and_reliable_wind_publishers_are_both_heard(ros_context):
    """Issue 11.3: a sensor-data (BEST_EFFORT) anemometer driver matches the subscription."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from std_msgs.msg import Float64

    node, ex = _node(ros_context, initial_wind_speed=10.0, real_time_factor=10.0)
    lis = _listener(ros_context, ex)
    be = lis.create_publisher(Float64, 'wind/speed', qos_profile_sensor_data)
    rel = lis.create_publisher(Float64, 'wind/speed',
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    assert spin_until(ex, lambda: be.get_subscription_count() == 1 and
                      rel.get_subscription_count() == 1, timeout=5)
    assert spin_until(ex, lambda: (be.publish(Float64(data=21.5)), node.rt.wind == 21.5)[1],
                      timeout=5)
    assert spin_until(ex, lambda: (rel.publish(Float64(data=23.5)), node.rt.wind == 23.5)[1],
                      timeout=5)
    node.close()


def test_diagnostics_warn_while_galloping_ok_at_rest(ros_context):
    """Issue 11.4: galloping is WARN on /diagnostics, as in the Rerun event log; rest OK.
    The return to OK is awaited in bridge time (about 200 s of it at 200x: one second of
    wall clock on any machine, with the ticks on time), never in a wall-clock second count
    that a loaded machine, running the bridge slower, cannot meet."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    node, ex = _node(ros_context, initial_wind_speed=39.0, initial_amplitude=2.0,
                     real_time_factor=200.0)
    ticks_on_time(node)
    lis = _listener(ros_context, ex)
    got = []
    lis.create_subscription(DiagnosticArray, '/diagnostics', got.append, 10)
    warn, ok = _byte(DiagnosticStatus.WARN), _byte(DiagnosticStatus.OK)
    assert spin_until(ex, lambda: got and _level(got[-1]) == warn, timeout=10)
    assert 'galloping' in got[-1].status[0].message
    assert node.diagnostics().level == Severity.WARN
    node.rt.set_wind(20.0)  # below U*: the deck returns to rest, the regime is stable
    t0 = node.rt.sim_time_s
    node._publish_diagnostics()
    spin_until(ex, lambda: _level(got[-1]) == ok or node.rt.sim_time_s > t0 + 2000,
               timeout=300)  # a guard against a hang only
    assert _level(got[-1]) == ok, (node.rt.sim_time_s - t0, got[-1].status[0].message)
    node.close()


def test_shipped_params_file_applies_under_a_namespace(ros_context, tmp_path):
    """Issue 11.5: the shipped file's '/**' key matches a namespaced node."""
    text = (REPO / 'bridge_sim' / 'config' / 'params.yaml').read_text()
    assert text.lstrip('#').find('/**:') >= 0
    f = tmp_path / 'p.yaml'
    f.write_text(text.replace('publish_rate: 50.0', 'publish_rate: 25.0')
                 .replace('initial_wind_speed: 0.0', 'initial_wind_speed: 31.5'))
    node, ex = _node(ros_context, cli_args=['--ros-args', '-r', '__ns:=/b1',
                                            '--params-file', str(f)])
    assert node.get_namespace() == '/b1'
    assert node.rate == 25.0 and node.rt.wind == 31.5
    node.close()


def test_markers_and_labelled_mode_amplitudes(ros_context):
    """Issue 11.11 / 13.3: deck/markers draws deck, cable and hangers in frame 'bridge' (the
    exaggeration changes live); deck/mode_amplitudes carries A1, S1, A2, S2 in metres."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import Marker, MarkerArray

    from msgs_adapter.ros_msgs import labelled_array_from_msg, ns_from_time, points_from_msg

    node, ex = _node(ros_context, initial_wind_speed=30.0, initial_amplitude=1.0,
                     real_time_factor=50.0)
    lis = _listener(ros_context, ex)
    marks, modes, points = [], [], {}
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda q: points.__setitem__(ns_from_time(q.header.stamp), q), 50)
    lis.create_subscription(MarkerArray, 'deck/markers', marks.append, 10)
    lis.create_subscription(Float64MultiArray, 'deck/mode_amplitudes', modes.append, 10)
    assert spin_until(ex, lambda: marks and modes, timeout=10)
    m = marks[-1].markers
    assert [k.type for k in m] == [Marker.LINE_STRIP, Marker.LINE_STRIP, Marker.LINE_LIST]
    assert all(k.header.frame_id == 'bridge' for k in m)
    assert len(m[0].points) == 129 and len(m[2].points) % 2 == 0 and m[2].points
    amps = labelled_array_from_msg(modes[-1])
    assert list(amps) == ['A1', 'S1', 'A2', 'S2']
    assert amps['A1'] > 0.5 and amps['S1'] < 1e-3 * amps['A1']  # started in A1
    assert 'x' not in m[0].text  # true scale
    assert node.set_parameters([Parameter('marker_exaggeration', value=10.0)])[0].successful
    n = len(marks)
    assert spin_until(ex, lambda: len(marks) > n + 1, timeout=5)
    deck = marks[-1].markers[0]
    assert 'x10' in deck.text
    stamp = ns_from_time(deck.header.stamp)
    assert spin_until(ex, lambda: stamp in points, timeout=5)
    x, z = points_from_msg(points[stamp])
    # the same state, unexaggerated in deck/points (float32: 1e-6 relative)
    np.testing.assert_allclose([q.x for q in deck.points], x, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose([q.z for q in deck.points], 10.0 * z, rtol=1e-5, atol=1e-5)
    node.close()


def test_integer_for_float_parameter_is_accepted(ros_context):
    """Issue 12.5: `-p real_time_factor:=100` is what users type."""
    node, ex = _node(ros_context, real_time_factor=100, initial_wind_speed=30)
    assert node.pacer.real_time_factor == 100.0 and node.rt.wind == 30.0
    node.close()


def test_two_clock_publishers_are_reported(ros_context):
    """Issue 11.9: a second /clock publisher on the graph is a WARN on /diagnostics."""
    a, ex = _node(ros_context, ns='/b1', publish_clock=True, real_time_factor=10.0)
    b, ex2 = _node(ros_context, ns='/b2', publish_clock=True, real_time_factor=10.0)
    ex.add_node(b)
    assert spin_until(ex, lambda: a.count_publishers('/clock') == 2, timeout=5)
    a._publish_diagnostics()
    d = a.diagnostics()
    assert d.values['clock_publishers'] == 2
    assert d.level == Severity.WARN
    a.close()
    b.close()


def _run(args, env, timeout=60):
    return subprocess.run([str(BIN / 'bridge-sim'), 'run', '--ros-args', *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


START_UP_ERRORS = [
    (['-p', 'n_intervals:=3'], r'n_intervals := 3 is out of range 8\.\.8192'),
    (['-p', 'real_time_factor:=fast'], r'real_time_factor := .fast. is not a float'),
    (['-p', 'time_step:=-1.0'], r'time_step'),
    (['-p', 'time_step:=0.5'], r'time step 0.5 s is too large for this bridge'),
    (['-p', 'initial_mode:=s100000'], r'mode index must be'),
    (['-p'], r'malformed --ros-args'),
    (['-r', 'bad remap'], r'malformed --ros-args'),
]


def _one_error_line(rc, err, match):
    assert rc == 2, err
    assert 'Traceback' not in err
    lines = [ln for ln in err.splitlines() if 'error' in ln]
    assert len(lines) == 1 and re.search(match, lines[0]), err


@pytest.mark.parametrize('args, match', START_UP_ERRORS)
def test_start_up_errors_are_one_line(domain_id, capfd, args, match):
    """Issue 12.5: exit 2 and one line naming the fault, never a traceback. In this
    process (the command's main; rclpy's and rcl's own writes to the stderr descriptor
    are read too, through capfd); the console script's exit status is the next test's."""
    from support.cli import run_cli

    out = run_cli('run', '--ros-args', *args, timeout=60)
    _one_error_line(out.returncode, out.stderr + capfd.readouterr().err, match)


def test_a_start_up_error_of_the_console_script_is_one_line(subprocess_env):
    """The same contract across the process boundary, once: `bridge-sim run` started as
    a user starts it exits 2 with one error line (rcl's own parse error included)."""
    args, match = START_UP_ERRORS[-1]
    out = _run(args, subprocess_env)
    _one_error_line(out.returncode, out.stderr, match)


def _wait_for(proc, pattern: str, timeout: float) -> str:
    """Read proc's merged output until a line matches ``pattern``."""
    deadline = time.monotonic() + timeout
    seen = []
    os.set_blocking(proc.stdout.fileno(), False)
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line:
            seen.append(line)
            if re.search(pattern, line):
                return ''.join(seen)
        elif proc.poll() is not None:
            break
        else:
            time.sleep(0.05)
    raise AssertionError(f'{pattern!r} not seen:\n' + ''.join(seen))


def _udp_sockets(pid: int) -> list[str]:
    out = subprocess.run(['ss', '-H', '-u', '-a', '-n', '-p'], capture_output=True, text=True)
    return [ln.split()[3] for ln in out.stdout.splitlines() if f'pid={pid},' in ln]


def test_unknown_parameter_warned_and_rtps_sockets_on_loopback(subprocess_env):
    """Issue 12.6 (a misspelt parameter is named, with a suggestion) and 12.11: with the
    shipped Fast DDS profile every RTPS receiving port (discovery and user traffic, the
    ports RTPS derives from the domain id) is bound to 127.0.0.1."""
    if shutil_which('ss') is None:
        pytest.skip('ss (iproute2) is not installed')
    env = dict(subprocess_env)
    proc = subprocess.Popen([str(BIN / 'bridge-sim'), 'run', '--ros-args', '-p',
                             'real_time_facter:=100.0'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        out = _wait_for(proc, 'bridge ready', timeout=60)
        assert "unknown parameter 'real_time_facter'" in out and 'real_time_factor' in out
        domain = int(env['ROS_DOMAIN_ID'])
        # RTPS well-known ports (spec 9.6.1.1): PB + DG d + (d0 | d2) multicast, and
        # PB + DG d + (d1 | d3) + PG p unicast, PB 7400, DG 250, PG 2, d0..d3 0, 1, 10, 11
        base = 7400 + 250 * domain
        # participant ids p of one process on a test machine are small (0, 1, ...); a wide
        # range would catch the RMW's ephemeral send sockets by chance (seen: p = 109)
        rtps = {base, base + 1} | {base + off + 2 * p for off in (10, 11) for p in range(8)}
        socks = _udp_sockets(proc.pid)
        ports = {s: int(s.rsplit(':', 1)[1]) for s in socks}
        listening = [s for s, p in ports.items() if p in rtps]
        assert listening, f'no RTPS port found among {socks}'
        assert all(s.startswith('127.0.0.1:') for s in listening), socks
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
    assert proc.returncode == 130  # the signal rule (docs/hardening.md)


def shutil_which(name):
    import shutil

    return shutil.which(name)


def test_supercritical_bridge_diagnostics_say_none_for_u_star(ros_context):
    """Issue 13.5: a supercritical Hopf has no turning point; /diagnostics says so."""
    cfg = REPO / 'bridge_sim' / 'config' / 'supercritical.yaml'
    node, ex = _node(ros_context, config_file=str(cfg), initial_wind_speed=20.0)
    d = node.diagnostics()
    vals = d.values
    assert vals['U* [m/s]'] == 'none' and vals['bifurcation'] == 'supercritical'
    assert d.level == Severity.OK
    node.close()


def test_branch_file_sets_the_single_mode_limit_from_floquet_stability(ros_context, tmp_path):
    """Issue 13.7 with issue 14: given the FD limit cycles of `bridge-sim continue`, the
    node stops trusting the one-mode prediction where the cycle itself loses stability,
    not at the next mode's Uc. On the case study the antisymmetric-1 cycle stays stable
    well past the symmetric modes' Uc (51.5 m/s), so 55 m/s is no longer 'beyond'."""
    branch = tmp_path / 'branch.json'
    out = subprocess.run([str(BIN / 'bridge-sim'), 'continue', '--n-intervals', '32',
                          '--u-max', '1.3', '--json', str(branch)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    node, ex = _node(ros_context, branch_file=str(branch), initial_wind_speed=55.0,
                     n_intervals=32)
    rt = node.rt
    assert rt.single_mode_source.startswith('Floquet')
    assert rt.single_mode_limit > 55.0 > rt.next_uc
    assert rt.regime() != 'beyond single-mode theory'
    vals = node.diagnostics().values
    assert vals['single_mode_limit [m/s]'] == rt.single_mode_limit
    node.close()
    # a branch of another bridge is refused in one line
    other = REPO / 'bridge_sim' / 'config' / 'stiff_deck.yaml'
    from bridge_sim.errors import BridgeSimError

    with pytest.raises(BridgeSimError, match='another bridge or mode'):
        _node(ros_context, branch_file=str(branch), config_file=str(other))
