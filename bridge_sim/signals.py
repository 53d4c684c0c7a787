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
- ``defer_teardown(fn)``: in a console process, a ROS session's last step (destroying
  the DDS participant) waits for ``finish``, after every file and report is written, and
  runs there under ``hard_deadline``: Fast DDS 2.14 can lock up in that step for good,
  holding the GIL (docs/hardening.md, "Signals"), so the process then says so in one
  line and exits with its status after ``TEARDOWN_S``, instead of hanging.

Standard library only: imported before anything heavy.
"""
from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import signal
import sys
import threading

#: exit status after a clean stop on SIGINT or SIGTERM (128 + SIGINT, for both)
SIGNAL_EXIT = 130
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: how long a console process waits for DDS's own teardown at its end (normally well
#: under a second; seconds on a loaded machine) before it exits without it
TEARDOWN_S = 20.0

_noted: list[int] = []
_status: list[int] = []  # what finish() returned: the exit status of the process
_teardowns: list = []  # defer_teardown's callables, run by finish() (last in, first out)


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
    raise KeyboardInterrupt (``raise_when_safe``), unless within ``deferred()``."""
    note(signum)
    if _deferring[0]:
        _deferred[0] += 1
        return
    raise_when_safe(signum, frame)


#: where a KeyboardInterrupt must not be raised: Python code that compiled code calls
#: and whose result it uses unchecked. numba boxes a NamedTuple that a jitted function
#: returns by fetching its class through numba.core.serialize._numba_unpickle and calls
#: it with no NULL check: a KeyboardInterrupt raised there was a segfault (exit -11 from
#: `bridge-sim continue` on SIGTERM, 2 in 300; tests/test_signal_rule_native.py).
#: llvmlite's Python runs as ctypes callbacks inside LLVM (its object cache). The rest
#: of numba's compiler is called through checked calls: a Ctrl-C there stops at once.
NATIVE_CALLERS = (f'{os.sep}numba{os.sep}core{os.sep}serialize.py', f'{os.sep}llvmlite{os.sep}')
#: how soon a signal that arrived inside NATIVE_CALLERS is delivered again
RETRY_S = 0.01


def raise_when_safe(signum, frame) -> None:
    """Raise KeyboardInterrupt in the frame a signal handler was called in, unless that
    frame or one of its callers is in NATIVE_CALLERS: then the signal is sent again to
    the main thread in RETRY_S, and handled once that code is left."""
    f = frame
    while f is not None:
        if any(p in f.f_code.co_filename for p in NATIVE_CALLERS):
            retry = threading.Timer(RETRY_S, signal.pthread_kill,
                                    (threading.main_thread().ident, signum))
            retry.daemon = True
            retry.start()
            return
        f = f.f_back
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
        status = SIGNAL_EXIT
    elif _status:
        status = _status[0]
    else:
        return
    _run_teardowns(status)
    _flush()
    os._exit(status)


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
    _run_teardowns(_status[0])
    return _status[0]


def defer_teardown(fn) -> bool:
    """In a console process (``install`` ran): keep ``fn`` for ``finish``, which runs it
    under ``hard_deadline``; True. Elsewhere (a test, a library user): False, and the
    caller runs it now."""
    if not getattr(install, 'done', False):
        return False
    _teardowns.append(fn)
    return True


def _run_teardowns(status: int) -> None:
    if not _teardowns:
        return
    _flush()  # what a hard exit would lose
    prog = os.path.basename(sys.argv[0] or '') or 'bridge-sim'
    with hard_deadline(TEARDOWN_S, status, f'warning: DDS did not finish its shutdown '
                       f'within {TEARDOWN_S:g} s (a Fast DDS 2.14 lock-up: '
                       'docs/hardening.md, "Signals"); exiting without it with status '
                       f'{status}, everything written', prog=prog):
        while _teardowns:
            fn = _teardowns.pop()
            try:
                fn()
            except Exception:  # noqa: BLE001 - best effort at the exit
                pass


# --- a deadline no Python code can miss -------------------------------------------------
# A POSIX timer with SIGEV_THREAD runs a C function in a new thread of libc's at expiry:
# warnx(message) at the deadline, _exit(status) a moment later. Neither needs the GIL, so
# it fires while C++ that never returns holds it (a Python watchdog thread cannot run
# then). Linux/glibc; elsewhere faulthandler's C watchdog (a thread dump, exit 1).

class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('it_interval', _Timespec), ('it_value', _Timespec)]


class _Sigval(ctypes.Union):
    _fields_ = [('sival_int', ctypes.c_int), ('sival_ptr', ctypes.c_void_p)]


class _SigevThread(ctypes.Structure):
    _fields_ = [('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    _fields_ = [('pad', ctypes.c_int * 12), ('thread', _SigevThread)]


class _Sigevent(ctypes.Structure):  # glibc's struct sigevent: 64 bytes
    _fields_ = [('value', _Sigval), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('un', _SigevUnion)]


_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1
_keep: list = []  # buffers the C side points at while a deadline is armed


def _libc():
    """glibc, named (ctypes.util.find_library would start a subprocess); its timer_*
    functions are in librt before glibc 2.34."""
    lib = ctypes.CDLL('libc.so.6', use_errno=True)
    timers = lib if hasattr(lib, 'timer_create') else ctypes.CDLL('librt.so.1',
                                                                   use_errno=True)
    for name in ('timer_create', 'timer_settime', 'timer_delete'):
        setattr(lib, name, getattr(timers, name))
    lib.timer_create.argtypes = [ctypes.c_int, ctypes.POINTER(_Sigevent),
                                 ctypes.POINTER(ctypes.c_void_p)]
    lib.timer_settime.argtypes = [ctypes.c_void_p, ctypes.c_int,
                                  ctypes.POINTER(_Itimerspec), ctypes.c_void_p]
    lib.timer_delete.argtypes = [ctypes.c_void_p]
    return lib


def _c_timer(lib, seconds: float, function: str, value: _Sigval):
    ev = _Sigevent()
    ev.notify = _SIGEV_THREAD
    ev.value = value
    ev.un.thread.function = ctypes.cast(getattr(lib, function), ctypes.c_void_p).value
    timer = ctypes.c_void_p()
    if lib.timer_create(_CLOCK_MONOTONIC, ctypes.byref(ev), ctypes.byref(timer)) != 0:
        raise OSError(ctypes.get_errno(), 'timer_create')
    when = _Itimerspec()
    when.it_value.tv_sec = int(seconds)
    when.it_value.tv_nsec = int((seconds - int(seconds)) * 1e9)
    if lib.timer_settime(timer, 0, ctypes.byref(when), None) != 0:
        lib.timer_delete(timer)
        raise OSError(ctypes.get_errno(), 'timer_settime')
    return timer


@contextlib.contextmanager
def hard_deadline(seconds: float, status: int, message: str, prog: str = 'bridge-sim'):
    """Within: if the block has not ended ``seconds`` from now, "PROG: MESSAGE" is printed
    on stderr and the process exits with ``status`` (``_exit``: no Python runs, so flush
    first), even if the block is stuck in C with the GIL held."""
    timers, lib, name, old_name = [], None, None, None
    try:
        lib = _libc()
        text = ctypes.create_string_buffer(message.replace('%', '%%').encode(
            'utf-8', 'replace'))
        label = ctypes.create_string_buffer(prog.encode('utf-8', 'replace'))
        _keep[:] = [text, label]
        # warnx prints "program_invocation_short_name: MESSAGE\n" (python's, else)
        name = ctypes.c_void_p.in_dll(lib, 'program_invocation_short_name')
        old_name, name.value = name.value, ctypes.addressof(label)
        timers.append(_c_timer(lib, seconds, 'warnx',
                               _Sigval(sival_ptr=ctypes.addressof(text))))
        timers.append(_c_timer(lib, seconds + 0.2, '_exit', _Sigval(sival_int=status)))
    except (OSError, AttributeError, ValueError):  # not glibc: the portable C watchdog
        for t in timers:
            lib.timer_delete(t)
        timers, lib = [], None
        if name is not None:
            name.value = old_name
        import faulthandler

        faulthandler.dump_traceback_later(seconds + 0.2, exit=True)
    try:
        yield
    finally:
        if lib is None:
            import faulthandler

            faulthandler.cancel_dump_traceback_later()
        for t in timers:
            lib.timer_delete(t)
        if timers:
            name.value = old_name
