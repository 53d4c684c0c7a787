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
