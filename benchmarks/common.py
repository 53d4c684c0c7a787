"""What the benchmarks share: the CPU their figures are reported with.

Imported by the scripts beside it (``from common import cpu_model``: a script's own
folder is first on sys.path when it runs).
"""
from __future__ import annotations

import platform


def cpu_model() -> str:
    """The CPU's model name, as lscpu shows it (Linux /proc/cpuinfo; elsewhere the
    platform's processor name, or 'unknown')."""
    try:
        with open('/proc/cpuinfo') as fh:
            for line in fh:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def rounds_against(script: str, child_flag: str, tree: str, measure, rounds: int,
                   say=print) -> tuple[list[dict], list[dict]]:
    """A measurement of this tree against the checkout ``tree``'s, rounds alternated in
    one run: ``script`` run again with ``child_flag`` and BENCH_BRIDGE_SIM_TREE=tree
    (the script puts that tree first on sys.path and prints its figures as the last
    line, one JSON object), then ``measure()`` here. Returns (theirs, mine), a dict a
    round each."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, BENCH_BRIDGE_SIM_TREE=tree)
    theirs, mine = [], []
    for r in range(rounds):
        out = subprocess.run([sys.executable, script, child_flag], env=env,
                             capture_output=True, text=True, check=True).stdout
        theirs.append(json.loads(out.splitlines()[-1]))
        mine.append(measure())
        say(f'   round {r + 1}: load average '
            + ' / '.join(f'{x:.1f}' for x in os.getloadavg()))
    return theirs, mine


def cpu_seconds(pid: int) -> float:
    """utime + stime of a live process [s] (Linux /proc), NaN once it is gone: CPU time,
    not wall time, since the machine is shared."""
    import os
    from pathlib import Path

    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return float('nan')


def rss_mb(pid: int) -> float:
    """The resident set of a live process [MiB] (VmRSS, Linux /proc), NaN if unknown."""
    from pathlib import Path

    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except (OSError, IndexError, ValueError):
        pass
    return float('nan')


def stop(proc, timeout: float = 20.0) -> None:
    """End a node started by a benchmark as a user would (SIGINT), killed if it has not
    exited after ``timeout`` seconds."""
    import signal
    import subprocess

    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def fmt(x, spec: str = '.1f', unit: str = '') -> str:
    """A figure in a report's table: ``x`` formatted by ``spec`` with ``unit``, or '-'
    for none (None, NaN, inf)."""
    import math

    return '-' if x is None or not math.isfinite(x) else f'{x:{spec}}{unit}'
