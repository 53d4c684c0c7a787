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

from bridge_sim.cli.common import StopSignals, namespace, real
from bridge_sim.cli.rerun_args import add_rerun_args, choose
from bridge_sim.errors import CliError

# the same bounds as RerunSink's (msgs_adapter.rerun.sink), without importing rerun here
MAX_EXAGGERATION = 1e6
MAX_TRAIL_S = 1e9


class ViewInputError(CliError, ValueError):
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
    add_rerun_args(parser, 'a viewer is spawned where there is a display, else the '
                   'view is saved next to FILE (FILE.rrd)')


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
    """(mode, target, note): where the view goes (the shared Rerun group's choice)."""
    choice = choose(args, 'spawn-or-save', default_output(Path(args.file)))
    if choice is None:
        raise ViewInputError('--no-rerun: the view has nowhere to go; give --save OUT.rrd '
                             '(or --spawn, --serve, --connect, --stdout)')
    return choice.mode, choice.target, choice.note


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
    """Everything that can fail on bad input, before any work: (params, msm, branch,
    next_uc, natural frequencies). The bridge: --config, else the recording's own
    description, else the case study."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.msm import critical_mode, next_critical_speed
    from bridge_sim.sim import description as D
    from msgs_adapter.rerun import load_fd_branch

    branch = None if args.branch is None else load_fd_branch(args.branch)
    from bridge_sim.cli.identify_input import recorded_description

    doc = None if args.config else recorded_description(Path(args.file))
    params = D.params_from_description(doc) if doc is not None else load_params(args.config)
    freqs = (doc or {}).get('natural_frequencies_hz') or D.natural_frequencies_hz(params)
    return params, critical_mode(params), branch, next_critical_speed(params), freqs


def main(args) -> int:
    _check_args(args)
    params, msm, branch, next_uc, freqs = _load(args)
    from bridge_sim.sim import recording_format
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
    fmt = None
    try:
        info = summarize(src)
        total = info.message_count or None
        fmt = recording_format.infer(info.recording_format, (t.topic for t in info.topics))
    except Exception:  # noqa: BLE001 - the total is only for the progress line
        total = None
    if note:
        print(f'bridge-sim view: {note}', file=sys.stderr)

    with StopSignals(force_after=2) as stop:  # a second signal: at once
        # save: to a temporary file beside the target, renamed over it only on success
        viewer = start_viewer(mode, target, bind=args.bind, grpc_port=args.port,
                              web_port=args.web_port, atomic=True)
        if fmt is not None and fmt.number != recording_format.RECORDING_FORMAT:
            # (once the viewer is up: a refusal before it stays one line)
            print(f'bridge-sim view: recording format {fmt.describe()}', file=sys.stderr)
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
                             trail_s=args.trail, fd_branch=branch, natural_frequencies=freqs)
            progress = _Progress(total)
            for item in frames_from_messages(until_stopped(reader), params,
                                             namespace=args.namespace, msm=msm,
                                             next_uc=next_uc):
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
