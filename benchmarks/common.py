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
