"""What the bridge-sim commands share: argument types with ranges, ROS name checks,
progress lines and signal handling (files: bridge_sim.io).

Every check here runs while the arguments are parsed or right after, before any work
starts, and fails with one line that names the argument, says what is wrong and what to do:
argparse types raise ``argparse.ArgumentTypeError`` (argparse prints the usage and
``bridge-sim CMD: error: argument --x: ...``, exit 2); the other checks raise
``BridgeSimError`` (``bridge-sim CMD: error: ...``, exit 2). No import here is heavier
than the standard library.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable

from bridge_sim.errors import BridgeSimError, CliError
from bridge_sim.signals import SIGNAL_EXIT  # noqa: F401 - 130 after SIGINT or SIGTERM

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


#: what an identification may search and cut (identify's and calibrate's --fmin, --fmax,
#: --window): a band inside [1e-6, 1e6] Hz and windows of 1e-3 to 1e9 s (31 years). A
#: subnormal --fmin or a 1e308 --window overflowed the window plan: a traceback
FREQUENCY_RANGE_HZ = (1e-6, 1e6)
WINDOW_RANGE_S = (1e-3, 1e9)


def frequency_hz(text: str) -> float:
    """An argparse ``type``: a frequency [Hz] within FREQUENCY_RANGE_HZ."""
    return real(*FREQUENCY_RANGE_HZ, unit='Hz')(text)


def window_seconds(text: str) -> float:
    """An argparse ``type``: a window length [s] within WINDOW_RANGE_S."""
    return real(*WINDOW_RANGE_S, unit='s')(text)


def file_identity(path):
    """What makes two paths one file (an output against the inputs): its device and inode
    where it exists (a hard link or another spelling of the same file), else its resolved
    path."""
    try:
        st = os.stat(path)
        return ('inode', st.st_dev, st.st_ino)
    except OSError:
        return ('path', os.path.realpath(path))


def inside(path, directory) -> bool:
    """Whether ``path`` lies under ``directory`` (both resolved): an output written into
    a bag directory that is being read."""
    d = os.path.realpath(directory)
    return os.path.realpath(path).startswith(d.rstrip(os.sep) + os.sep)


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
        from bridge_sim import signals

        signals.note(signum)  # the process exits 130 (bridge_sim.signals)
        self._count += 1
        if self.signum is None:
            self.signum = signum
        if self._count >= self.force_after:  # the user insists: skip the clean-up
            signals.raise_when_safe(signum, frame)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()


def add_foxglove_args(parser, what: str) -> None:
    """--foxglove, --foxglove-port and --foxglove-clients of run and replay; ``what``
    says what --foxglove serves."""
    from bridge_sim.ros.foxglove_server import MAX_CLIENTS

    parser.add_argument('--foxglove', action='store_true',
                        help=f'{what} to the Foxglove app on ws://127.0.0.1:PORT (Foxglove '
                        'WebSocket, ROS 2 schemas; no ROS install needed there)')
    parser.add_argument('--foxglove-port', type=int, default=8765, metavar='PORT',
                        help='port of --foxglove on 127.0.0.1 (default 8765; 0: any free)')
    parser.add_argument('--foxglove-clients', type=int, default=MAX_CLIENTS, metavar='N',
                        help=f'serve at most N Foxglove clients at once (default '
                        f'{MAX_CLIENTS}); one beyond is disconnected, counted and warned '
                        'about')
