"""The bridge node as a process: `bridge-sim run` and `ros2 run bridge_sim bridge_node`.

``run`` opens the ROS session (``ros.lifecycle``), builds the ``BridgeNode``, attaches
the optional Foxglove server and Rerun view, spins until SIGINT/SIGTERM and closes
everything; start-up errors are one line (exit 2 from ``main``).
"""
from __future__ import annotations

import sys

from bridge_sim.errors import RosError
from bridge_sim.failures import USER_ERRORS
from bridge_sim.ros.node import BridgeNode
from bridge_sim.signals import SIGNAL_EXIT


def run(argv_ros: list[str], rerun_args=None, exaggeration: float = 1.0,
        foxglove_port: int | None = None, foxglove_clients: int | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; start-up errors are one line and exit 2."""
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException

    from bridge_sim.ros.lifecycle import RosSession

    try:
        session = RosSession(argv_ros).__enter__()
    except (RCLError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RosError(f'malformed --ros-args: {first[:200]}; see '
                             '`bridge-sim run --help` for the syntax') from None
    node = None
    try:
        try:
            node = BridgeNode(context=session.context)
        except (RCLError, KeyboardInterrupt, ExternalShutdownException):
            if session.context.ok():
                raise
            return SIGNAL_EXIT  # SIGINT/SIGTERM while the node was being built
        session.add(node)
        if foxglove_port is not None:
            from bridge_sim.ros.foxglove_server import FoxgloveSink

            fox = FoxgloveSink(foxglove_port, **({} if foxglove_clients is None else
                                                 {'max_clients': foxglove_clients}))
            node.add_tap(fox)
            node.get_logger().info(f'Foxglove: open {fox.url} in the Foxglove app (layout: '
                                   'bridge_sim/config/foxglove_layout.json)')
        if rerun_args is not None:  # a cli.rerun_args.Choice
            from msgs_adapter.rerun import RerunSink

            rec = rerun_args.start()
            from bridge_sim.sim.description import natural_frequencies_hz

            node.sinks.append(RerunSink(rec, node.rt.params, node.rt.msm,
                                        natural_frequencies=natural_frequencies_hz(
                                            node.rt.params),
                                        exaggeration=exaggeration,
                                        fd_branch=None if node.fd_branch is None
                                        else node.fd_branch.points()))
        session.spin()
    finally:
        if node is not None:
            node.close()
        session.__exit__(None, None, None)
    return SIGNAL_EXIT if session.interrupted else 0


def main(argv=None) -> int:
    """`ros2 run bridge_sim bridge_node [--ros-args ...]` (through cli.main.node_main)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] != '--ros-args':
        argv = ['--ros-args'] + argv if any(a.startswith('-p') for a in argv) else argv
    from bridge_sim.io.work import InputsChecked

    try:
        return run(argv)
    except InputsChecked:
        print('bridge_node: inputs checked, nothing done (BRIDGE_SIM_CHECK_ONLY is set)',
              file=sys.stderr)
        return 0
    except USER_ERRORS as exc:
        print(f'bridge_node: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
