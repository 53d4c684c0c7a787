"""The ``bridge-sim`` command line: one module per command, imported only when it runs.

Each command module ``bridge_sim.cli.<module>`` defines ``add_arguments(parser)`` and
``main(args) -> int``. ``bridge-sim --help`` imports none of them; ``bridge-sim CMD ...``
imports only CMD's module, so ``bridge-sim info --help`` does not pay for scipy or numba.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from bridge_sim import signals

# name -> (module under bridge_sim.cli, one-line help)
COMMANDS = {
    'analyze': ('analyze', 'modes, critical wind speeds and limit cycles'),
    'validate': ('validate', 'FD model against the MSM prediction (Fig. 5)'),
    'run': ('run', 'run the ROS 2 bridge node (real time or faster)'),
    'wind': ('wind', 'publish a wind-speed profile on the wind topic'),
    'record': ('record', 'record the bridge topics to a rosbag2 MCAP bag'),
    'info': ('info', 'summarise a recording, like ros2 bag info'),
    'replay': ('replay', 'republish a recording with its timing'),
    'recover': ('recover', 'write a finalised copy of a killed or damaged recording'),
    'view': ('view', 'turn a recording into the Rerun view (.rrd)'),
    'demo': ('demo', 'the hysteresis demo: rising and falling wind, end to end'),
    'continue': ('continuation', 'limit cycles of the FD model by continuation (Hopf, fold)'),
    'spectrum': ('spectrum', 'modal peaks and damping of a recorded accelerometer'),
    'identify': ('identify', 'modes from accelerometers (SSI-cov) and the galloping forecast'),
    'calibrate': ('calibrate', 'the design calibrated to records, and its forecast with bands'),
    'monitor': ('monitor', 'live modes and galloping forecast from the sensors'),
    'sweep': ('sweep', 'ensembles of FD runs: basin map, separatrix, parameter studies'),
}

EPILOG = """\
Units: SI on every interface (m, s, m/s, Hz). The default bridge is the case study of
Di Nino & Luongo, Appl. Sci. 2020, 10, 1689; pass --config FILE for another one.
Run 'bridge-sim COMMAND --help' for the options of each command."""


MAX_MESSAGE = 400  # characters of an error message, at most (a hostile value is cut)


def one_line(text: str, limit: int = MAX_MESSAGE) -> str:
    """An error message as one bounded line: newlines become spaces, the middle of an
    overlong message (a huge echoed value) is cut, its end (what to do) stays."""
    from bridge_sim.io.paths import controls_escaped

    text = controls_escaped(' '.join(str(text).split()))
    if len(text) <= limit:
        return text
    head = limit // 2
    return text[:head] + ' ... ' + text[-(limit - head - 5):]


class Parser(argparse.ArgumentParser):
    """argparse with bounded error lines: an invalid choice or value is echoed cut."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f'{self.prog}: error: {one_line(message)}\n')


def command_module(name: str):
    """The module implementing command ``name`` (imported now)."""
    return importlib.import_module(f'bridge_sim.cli.{COMMANDS[name][0]}')


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported and gets its real arguments."""
    parser = Parser(
        prog='bridge-sim',
        description='Galloping of a suspension bridge in a steady crosswind: physics, '
        'ROS 2 node, recording, replay and Rerun view.',
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (_, helptext) in COMMANDS.items():
        if name != command:
            sub.add_parser(name, help=helptext, add_help=False)
            continue
        mod = command_module(name)
        p = sub.add_parser(
            name,
            help=helptext,
            description=(mod.__doc__ or helptext).strip(),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def _process_defaults() -> None:
    """Environment that must be set before numpy loads (it reads it once, at import):
    one BLAS thread, because the integrator's small solves lose badly to spinning BLAS
    threads on a shared machine."""
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def node_main() -> int:
    """The ``bridge_node`` console script (``ros2 run bridge_sim bridge_node``): the
    signal rule (``bridge_sim.signals``) holds from before its imports."""
    signals.install()
    try:
        _process_defaults()
        from bridge_sim.ros.process import main as node

        status = node()
    except KeyboardInterrupt:
        status = signals.SIGNAL_EXIT
    except Exception:
        if not signals.seen():
            raise
        status = signals.SIGNAL_EXIT  # what the signal broke on its way out
    return signals.finish(status)


def main(argv: list[str] | None = None) -> int:
    """``bridge-sim``. As the console script (``argv`` None) the signal rule holds for the
    whole process (``bridge_sim.signals``): SIGINT or SIGTERM at any moment, exit 130."""
    if argv is not None:
        return _main(list(argv))
    return _console([])


def monitor_main() -> int:
    """The ``monitor`` console script (``ros2 run bridge_sim monitor``): ``bridge-sim
    monitor`` with the same arguments, exit codes and signal rule."""
    return _console(['monitor'])


def _console(command: list[str]) -> int:
    signals.install()
    try:
        status = _main(command + sys.argv[1:])
    except KeyboardInterrupt:  # before or after the command's own handling
        status = signals.SIGNAL_EXIT
    except Exception:
        if not signals.seen():
            raise
        status = signals.SIGNAL_EXIT
    return signals.finish(status)


def _main(argv: list[str]) -> int:
    from bridge_sim.failures import USER_ERRORS

    _process_defaults()
    noted = signals.seen()
    # ROS arguments (--ros-args ...) belong to rclpy, not to argparse.
    ros_args: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    command = next((a for a in argv if not a.startswith('-')), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    args.ros_args = ros_args
    from bridge_sim.io.work import InputsChecked

    old_term = _sigterm_as_sigint()
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Escaping(sys.stdout), _Escaping(sys.stderr)
    try:
        status = int(args._module.main(args) or 0)
        sys.stdout.flush()  # a full disk under a redirected stdout fails here, said below
        # stopped by a signal: 130, whatever the command made of it (run, record, replay)
        return signals.SIGNAL_EXIT if signals.seen() and not noted else status
    except _OutputFailed as exc:  # `bridge-sim info BAG > /dev/full`: the file rule's exit 1
        for stream in (sys.stdout, sys.stderr):
            if isinstance(stream, _Escaping):
                stream.drop()  # what could not be written is not retried at the exit
        try:
            streams[1].write(f'bridge-sim {args.command}: error: cannot write the '
                             f'{exc.which}: {exc.reason}; the output is incomplete\n')
            streams[1].flush()
        except OSError:
            pass
        return 1
    except InputsChecked:
        print(f'bridge-sim {args.command}: inputs checked, nothing done '
              '(BRIDGE_SIM_CHECK_ONLY is set)', file=sys.stderr)
        return 0
    except USER_ERRORS as exc:
        print(f'bridge-sim {args.command}: error: {one_line(exc)}', file=sys.stderr)
        return int(getattr(exc, 'exit_code', 2))
    except KeyboardInterrupt:
        return signals.SIGNAL_EXIT
    except BrokenPipeError:  # `bridge-sim info BAG | head`: the reader left, not an error
        try:
            sys.stdout = open(os.devnull, 'w')  # noqa: SIM115 - silence the exit flush
        except OSError:
            pass
        return 0
    finally:
        if isinstance(sys.stdout, _Escaping):  # (BrokenPipeError replaced it: leave that)
            sys.stdout = streams[0]
        sys.stderr = streams[1]
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


class _OutputFailed(Exception):
    """Writing a command's standard output or error failed (not a closed pipe)."""

    def __init__(self, stream, exc: OSError) -> None:
        super().__init__(str(exc))
        self.which = 'standard error' if stream is sys.__stderr__ else 'standard output'
        self.reason = exc.strerror or str(exc)


class _Escaping:
    """The net under ``io.paths.plain`` for every command's text output: a control
    character (ESC, BEL, a C1 control, a bidirectional override) that reached a message
    unescaped is written escaped, so nothing printed can recolour or rewrite the terminal.
    A message's own newlines, tabs and carriage returns (progress lines) pass."""

    def __init__(self, stream):
        from bridge_sim.io.paths import controls_escaped

        self._stream, self._escape = stream, controls_escaped

    def write(self, text):
        try:
            return self._stream.write(self._escape(text, keep='\n\t\r')
                                      if isinstance(text, str) else text)
        except BrokenPipeError:
            raise
        except OSError as exc:  # ENOSPC, EIO: one line and exit 1, not a traceback
            raise _OutputFailed(self._stream, exc) from None

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:  # a small output's only write: exit 0, silently, before
            raise _OutputFailed(self._stream, exc) from None

    def drop(self) -> None:
        """Point the stream at /dev/null (its buffer cannot be written)."""
        try:
            self._stream = open(os.devnull, 'w')  # noqa: SIM115 - for the exit flush
        except OSError:
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _on_sigterm(signum, frame):
    # SIGTERM == SIGINT: noted, KeyboardInterrupt (or held back during a ROS spin:
    # signals.deferred); clean-up runs, the exit status is 130
    signals.interrupt(signum, frame)


def _sigterm_as_sigint():
    """SIGTERM handled as SIGINT for the whole command (a command that installs its own
    StopSignals overrides both); the previous handler, or None off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _on_sigterm)


if __name__ == '__main__':
    sys.exit(main())
