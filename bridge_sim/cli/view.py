"""Turn a recording of the bridge node into the Rerun view (the same one as a live run).

FILE is a bag directory (from 'bridge-sim record', 'bridge-sim demo' or 'ros2 bag record
-s mcap') or a bare .mcap file. The deck shape, amplitudes, wind, bifurcation diagram with
the operating point's trail, and the node's events are rebuilt tick by tick on the
'sim_time' timeline.

Where the view goes (Rerun's usual script flags):
  --save OUT.rrd      write a Rerun file (open it with: rerun OUT.rrd)
  --connect [--url U] stream to a running viewer (default rerun+http://127.0.0.1:9876/proxy)
  --serve             serve a web viewer on 127.0.0.1 (--bind ADDR to open it up)
  --stdout            write the stream to standard output (pipe into: rerun -)
  (none)              open a local viewer if there is a display, else save FILE.rrd next
                      to the recording (--headless: always save)

Pass the node's --config if it simulated another bridge than the paper's case study.
--branch JSON adds the FD model's limit cycles (bridge-sim continue --json) to the
bifurcation diagram.

examples:
  bridge-sim view recordings/run1                       # viewer, or recordings/run1.rrd
  bridge-sim view recordings/run1 --save run1.rrd --exaggeration 10
  bridge-sim view run1/run1_0.mcap --serve --web-port 9090
"""
from __future__ import annotations

import contextlib
import stat
import sys
import time
from pathlib import Path

from bridge_sim.cli.common import StopSignals, integer, namespace, real
from bridge_sim.errors import BridgeSimError

# the same bounds as RerunSink's (msgs_adapter.rerun.sink), without importing rerun here
MAX_EXAGGERATION = 1e6
MAX_TRAIL_S = 1e9


class ViewInputError(BridgeSimError, ValueError):
    """The recording or an option of 'bridge-sim view' is unusable."""


def add_arguments(parser) -> None:
    parser.add_argument('file', metavar='FILE', help='bag directory or .mcap file')
    parser.add_argument('--config', metavar='FILE', default=None,
                        help='bridge parameters (YAML) the node ran with (default: case study)')
    parser.add_argument('--exaggeration', type=real(0.0, MAX_EXAGGERATION, lo_open=True),
                        default=1.0, metavar='X',
                        help='scale the deck displacement in the 3D view by X (default 1: '
                             'true scale)')
    parser.add_argument('--trail', type=real(0.0, MAX_TRAIL_S, lo_open=True, unit='s',
                                             hint='omit it for the whole run'),
                        default=None, metavar='S',
                        help='length of the operating point trail on the bifurcation '
                             'diagram [s of simulated time] (default: the whole run)')
    parser.add_argument('--namespace', type=namespace, default=None, metavar='NS',
                        help="the node's namespace if the recording has several bridges")
    parser.add_argument('--branch', default=None, metavar='JSON',
                        help='FD limit-cycle branch (the JSON of bridge-sim continue --json) '
                             'drawn over the MSM curves of the bifurcation diagram')
    parser.add_argument('--force', action='store_true',
                        help='overwrite an existing output .rrd')
    # The flags of rerun.script_add_args, spelled out: rr.script_add_args would import
    # rerun for --help, and rr.script_setup logs to the global recording and serves on
    # 0.0.0.0; --bind/--port/--web-port keep the server on this machine.
    g = parser.add_argument_group('Rerun output (the flags of rerun.script_add_args)')
    g.add_argument('--headless', action='store_true',
                   help='no viewer: save the view next to FILE (or to --save)')
    g.add_argument('--connect', action='store_true', help='stream to a running viewer')
    g.add_argument('--serve', action='store_true',
                   help='serve a web viewer (on --bind, default 127.0.0.1) and stream to it')
    g.add_argument('--url', default=None, help='the viewer to --connect to (a rerun+http URL)')
    g.add_argument('--save', default=None, metavar='OUT.rrd', help='write a Rerun .rrd file')
    g.add_argument('--stdout', action='store_true',
                   help='write the stream to standard output (pipe into: rerun -)')
    g.add_argument('--bind', default='127.0.0.1', metavar='ADDR',
                   help='address --serve listens on (default 127.0.0.1: this machine only)')
    g.add_argument('--port', type=integer(1, 65535), default=9876, metavar='PORT',
                   help='gRPC port for --serve (9876)')
    g.add_argument('--web-port', type=integer(1, 65535), default=9090, metavar='WEB_PORT',
                   help='web viewer port (9090)')


def default_output(path: Path) -> Path:
    """FILE.rrd next to the recording: run1/ -> run1.rrd, x/x_0.mcap -> x/x_0.rrd."""
    path = Path(path)
    if path.is_dir():
        return path.with_name(path.name.rstrip('/') + '.rrd')
    return path.with_suffix('.rrd')


def _check_args(args) -> None:
    src = Path(args.file)
    try:
        mode = src.stat().st_mode
    except FileNotFoundError:
        raise ViewInputError(f'{src}: no such file or directory') from None
    except OSError as exc:
        raise ViewInputError(f'{src}: cannot be read ({exc.strerror})') from None
    if not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
        raise ViewInputError(f'{src}: not a regular file or directory (a FIFO, device or '
                             'socket?): give a bag directory or a .mcap file')
    if stat.S_ISREG(mode) and src.suffix not in ('.mcap',):
        hint = ' (that is already a Rerun file: open it with rerun)' if src.suffix == '.rrd' \
            else ''
        raise ViewInputError(f'{src}: expected a bag directory or a .mcap file{hint}')


def _choose_output(args):
    """(mode, target, note): where the view goes."""
    from msgs_adapter.rerun import has_display

    if args.stdout:
        return 'stdout', None, None
    if args.serve:
        return 'serve', None, None
    if args.connect or args.url:
        return 'connect', args.url, None
    if args.save is not None:  # --save '' is refused by the output check, not ignored
        return 'save', args.save, None
    out = default_output(Path(args.file))
    if args.headless:
        return 'save', str(out), f'--headless: saving the view to {out}'
    if not has_display():
        return 'save', str(out), (f'no display here (DISPLAY is not set): saving the view to '
                                  f'{out}; open it where there is one with: rerun {out} '
                                  '(or pass --save OUT.rrd, --serve or --connect)')
    return 'spawn', None, None


def _check_output(args, target: str) -> None:
    from bridge_sim.io import check_output_file

    flag = '--save' if args.save is not None else 'the view file'
    out = check_output_file(target, flag, force=args.force, suffixes=('.rrd',))
    src = Path(args.file)
    with contextlib.suppress(OSError):
        if out.exists() and out.resolve() == src.resolve():
            raise ViewInputError(f'{out} is the recording itself: --save another path')


class _Progress:
    """One line on stderr: messages read (of the total if known), frames, events."""

    def __init__(self, total: int | None, stream=None):
        stream = sys.stderr if stream is None else stream
        self.total, self.stream = total, stream
        self.tty = hasattr(stream, 'isatty') and stream.isatty()
        self.last = 0.0
        self.t0 = time.monotonic()

    def show(self, read: int, frames: int, events: int, final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self.last < (0.25 if self.tty else 5.0):
            return
        self.last = now
        of = f'/{self.total}' if self.total else ''
        pct = f' ({100 * read / self.total:.0f} %)' if self.total else ''
        line = (f'view: {read}{of} messages{pct}, {frames} frames, {events} events, '
                f'{now - self.t0:.1f} s')
        if self.tty:
            self.stream.write('\r' + line + ('\n' if final else ''))
        else:
            self.stream.write(line + '\n')
        self.stream.flush()


def _load(args):
    """Everything that can fail on bad input, before any work: (params, msm, branch)."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.msm import critical_mode
    from msgs_adapter.rerun import load_fd_branch

    branch = None if args.branch is None else load_fd_branch(args.branch)
    params = load_params(args.config)
    return params, critical_mode(params), branch


def main(args) -> int:
    _check_args(args)
    params, msm, branch = _load(args)
    from bridge_sim.sim.frame import Frame
    from msgs_adapter.mcap import read_messages, summarize
    from msgs_adapter.rerun import RerunSink, frames_from_messages, start_viewer

    src = Path(args.file)
    mode, target, note = _choose_output(args)
    if mode == 'save':
        _check_output(args, target)
    from bridge_sim.io import inputs_checked

    inputs_checked('view')
    reader = read_messages(src)  # McapFileError (a BridgeSimError) if unreadable
    try:
        total = summarize(src).message_count or None
    except Exception:  # noqa: BLE001 - the total is only for the progress line
        total = None
    if note:
        print(f'bridge-sim view: {note}', file=sys.stderr)

    with StopSignals(force_after=2) as stop:  # a second signal: at once
        # save: to a temporary file beside the target, renamed over it only on success
        viewer = start_viewer(mode, target, bind=args.bind, grpc_port=args.port,
                              web_port=args.web_port, atomic=True)
        count = [0]

        def until_stopped(messages):
            for m in messages:
                if stop.stopped:
                    return
                count[0] += 1
                yield m

        ok = False
        try:
            sink = RerunSink(viewer, params, msm, exaggeration=args.exaggeration,
                             trail_s=args.trail, fd_branch=branch)
            progress = _Progress(total)
            for item in frames_from_messages(until_stopped(reader), params,
                                             namespace=args.namespace, msm=msm):
                if isinstance(item, Frame):
                    sink.frame(item)
                else:
                    sink.event(item)
                progress.show(count[0], sink.frames, sink.events)
            if not stop.stopped and sink.frames > 0:
                viewer.flush()  # a viewer that does not take the data: ViewerError
                ok = True
        finally:
            reader.close()
            if not ok:
                viewer.abort()
        if stop.stopped:
            what = stop.name
            kept = '' if mode != 'save' else f'; {target} was not written'
            print(f'\nbridge-sim view: stopped by {what} after {count[0]} messages{kept}',
                  file=sys.stderr)
            return 130
        progress.show(count[0], sink.frames, sink.events, final=True)
        for problem in reader.problems:
            print(f'bridge-sim view: warning: {problem}', file=sys.stderr)
        if sink.frames == 0:
            raise ViewInputError(
                f'{src}: no bridge frames in this recording (no deck/points or '
                'deck/displacement topic'
                + (f' in namespace {args.namespace}' if args.namespace else '') + ')')
        if mode == 'serve':
            print(f'bridge-sim view: {sink.frames} frames served at {viewer.web_url} ; '
                  'Ctrl-C to stop the server', file=sys.stderr, flush=True)
            viewer.serve_until_stopped(lambda: stop.stopped)
            if not stop.stopped:
                print('bridge-sim view: the rerun server exited on its own', file=sys.stderr)
        sink.close()
    if mode == 'save':
        print(f'bridge-sim view: wrote {target} ({sink.frames} frames); open it with: '
              f'rerun {target}', file=sys.stderr)
    return 0
