"""A real full disk for the tests."""
from __future__ import annotations

import contextlib
import subprocess
from pathlib import Path


@contextlib.contextmanager
def small_disk(path: Path, size: str = '256k'):
    """A real full disk: a tmpfs of ``size`` mounted at ``path`` (needs root, as on the
    CI machine). Yields 'tmpfs', or 'none' where mounting is not permitted (then the
    directory is plain, and callers fall back to RLIMIT_FSIZE or skip)."""
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        yield 'none'
        return
    try:
        yield 'tmpfs'
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)
