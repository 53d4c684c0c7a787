"""`bridge-sim view`: conversions, bad input, and its lifecycle with real processes
(signals, served web viewer, output files)."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.cli import main as cli

pytest.importorskip('rerun')
from support.bags import write_bag
from support.rerun import (
    PER_FRAME_ENTITIES,
    T0,
    frames_of,
    free_port,
    gone,
    listening,
    node_messages,
    read_rrd,
    simulate,
    verify,
)
from support.ros import wait_until

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SAMPLE = REPO / 'recordings' / 'samples' / 'demo-hysteresis'  # 20599 messages, in git
HANG = 120  # s: a hang detector for subprocesses, far above any normal run


@pytest.fixture(scope='module')
def bag(tmp_path_factory, bridge):  # noqa: F811
    """A real bag of 200 node ticks (the node's own recorder's topics)."""
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 200))
    path = write_bag(tmp_path_factory.mktemp('bags') / 'run1', node_messages(frames))
    return path, frames


def view(*args, env=None, **kw) -> subprocess.Popen:
    """`bridge-sim view ARGS` as its own process, as a user runs it."""
    return subprocess.Popen([sys.executable, '-m', 'bridge_sim.cli.main', 'view', *map(str, args)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, RERUN_ANALYTICS='0', **(env or {})), **kw)


def read_until(stream, pattern: str, lines: list) -> re.Match | None:
    """Read lines from ``stream`` until one matches ``pattern`` (or EOF)."""
    for line in stream:
        lines.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    return None


def test_recording_converted_by_the_cli(tmp_path, bag, capsys):
    path, frames = bag
    out = tmp_path / 'run1-view.rrd'
    assert cli.main(['view', str(path), '--save', str(out), '--exaggeration', '5']) == 0
    err = capsys.readouterr().err
    assert f'wrote {out} (200 frames)' in err and 'messages (100 %)' in err
    verify(out)
    data = read_rrd(out)
    stamps = [f.stamp_ns for f in frames]
    for ent in PER_FRAME_ENTITIES:
        assert data[ent]['rows'] == len(frames), ent
        assert data[ent]['sim_time'] == stamps, ent
    assert data['/log/events']['rows'] == 2
    deck = np.array(data['/bridge/deck']['cols']['LineStrips3D:strips'][-1][0])
    # Rerun stores 3D points as float32 (2^-24 relative, ~1e-6 m absolute at 5 m)
    np.testing.assert_allclose(deck[:, 2], 5.0 * frames[-1].z_m, rtol=1e-6, atol=1e-5)
    amp = np.array(data['/series/amplitude']['cols']['Scalars:scalars'])
    np.testing.assert_array_equal(amp[:, 0], [f.modal_amplitude_m for f in frames])
    assert not list(tmp_path.glob('.*.part'))


def test_headless_saves_beside_the_recording_never_over_a_file(tmp_path, bag, capsys):
    src, _ = bag
    copy = tmp_path / 'run1'
    copy.mkdir()
    for f in src.iterdir():
        (copy / f.name).write_bytes(f.read_bytes())
    assert cli.main(['view', str(copy), '--headless']) == 0
    verify(tmp_path / 'run1.rrd')
    before = (tmp_path / 'run1.rrd').read_bytes()
    assert cli.main(['view', str(copy), '--headless']) == 2
    assert 'already exists: refusing to overwrite it; pass --force' in capsys.readouterr().err
    assert (tmp_path / 'run1.rrd').read_bytes() == before


def test_branch_overlay_from_the_cli(tmp_path, bag, bridge):  # noqa: F811
    params, msm = bridge
    doc = {'hopf': {'u': 0.7, 'U_m_per_s': float(msm.Uc)}, 'fold': {}, 'bifurcations': [],
           'branch': [{'u': 0.6, 'U_m_per_s': 30.0 + k, 'amplitude': 0.0, 'amplitude_m': 0.5 * k,
                       'period_s': 2.9, 'stable': k % 2 == 0, 'floquet': [1.0]}
                      for k in range(6)]}
    js = tmp_path / 'branch.json'
    js.write_text(json.dumps(doc))
    out = tmp_path / 'b.rrd'
    assert cli.main(['view', str(bag[0]), '--save', str(out), '--branch', str(js)]) == 0
    verify(out)
    data = read_rrd(out)
    assert len(data['/bifurcation/fd_branch/stable']['cols']['static:Points2D:positions'][0]) == 3
    assert len(data['/bifurcation/fd_branch/unstable']['cols']['static:LineStrips2D:strips'][0]) \
        == 3


def _file(d: Path, name: str, data: bytes) -> Path:
    (d / name).write_bytes(data)
    return d / name


def _dir(d: Path, name: str) -> Path:
    (d / name).mkdir()
    return d / name


def _fifo(d: Path, name: str) -> Path:
    os.mkfifo(d / name)
    return d / name


def _fifo_in_dir(d: Path, name: str) -> Path:
    (d / name).mkdir()
    os.mkfifo(d / name / f'{name}_0.mcap')
    return d / name


@pytest.mark.parametrize('make, match', [
    (lambda d: d / 'missing', 'no such file or directory'),
    (lambda d: _file(d, 'x.rrd', b''), 'already a Rerun file'),
    (lambda d: _dir(d, 'empty'), 'no .mcap file'),
    (lambda d: _file(d, 'bad.mcap', b'not mcap at all'), 'not an MCAP file'),
])
def test_view_cli_bad_inputs(tmp_path, capsys, make, match):
    path = make(tmp_path)
    assert cli.main(['view', str(path), '--save', str(tmp_path / 'o.rrd')]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'o.rrd').exists() and not list(tmp_path.glob('.*.part'))


@pytest.mark.parametrize('make, match', [
    (lambda d: _fifo(d, 'x.mcap'), 'not a regular file or directory'),
    (lambda d: _fifo_in_dir(d, 'fifo'), 'not a regular file'),
])
def test_view_cli_refuses_fifos(tmp_path, make, match):
    """A FIFO is refused, not opened (which would hang): run in this process under the
    hostile harness's hang detector (SIGALRM interrupts a blocked open); one line, exit 2,
    nothing written."""
    from tests.hostile.harness import run_in_process

    path = make(tmp_path)
    rc, out, err = run_in_process(['view', str(path), '--save', str(tmp_path / 'o.rrd')],
                                  timeout=HANG)
    assert rc == 2, err
    assert match in err and 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'o.rrd').exists() and not list(tmp_path.glob('.*.part'))


@pytest.mark.parametrize('args, match', [
    (['--exaggeration', '0'], 'argument --exaggeration: must be'),
    (['--exaggeration', '1e308'], 'argument --exaggeration: must be'),
    (['--trail', 'nan'], 'argument --trail: must be'),
    (['--trail', '1e308'], 'omit it for the whole run'),
    (['--port', '9' * 5000], 'argument --port: expected an integer in [1, 65535]'),
    (['--web-port', '0'], 'argument --web-port: must be an integer in [1, 65535]'),
    (['--namespace', 'bad ns'], 'is not a valid ROS namespace'),
    (['--namespace', '/a//b'], "holds '//'"),
])
def test_view_cli_rejects_bad_options_before_work(tmp_path, bag, capsys, args, match):
    """Refused while parsing (argparse, exit 2): nothing started, nothing written, and
    the error echoes a bounded part of the value."""
    with pytest.raises(SystemExit) as exc:
        cli.main(['view', str(bag[0]), '--save', str(tmp_path / 'o.rrd'), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert match in err and 'rerun: saving' not in err and len(err) < 1000, err
    assert not (tmp_path / 'o.rrd').exists()


@pytest.mark.parametrize('args, match', [
    (['--branch', 'missing.json'], '--branch missing.json: it does not exist'),
    (['--connect', '--url', 'http://x'], 'rerun+http://HOST:PORT/proxy'),
    (['--connect', '--url', 'http://' + 'x' * 5000], 'rerun+http://HOST:PORT/proxy'),
])
def test_view_cli_rejects_bad_options(tmp_path, bag, capsys, args, match):
    assert cli.main(['view', str(bag[0]), '--save', str(tmp_path / 'o.rrd'), *args]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1 and len(err) < 400, err
    assert not (tmp_path / 'o.rrd').exists()


def test_view_cli_recording_without_bridge_topics(tmp_path, capsys):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from msgs_adapter.mcap import RecordedMessage

    msgs = [RecordedMessage('/other', 'std_msgs/msg/Float64', T0 + k, T0 + k,
                            serialize_message(Float64(data=1.0))) for k in range(3)]
    other = write_bag(tmp_path / 'other', msgs)
    assert cli.main(['view', str(other), '--save', str(tmp_path / 'o.rrd')]) == 2
    assert 'no bridge frames' in capsys.readouterr().err
    assert not (tmp_path / 'o.rrd').exists()
    # --force and a failed conversion: the user's existing file is kept as it was
    keep = tmp_path / 'keep.rrd'
    keep.write_bytes(b'the user file')
    assert cli.main(['view', str(other), '--save', str(keep), '--force']) == 2
    assert keep.read_bytes() == b'the user file'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['keep.rrd', 'other']


def test_save_refuses_a_symlink_output(tmp_path, bag, capsys):
    link = tmp_path / 'link.rrd'
    link.symlink_to(tmp_path / 'nowhere' / 'x.rrd')  # dangling
    for extra in ([], ['--force']):
        assert cli.main(['view', str(bag[0]), '--save', str(link), *extra]) == 2
        assert 'symbolic link: refusing to write through it' in capsys.readouterr().err
    assert link.is_symlink() and not (tmp_path / 'nowhere').exists()


def test_connect_to_an_absent_viewer_fails_fast_with_a_message(bag):
    port = free_port()
    p = view(bag[0], '--connect', '--url', f'rerun+http://127.0.0.1:{port}/proxy')
    out, err = p.communicate(timeout=HANG)
    assert p.returncode == 2
    assert f'no Rerun viewer is listening at rerun+http://127.0.0.1:{port}/proxy' in err
    assert 'Traceback' not in err


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_during_save_leaves_no_partial_file(tmp_path, sig):
    """Stopped mid-conversion: exit 130, one line, no traceback, no OUT.rrd and no
    temporary file; an existing OUT.rrd (with --force) is kept."""
    out = tmp_path / 'out.rrd'
    out.write_bytes(b'the user file')
    p = view(SAMPLE, '--save', out, '--force')
    lines: list = []
    assert read_until(p.stderr, r'^view: \d+/\d+ messages', lines), ''.join(lines)
    p.send_signal(sig)
    _, err = p.communicate(timeout=HANG)
    err = ''.join(lines) + err
    assert p.returncode == 130, err
    assert 'Traceback' not in err and 'Error' not in err
    assert f'stopped by {sig.name}' in err
    assert out.read_bytes() == b'the user file'
    assert sorted(x.name for x in tmp_path.iterdir()) == ['out.rrd']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_serve_keeps_serving_until_stopped_and_leaves_no_child(bag, sig):
    grpc, web = free_port(), free_port()
    p = view(bag[0], '--serve', '--port', grpc, '--web-port', web)
    lines: list = []
    try:
        m = read_until(p.stderr, r'server pid (\d+)', lines)
        assert m, ''.join(lines)
        server = int(m.group(1))
        assert read_until(p.stderr, r'200 frames served at .*Ctrl-C to stop', lines), \
            ''.join(lines)
        # the conversion is over and the web viewer still answers (it used to exit 0.6 s
        # after printing its URL)
        with urllib.request.urlopen(f'http://127.0.0.1:{web}/', timeout=10) as r:
            assert r.status == 200
        assert p.poll() is None and not gone(server)
        assert listening(grpc) == {'0100007F'} and listening(web) == {'0100007F'}
        p.send_signal(sig)
        _, err = p.communicate(timeout=HANG)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    err = ''.join(lines) + err
    assert p.returncode == 130, err  # the one signal rule (docs/hardening.md#signals)
    assert 'Traceback' not in err
    assert wait_until(lambda: gone(server), timeout=10)  # no orphaned rerun server
    assert not listening(grpc) and not listening(web)
