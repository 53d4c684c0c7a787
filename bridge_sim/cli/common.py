"""What the bridge-sim commands share: argument types with ranges, ROS name checks, output
files that are never overwritten by surprise, progress lines and signal handling.

Every check here runs while the arguments are parsed or right after, before any work
starts, and fails with one line that names the argument, says what is wrong and what to do:
argparse types raise ``argparse.ArgumentTypeError`` (argparse prints the usage and
``bridge-sim CMD: error: argument --x: ...``, exit 2); the other checks raise
``BridgeSimError`` (``bridge-sim CMD: error: ...``, exit 2). No import here is heavier
than the standard library.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bridge_sim.errors import BridgeSimError, CliError

ECHO_LIMIT = 60  # characters of a user's value an error message repeats, at most


def shown(value, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters: an error never echoes a whole input."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + '...' + text[-1]


# --- numbers --------------------------------------------------------------------------------
def _bounds_text(lo, hi, lo_open, hi_open, unit) -> str:
    u = f' {unit}' if unit else ''
    if lo is not None and hi is not None:
        return f'in {"(" if lo_open else "["}{lo:g}, {hi:g}{")" if hi_open else "]"}{u}'
    if lo is not None:
        return f'{">" if lo_open else ">="} {lo:g}{u}'
    if hi is not None:
        return f'{"<" if hi_open else "<="} {hi:g}{u}'
    return 'finite'


def check_float(name: str, value: float, lo: float | None = None, hi: float | None = None, *,
                lo_open: bool = False, hi_open: bool = False, unit: str = '') -> float:
    """``value`` if finite and within the bounds, else BridgeSimError naming ``name``."""
    if not (isinstance(value, (int, float)) and not isinstance(value, bool)):
        raise CliError(f'{name} must be a number, got {shown(value)}')
    v = float(value) + 0.0  # -0.0 -> 0.0
    ok = math.isfinite(v)
    ok = ok and (lo is None or (v > lo if lo_open else v >= lo))
    ok = ok and (hi is None or (v < hi if hi_open else v <= hi))
    if not ok:
        raise CliError(f'{name} must be {_bounds_text(lo, hi, lo_open, hi_open, unit)}'
                             f', got {value:g}')
    return v


def real(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
         hi_open: bool = False, unit: str = '', hint: str = '') -> Callable[[str], float]:
    """An argparse ``type``: a finite float within the bounds (NaN, inf, 1e400 refused);
    ``hint`` (why the bounds, what to do) is added to the message."""
    want = _bounds_text(lo, hi, lo_open, hi_open, unit)
    tail = f' ({hint})' if hint else ''

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a number {want}, got {shown(text)}{tail}') from None
        try:
            return check_float('value', v, lo, hi, lo_open=lo_open, hi_open=hi_open,
                               unit=unit)
        except BridgeSimError:
            raise argparse.ArgumentTypeError(
                f'must be {want}, got {shown(text)}{tail}') from None

    parse.__name__ = 'number'
    return parse


def integer(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: a decimal integer within [lo, hi] (no '3.0', no 10**5000)."""
    want = ('an integer' + (f' in [{lo}, {hi}]' if lo is not None and hi is not None else
                            f' >= {lo}' if lo is not None else f' <= {hi}' if hi is not None
                            else ''))

    def parse(text: str) -> int:
        t = text.strip()
        if not re.fullmatch(r'[+-]?[0-9]{1,40}', t):
            raise argparse.ArgumentTypeError(f'expected {want}, got {shown(text)}')
        v = int(t)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f'must be {want}, got {shown(text)}')
        return v

    parse.__name__ = 'integer'
    return parse


# --- ROS names ------------------------------------------------------------------------------
_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
NAME_MAX = 255  # rmw's limit on a namespace (a topic's fully qualified name is longer)


def check_namespace(text: str, flag: str = '--namespace') -> str:
    """A ROS namespace, made absolute ('bridge1' -> '/bridge1'), or BridgeSimError saying
    which rule it breaks (the rules of rmw_validate_namespace)."""
    if not isinstance(text, str) or not text:
        raise CliError(f"{flag}: empty namespace: give '/' or a name like "
                             '/bridge1'.lstrip(': '))
    ns = text if text.startswith('/') else '/' + text
    why = None
    if len(ns) > NAME_MAX:
        why = f'longer than {NAME_MAX} characters'
    elif ns != '/' and ns.endswith('/'):
        why = "ends with '/'"
    elif '//' in ns:
        why = "holds '//'"
    elif ns != '/' and not re.fullmatch(rf'(/{_TOKEN})+', ns):
        bad = re.search(r'[^A-Za-z0-9_/]', ns)
        why = (f'holds {shown(bad.group())}: only letters, digits and _ are allowed' if bad
               else 'has a part that starts with a digit')
    if why:
        raise CliError(f'{flag} {shown(text)}'.strip() + ' is not a valid ROS namespace: it '
                             f'{why} '
                             "(example: /bridge1; '/' is the root)")
    return ns


def namespace(text: str) -> str:
    """An argparse ``type`` for a ROS namespace (see ``check_namespace``)."""
    try:
        return check_namespace(text, '')
    except BridgeSimError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip(' :')) from None


def check_topic(text: str, flag: str = '--topics') -> str:
    """A ROS topic name (absolute, relative or ~/private), or BridgeSimError."""
    if not isinstance(text, str) or not text:
        raise CliError(f'{flag}: empty topic name: give a name like /deck/displacement')
    body = text[2:] if text.startswith('~/') else text[1:] if text.startswith('/') else text
    if len(text) > NAME_MAX or not re.fullmatch(rf'{_TOKEN}(/{_TOKEN})*', body):
        raise CliError(f'{flag} {shown(text)} is not a valid ROS topic name: use '
                             'letters, digits and _ in parts separated by /, no part '
                             'starting with a digit (example: /deck/displacement)')
    return text


def check_node_name(text: str, flag: str = '--name') -> str:
    """A ROS node name (one token), or BridgeSimError."""
    if not isinstance(text, str) or len(text) > NAME_MAX or not re.fullmatch(_TOKEN, text):
        raise CliError(f'{flag} {shown(text)} is not a valid ROS node name: letters, '
                             'digits and _, not starting with a digit (example: bridge_sim)')
    return text


# --- files ----------------------------------------------------------------------------------
def _nearest_existing(p: Path) -> Path:
    p = Path(os.path.abspath(p))
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def check_output_file(text: str | os.PathLike | None, flag: str, *, force: bool = False,
                      force_flag: str = '--force') -> Path:
    """The path a command will write a file to, checked before any work starts.

    Refused: an empty name; a symbolic link (even a dangling one: a write would land
    elsewhere); a directory, device or FIFO; an existing file unless ``force``; a parent
    directory that does not exist or is not writable.
    """
    if text is None or not str(text).strip():
        raise CliError(f'{flag}: empty file name: give a path like out/report.json')
    p = Path(text)
    if p.is_symlink():
        raise CliError(f'{flag} {p} is a symbolic link: refusing to write through it; '
                             'give the real path')
    if p.exists():
        st = p.stat()
        if stat.S_ISDIR(st.st_mode):
            raise CliError(f'{flag} {p} is a directory: give a file name inside it')
        if not stat.S_ISREG(st.st_mode):
            raise CliError(f'{flag} {p} is not a regular file (a device or FIFO): give '
                                 'the name of a file to create')
        if not force:
            raise CliError(f'{flag} {p} already exists: refusing to overwrite it; pass '
                                 f'{force_flag} to replace it, or choose another name')
    parent = Path(os.path.abspath(p)).parent
    if not parent.is_dir():
        what = 'is not a directory' if os.path.lexists(parent) else 'does not exist'
        raise CliError(f'{flag} {p}: the directory {parent} {what}: create it first '
                             f'(mkdir -p {parent}) or choose another path')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f'{flag} {p}: cannot write in {parent} (permission denied): '
                             'choose another directory')
    return p


def check_output_dir(text: str | os.PathLike | None, flag: str, *, create: bool = True) -> Path:
    """A directory a command writes new files into: it exists (a symbolic link to a
    directory is fine) or can be created, and is writable. Created now if ``create``."""
    if text is None or not str(text).strip():
        raise CliError(f'{flag}: empty directory name: give a path like recordings')
    p = Path(text)
    if os.path.lexists(p) and not p.exists():
        raise CliError(f'{flag} {p} is a dangling symbolic link: give a real directory')
    if p.exists() and not p.is_dir():
        raise CliError(f'{flag} {p} is not a directory: give a directory to write into')
    base = _nearest_existing(p)
    if not base.is_dir():
        raise CliError(f'{flag} {p}: {base} is not a directory: choose another path')
    if not os.access(base, os.W_OK | os.X_OK):
        raise CliError(f'{flag} {p}: cannot write in {base} (permission denied): '
                             'choose another directory')
    if create:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CliError(f'{flag} {p}: cannot create the directory: '
                                 f'{exc.strerror or exc}') from None
    return p


def write_file_atomic(path: str | os.PathLike, data: str | bytes, *, force: bool = False,
                      flag: str = 'output') -> Path:
    """Write ``data`` to a temporary file beside ``path``, then move it into place: a
    reader never sees half a file, and a failure leaves any old file as it was. Without
    ``force`` an existing ``path`` (even one created meanwhile) is never replaced."""
    p = Path(path)
    raw = data.encode() if isinstance(data, str) else bytes(data)
    fd, tmp = tempfile.mkstemp(prefix=f'.{p.name}.', suffix='.tmp', dir=p.parent or '.')
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        if force:
            os.replace(tmp, p)
        else:
            try:
                os.link(tmp, p)  # fails if p appeared since the check: never overwrite
            except FileExistsError:
                raise CliError(f'{flag} {p} appeared while this command ran: not '
                                     f'overwritten; the output was not saved') from None
            except OSError:  # no hard links on this file system
                if os.path.lexists(p):
                    raise CliError(f'{flag} {p} exists: not overwritten') from None
                os.replace(tmp, p)
    except OSError as exc:
        raise CliError(f'{flag} {p}: cannot write: {exc.strerror or exc}') from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return p


# --- progress and signals -------------------------------------------------------------------
class Progress:
    """Prints a line at most every ``every_s`` seconds (of ``clock``, monotonic by default).

        prog = Progress(5.0)
        prog.maybe(lambda: f't = {t:.0f} s')   # the text is built only when printed
    """

    def __init__(self, every_s: float = 5.0, *, stream=None, quiet: bool = False,
                 clock: Callable[[], float] = time.monotonic):
        self.every_s, self.quiet, self.clock = every_s, quiet, clock
        self.stream = stream
        self._last = -math.inf

    def maybe(self, text: Callable[[], str], force: bool = False) -> bool:
        now = self.clock()
        if self.quiet or not (force or now - self._last >= self.every_s):
            return False
        self._last = now
        print(text(), file=self.stream or sys.stdout, flush=True)
        return True


SIGNAL_EXIT = 130  # exit status after a clean stop on SIGINT or SIGTERM


class StopSignals:
    """SIGINT and SIGTERM handled the same way: the first one only sets ``signum`` (the
    command's loop sees ``stopped``, finalises its files and returns ``SIGNAL_EXIT``), so no
    exception lands in the middle of a file write; the ``force_after``-th one (default the
    third) stops the process at once.

        with StopSignals() as stop:
            while not stop.stopped and not done():
                work()
    """

    def __init__(self, force_after: int = 3):
        self.signum: int | None = None
        self.force_after = int(force_after)
        self._count = 0
        self._old: dict[int, object] = {}

    @property
    def stopped(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return '' if self.signum is None else signal.Signals(self.signum).name

    def _handler(self, signum, frame):
        self._count += 1
        if self.signum is None:
            self.signum = signum
        if self._count >= self.force_after:  # the user insists: skip the clean-up
            raise KeyboardInterrupt

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()
