"""start_viewer and Viewer: real rerun servers and files, no process left behind."""
from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip('rerun')
from msgs_adapter.rerun import (  # noqa: E402
    RerunSink,
    Viewer,
    ViewerError,
    start_viewer,
    viewer_process,
)
from msgs_adapter.rerun.viewer import ServerProcess  # noqa: E402
from support.rerun import feed, free_port, gone, listening, simulate, verify
from support.ros import wait_until

pytestmark = pytest.mark.slow


def quiet(_):
    pass


@pytest.mark.parametrize('args, match', [
    (('show',), 'viewer mode must be one of'),
    (('save',), 'needs a file path'),
    (('save', 'out.txt'), r'must end in \.rrd'),
    (('save', '/no/such/dir/out.rrd'), 'does not exist'),
    (('connect', 'http://localhost:9876'), 'rerun\\+http://HOST:PORT/proxy'),
    (('connect', 'rerun+http://:9876/proxy'), 'no host'),
])
def test_start_viewer_rejects_bad_requests(args, match):
    with pytest.raises(ViewerError, match=match):
        start_viewer(*args, announce=quiet)


def test_save_refuses_symlinks_and_directories(tmp_path):
    link = tmp_path / 'link.rrd'
    link.symlink_to(tmp_path / 'elsewhere' / 'target.rrd')  # dangling
    with pytest.raises(ViewerError, match='symbolic link: refusing to write through it'):
        start_viewer('save', str(link), announce=quiet)
    assert not (tmp_path / 'elsewhere').exists()
    real = tmp_path / 'real.rrd'
    real.write_bytes(b'keep')
    link2 = tmp_path / 'link2.rrd'
    link2.symlink_to(real)
    with pytest.raises(ViewerError, match='symbolic link'):
        start_viewer('save', str(link2), announce=quiet)
    assert real.read_bytes() == b'keep'
    (tmp_path / 'dir.rrd').mkdir()
    with pytest.raises(ViewerError, match='not a regular file'):
        start_viewer('save', str(tmp_path / 'dir.rrd'), announce=quiet)


def test_atomic_save_replaces_only_on_success(tmp_path, bridge):  # noqa: F811
    out = tmp_path / 'out.rrd'
    out.write_bytes(b'the user file')
    items = simulate(*bridge, 5)
    # a failed run (an exception inside the with block): the user's file is untouched,
    # and the temporary file is gone
    with pytest.raises(RuntimeError, match='conversion failed'):
        with start_viewer('save', str(out), announce=quiet, atomic=True) as viewer:
            sink = RerunSink(viewer, *bridge)
            feed(sink, items)
            assert out.read_bytes() == b'the user file'  # nothing written there yet
            raise RuntimeError('conversion failed')
    assert out.read_bytes() == b'the user file'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.rrd']
    # a successful one: renamed over it, complete, with the usual permissions
    viewer = start_viewer('save', str(out), announce=quiet, atomic=True)
    parts = [p for p in tmp_path.iterdir() if p.name.endswith('.rrd.part')]
    assert len(parts) == 1 and parts[0].name.startswith('.out.')
    sink = RerunSink(viewer, *bridge)
    feed(sink, items)
    sink.close()  # closes the viewer: flush, rename
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.rrd']
    verify(out)
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_spawn_without_display_says_what_to_do(monkeypatch):
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    with pytest.raises(ViewerError, match="no display.*'save PATH.rrd'"):
        start_viewer('spawn')


def test_connect_to_an_absent_viewer_fails_with_a_clear_message():
    port = free_port()  # nothing listens there
    with pytest.raises(ViewerError, match=f'no Rerun viewer is listening at rerun\\+http://'
                                          f'127.0.0.1:{port}/proxy'):
        start_viewer('connect', f'rerun+http://127.0.0.1:{port}/proxy', announce=quiet,
                     connect_timeout=0.5)


def test_connect_streams_to_a_running_server(bridge):  # noqa: F811
    port = free_port()
    server = ServerProcess(['--serve-grpc', '--bind', '127.0.0.1', '--port', str(port)],
                           '127.0.0.1', [port], timeout=15)
    try:
        lines = []
        viewer = start_viewer('connect', f'rerun+http://127.0.0.1:{port}/proxy',
                              announce=lines.append)
        assert viewer.server is None  # not ours to stop
        sink = RerunSink(viewer, *bridge)
        feed(sink, simulate(*bridge, 5))
        sink.close()  # flush within its timeout: the server took the data
        assert lines == [f'rerun: streaming to rerun+http://127.0.0.1:{port}/proxy']
        assert server.running()
    finally:
        server.stop()
    assert gone(server.pid)


def test_serve_binds_localhost_only_and_stops(bridge):  # noqa: F811
    grpc, web = free_port(), free_port()
    lines = []
    viewer = start_viewer('serve', grpc_port=grpc, web_port=web, announce=lines.append)
    proc = viewer_process(viewer)
    sink = None
    try:
        assert isinstance(viewer, Viewer) and proc is not None and proc.poll() is None
        assert listening(grpc) == {'0100007F'}  # 127.0.0.1, nothing else
        assert listening(web) == {'0100007F'}
        assert lines and f'http://127.0.0.1:{web}/' in lines[0]
        assert f'server pid {proc.pid}' in lines[0]
        with pytest.raises(ViewerError, match=f'port {grpc} on 127.0.0.1 is in use'):
            start_viewer('serve', grpc_port=grpc, web_port=free_port(), announce=quiet)
        sink = RerunSink(viewer, *bridge)
        feed(sink, simulate(*bridge, 5))
    finally:
        if sink is not None:
            sink.close()  # flushes, disconnects and stops the server it started
        else:
            viewer.close()
    assert proc.poll() is not None
    assert listening(grpc) == set() and listening(web) == set()  # no server left behind


def test_a_dropped_viewer_stops_its_server():
    grpc, web = free_port(), free_port()
    viewer = start_viewer('serve', grpc_port=grpc, web_port=web, announce=quiet)
    pid = viewer.server.pid
    assert not gone(pid)
    del viewer
    gc.collect()
    assert wait_until(lambda: gone(pid), timeout=10)


def test_server_dies_with_its_parent_even_on_sigkill(tmp_path):
    """The server is told to die with its parent (PR_SET_PDEATHSIG), so a SIGKILLed
    bridge-sim leaves no rerun server behind."""
    grpc, web = free_port(), free_port()
    code = ('import sys, time\n'
            'from msgs_adapter.rerun import start_viewer\n'
            f"v = start_viewer('serve', grpc_port={grpc}, web_port={web}, "
            'announce=lambda s: None)\n'
            'print(v.server.pid, flush=True)\n'
            'time.sleep(600)\n')
    parent = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                              cwd=Path(__file__).resolve().parent.parent)
    try:
        pid = int(parent.stdout.readline())
        assert not gone(pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        assert wait_until(lambda: gone(pid), timeout=10)
        assert wait_until(lambda: not listening(grpc) and not listening(web), timeout=10)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
