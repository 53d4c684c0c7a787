"""The hostile tiers' harness: run a command in this process with a hang guard, and judge
its stderr (tests/test_hostile.py, tests/test_hostile_generated.py)."""
from __future__ import annotations

import contextlib
import io
import os
import signal
import traceback

INPROC_TIMEOUT_S = 10
MAX_ERROR_LINE = 600


class Hang(BaseException):
    """Raised by SIGALRM in an in-process case that ran too long (BaseException: no
    command's `except Exception` swallows it)."""


def _on_alarm(signum, frame):
    raise Hang


def run_in_process(argv: list[str], timeout: float = INPROC_TIMEOUT_S):
    """(exit code or 'hang'/'traceback', stdout, stderr) of main(argv) in this process;
    'hang' past ``timeout`` seconds. The environment is put back afterwards: a command
    sets what its own process needs (bridge_sim.ros.dds: the DDS discovery range)."""
    from bridge_sim.cli.main import main

    environ = dict(os.environ)
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else 1
            except Hang:
                rc = 'hang'
            except BaseException:  # noqa: BLE001 - the point: anything escaping main
                rc = 'traceback'
                traceback.print_exc(file=err)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        if os.environ != environ:
            os.environ.clear()
            os.environ.update(environ)
    return rc, out.getvalue(), err.getvalue()


def _is_refusal(err: str, *, ros_logs: bool, reading: bool = False) -> str | None:
    """None if ``err`` is a clean one-line refusal, else what is wrong with it. With
    ``reading`` (a damaged recording: the damage is found while reading it), warnings and
    progress lines may precede the error."""
    if 'Traceback' in err:
        return 'a traceback'
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ': error: ' in ln]
    if len(errors) != 1:
        return f'{len(errors)} error lines'
    if not errors[0].startswith('bridge-sim'):
        return 'the error line does not start with bridge-sim'
    if len(errors[0]) > MAX_ERROR_LINE:
        return f'an error line of {len(errors[0])} characters'
    for ln in lines:
        if ln in errors or ln.startswith(('usage:', ' ')):
            continue
        if ros_logs and ln.startswith('['):
            continue
        if reading:  # warnings about skipped chunks, progress lines
            continue
        return f'an extra line: {ln[:100]!r}'
    return None




def judge(rc, err) -> str | None:
    """None if (rc, err) is an acceptable outcome, else what is wrong."""
    if rc not in (0, 1, 2, 130):
        return f'ended with {rc!r}'
    if 'Traceback' in err:
        return 'a traceback'
    errors = [ln for ln in err.splitlines() if ': error: ' in ln]
    if rc == 0:
        return f'exit 0 with an error line: {errors[0][:200]!r}' if errors else None
    return _is_refusal(err, ros_logs=False, reading=True)
