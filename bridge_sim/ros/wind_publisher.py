"""The wind publisher: a wind profile on the bridge's wind/speed topic (std_msgs/Float64, m/s).

``WindPublisher`` is the node (any rclpy context: the demo runs it beside the bridge node);
``publish`` is ``bridge-sim wind``'s process: a ``RosSession`` spun until the profile ends or
``stop()`` turns true (the CLI's SIGINT/SIGTERM flag), the last value delivered either way.
"""
from __future__ import annotations

import contextlib
import math
import re
import time
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from bridge_sim.errors import RosError
from bridge_sim.ros.guard import no_type_description, parameter_services
from bridge_sim.sim import topics


class WindPublisher:
    """A node publishing ``prof`` on wind/speed at ``rate`` Hz (wall clock), in profile
    time from the wall clock x ``time_scale`` or from /clock (``follow_clock``).
    ``done`` turns true after ``length`` profile seconds unless ``loop``."""

    def __init__(self, prof, length: float, *, context=None, namespace: str = '/',
                 rate: float = 10.0, time_scale: float = 1.0, follow_clock: bool = False,
                 loop: bool = False, quiet: bool = False):
        from rosgraph_msgs.msg import Clock as ClockMsg
        from std_msgs.msg import Float64

        self.prof, self.length, self.loop, self.quiet = prof, length, loop, quiet
        self.time_scale, self.follow_clock = time_scale, follow_clock
        self.node = Node('bridge_wind', namespace=namespace, context=context,
                         parameter_overrides=no_type_description(),
                         start_parameter_services=False)
        self.node._parameter_service = parameter_services(self.node)  # bounded (guard.py)
        self.pub = self.node.create_publisher(Float64, topics.WIND, 10)
        self._Float64 = Float64
        self.t0 = self.clock0 = self.clock = None
        self.done = False
        self.sent = 0
        self.last_t = 0.0
        self._last_print = 0.0
        if follow_clock:
            self.node.create_subscription(ClockMsg, topics.CLOCK, self._on_clock, 10)
        self.timer = self.node.create_timer(1.0 / rate, self._tick,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME),
                                            autostart=False)

    def start(self):
        self.timer.reset()

    def _on_clock(self, msg):
        from msgs_adapter.ros_msgs import ns_from_time

        ns = ns_from_time(msg.clock)
        if self.clock0 is None:
            self.clock0 = ns
        self.clock = ns

    def profile_time(self, now: float):
        if self.follow_clock:
            return None if self.clock is None else (self.clock - self.clock0) * 1e-9
        if self.t0 is None:
            self.t0 = now
        return (now - self.t0) * self.time_scale

    def _tick(self):
        now = time.monotonic()
        t = self.profile_time(now)
        if t is None or self.done:
            return
        if math.isfinite(self.length) and t > self.length:
            if self.loop:
                t = math.fmod(t, self.length)
            else:
                t = self.length
                self.done = True
        U = self.prof(t)
        self.pub.publish(self._Float64(data=float(U)))
        self.sent += 1
        self.last_t = t
        if not self.quiet and (now - self._last_print >= 5.0 or self.done):
            self._last_print = now
            total = f'/{self.length:g}' if math.isfinite(self.length) else ''
            print(f'[wind] t = {t:8.1f}{total} s  U = {U:6.2f} m/s  ({self.prof.name}, '
                  f'{self.sent} msgs)', flush=True)

    def flush(self, timeout_s: float = 1.0) -> None:
        """Wait (up to ``timeout_s``) until subscribers acknowledged what was sent."""
        from rclpy.duration import Duration

        with contextlib.suppress(Exception):  # the context may be shutting down
            self.pub.wait_for_all_acked(Duration(seconds=timeout_s))


def _ros_args_error(ros_args, exc) -> str:
    """One line for rclpy's refusal of ``ros_args``."""
    if type(exc).__name__ == 'UnknownROSArgsError':
        unknown = str(exc.args[0]) if exc.args else ''
        return (f'unknown ROS arguments {unknown[:80]}: bridge-sim options go before '
                '--ros-args, ROS arguments after it (see --ros-args --help)')
    why = re.sub(r',? at /\S+.*$', '', str(exc).splitlines()[0] if str(exc) else repr(exc))
    why = why.replace('failed to initialize rcl: ', '')
    return (f'--ros-args rejected by rclpy: {why[:160]} (got {" ".join(ros_args)[:80]!r}; '
            'example: --ros-args -r __ns:=/bridge1)')


def publish(prof, length: float, *, ros_args=(), namespace: str = '/', rate: float = 10.0,
            time_scale: float = 1.0, follow_clock: bool = False, loop: bool = False,
            quiet: bool = False, stop: Callable[[], bool] = lambda: False) -> str:
    """Publish ``prof`` until ``length`` profile seconds (or forever). Returns 'done', or
    'stopped' when ``stop()`` turned true or a signal reached rclpy; the last value is
    delivered (acknowledged, up to 1 s) either way."""
    from bridge_sim.ros.lifecycle import RosSession

    session = RosSession(ros_args, prog='bridge-sim-wind')
    try:
        session.__enter__()
    except Exception as exc:  # rclpy's RCLError / UnknownROSArgsError: bad --ros-args
        raise RosError(_ros_args_error(ros_args, exc)) from None
    try:
        wp = WindPublisher(prof, length, context=session.context, namespace=namespace,
                           rate=rate, time_scale=time_scale, follow_clock=follow_clock,
                           loop=loop, quiet=quiet)
        session.add(wp.node)
        # wait (up to 5 s) for the bridge to subscribe so the first messages are not lost
        session.spin(until=lambda: stop() or wp.pub.get_subscription_count() > 0,
                     timeout_s=5.0)
        if not stop() and wp.pub.get_subscription_count() == 0 and not quiet:
            print(f'[wind] no subscriber on {wp.node.resolve_topic_name(topics.WIND)} '
                  'yet; publishing anyway (is the bridge node running, same '
                  'ROS_DOMAIN_ID?)', flush=True)
        if session.ok() and not stop():
            wp.start()
            session.spin(until=lambda: wp.done or stop())
        if session.context.ok():  # let the last profile value reach the bridge
            wp.flush()
    finally:
        session.__exit__(None, None, None)
    if not quiet and not wp.done:
        print(f'[wind] stopped after {wp.sent} messages (t = {wp.last_t:.1f} s)', flush=True)
    return 'done' if wp.done else 'stopped'
