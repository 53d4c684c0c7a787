"""The bridge-sim command line as a user meets it: help for every command, clear errors."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bridge_sim.cli.main import COMMANDS
from support.cli import run_cli

EXE = str(Path(sys.prefix) / 'bin' / 'bridge-sim')


def run(*args):
    """bridge-sim ARGS in this process (tests/support/cli.py): the console script itself is
    started by test_top_level_help_lists_every_command."""
    return run_cli(*args, timeout=60)


def test_top_level_help_lists_every_command():
    out = subprocess.run([EXE, '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for name, (_, helptext) in COMMANDS.items():
        assert name in out.stdout and helptext in out.stdout


@pytest.mark.parametrize('name', list(COMMANDS))
def test_each_command_has_help_with_an_example(name):
    out = run(name, '--help')
    assert out.returncode == 0, out.stderr
    # an indented example line, not argparse's own 'usage: bridge-sim NAME' line
    examples = [ln for ln in out.stdout.splitlines()
                if ln.startswith((' ', '\t')) and ln.strip().startswith(f'bridge-sim {name} ')]
    assert examples, f'no example line in bridge-sim {name} --help:\n{out.stdout}'


def test_no_command_prints_help_and_fails():
    out = run()
    assert out.returncode == 2 and 'COMMAND' in out.stdout


@pytest.mark.parametrize('args, match', [
    (['wind', 'ramp', '20', '-3', '10', '--dry-run'], 'argument to: must be in [0, 200] m/s'),
    (['wind', 'constant', '30', '--rate', '0', '--dry-run'], 'argument --rate: must be in'),
    (['wind', 'sine', '10', '20', '60', '--duration', '10', '--dry-run'], 'negative speeds'),
    (['wind', 'csv', '/nonexistent.csv', '--dry-run'], 'cannot read wind file'),
    (['run', '--rerun', 'projector'], 'spawn, serve, save PATH or connect URL'),
    (['demo', '--real-time-factor', '0'], 'argument --real-time-factor: must be in [0.001'),
])
def test_bad_arguments_get_a_clear_message(args, match):
    out = run(*args)
    assert out.returncode == 2, out.stdout + out.stderr
    assert match in out.stderr
    assert 'Traceback' not in out.stderr


def test_wind_dry_run_prints_the_profile():
    out = run('wind', 'triangle', '20', '40', '10', '--rate', '1', '--dry-run')
    assert out.returncode == 0
    rows = [tuple(map(float, r.split(','))) for r in out.stdout.split()[1:]]
    assert rows[0] == (0.0, 20.0) and rows[10] == (10.0, 40.0) and rows[-1] == (20.0, 20.0)


def test_wind_csv_profile(tmp_path):
    f = tmp_path / 'w.csv'
    f.write_text('time,speed\n0,10\n10,30\n')
    out = run('wind', 'csv', str(f), '--rate', '1', '--dry-run')
    assert out.returncode == 0 and '5,20' in out.stdout
    f.write_text('0,10\n5,x\n')
    out = run('wind', 'csv', str(f), '--dry-run')
    assert out.returncode == 2 and 'w.csv:2' in out.stderr


# --- the shared argument types and file checks (bridge_sim.cli.common), in process ---------
def test_number_types_refuse_non_finite_and_out_of_range():
    import argparse

    from bridge_sim.cli import common as C

    pos = C.real(0.0, 10.0, lo_open=True, unit='Hz')
    assert pos('2.5') == 2.5 and pos('1e1') == 10.0
    for bad in ('nan', 'inf', '-inf', '1e400', '0', '-0.0', '-1', '10.000001', '', 'x', '0x10'):
        with pytest.raises(argparse.ArgumentTypeError, match=r'in \(0, 10\] Hz'):
            pos(bad)
    nonneg = C.real(0.0, 1.0)
    assert math.copysign(1.0, nonneg('-0.0')) == 1.0  # -0.0 comes back as +0.0
    assert nonneg('5e-324') == 5e-324
    n = C.integer(8, 8192)
    assert n('128') == 128 and n(' +8 ') == 8
    for bad in ('7', '8193', '3.0', '1e3', '9' * 5000, '', '0x10', 'nan'):
        with pytest.raises(argparse.ArgumentTypeError, match=r'integer in \[8, 8192\]'):
            n(bad)
    # an error never echoes more than ECHO_LIMIT characters of the input
    with pytest.raises(argparse.ArgumentTypeError) as e:
        n('9' * 5000)
    assert len(str(e.value)) < 2 * C.ECHO_LIMIT


@pytest.mark.parametrize('ns, ok', [
    ('/', '/'), ('/bridge1', '/bridge1'), ('bridge1', '/bridge1'), ('/a/b_c/D9', '/a/b_c/D9'),
    ('', None), ('bad ns', None), ('/a//b', None), ('/a/', None), ('/1a', None), ('/a/2', None),
    ('/a-b', None), ('/ü', None), ('~', None), ('/' + 'a' * 300, None), ('/a\nb', None),
])
def test_namespace_follows_the_ros_rules(ns, ok):
    from bridge_sim.cli.common import check_namespace
    from bridge_sim.errors import BridgeSimError

    if ok is not None:
        assert check_namespace(ns) == ok
    else:
        with pytest.raises(BridgeSimError, match='namespace'):
            check_namespace(ns)


def test_namespace_check_agrees_with_rclpy():
    """Our pure check (no rclpy import at parse time) accepts what rclpy accepts."""
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace

    from bridge_sim.cli.common import check_namespace
    from bridge_sim.errors import BridgeSimError

    for ns in ('/', '/a', '/a/b', '/_x/y9', '/a//b', '/a/', '/1a', '/a-b', '/a b',
               '/' + 'x' * 300):
        try:
            validate_namespace(ns)
            rclpy_ok = True
        except InvalidNamespaceException:
            rclpy_ok = False
        try:
            check_namespace(ns)
            ours = True
        except BridgeSimError:
            ours = False
        assert ours == rclpy_ok, ns


def test_topic_and_node_names():
    from bridge_sim.cli.common import check_node_name, check_topic
    from bridge_sim.errors import BridgeSimError

    for t in ('/deck/displacement', 'wind/speed', '~/x', '/clock'):
        assert check_topic(t) == t
    for t in ('', 'bad topic', '/a//b', '/9a', '/a/', 'a.b'):
        with pytest.raises(BridgeSimError, match='topic'):
            check_topic(t)
    assert check_node_name('bridge_sim') == 'bridge_sim'
    for n in ('', '1a', 'a/b', 'a b'):
        with pytest.raises(BridgeSimError, match='node name'):
            check_node_name(n)


def test_output_file_checks_happen_before_work(tmp_path):
    import os

    from bridge_sim.errors import BridgeSimError
    from bridge_sim.io import check_output_file

    existing = tmp_path / 'r.json'
    existing.write_text('old')
    (tmp_path / 'dir').mkdir()
    os.symlink(tmp_path / 'nowhere', tmp_path / 'dangling.json')
    os.symlink(existing, tmp_path / 'link.json')
    os.mkfifo(tmp_path / 'fifo.json')
    cases = {
        '': 'empty path',
        str(existing): 'already exists: refusing to overwrite it; pass --force',
        str(tmp_path / 'dir'): 'is a directory',
        str(tmp_path / 'dangling.json'): 'symbolic link',
        str(tmp_path / 'link.json'): 'symbolic link',
        str(tmp_path / 'fifo.json'): 'not a regular file',
        '/dev/null': 'not a regular file',
        str(tmp_path / 'missing' / 'r.json'): 'does not exist: create it first',
        str(existing / 'r.json'): 'is not a directory',
    }
    for path, match in cases.items():
        with pytest.raises(BridgeSimError, match=match):
            check_output_file(path, '--report')
    assert check_output_file(existing, '--report', force=True) == existing
    with pytest.raises(BridgeSimError, match='symbolic link'):  # --force never follows links
        check_output_file(tmp_path / 'link.json', '--report', force=True)
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / 'ro'
        ro.mkdir(mode=0o500)
        with pytest.raises(BridgeSimError, match='permission denied'):
            check_output_file(ro / 'r.json', '--report')


def test_atomic_write_never_overwrites_without_force(tmp_path):
    from bridge_sim.errors import BridgeSimError
    from bridge_sim.io import write_file_atomic

    p = tmp_path / 'r.json'
    write_file_atomic(p, 'one')
    assert p.read_text() == 'one'
    with pytest.raises(BridgeSimError, match='appeared while this command ran'):
        write_file_atomic(p, 'two')  # e.g. created by someone else after the check
    assert p.read_text() == 'one'
    write_file_atomic(p, 'three', force=True)
    assert p.read_text() == 'three'
    assert sorted(x.name for x in tmp_path.iterdir()) == ['r.json']  # no temporary left


def test_output_dir_checks(tmp_path):
    import os

    from bridge_sim.errors import BridgeSimError
    from bridge_sim.io import check_output_dir

    f = tmp_path / 'f'
    f.write_text('')
    os.symlink(tmp_path / 'nowhere', tmp_path / 'dangling')
    for path, match in {'': 'empty', str(f): 'not a directory', '/dev/null': 'not a directory',
                        str(f / 'sub'): 'is not a directory',
                        str(tmp_path / 'dangling'): 'symbolic link'}.items():
        with pytest.raises(BridgeSimError, match=match):
            check_output_dir(path, '--out')
    new = tmp_path / 'a' / 'b'
    assert check_output_dir(new, '--out', create=False) == new and not new.exists()
    check_output_dir(new, '--out')
    assert new.is_dir()


# --- wind: dry runs in process, publishing for real ------------------------------------------
def _main(argv, capsys):
    from bridge_sim.cli.main import main

    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_wind_gusty_long_dry_run_is_streamed(capsys):
    """Issue 12.7: 20000 s of gusts took 2.6 GB whatever the rate (the whole profile was
    synthesised at once); now blocks of the turbulence field are, one at a time."""
    import tracemalloc

    tracemalloc.start()
    try:
        rc, out, err = _main(['wind', 'gusty', '36', '--duration', '20000', '--rate', '1',
                              '--dry-run'], capsys)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert rc == 0, err
    rows = out.split()[1:]
    assert len(rows) == 20001 and rows[-1].startswith('20000,')
    # the synthesis tables are 6.6 MB (test_wind checks them exactly); the captured text
    # under 1 MB: 32 MiB bounds both with room, against 2.6 GB before
    assert peak < 32 * 2**20, peak


@pytest.mark.parametrize('argv, match', [
    (['wind', 'gusty', '30', '--seed', '-1', '--dry-run'], 'argument --seed: must be an integer'),
    (['wind', 'constant', '30', '--namespace', 'bad ns'], 'is not a valid ROS namespace'),
    (['wind', 'constant', '30', '--duration', '1e9', '--dry-run'], 'would print 1e+10 rows'),
    (['wind', 'constant', '30', '--loop'], '--loop needs a profile with an end'),
    (['wind', 'constant', '30', '--dry-run'], 'endless profile needs --duration'),
    (['wind', 'steps', '30', '--hold', 'inf', '--dry-run'], 'argument --hold: must be in'),
])
def test_wind_refuses_before_publishing(argv, match, capsys):
    rc, out, err = _main(argv, capsys)
    assert rc == 2 and match in err and 'Traceback' not in err, err
    assert out == ''


def test_wind_csv_three_columns_names_the_line(tmp_path, capsys):
    f = tmp_path / 'w.csv'
    f.write_text('time,speed\n0,10\n10,30,7\n')
    rc, _, err = _main(['wind', 'csv', str(f), '--dry-run'], capsys)
    assert rc == 2 and 'w.csv:3: expected 2 columns' in err


@pytest.mark.ros
def test_wind_publisher_delivers_the_profile(ros_context):
    """The node the wind command and the demo use, against a real subscriber."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from bridge_sim.physics.wind.profiles import ramp
    from bridge_sim.ros.wind_publisher import WindPublisher
    from support.ros import spin_until

    prof = ramp(10.0, 20.0, 2.0)
    wp = WindPublisher(prof, prof.duration, context=ros_context, namespace='/b1', rate=50.0,
                       time_scale=4.0, quiet=True)
    got = []
    sub = Node('listener', context=ros_context)
    sub.create_subscription(Float64, '/b1/wind/speed', lambda m: got.append(m.data), 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(wp.node)
    ex.add_node(sub)
    assert spin_until(ex, lambda: wp.pub.get_subscription_count() > 0, timeout=5)
    wp.start()
    assert spin_until(ex, lambda: wp.done, timeout=10)
    spin_until(ex, lambda: got and got[-1] == 20.0, timeout=2)
    # 2 profile s at 4x: 0.5 wall s at 50 Hz, about 25 messages; monotone from 10 to 20
    assert got[-1] == 20.0 and 10.0 <= got[0] < 12.0 and len(got) >= 10
    assert all(b >= a for a, b in zip(got, got[1:]))
    wp.node.destroy_node()
    sub.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_wind_process_stops_alike_on_sigint_and_sigterm(sig, subprocess_env, ros_context):
    """Issue 12.8: both signals stop `bridge-sim wind` cleanly (exit 130, no traceback)."""
    import signal

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from support.ros import spin_until

    got = []
    sub = Node('listener', context=ros_context)
    sub.create_subscription(Float64, '/wind/speed', lambda m: got.append(m.data), 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sub)
    p = subprocess.Popen([EXE, 'wind', 'constant', '30', '--rate', '20'], env=subprocess_env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert spin_until(ex, lambda: len(got) >= 3, timeout=20)  # it is publishing
        p.send_signal(getattr(signal, sig))
        out, err = p.communicate(timeout=20)
    finally:
        p.kill()
        sub.destroy_node()
    assert p.returncode == 130, out + err
    assert got[0] == 30.0 and 'stopped after' in out and 'Traceback' not in err
