"""A real full disk for the tests."""
from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path


@contextlib.contextmanager
def small_disk(path: Path, size: str = '256k', read_only: bool = False):
    """A real full disk: a tmpfs of ``size`` mounted at ``path`` (needs root, as on the
    CI machine); ``read_only``: mounted read-only. Yields 'tmpfs', or 'none' where
    mounting is not permitted (then the directory is plain, and callers fall back to
    RLIMIT_FSIZE or skip)."""
    path.mkdir(parents=True, exist_ok=True)
    opts = f'size={size}' + (',ro' if read_only else '')
    res = subprocess.run(['mount', '-t', 'tmpfs', '-o', opts, 'tmpfs', str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        yield 'none'
        return
    try:
        yield 'tmpfs'
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)


def fill(path: Path) -> None:
    """Fill the file system under ``path`` with a file ``filler``: every later write there
    fails with ENOSPC."""
    fd = os.open(path / 'filler', os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b'\0' * 4096):
            pass
    except OSError:
        pass
    finally:
        os.close(fd)
