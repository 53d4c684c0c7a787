"""One signal rule for every bridge_sim process: SIGINT and SIGTERM at any moment, from
the console script's first line to the last instant of the interpreter, give exit
status 130 and no traceback, after the command's own clean-up (files finalised, workers
stopped). Before that first line is the interpreter's own start (its site import: up to
a few hundred ms on a loaded machine), which no program can cover.

- ``install()`` runs first in each console script (``bridge-sim``, ``bridge_node``):
  both signals then raise KeyboardInterrupt (SIGTERM as SIGINT), and are noted.
- Inside ``deferred()`` (a ROS spin: callbacks run in rclpy's C++ loop) they are noted
  and counted instead, and the loop stops between two steps.
- A command that handles them itself (``StopSignals``: record, replay, wind, demo, view)
  calls ``note(signum)`` from its handler; rclpy's handler (RosSession) chains to the
  Python one, so a signal that stops a spin is noted too.
- ``finish(status)`` is the exit status: ``SIGNAL_EXIT`` once a signal was noted (whatever
  the command returned or raised because of it), else ``status``; from then on a signal
  flushes stdout/stderr and exits 130 at once, and the interpreter's last exit hook ends
  the process with its status before the teardown (no -2 or -15 from there).

Standard library only: imported before anything heavy.
"""
from __future__ import annotations

import atexit
import contextlib
import os
import signal
import sys
import threading

#: exit status after a clean stop on SIGINT or SIGTERM (128 + SIGINT, for both)
SIGNAL_EXIT = 130
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_noted: list[int] = []
_status: list[int] = []  # what finish() returned: the exit status of the process


def note(signum: int) -> None:
    """Remember that a stop signal reached the process (the first one is kept)."""
    if not _noted:
        _noted.append(int(signum))


def seen() -> bool:
    """True once SIGINT or SIGTERM reached the process."""
    return bool(_noted)


_deferring = [0]  # depth of deferred() blocks
_deferred = [0]  # signals deferred so far


@contextlib.contextmanager
def deferred():
    """Within: a stop signal that would raise KeyboardInterrupt (``install``) is noted
    and counted (``deferred_count``) instead, for a loop that looks between its steps.
    For callbacks run inside rclpy's C++ EventsExecutor, which logged a KeyboardInterrupt
    raised in one (a timer's, at Ctrl-C) as a FATAL error with its traceback."""
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1


def deferred_count() -> int:
    """The stop signals ``deferred`` has held back so far."""
    return _deferred[0]


def interrupt(signum, frame):
    """The handler ``install`` sets (and the CLI's SIGTERM one): note the signal, then
    raise KeyboardInterrupt, unless within ``deferred()``."""
    note(signum)
    if _deferring[0]:
        _deferred[0] += 1
        return
    raise KeyboardInterrupt


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe: nothing more to say
            pass


def _late(signum, frame):
    note(signum)
    _flush()
    os._exit(SIGNAL_EXIT)


def _last_exit_hook() -> None:
    """Registered first, so it runs last of the exit hooks: block both signals, then end
    the process here with its status (130 if a signal is pending or was noted). What
    would follow is the interpreter's own teardown (modules freed, seconds with numba and
    pyarrow loaded), where Python has put the default handlers back: a signal there
    killed the process with -2 or -15 after main had returned 0."""
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        pending = signal.sigpending()
    except (AttributeError, OSError, ValueError):  # not POSIX
        return
    if any(s in pending for s in STOP_SIGNALS) or _noted:
        _flush()
        os._exit(SIGNAL_EXIT)
    if _status:
        _flush()
        os._exit(_status[0])


def _unraisable(hook):
    """sys.unraisablehook that stays quiet once a signal was noted: the KeyboardInterrupt
    may have cut an object's constructor short (numba compiling: llvmlite's __del__ then
    prints 'Exception ignored ... AttributeError'), which is the stop, not an error."""

    def quiet(unraisable):
        if not _noted:
            hook(unraisable)

    return quiet


def install() -> None:
    """The process-wide handlers (module doc); main thread only, once."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s in STOP_SIGNALS:
        signal.signal(s, interrupt)
    if not getattr(install, 'done', False):
        atexit.register(_last_exit_hook)
        sys.unraisablehook = _unraisable(sys.unraisablehook)
        install.done = True


def finish(status: int) -> int:
    """The process's exit status (module doc); installs the late handlers."""
    if threading.current_thread() is threading.main_thread():
        for s in STOP_SIGNALS:
            signal.signal(s, _late)
    _status[:] = [SIGNAL_EXIT if _noted else int(status)]
    return _status[0]
