"""SIGTERM behaves as SIGINT (issue 22): status 130, nothing partial written, a Dask
cluster's worker processes stopped; and a full disk (a real tmpfs) during the work ends
in status 1 with one line naming the file and nothing partial. Real processes, real
signals, real mounts (the full-disk tests skip where mounting is not allowed)."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from support.disk import fill, small_disk

pytestmark = pytest.mark.slow

EXE = str(Path(sys.prefix) / 'bin' / 'bridge-sim')


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc)."""
    kids, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for t in Path(f'/proc/{p}/task').glob('*'):
            try:
                found = {int(c) for c in (t / 'children').read_text().split()}
            except OSError:
                continue
            todo.extend(found - kids)
            kids |= found
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().split(') ', 1)[1][0]
    except OSError:
        return False
    return state != 'Z'


def _default_sigint():
    """In the child: SIGINT back to its default. A shell's background job (a CI script
    run with '&') starts with SIGINT ignored, and Python then never installs its
    KeyboardInterrupt handler: the signal these tests send would be lost (seen: a sweep
    ran to the end after SIGINT in a CI run started that way)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv, env, marker: str, timeout: float = 60.0):
    p = subprocess.Popen([EXE, *argv], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True,
                         preexec_fn=_default_sigint)
    lines, t0 = [], time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
        if marker in line:
            return p, lines
    p.kill()
    pytest.fail(f'{argv[0]} never printed {marker!r}:\n{"".join(lines)[-2000:]}')


def _stop(p, sig=signal.SIGTERM, timeout=60.0):
    kids = _children(p.pid)
    p.send_signal(sig)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        pytest.fail('the command did not stop within 60 s of the signal')
    return p.returncode, out, kids


def test_sigterm_stops_continue_with_130_and_no_partial_file(tmp_path, subprocess_env):
    j, png = tmp_path / 'b.json', tmp_path / 'b.png'
    p, _ = _start(['continue', '--n-intervals', '64', '--json', str(j), '--png', str(png)],
                  subprocess_env, 'continue:')
    time.sleep(1.0)  # inside the continuation
    rc, out, _ = _stop(p)
    assert rc == 130, out[-2000:]
    assert 'Traceback' not in out
    assert list(tmp_path.iterdir()) == []  # no output, no temporary file


def test_sigterm_stops_a_dask_sweep_and_its_workers(tmp_path, subprocess_env):
    out_dir = tmp_path / 'sw'
    p, _ = _start(['sweep', '--out', str(out_dir), '--scheduler', 'local:1',
                   '--n-intervals', '16', '--dt', '0.02', '--wind', '30:40:4',
                   '--amplitude', '0.2:2:4', '--chunk-size', '2', '--max-time', '3000'],
                  subprocess_env, 'sweep:', timeout=120)
    time.sleep(1.0)
    rc, out, kids = _stop(p)
    assert rc == 130, out[-3000:]
    assert 'Traceback' not in out
    assert kids, 'the LocalCluster started no worker process'
    t0 = time.monotonic()
    while any(_alive(k) for k in kids) and time.monotonic() - t0 < 20:
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)], 'worker processes outlived the sweep'
    for f in out_dir.rglob('*'):  # every file there is whole: no temporary left
        assert '.part' not in f.name, f


@pytest.fixture
def full(tmp_path):
    d = tmp_path / 'full'
    with small_disk(d, '64k') as how:
        if how != 'tmpfs':
            pytest.skip('mounting a tmpfs is not allowed here')
        yield d


def test_full_disk_in_continue_is_one_line_exit_1_nothing_partial(full, subprocess_env):
    big = full / 'filler'
    with open(big, 'wb') as fh:  # leave about 4 KiB: the JSON of a branch is larger
        fh.write(b'\0' * (60 * 1024))
    res = subprocess.run([EXE, 'continue', '--n-intervals', '8', '--max-points', '30',
                          '--json', str(full / 'b.json')], env=subprocess_env,
                         capture_output=True, text=True, timeout=300)
    errors = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
    assert res.returncode == 1, res.stderr[-2000:]
    assert len(errors) == 1 and 'b.json' in errors[0] and 'No space left' in errors[0], \
        res.stderr[-2000:]
    assert sorted(p.name for p in full.iterdir()) == ['filler']


def test_full_disk_in_sweep_is_one_line_exit_1_nothing_partial(full, subprocess_env):
    (full / 'sw').mkdir()
    fill(full)  # fill it completely
    res = subprocess.run([EXE, 'sweep', '--out', str(full / 'sw'), '--n-intervals', '8',
                          '--dt', '0.05', '--wind', '30:40:2', '--amplitude', '0.2:1:2',
                          '--max-time', '60', '--no-progress'], env=subprocess_env,
                         capture_output=True, text=True, timeout=300)
    errors = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
    assert res.returncode == 1, res.stderr[-2000:]
    assert len(errors) == 1 and 'No space left' in errors[0], res.stderr[-2000:]
    assert 'None' not in errors[0]  # the file is named, never 'None'
    left = sorted(str(p.relative_to(full)) for p in full.rglob('*'))
    assert all('.part' not in name for name in left), left


def test_sigint_stops_a_threaded_sweep_without_running_the_rest(tmp_path, subprocess_env):
    """The thread-pool engine: SIGINT cancels the chunks not started (the running ones
    finish and are saved whole), exit 130, far fewer chunks cached than planned."""
    out_dir = tmp_path / 'sw'
    p, _ = _start(['sweep', '--out', str(out_dir), '--jobs', '1', '--n-intervals', '128',
                   '--wind', '30:40:6', '--amplitude', '0.2:2:6', '--chunk-size', '1'],
                  subprocess_env, 'sweep:')
    time.sleep(0.5)
    rc, out, _ = _stop(p, signal.SIGINT)
    assert rc == 130, out[-3000:]
    chunks = list((out_dir / 'chunks').glob('*.npz'))
    assert len(chunks) < 36, 'every chunk ran after the signal'
    assert not [f for f in out_dir.rglob('*') if '.part' in f.name]


def _listening(pids: set[int]) -> list[str]:
    """Local addresses of the TCP sockets that the processes ``pids`` listen on (ss)."""
    res = subprocess.run(['ss', '-ltnpH'], capture_output=True, text=True, timeout=10)
    out = []
    for line in res.stdout.splitlines():
        owners = {int(x) for x in re.findall(r'pid=(\d+)', line)}
        if owners & pids:
            out.append(line.split()[3])
    return out


def test_a_dask_sweep_listens_on_loopback_only_and_has_no_dashboard(tmp_path,
                                                                     subprocess_env):
    p, _ = _start(['sweep', '--out', str(tmp_path / 'sw'), '--scheduler', 'local:1',
                   '--n-intervals', '128', '--wind', '30:40:4', '--amplitude', '0.2:2:4',
                   '--chunk-size', '1'], subprocess_env, 'sweep:', timeout=120)
    try:
        time.sleep(0.5)
        addrs = _listening({p.pid} | _children(p.pid))
        assert addrs, 'the scheduler listens nowhere?'
        assert all(a.startswith('127.0.0.1:') for a in addrs), addrs
        assert not any(a.endswith(':8787') for a in addrs), addrs  # Dask's dashboard port
        import urllib.error
        import urllib.request

        for a in addrs:  # no listener serves a dashboard page
            try:
                urllib.request.urlopen(f'http://{a}/status', timeout=2)
                served = True
            except urllib.error.HTTPError:
                served = False  # an HTTP server without the dashboard's route
            except Exception:  # noqa: BLE001 - not HTTP at all (Dask's own comms)
                served = False
            assert not served, f'a dashboard at {a}'
    finally:
        rc, out, _ = _stop(p)
    assert rc == 130, out[-2000:]


def test_the_dashboard_is_refused_without_its_package_or_its_own_cluster(tmp_path):
    import importlib.util

    from bridge_sim.cli.main import main

    argv = ['sweep', '--out', str(tmp_path / 'sw'), '--dashboard', '8799']
    assert main(argv) == 2  # the thread pool has no dashboard
    if importlib.util.find_spec('bokeh') is None:
        assert main(argv + ['--scheduler', 'local:1']) == 2
    assert not (tmp_path / 'sw').exists()
