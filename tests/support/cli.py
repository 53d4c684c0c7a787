"""``bridge-sim ARGS`` run in the test's own process (issue 28: process starts were 43 %
of the suite's time). Where a test reads only the exit status, stdout and stderr, a
subprocess adds nothing; tests of signals, of the console script, of ROS processes and
of what a process leaves behind still start one."""
from __future__ import annotations

import subprocess


def run_cli(*argv, timeout: float = 300) -> subprocess.CompletedProcess:
    """``bridge-sim ARGV`` through ``bridge_sim.cli.main.main`` in this process, as a
    CompletedProcess (returncode, stdout, stderr). A traceback escaping main is exit 1
    with the traceback on stderr (as the process would show it); past ``timeout``
    seconds, subprocess.TimeoutExpired."""
    from tests.hostile.harness import run_in_process

    args = [str(a) for a in argv]
    rc, out, err = run_in_process(args, timeout=timeout)
    if rc == 'hang':
        raise subprocess.TimeoutExpired(['bridge-sim', *args], timeout, out, err)
    if rc == 'traceback':
        rc = 1
    return subprocess.CompletedProcess(['bridge-sim', *args], rc, out, err)
