"""One Rerun argument group for ``run``, ``demo`` and ``view``, in the style of
``rerun.script_add_args`` (its flags, spelled out here: ``rr.script_add_args`` would
import rerun for --help, and ``rr.script_setup`` logs to the global recording and
serves on 0.0.0.0; --bind keeps a server on this machine).

    --spawn          a native viewer on this machine (needs a display)
    --headless       no viewer: save the view to a file (where, the command says)
    --connect        stream to a running viewer (at --url)
    --serve          a web viewer on --bind (127.0.0.1), --port, --web-port
    --save OUT.rrd   write a Rerun file
    --stdout         write the stream to standard output (pipe into: rerun -)
    --no-rerun       no Rerun output at all

Given several, a live stream wins (--stdout, --serve, --connect, --spawn, in that order),
then --save, as ``view`` always had it; --no-rerun with any other is refused. What a
command does with none of them is its own default (``Choice`` is None for
"off"): ``view`` spawns where there is a display and saves next to the recording
otherwise; ``demo`` saves next to its bag; ``run`` logs nothing. The older spellings
still work: ``run --rerun MODE [ARG]`` and ``demo --view`` (open a viewer on the saved
file at the end).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from bridge_sim.cli.common import integer
from bridge_sim.errors import CliError

MODES = ('spawn', 'serve', 'save', 'connect', 'stdout')


@dataclass(frozen=True)
class Choice:
    """Where the Rerun stream goes: ``mode`` one of MODES, ``target`` the file (save) or
    URL (connect), and the server options; ``note`` a line to tell the user."""

    mode: str
    target: str | None = None
    bind: str = '127.0.0.1'
    port: int = 9876
    web_port: int = 9090
    note: str | None = None

    def start(self, **kwargs):
        """The viewer (``msgs_adapter.rerun.start_viewer``) for this choice."""
        from msgs_adapter.rerun import start_viewer

        return start_viewer(self.mode, self.target, bind=self.bind, grpc_port=self.port,
                            web_port=self.web_port, **kwargs)


def add_rerun_args(parser: argparse.ArgumentParser, default: str) -> None:
    """The group; ``default`` is one sentence saying what the command does without it."""
    g = parser.add_argument_group(
        'Rerun output (the flags of rerun.script_add_args)', f'Without these: {default}')
    g.add_argument('--spawn', action='store_true',
                   help='stream to a native viewer started on this machine (needs a display)')
    g.add_argument('--headless', action='store_true',
                   help='no viewer: save the view to a file (see --save)')
    g.add_argument('--connect', action='store_true', help='stream to a running viewer')
    g.add_argument('--serve', action='store_true',
                   help='serve a web viewer (on --bind, default 127.0.0.1) and stream to it')
    g.add_argument('--url', default=None, help='the viewer to --connect to (a rerun+http URL)')
    g.add_argument('--save', default=None, metavar='OUT.rrd', help='write a Rerun .rrd file')
    g.add_argument('--stdout', action='store_true',
                   help='write the stream to standard output (pipe into: rerun -)')
    g.add_argument('--no-rerun', action='store_true', help='no Rerun output at all')
    g.add_argument('--bind', default='127.0.0.1', metavar='ADDR',
                   help='address --serve listens on (default 127.0.0.1: this machine only)')
    g.add_argument('--port', type=integer(1, 65535), default=9876, metavar='PORT',
                   help='gRPC port for --serve and --spawn (9876)')
    g.add_argument('--web-port', type=integer(1, 65535), default=9090, metavar='WEB_PORT',
                   help='web viewer port (9090)')


def choose(args, default: str, save_to: Path | None = None) -> Choice | None:
    """The Choice the flags make, or the command's ``default`` ('off', 'save' to
    ``save_to``, or 'spawn-or-save': spawn with a display, else save to ``save_to``);
    None means no Rerun output. CliError for contradictory flags."""
    if args.save is not None and args.save == '':
        raise CliError('--save: an empty file name; give OUT.rrd')
    server = {'bind': args.bind, 'port': args.port, 'web_port': args.web_port}
    live = [f for f in ('stdout', 'serve', 'connect', 'spawn') if getattr(args, f, False)]
    if getattr(args, 'no_rerun', False):
        if live or args.save is not None:
            flags = ', '.join('--' + f for f in live + (['save'] if args.save else []))
            raise CliError(f'--no-rerun contradicts {flags}: choose one')
        return None
    # precedence as view had it: a live stream first, then the file
    if live:
        mode = live[0]
        return Choice(mode, args.url if mode == 'connect' else None, **server)
    if args.url:
        return Choice('connect', args.url, **server)
    if args.save is not None:
        return Choice('save', args.save, **server)
    if args.headless or default == 'save':
        if save_to is None:
            raise CliError('--headless: give the file with --save OUT.rrd')
        note = f'--headless: saving the view to {save_to}' if args.headless else None
        return Choice('save', str(save_to), note=note, **server)
    if default == 'spawn-or-save':
        from msgs_adapter.rerun.viewer import has_display

        if has_display():
            return Choice('spawn', None, **server)
        return Choice('save', str(save_to), note=(
            f'no display here (DISPLAY is not set): saving the view to {save_to}; open it '
            f'where there is one with: rerun {save_to} (or pass --save OUT.rrd, --serve or '
            '--connect)'), **server)
    return None


def from_legacy(args) -> None:
    """``run --rerun MODE [ARG]`` (the first spelling) onto the group's flags."""
    legacy = getattr(args, 'rerun', None)
    if not legacy:
        return
    mode, rest = legacy[0], legacy[1:]
    if mode not in ('spawn', 'serve', 'save', 'connect') or len(rest) > 1:
        raise CliError(f'--rerun mode must be spawn, serve, save PATH or connect URL, got '
                       f'{" ".join(legacy)!r}; or use --spawn, --serve, --save OUT.rrd, '
                       '--connect --url URL')
    if mode == 'save':
        if not rest:
            raise CliError('--rerun save needs a PATH.rrd (or use --save OUT.rrd)')
        args.save = rest[0]
    elif mode == 'connect':
        args.connect, args.url = True, (rest[0] if rest else args.url)
    elif mode == 'serve':
        args.serve = True
        if rest:  # 'serve ADDR': the address to listen on
            args.bind = rest[0]
    elif rest:
        raise CliError(f'--rerun spawn takes no argument, got {rest[0]!r}')
    else:
        args.spawn = True
