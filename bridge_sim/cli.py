"""The ``bridge-sim`` command line: one sub-command per module, imported lazily.

Each command module defines ``add_arguments(parser)`` and ``main(args) -> int`` and keeps
heavy imports (rclpy, mcap, rerun) inside its functions, so ``bridge-sim analyze`` and
``--help`` work without ROS.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import BridgeSimError

# (name, module, one-line help)
COMMANDS = [
    ('analyze', 'bridge_sim.analysis_cli', 'modes, critical wind speeds and limit cycles'),
    ('validate', 'bridge_sim.validate_cli', 'FD model against the MSM prediction (Fig. 5)'),
    ('run', 'bridge_sim.node', 'run the ROS 2 bridge node (real time or faster)'),
    ('wind', 'bridge_sim.wind_cli', 'publish a wind-speed profile on the wind topic'),
    ('record', 'bridge_sim.record_cli', 'record the bridge topics to a rosbag2 MCAP bag'),
    ('info', 'bridge_sim.info_cli', 'summarise a recording, like ros2 bag info'),
    ('replay', 'bridge_sim.replay_cli', 'republish a recording with its timing'),
    ('view', 'bridge_sim.view_cli', 'turn a recording into the Rerun view (.rrd)'),
    ('demo', 'bridge_sim.demo', 'the hysteresis demo: rising and falling wind, end to end'),
]

EPILOG = """\
Units: SI on every interface (m, s, m/s, Hz). The default bridge is the case study of
Di Nino & Luongo, Appl. Sci. 2020, 10, 1689; pass --config FILE for another one.
Run 'bridge-sim COMMAND --help' for the options of each command."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='bridge-sim',
        description='Galloping of a suspension bridge in a steady crosswind: physics, '
        'ROS 2 node, recording, replay and Rerun view.',
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, module, helptext in COMMANDS:
        mod = importlib.import_module(module)
        p = sub.add_parser(
            name,
            help=helptext,
            description=(mod.__doc__ or helptext).strip(),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # ROS arguments (--ros-args ...) belong to rclpy, not to argparse.
    ros_args: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    args.ros_args = ros_args
    try:
        return int(args._module.main(args) or 0)
    except BridgeSimError as exc:
        print(f'bridge-sim {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
