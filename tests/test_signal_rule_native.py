"""A signal never lands inside numba's own Python code (issue 31.8: `bridge-sim continue`
given SIGTERM died of SIGSEGV, exit -11, in CI and in 2 of 300 runs here). numba boxes a
NamedTuple that a jitted function returns (the FD scheme's Coefficients, Factors, ...) by
fetching its class through numba.core.serialize._numba_unpickle, a Python function, and
calls what it got with no NULL check (gdb on the core: PyObject_Call(callable=0x0) in the
cpython wrapper of scheme.coefficients). A KeyboardInterrupt raised by a signal handler
in that function made it NULL. ``signals.raise_when_safe`` sends such a signal again a
moment later instead, once the code is left. Real numba, real signals."""
import subprocess
import sys
import textwrap

HANG_S = 300  # a guard against a hang only: the case ends in a few seconds

LOOP = textwrap.dedent("""
    import signal, sys, threading
    from typing import NamedTuple
    import numba

    class P(NamedTuple):
        a: float
        b: float

    @numba.njit(cache=False)
    def make(x):
        return P(x, 2.0 * x)  # boxed through numba's _numba_unpickle at every return

    from bridge_sim import signals
    signals.install()
    make(1.0)
    main = threading.main_thread().ident
    caught = 0
    for _ in range(ROUNDS):  # a SIGINT 2 ms into a loop of nothing but such returns
        t = threading.Timer(0.002, signal.pthread_kill, (main, signal.SIGINT))
        try:
            t.start()  # (on a loaded machine the 2 ms may pass before start returns)
            while True:
                make(1.0)
        except KeyboardInterrupt:
            caught += 1
        t.join()
    print('caught', caught)
""")


def test_a_signal_during_numbas_boxing_is_a_keyboardinterrupt_not_a_segfault():
    """300 SIGINTs, each into a loop of jitted calls returning a NamedTuple: each one is a
    KeyboardInterrupt in the loop, and the process exits 130 (the signal rule). With a
    handler that raises at once (signal.default_int_handler, or this module before the
    fix) the same loop died of SIGSEGV (-11) within the 300 rounds on every try here."""
    rounds = 300
    out = subprocess.run([sys.executable, '-c', LOOP.replace('ROUNDS', str(rounds))],
                         capture_output=True, text=True, timeout=HANG_S)
    assert out.returncode == 130, (out.returncode, out.stderr[-2000:])
    assert out.stdout.split() == ['caught', str(rounds)], out.stdout
    assert 'Traceback' not in out.stderr, out.stderr[-2000:]
