"""The one rclpy lifecycle every bridge_sim ROS process shares.

    with RosSession(ros_args) as ros:
        node = ros.add(MyNode(context=ros.context))
        reason = ros.spin(until=lambda: done, timeout_s=None)

``RosSession`` initialises rclpy on a private Context (SIGINT and SIGTERM handlers
installed, so either stops ``spin`` cleanly), spins a SingleThreadedExecutor, and on
exit destroys its nodes and shuts the context down, whatever happened. ``spin`` returns
why it stopped: 'done' (the predicate), 'timeout', or 'signal' (SIGINT/SIGTERM/Ctrl-C).
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable, MutableMapping, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

#: the participant profile of bridge_sim/config/fastdds_localhost.xml
LOOPBACK_PROFILE = 'bridge_sim_loopback'


def loopback_discovery(environ: MutableMapping[str, str] = os.environ) -> bool:
    """With the shipped loopback profile in force and ROS_AUTOMATIC_DISCOVERY_RANGE =
    LOCALHOST, set the range to SYSTEM_DEFAULT (before rclpy.init) and return True.

    Under LOCALHOST, rmw_fastrtps appends a UDPv4 transport with no interface allowlist
    (its send sockets bind 0.0.0.0 and each external address); the profile does
    LOCALHOST's job itself (unicast discovery, 127.0.0.1 as the initial peer, no
    multicast) on transports restricted to loopback, and rmw leaves those alone only
    under SYSTEM_DEFAULT. Another RMW, another profile or another range: unchanged."""
    if environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() != 'LOCALHOST':
        return False
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return False
    path = (environ.get('FASTDDS_DEFAULT_PROFILES_FILE')
            or environ.get('FASTRTPS_DEFAULT_PROFILES_FILE'))
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read(100_000)
    except (OSError, TypeError):
        return False
    if f'profile_name="{LOOPBACK_PROFILE}"' not in text:
        return False
    environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    return True


def spin_once(executor, timeout_s: float) -> bool:
    """One ``executor.spin_once``; False when a signal has shut the context down.

    rclpy's signal handler shuts contexts down from another thread, so a wait that
    starts meanwhile raises ExternalShutdownException, or RCLError 'failed to initialize
    wait set: the given context is not valid' (ros2/ros2cli#854): both mean stopped.
    Any error while the context is still valid is re-raised."""
    try:
        executor.spin_once(timeout_sec=timeout_s)
    except ExternalShutdownException:
        return False
    except Exception:
        if executor.context.ok():
            raise
        return False
    return executor.context.ok()


class RosSession:
    def __init__(self, ros_args: Sequence[str] | None = None, *, domain_id: int | None = None,
                 prog: str = 'bridge-sim', signals: bool = True):
        self.context = Context()
        self._args = [prog, *(ros_args or [])]
        self._domain_id = domain_id
        self._signals = signals
        self.executor: SingleThreadedExecutor | None = None
        self.nodes: list = []
        self.interrupted = False

    def __enter__(self) -> RosSession:
        kw = {} if self._domain_id is None else {'domain_id': self._domain_id}
        loopback_discovery()  # every socket on 127.0.0.1 (see the function)
        # rclpy installs its SIGINT/SIGTERM handlers only for the default context unless
        # asked: a process-level app wants them (they shut every context down cleanly)
        rclpy.init(args=self._args, context=self.context,
                   signal_handler_options=SignalHandlerOptions.ALL if self._signals
                   else SignalHandlerOptions.NO, **kw)
        self.executor = SingleThreadedExecutor(context=self.context)
        return self

    def add(self, node):
        """Attach ``node`` to the executor; it is destroyed when the session ends."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def ok(self) -> bool:
        return self.context.ok() and not self.interrupted

    def spin(self, until: Callable[[], bool] | None = None, timeout_s: float | None = None,
             step_s: float = 0.05) -> str:
        """Spin until ``until()`` is true ('done'), ``timeout_s`` passes ('timeout') or a
        signal stops the process ('signal')."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            while self.context.ok():
                if until is not None and until():
                    return 'done'
                if deadline is not None and time.monotonic() >= deadline:
                    return 'timeout'
                if not spin_once(self.executor, step_s):
                    break
        except KeyboardInterrupt:
            pass
        self.interrupted = True
        return 'signal'

    def __exit__(self, exc_type, exc, tb) -> bool:
        for node in reversed(self.nodes):
            try:
                if self.executor is not None:
                    self.executor.remove_node(node)
                node.destroy_node()
            except Exception:  # noqa: BLE001 - best effort during shutdown
                pass
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=0.5)
        rclpy.try_shutdown(context=self.context)
        return exc_type is KeyboardInterrupt  # Ctrl-C during set-up is a clean stop too
