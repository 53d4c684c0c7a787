"""The one rclpy lifecycle every bridge_sim ROS process shares.

    with RosSession(ros_args) as ros:
        node = ros.add(MyNode(context=ros.context))
        reason = ros.spin(until=lambda: done, timeout_s=None)

``RosSession`` initialises rclpy on a private Context (SIGINT and SIGTERM handlers
installed, so either stops ``spin`` cleanly), spins an executor (``make_executor``:
rclpy's EventsExecutor, or SingleThreadedExecutor as the fallback), and on
exit destroys its nodes and shuts the context down, whatever happened. ``spin`` returns
why it stopped: 'done' (the predicate), 'timeout', or 'signal' (SIGINT/SIGTERM/Ctrl-C).
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from bridge_sim import signals
from bridge_sim.ros.dds import LOOPBACK_PROFILE, loopback_discovery, loopback_environment

__all__ = ['EXECUTORS', 'LOOPBACK_PROFILE', 'RosSession', 'executor_kind',
           'loopback_discovery', 'make_executor', 'spin_for', 'spin_once']

#: the executors a session can spin: EventsExecutor where rclpy has it (the default), or
#: SingleThreadedExecutor (the fallback: the node's `executor` parameter, or
#: BRIDGE_SIM_EXECUTOR=single for every command)
EXECUTORS = ('events', 'single')


def make_executor(context, kind: str | None = None):
    """The executor of ``kind`` ('events' | 'single'; None or empty: BRIDGE_SIM_EXECUTOR,
    else 'events') on ``context``; 'events' falls back to SingleThreadedExecutor where rclpy
    has no ``rclpy.experimental.EventsExecutor``. Its kind is ``executor_kind(ex)``."""
    from bridge_sim.errors import RosError

    given = str(kind or os.environ.get('BRIDGE_SIM_EXECUTOR', ''))
    name = (given or 'events').strip().lower()
    if name not in EXECUTORS:
        raise RosError(f'executor {given[:40]!r} is not one of {", ".join(EXECUTORS)} '
                       '(set it with -p executor:=single or BRIDGE_SIM_EXECUTOR=single)')
    if name == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an older rclpy: the fallback
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def executor_kind(executor) -> str:
    """'single' for rclpy's SingleThreadedExecutor, else 'events'."""
    return 'single' if isinstance(executor, SingleThreadedExecutor) else 'events'


def spin_once(executor, timeout_s: float, on_error=None) -> bool:
    """One ``executor.spin_once``; False when a signal has shut the context down.

    rclpy's signal handler shuts contexts down from another thread, so a wait that
    starts meanwhile raises ExternalShutdownException, or RCLError 'failed to initialize
    wait set: the given context is not valid' (ros2/ros2cli#854): both mean stopped
    (either executor). Any other error while the context is still valid goes to
    ``on_error(exc)`` (a PeerGuard's ``executor_failure``: the process goes on), or is
    re-raised without one."""
    return _served(executor, lambda: executor.spin_once(timeout_sec=timeout_s), on_error)


def spin_for(executor, timeout_s: float, on_error=None) -> bool:
    """Serve every callback that comes due within ``timeout_s``; False when a signal has
    shut the context down (errors as ``spin_once``).

    On EventsExecutor the callbacks of the whole span run inside rclpy's own C++ loop
    (``spin_until_future_complete`` on a future that never completes), which returns to
    Python once, at the end: a 200 Hz timer no longer costs a Python spin loop per tick
    (benchmarks/bench_node.py). On SingleThreadedExecutor it is one ``spin_once``. For
    spins that only stop on a signal or a deadline (the bridge node): a predicate is
    seen only between spans, so ``RosSession.spin(until=...)`` keeps ``spin_once``."""
    if isinstance(executor, SingleThreadedExecutor):
        return spin_once(executor, timeout_s, on_error)
    never = Future()
    return _served(executor, lambda: executor.spin_until_future_complete(
        never, timeout_sec=timeout_s), on_error)


def _served(executor, serve, on_error) -> bool:
    context = executor.context
    try:
        serve()
    except ExternalShutdownException:
        return False
    except Exception as exc:
        if not context.ok():
            return False
        if on_error is None:
            raise
        on_error(exc)
    return context.ok()


class RosSession:
    def __init__(self, ros_args: Sequence[str] | None = None, *, domain_id: int | None = None,
                 prog: str = 'bridge-sim', signals: bool = True, executor: str | None = None):
        self.context = Context()
        self._args = [prog, *(ros_args or [])]
        self._domain_id = domain_id
        self._signals = signals
        self._kind = executor  # None: the first node's parameter, else BRIDGE_SIM_EXECUTOR
        self._executor = None
        self._entered = False
        self.nodes: list = []
        self.interrupted = False
        self.on_error = None  # exceptions out of spin_once, context valid (a PeerGuard's)

    def __enter__(self) -> RosSession:
        kw = {} if self._domain_id is None else {'domain_id': self._domain_id}
        loopback_environment()  # every socket on 127.0.0.1 (bridge_sim.ros.dds)
        # rclpy installs its SIGINT/SIGTERM handlers only for the default context unless
        # asked: a process-level app wants them (they shut every context down cleanly)
        rclpy.init(args=self._args, context=self.context,
                   signal_handler_options=SignalHandlerOptions.ALL if self._signals
                   else SignalHandlerOptions.NO, **kw)
        self._entered = True
        return self

    @property
    def executor(self):
        """The session's executor, made on first use (``make_executor``: the session's
        ``executor`` if given, else the first added node's ``executor`` parameter if it
        declares one, else BRIDGE_SIM_EXECUTOR)."""
        if self._executor is None and self._entered:
            self._executor = make_executor(self.context, self._kind)
        return self._executor

    def add(self, node):
        """Attach ``node`` to the executor; it is destroyed when the session ends. A node
        with a ``guard`` (ros.guard.PeerGuard) gets what fails inside the executor."""
        self.nodes.append(node)
        if self._executor is None and self._kind is None and node.has_parameter('executor'):
            self._executor = make_executor(self.context,
                                           node.get_parameter('executor').value)
        if self.on_error is None and getattr(node, 'guard', None) is not None:
            self.on_error = node.guard.executor_failure
        self.executor.add_node(node)
        return node

    def ok(self) -> bool:
        return self.context.ok() and not self.interrupted

    def spin(self, until: Callable[[], bool] | None = None, timeout_s: float | None = None,
             step_s: float = 0.05) -> str:
        """Spin until ``until()`` is true ('done'), ``timeout_s`` passes ('timeout') or a
        signal stops the process ('signal')."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        held = signals.deferred_count()
        try:
            # a signal stops the loop between two spans, never inside a callback (the
            # C++ EventsExecutor logged a KeyboardInterrupt out of a timer as FATAL)
            with signals.deferred():
                while self.context.ok() and signals.deferred_count() == held:
                    if until is not None and until():
                        return 'done'
                    step = step_s
                    if deadline is not None:
                        step = min(step_s, deadline - time.monotonic())
                        if step <= 0:
                            return 'timeout'
                    if until is None:  # nothing to look at between callbacks
                        served = spin_for(self.executor, step, self.on_error)
                    else:
                        served = spin_once(self.executor, step, self.on_error)
                    if not served:
                        break
        except KeyboardInterrupt:
            pass
        self.interrupted = True
        return 'signal'

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Every node's publishers, subscriptions, services and timers are destroyed now
        (nothing more arrives or runs), and every node but the first; the first node,
        whose end destroys the DDS participant, and the context's shutdown follow in
        ``_release``: at once in a test or a library, and at the very end of a console
        process (``signals.defer_teardown``), under a hard deadline, because Fast DDS
        2.14 can lock up for good in the participant's destruction."""
        for node in reversed(self.nodes):
            try:
                if self._executor is not None:
                    self._executor.remove_node(node)
                if node is self.nodes[0]:
                    _destroy_entities(node)
                else:
                    node.destroy_node()
            except Exception:  # noqa: BLE001 - best effort during shutdown
                pass
        if self._executor is not None:
            try:
                self._executor.shutdown(timeout_sec=0.5)
            except Exception:  # noqa: BLE001 - the context may already be shut down
                pass
        if not signals.defer_teardown(self._release):
            self._release()
        return exc_type is KeyboardInterrupt  # Ctrl-C during set-up is a clean stop too

    def _release(self) -> None:
        if self.nodes:
            try:
                self.nodes[0].destroy_node()
            except Exception:  # noqa: BLE001 - best effort during shutdown
                pass
        rclpy.try_shutdown(context=self.context)


def _destroy_entities(node) -> None:
    """What ``Node.destroy_node`` destroys before the node itself."""
    for listing, destroy in ((node.publishers, node.destroy_publisher),
                             (node.subscriptions, node.destroy_subscription),
                             (node.clients, node.destroy_client),
                             (node.services, node.destroy_service),
                             (node.timers, node.destroy_timer),
                             (node.guards, node.destroy_guard_condition)):
        for entity in list(listing):
            destroy(entity)
