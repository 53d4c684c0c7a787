"""One signal rule (issues 29.4 and 31.8): SIGINT or SIGTERM at any moment of a long-running
command's start-up or run, imports included, gives exit status 130 and no traceback, its
files finalised; a signal after main returned gives 130 too (not -2 or -15); Dask workers
stop quietly on Ctrl-C (SIGINT to the whole process group, as a terminal sends it).
Real processes, real signals."""
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from support.ros import wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.prefix) / 'bin'
SAMPLE = next((REPO / 'recordings' / 'samples').glob('*'), None)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background shell job ignores it


def _commands(tmp: Path) -> dict:
    return {
        'run': ['bridge-sim', 'run'],
        'bridge_node': ['bridge_node'],
        'record': ['bridge-sim', 'record', '-o', str(tmp / 'bag')],
        'replay': ['bridge-sim', 'replay', str(SAMPLE), '--wait', '0', '--loop'],
        'monitor': ['bridge-sim', 'monitor'],
        'wind': ['bridge-sim', 'wind', 'constant', '30', '--quiet'],
        # 900 members of 30000 s: minutes of work (36 of 3000 s ended in 0.8 s on an
        # idle core, before the 4 s moment)
        'sweep': ['bridge-sim', 'sweep', '--out', str(tmp / 'sw'), '--n-intervals', '16',
                  '--dt', '0.02', '--wind', '30:40:30', '--amplitude', '0.2:2:30',
                  '--max-time', '30000'],
        'demo': ['bridge-sim', 'demo', '--quick', '--out', str(tmp / 'demo')],
        # a logger CSV of two winds (written first, _prepare), then 100000 posterior
        # samples: minutes of work
        'calibrate': ['bridge-sim', 'calibrate', str(tmp / 'logger.csv'), '--config',
                      str(REPO / 'bridge_sim' / 'config' / 'case_study.yaml'),
                      '--samples', '100000', '--out', str(tmp / 'c.yaml')],
    }


def _prepare(command: str, work: Path) -> None:
    """The input files a command's line names."""
    if command == 'calibrate':
        from bridge_sim.physics.model.params import BridgeParams
        from support.sensors import stepped_csv

        p = BridgeParams.case_study()
        stepped_csv(work / 'logger.csv', p, (0.25 * p.span, 0.4 * p.span, 0.7 * p.span),
                    (0.5, 0.8), hold_s=1200.0)


def _catches_sigterm(pid: int) -> bool:
    """bridge_sim's handlers are in place (/proc: SIGTERM among the caught signals; the
    interpreter alone catches only SIGINT)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('SigCgt:'):
                return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    except OSError:
        pass
    return False


def _run_and_signal(argv, env, sig, delay_s):
    """Start ``argv``; ``delay_s`` after its handlers are installed (the first thing the
    console script does: what comes before is the interpreter's own start), signal it."""
    p = subprocess.Popen([str(BIN / argv[0]), *argv[1:]], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, preexec_fn=_default_sigint)
    wait_until(lambda: _catches_sigterm(p.pid) or p.poll() is not None, 30, step=0.005)
    time.sleep(delay_s)
    signalled = p.poll() is None
    if signalled:
        p.send_signal(sig)
    out = _output_within(p, 90, f'{argv} after {sig.name}')
    return p.returncode, out, signalled


def _output_within(p, timeout_s: float, what: str) -> str:
    """``p``'s output once it ends; killed and failed (with its last output) if it
    is still running ``timeout_s`` later (a deadline against a hang, not a measurement)."""
    try:
        return p.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        p.kill()
        out = p.communicate()[0]
        pytest.fail(f'{what}: did not stop within {timeout_s:g} s:\n{out[-2000:]}')


@pytest.mark.parametrize('command', list(_commands(Path('/'))))
def test_a_signal_at_any_moment_exits_130_without_a_traceback(command, tmp_path,
                                                              subprocess_env):
    """Three moments per command, counted from its handlers' installation: during the
    imports (0-0.3 s), during start-up (0.3-2 s) and while running (4 s); SIGINT and
    SIGTERM alternate, the moments are drawn (the seed is in the failure message)."""
    if command == 'replay' and SAMPLE is None:
        pytest.skip('no sample recording in recordings/samples')
    seed = random.randrange(10**6)
    rng = random.Random(seed)
    moments = [rng.uniform(0.0, 0.3), rng.uniform(0.3, 2.0), 4.0]
    for k, delay in enumerate(moments):
        sig = (signal.SIGINT, signal.SIGTERM)[(k + seed) % 2]
        work = tmp_path / f'm{k}'
        work.mkdir()
        _prepare(command, work)
        rc, out, signalled = _run_and_signal(_commands(work)[command], subprocess_env, sig,
                                             delay)
        what = f'{command}: {sig.name} at {delay:.2f} s (seed {seed}):\n{out[-3000:]}'
        # a command that finished before the moment was not signalled: it exits 0
        assert rc == (130 if signalled else 0), what
        assert 'Traceback' not in out and 'Error:' not in out.replace('error:', ''), what
        for part in work.rglob('*.part'):
            pytest.fail(f'{part} left behind: {what}')
        if command == 'record' and (work / 'bag').exists():  # finalised: mcap reads it
            from mcap.reader import make_reader

            mcaps = list((work / 'bag').glob('*.mcap'))
            assert mcaps, what
            with open(mcaps[0], 'rb') as fh:
                assert make_reader(fh).get_summary() is not None, what


LATE = """
import os, signal, sys, time
from bridge_sim import signals
signals.install()
status = signals.finish(0)   # main has returned 0
{after}
sys.exit(status)
"""


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('after', [
    # a signal while Python still runs code (an exit hook, a thread join)
    'os.kill(os.getpid(), getattr(signal, SIG)); time.sleep(2)',
    # one sent from an exit hook, while the interpreter is tearing down
    'import atexit; atexit.register(lambda: os.kill(os.getpid(), getattr(signal, SIG)))',
])
def test_a_signal_after_main_returned_exits_130(sig, after):
    code = LATE.format(after=after.replace('SIG', repr(sig)))
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 130, res.stderr
    assert 'Traceback' not in res.stderr


def _dask_sweep(tmp_path, env):
    return subprocess.Popen(
        [str(BIN / 'bridge-sim'), 'sweep', '--out', str(tmp_path / 'sw'), '--scheduler',
         'local:2', '--n-intervals', '32', '--dt', '0.02', '--wind', '30:40:40',
         '--amplitude', '0.2:2:40', '--chunk-size', '2', '--max-time', '20000'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True, preexec_fn=_default_sigint)


def _group(pgid: int) -> list[int]:
    """The live processes of process group ``pgid`` (from /proc)."""
    found = []
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / 'stat').read_text().rsplit(') ', 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != 'Z':
            found.append(int(d.name))
    return found


def _worker_in_its_imports(pgid: int) -> bool:
    """A process of group ``pgid`` is a fresh multiprocessing interpreter (a Dask worker)
    whose SIGINT is caught (/proc SigCgt): Python's own KeyboardInterrupt handler, set
    at its start, before its quiet_worker preload ignores the signal (a second of
    imports on an idle core)."""
    for k in _group(pgid):
        try:
            if b'spawn_main' not in Path(f'/proc/{k}/cmdline').read_bytes():
                continue
            for line in Path(f'/proc/{k}/status').read_text().splitlines():
                if line.startswith('SigCgt:') and int(line.split()[1], 16) & 1 << (
                        signal.SIGINT - 1):
                    return True
        except OSError:
            pass
    return False


def test_ctrl_c_while_the_dask_cluster_starts_is_quiet(tmp_path, subprocess_env):
    """Ctrl-C (SIGINT to the process group) while a worker process is in its imports,
    before its quiet_worker preload: it printed KeyboardInterrupt
    tracebacks from those imports, and the sweep, interrupted inside the cluster's
    start, 'Task exception was never retrieved ... Nanny failed to start' (5 runs of 12
    at load 11-24). Now: exit 130, nothing but the sweep's own lines, and every process
    of the group gone (workers, nannies' children, the resource tracker)."""
    p = _dask_sweep(tmp_path, subprocess_env)
    try:
        assert wait_until(lambda: _worker_in_its_imports(p.pid) or p.poll() is not None,
                          120, step=0.005), 'no worker process was seen in its imports'
        os.killpg(p.pid, signal.SIGINT)
        out = _output_within(p, 120, 'sweep --scheduler local:2 after Ctrl-C at its start')
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    assert p.returncode == 130, out[-3000:]
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out[-3000:]
    assert ' - ERROR - ' not in out and 'never retrieved' not in out, out[-3000:]
    # a deadline against a process left behind, not a measurement
    assert wait_until(lambda: not _group(p.pid), 60), f'left running: {_group(p.pid)}'


def test_ctrl_c_stops_a_dask_sweep_and_its_workers_quietly(tmp_path, subprocess_env):
    """SIGINT to the process group (a terminal's Ctrl-C) while the workers run chunks:
    they get it too (and ignore it: the sweep closes them). Closing the cluster cancels
    the scheduler's work in flight, which distributed logged as 'ERROR' with a
    CancelledError traceback (8 runs of 15 at load 20-27); the sweep's own process says
    nothing of it now, and no process of the group is left."""
    p = _dask_sweep(tmp_path, subprocess_env)
    lines = []
    assert wait_until(lambda: lines.append(p.stdout.readline()) or 'sweep:' in lines[-1],
                      120, step=0), ''.join(lines)
    # the workers run chunks (1600 members: 144 took 2.5 s on an idle core, a minute
    # under load; this is well past the moment on any machine)
    time.sleep(3.0)
    os.killpg(p.pid, signal.SIGINT)
    try:
        out = ''.join(lines) + _output_within(p, 120, 'sweep --scheduler local:2 after '
                                              'Ctrl-C')
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    assert p.returncode == 130, out[-3000:]
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out[-3000:]
    assert ' - ERROR - ' not in out, out[-3000:]  # distributed's log of a cut heartbeat
    assert wait_until(lambda: not _group(p.pid), 60), f'left running: {_group(p.pid)}'


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_a_real_commands_last_moments_exits_130_or_0(sig, tmp_path,
                                                                   subprocess_env):
    """A real short command (analyze: its report printed, then main returns, the exit hooks
    run, the interpreter ends), signalled at drawn moments after its last line: the
    status is 130 when the signal found it alive, 0 only when it had already ended, never
    -2/-15 and never a traceback (the LATE cases above hold the rule in a bare script)."""
    rng = random.Random(31)
    for k in range(6):
        p = subprocess.Popen([str(BIN / 'bridge-sim'), 'analyze'], env=subprocess_env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=_default_sigint)
        for line in p.stdout:  # its last line: stdout (a pipe) is flushed as main ends
            if line.startswith('  assembled bridge damping ratios'):
                break
        time.sleep(rng.choice([0.0, 0.0005, 0.002, 0.01]) if k else 0.0)
        try:
            p.send_signal(sig)
            sent = True
        except ProcessLookupError:
            sent = False
        _, err = p.communicate(timeout=60)
        assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err[-2000:]
        # 0 only if it ended before the signal (a process that is exiting may be gone
        # between the last line and the kill: no assertion on how fast the machine is)
        assert p.returncode in (0, 130), (p.returncode, err[-2000:])
        assert sent or p.returncode == 0


#: what rclpy's C++ EventsExecutor logs when an exception leaves a callback
_CALLBACK_ESCAPE = ("Exception in '", 'Error occurred at:', '[FATAL]')


def _foxglove_round(env, pause_s: float, sig) -> tuple[int, str]:
    """`bridge-sim run --foxglove` with six clients subscribed to every channel (every
    other one never reading), signalled ``pause_s`` after they receive."""
    import socket

    from support.foxglove_ws import FoxgloveClient

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    p = subprocess.Popen([str(BIN / 'bridge-sim'), 'run', '--foxglove', '--foxglove-port',
                          str(port), '--ros-args', '-p', 'sensors:=true', '-p',
                          'real_time_factor:=10.0'], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, preexec_fn=_default_sigint)
    clients = []

    def connect():
        try:
            clients.append(FoxgloveClient('127.0.0.1', port))
        except OSError:
            pass
        return len(clients) == 6 or p.poll() is not None

    try:
        assert wait_until(connect, 60, step=0.2), f'{len(clients)} clients connected'
        assert wait_until(lambda: all(len(c.by_topic) >= 10 for c in clients), 60)
        for i, c in enumerate(clients):
            for topic in list(c.by_topic):
                c.subscribe(topic)
            if i % 2:
                c.stop_reading()
        assert wait_until(lambda: len(clients[0].messages) > 100, 60)
        time.sleep(pause_s)
        p.send_signal(sig)
        out = _output_within(p, 90, f'run --foxglove after {sig.name}')
    finally:
        for c in clients:
            c.close()
        if p.poll() is None:
            p.kill()
            p.communicate()
    return p.returncode, out


def test_ctrl_c_with_foxglove_clients_connected_is_quiet(subprocess_env):
    """Ctrl-C on `bridge-sim run --foxglove` with six real Foxglove clients subscribed to
    every channel (three never reading), at a drawn moment, three times, SIGINT and
    SIGTERM: exit 130 with nothing but the node's own lines. A KeyboardInterrupt raised
    in the tick's timer, or a publish failing once the context was shut down, escaped
    the callback and rclpy's EventsExecutor logged it as FATAL with its stack (4 runs of
    12 before; now a signal stops the spin between two spans and a callback returns
    quietly during the shutdown)."""
    seed = random.randrange(10**6)
    rng = random.Random(seed)
    for k in range(3):
        sig = (signal.SIGINT, signal.SIGTERM)[(k + seed) % 2]
        rc, out = _foxglove_round(subprocess_env, rng.uniform(0.0, 2.0), sig)
        what = f'{sig.name}, round {k} (seed {seed}):\n{out[-3000:]}'
        assert rc == 130, what
        assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, what
        assert not any(s in out for s in _CALLBACK_ESCAPE), what
