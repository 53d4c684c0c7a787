"""Run the bridge node: the galloping simulation in real time (or faster), on ROS 2.

    bridge-sim run                                  # real time, case-study bridge
    bridge-sim run --ros-args -p real_time_factor:=100.0 -p initial_wind_speed:=38.0
    bridge-sim run --rerun save out.rrd             # also log to Rerun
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

from bridge_sim.errors import BridgeSimError
from bridge_sim.sim.config import PARAMETERS

RERUN_MODES = ('spawn', 'serve', 'save', 'connect')


def add_arguments(parser):
    parser.add_argument(
        '--rerun', nargs='+', metavar=('MODE', 'ARG'),
        help="also log to Rerun: 'spawn' (a local viewer), 'serve' (web viewer on "
        "127.0.0.1), 'save PATH.rrd', or 'connect URL'")
    parser.add_argument('--exaggeration', type=float, default=1.0,
                        help='vertical exaggeration of the deck in the Rerun view (default 1)')
    parser.add_argument('--foxglove', action='store_true',
                        help='serve the topics to the Foxglove app on ws://127.0.0.1:PORT '
                        '(Foxglove WebSocket, ROS 2 schemas; no ROS install needed there)')
    parser.add_argument('--foxglove-port', type=int, default=8765, metavar='PORT',
                        help='port of --foxglove on 127.0.0.1 (default 8765; 0: any free)')
    parser.epilog = 'Parameters (set with --ros-args -p NAME:=VALUE):\n' + '\n'.join(
        f'  {n} (default {d!r}{"" if r is None else f", range {r[0]}..{r[1]}"})'
        f'{" [read-only]" if ro else ""}: {desc}'
        for n, (d, desc, r, ro) in PARAMETERS.items())


def main(args) -> int:
    if args.rerun and args.rerun[0] not in RERUN_MODES:
        raise BridgeSimError(f'--rerun mode must be spawn, serve, save PATH or connect URL, '
                             f'got {args.rerun[0]!r}')
    from bridge_sim.ros.node import run

    return run(args.ros_args, args.rerun, args.exaggeration,
               args.foxglove_port if args.foxglove else None)
