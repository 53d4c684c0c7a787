"""The one output path: every file or directory a command writes is checked here before
any work starts, and written here, atomically.

The rules (docs/hardening.md states them for users):
- an existing file is refused unless the command's --force is given;
- a symbolic link, a FIFO, a device or a socket is refused, and so is a path through a
  symbolically linked directory;
- names are checked for length and encoding (bridge_sim.io.paths) before any work;
- a file is written to a temporary name in its directory and renamed into place, so a
  full disk or a signal leaves nothing partial: the old file (if any) is as it was, the
  temporary file is removed, and the error is one line naming the file (exit status 1).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from bridge_sim.errors import BridgeSimError, IoError
from bridge_sim.io.paths import PathError, check_name, kind, refuse_links, shown


class OutputError(IoError, OSError):
    """An output could not be written although its checks passed (a full disk, a
    directory removed meanwhile): the work is lost, the inputs were fine (exit 1)."""

    exit_code = 1


def _nearest_existing(p: Path) -> Path:
    p = Path(os.path.abspath(p))
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def check_output_file(text, flag: str, *, force: bool = False, force_flag: str = '--force',
                      suffixes: tuple[str, ...] | None = None) -> Path:
    """The path a command will write a file to, checked before any work starts.

    Refused: an empty, overlong or non-UTF-8 name; a symbolic link (even a dangling
    one) or a path through a linked directory; a directory, FIFO, device or socket; an
    existing file unless ``force``; a suffix not in ``suffixes`` (e.g. ('.png',) where the
    format follows from it); a parent directory that does not exist or is not writable.
    """
    p = check_name(text, flag)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise PathError(f'{flag} {shown(str(p))}: the name must end in '
                        f'{" or ".join(suffixes)} (the format follows from it)')
    refuse_links(p, flag)
    if os.path.lexists(p):
        what = kind(os.lstat(p))
        if what == 'directory':
            raise PathError(f'{flag} {shown(str(p))} is a directory: give a file name inside it')
        if what != 'file':
            raise PathError(f'{flag} {shown(str(p))} is a {what}, not a regular file: give '
                            'the name of a file to create')
        if not force:
            raise PathError(f'{flag} {shown(str(p))} already exists: refusing to overwrite '
                            f'it; pass {force_flag} to replace it, or choose another name')
    parent = Path(os.path.abspath(p)).parent
    if not parent.is_dir():
        what = 'is not a directory' if os.path.lexists(parent) else 'does not exist'
        raise PathError(f'{flag} {shown(str(p))}: the directory {shown(str(parent))} {what}: '
                        'create it first or choose another path')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f'{flag} {shown(str(p))}: cannot write in {shown(str(parent))} '
                        '(permission denied): choose another directory')
    return p


def check_output_dir(text, flag: str, *, create: bool = True) -> Path:
    """A directory a command writes new files into: it exists or can be created, it is
    writable, and neither it nor a directory on the way is a symbolic link. Created now
    if ``create``."""
    p = check_name(text, flag)
    refuse_links(p, flag)
    if os.path.lexists(p):
        what = kind(os.lstat(p))
        if what != 'directory':
            raise PathError(f'{flag} {shown(str(p))} is a {what}, not a directory: give a '
                            'directory to write into')
    base = _nearest_existing(p)
    if not base.is_dir():
        raise PathError(f'{flag} {shown(str(p))}: {shown(str(base))} is not a directory: '
                        'choose another path')
    if not os.access(base, os.W_OK | os.X_OK):
        raise PathError(f'{flag} {shown(str(p))}: cannot write in {shown(str(base))} '
                        '(permission denied): choose another directory')
    if create:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f'{flag} {shown(str(p))}: cannot create the directory: '
                              f'{exc.strerror or exc}') from None
    return p


def _temporary(p: Path) -> Path:
    """A new, empty file beside ``p`` with the same suffix (matplotlib and numpy pick the
    format from it), created exclusively."""
    parent = p.parent if str(p.parent) else Path('.')
    for _ in range(100):
        tmp = parent / f'.{p.stem[:100]}.{secrets.token_hex(4)}.part{p.suffix}'
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise OutputError(f'cannot write {shown(str(p))}: no free temporary name in '
                      f'{shown(str(parent))}')


def _place(tmp: Path, p: Path, force: bool, flag: str) -> None:
    if force:
        if os.path.islink(p) or (os.path.lexists(p) and kind(os.lstat(p)) != 'file'):
            raise OutputError(f'{flag} {shown(str(p))} became a link or special file while '
                              'this command ran: not replaced; the output was not saved')
        os.replace(tmp, p)
        return
    try:
        os.link(tmp, p)  # fails if p appeared since the check: never overwrite
    except FileExistsError:
        raise OutputError(f'{flag} {shown(str(p))} appeared while this command ran: not '
                          'overwritten; the output was not saved') from None
    except OSError:  # no hard links on this file system
        if os.path.lexists(p):
            raise OutputError(f'{flag} {shown(str(p))} exists: not overwritten') from None
        os.replace(tmp, p)


@contextlib.contextmanager
def atomic_output(path, *, force: bool = False, flag: str = 'output') -> Iterator[Path]:
    """A temporary path to write to; on success it is moved to ``path`` (refusing to
    replace a file that appeared meanwhile unless ``force``). On any failure (OSError:
    OutputError naming ``path``) or interruption the temporary file is removed and
    ``path`` is untouched.

        with atomic_output(out / 'map.png', force=True) as tmp:
            fig.savefig(tmp)
    """
    p = Path(path)
    try:
        tmp = _temporary(p)
    except OSError as exc:
        raise OutputError(f'{flag} {shown(str(p))}: cannot write: '
                          f'{exc.strerror or exc}') from None
    try:
        yield tmp
        with open(tmp, 'rb+') as fh:
            os.fsync(fh.fileno())
        _place(tmp, p, force, flag)
    except OSError as exc:
        if isinstance(exc, BridgeSimError):
            raise
        raise OutputError(f'{flag} {shown(str(p))}: cannot write: {exc.strerror or exc}; '
                          'nothing was written') from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_file_atomic(path, data: str | bytes, *, force: bool = False,
                      flag: str = 'output') -> Path:
    """Write ``data`` through ``atomic_output``: a reader never sees half a file, and a
    failure leaves any old file as it was. Without ``force`` an existing ``path`` (even
    one created meanwhile) is never replaced."""
    raw = data.encode() if isinstance(data, str) else bytes(data)
    with atomic_output(path, force=force, flag=flag) as tmp, open(tmp, 'wb') as fh:
        fh.write(raw)
    return Path(path)


def finite_or_none(obj):
    """A document made JSON-safe: JSON has no inf or nan, so every non-finite float in
    ``obj`` (dicts, lists and tuples walked) becomes None, written as null; the one rule
    of every JSON file and document bridge-sim writes from numbers (analyze --json,
    calibrate --json, the twin's monitor/twin)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    return obj


def json_text(obj, **kw) -> str:
    """``obj`` as strict JSON text: every non-finite float written as null
    (``finite_or_none``), so no NaN or Infinity token reaches a file or a topic that a
    strict reader (JavaScript's JSON.parse, jq) refuses; ``kw`` goes to json.dumps."""
    return json.dumps(finite_or_none(obj), allow_nan=False, **kw)

