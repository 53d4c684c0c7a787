"""Run the bridge node: the galloping simulation in real time (or faster), on ROS 2.

    bridge-sim run                                  # real time, case-study bridge
    bridge-sim run --ros-args -p real_time_factor:=100.0 -p initial_wind_speed:=38.0
    bridge-sim run --save out.rrd                   # also log to Rerun (--spawn, --serve,
                                                    # --connect: the Rerun group below)
    bridge-sim run --foxglove                       # Foxglove app: ws://127.0.0.1:8765
    bridge-sim run --ros-args --params-file config/params.yaml -r __ns:=/bridge1

Subscribes wind/speed (std_msgs/Float64, m/s). Publishes deck/displacement,
deck/points, deck/modal_amplitude, msm/amplitude, msm/steady_amplitude (SI units),
/diagnostics (1 Hz and on every regime change) and /clock (bridge time; with
use_sim_time:=true the node follows another node's /clock instead).
Services ~/reset (std_srvs/Trigger) and ~/pause (std_srvs/SetBool). With colcon the
same node is `ros2 run bridge_sim bridge_node`. DDS stays on this machine when
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (run.sh sets it).
"""
from __future__ import annotations

from bridge_sim.cli.common import add_foxglove_args
from bridge_sim.cli.rerun_args import add_rerun_args, choose, from_legacy
from bridge_sim.errors import CliError
from bridge_sim.sim.config import PARAMETERS


def add_arguments(parser):
    parser.add_argument(
        '--rerun', nargs='+', metavar=('MODE', 'ARG'),
        help="the first spelling of the Rerun group, still accepted: 'spawn', 'serve', "
        "'save PATH.rrd' or 'connect URL'")
    add_rerun_args(parser, 'no Rerun output (the node publishes on ROS 2 only)')
    parser.add_argument('--exaggeration', type=float, default=1.0,
                        help='vertical exaggeration of the deck in the Rerun view (default 1)')
    add_foxglove_args(parser, 'serve the topics')
    parser.epilog = 'Parameters (set with --ros-args -p NAME:=VALUE):\n' + '\n'.join(
        f'  {n} (default {d!r}{"" if r is None else f", range {r[0]}..{r[1]}"})'
        f'{" [read-only]" if ro else ""}: {desc}'
        for n, (d, desc, r, ro) in PARAMETERS.items())


def main(args) -> int:
    from_legacy(args)
    if args.headless and args.save is None:
        raise CliError('--headless: give the file with --save OUT.rrd')
    choice = choose(args, 'off')
    if choice is not None and choice.mode == 'save':
        from bridge_sim.io import check_output_file

        check_output_file(choice.target, '--save', suffixes=('.rrd',))
    if args.foxglove:
        from bridge_sim.ros.foxglove_server import check_max_clients

        check_max_clients(args.foxglove_clients)
    if not args.ros_args:
        from bridge_sim.io import inputs_checked

        # the parameters are the table's defaults (tests/test_params.py): nothing to check
        inputs_checked('run')
    # else the node checks its parameters, bridge file, branch file and record_path at
    # start-up, then calls inputs_checked itself, before anything is created or published
    from bridge_sim.ros.process import run

    return run(args.ros_args, choice, args.exaggeration,
               args.foxglove_port if args.foxglove else None, args.foxglove_clients)
