"""The bridge node: the galloping simulation in real time (or faster), on ROS 2.

``BridgeNode`` only wires: it declares the parameters (ranges from ``sim.config``),
builds a ``BridgeRuntime`` (the physics), a ``RealTimePacer`` (wall time), and a
``PublisherSink`` (messages, serialised once, published and recorded as the same bytes),
and on each timer tick advances the runtime and hands every new state, as one ``Frame``,
to every sink (publishers, the Rerun view, ...). A tick with no new integrator step
publishes no deck message, so no two deck messages carry the same stamp.

Subscribes wind/speed (std_msgs/Float64, m/s; best effort, so both reliable and
sensor-data publishers are heard). Services ~/reset (std_srvs/Trigger), ~/pause
(std_srvs/SetBool). With colcon the node is `ros2 run bridge_sim bridge_node`.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bridge_sim.errors import RosError
from bridge_sim.failures import USER_ERRORS
from bridge_sim.io.bridge import load_params
from bridge_sim.physics.fd.simulation import IntegrationError
from bridge_sim.ros.guard import PeerGuard, parameters_fallback, service_fallback
from bridge_sim.ros.parameters import (
    MONITORING_PARAMETERS,
    declare_all,
    monitoring_config,
)
from bridge_sim.ros.sinks import (
    GuardedRecorder,
    PublisherSink,
    RecorderSink,
    Tee,
    decode_wind,
)
from bridge_sim.sim import topics as T
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.description import describe
from bridge_sim.sim.diagnostics import Diagnostics, NodeState, compose
from bridge_sim.sim.frame import Event, Regime
from bridge_sim.sim.pacer import ClockFollower, RealTimePacer, Throttle
from bridge_sim.sim.runtime import Advanced, BridgeRuntime, WindRejected
from msgs_adapter import ros_msgs as rm
from msgs_adapter.ros_msgs import STANDARD_GRAVITY

#: /diagnostics period, besides every regime change [s]
DIAGNOSTICS_PERIOD_S = 1.0
#: how long a throttled warning stays quiet [s]
WARN_THROTTLE_S = 5.0
class BridgeNode(Node):
    """The bridge simulation node; see the module docstring."""

    def __init__(self, *, context=None, node_name: str = 'bridge_sim',
                 namespace: str | None = None, parameter_overrides=None, sinks=(),
                 cli_args=None):
        kw = {'context': context, 'parameter_overrides': list(parameter_overrides or []),
              'cli_args': cli_args}
        if namespace is not None:
            kw['namespace'] = namespace
        super().__init__(node_name, **kw)
        self.sinks = list(sinks)
        self._declare_parameters()
        try:
            self._build()
        except Exception:
            self._close_outputs()
            raise

    # --- set-up ---------------------------------------------------------------------------
    def _declare_parameters(self):
        declare_all(self)

    def _build(self):
        from std_msgs.msg import Float64
        from std_srvs.srv import SetBool, Trigger

        g = lambda name: self.get_parameter(name).value  # noqa: E731
        params = load_params(g('config_file') or None)
        cfg = RuntimeConfig(
            n_intervals=g('n_intervals'),
            time_step=g('time_step'),
            initial_mode=g('initial_mode'),
            initial_amplitude=g('initial_amplitude'),
            initial_wind_speed=g('initial_wind_speed'),
            max_wind_speed=g('max_wind_speed'),
            allow_coarse_time_step=g('allow_coarse_time_step'),
            tick_s=g('real_time_factor') / g('publish_rate'),
        )
        sensors = g('sensors')
        cfg = dataclasses.replace(cfg, sample_s=1.0 / g('sensor_rate') if sensors else 0.0)
        self.rt = BridgeRuntime(params, cfg, monitoring=self._monitoring_config(params))
        cfg = self.rt.config  # with the time step actually used
        self.fd_branch = None
        if g('branch_file'):
            from bridge_sim.io.branch import load_branch

            self.fd_branch = load_branch(g('branch_file'))
            self.get_logger().info(f"branch file {g('branch_file')}: "
                                   f'{self.rt.use_branch(*self.fd_branch)}')
        note = self.rt.time_step_note
        if note and ('coarse' in note or 'too large' in note):
            self.get_logger().warning(note)
        elif note:
            self.get_logger().info(note)
        self.rate = g('publish_rate')
        self.frame_id = g('frame_id')
        self.use_sim_time = bool(g('use_sim_time'))
        self.follower = ClockFollower(cfg.time_step) if self.use_sim_time else None
        # one timeline on the graph: the node's own /clock, or another node's it follows
        self.publish_clock = g('publish_clock') and not self.use_sim_time
        if not g('publish_clock') and not self.use_sim_time:
            raise RosError(
                'publish_clock:=false would stamp messages in bridge time that nothing on '
                'the graph publishes: keep publish_clock (the default), or follow another '
                "node's /clock with use_sim_time:=true")
        self.pacer = RealTimePacer(self.rate, g('real_time_factor'))
        self._diag_due = Throttle(DIAGNOSTICS_PERIOD_S)
        self.recorder = RecorderSink(g('record_path')) if g('record_path') else None
        self.out = PublisherSink(self, frame_id=self.frame_id, publish_clock=self.publish_clock,
                                 params=params, recorder=self.recorder,
                                 frame_rate_hz=self.rate)
        self.out.marker_exaggeration = g('marker_exaggeration')
        self.out.on_recording_error = self._on_recording_error
        self.recording_error: str | None = None
        self.imu = None
        self._make_imu_sink()
        # best effort hears reliable and best-effort (sensor-data) publishers alike
        wind_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        guard = self.guard = PeerGuard(self.get_logger(), alive=self.context.ok,
                                       on_failure=lambda source, text:
                                       self._event('warn', f'{source}: dropped: {text}'))
        self.create_subscription(Float64, T.WIND, guard.wrap(T.WIND, self._on_wind),
                                 wind_qos, raw=True)
        self.create_service(Trigger, '~/reset', guard.wrap('~/reset', self._on_reset,
                                                            service_fallback))
        self.create_service(SetBool, '~/pause', guard.wrap('~/pause', self._on_pause,
                                                            service_fallback))
        self.add_on_set_parameters_callback(guard.wrap('parameters', self._on_set_parameters,
                                                       parameters_fallback))
        self.paused = False
        self.ticks = 0  # timer ticks so far (tests wait on it instead of sleeping)
        self.clock_publishers = 1
        # stamps = this epoch + bridge time: the wall clock at start with the node's own
        # /clock, the first clock time received when it follows another node's
        self.start_ns = 0 if self.use_sim_time else time.time_ns()
        self._last_regime = self.rt.regime()
        self._last_stamp = None
        self.timer = self.create_timer(1.0 / self.rate, guard.wrap('tick', self._tick),
                                       clock=self._steady_clock())
        s = self.rt.summary()
        u_star = s['U* [m/s]']
        u_star_text = (f'{u_star:.2f} m/s' if math.isfinite(u_star)
                       else f'none ({self.rt.msm.kind})')
        new_rate = min(self.rate, self.pacer.real_time_factor / cfg.time_step)
        self.get_logger().info(
            f"bridge ready: {s['critical_mode']} mode critical, Uc = {s['Uc [m/s]']:.2f} m/s, "
            f'U* = {u_star_text}; N = {cfg.n_intervals}, dt = {cfg.time_step:.4g} s, '
            f'real_time_factor = {self.pacer.real_time_factor:g}, ticking at {self.rate:g} Hz; '
            f'deck topics carry each new state once (about {new_rate:g} Hz at this factor)')
        self._publish_description()
        self._publish_diagnostics()

    def _publish_description(self):
        """bridge/description now (at start, and when what it says changes)."""
        self.out.describe(describe(self.rt), self.stamp_ns())

    def _monitoring_config(self, params, changes: dict | None = None):
        return monitoring_config(self, params, changes)

    def _make_imu_sink(self):
        from bridge_sim.ros.sensors import ImuSink

        mon = self.rt.monitor
        if self.imu is not None:
            self.imu.destroy(self)
            self.imu = None
        if mon is not None and mon.names:
            per_tick = mon.rate * self.pacer.real_time_factor / self.rate
            self.imu = ImuSink(self, mon.names, qos_depth=max(10, int(2 * per_tick) + 10),
                               recorder=Tee(GuardedRecorder(self.recorder,
                                                            self._on_recording_error),
                                            *self.out.taps),
                               include_gravity=not self.get_parameter(
                                   'sensor_remove_gravity').value)

    def add_tap(self, tap) -> None:
        """Give every message's bytes also to ``tap`` (``write(topic, type_name, cdr,
        log_time_ns)``, ``close()``; a FoxgloveSink), the accelerometers' included."""
        self.out.taps.append(tap)
        self._make_imu_sink()

    @staticmethod
    def _steady_clock():
        from rclpy.clock import Clock, ClockType

        return Clock(clock_type=ClockType.STEADY_TIME)

    # legacy read access used by tools and tests
    @property
    def rtf(self) -> float:
        return self.pacer.real_time_factor

    # --- callbacks ------------------------------------------------------------------------
    def _on_wind(self, cdr: bytes):
        self.out.record(T.WIND, cdr, self.stamp_ns())  # the input, rejected values included
        try:
            self.rt.set_wind(decode_wind(cdr))
        except WindRejected as exc:
            self.get_logger().warning(
                f'rejected wind message ({self.rt.rejected} so far): {exc}; keeping '
                f'{self.rt.wind:g} m/s', throttle_duration_sec=1.0)
            self._event('warn', f'rejected wind: {exc}')

    def _on_reset(self, request, response):
        self.rt.reset()
        self._event('info', 'reset to the initial condition')
        response.success = True
        response.message = 'state reset to the initial condition'
        return response

    def _on_pause(self, request, response):
        self.paused = bool(request.data)
        self.pacer.resume()
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        self._event('info', response.message)
        return response

    def _on_set_parameters(self, plist):
        from rcl_interfaces.msg import SetParametersResult

        mon_changes = {p.name: p.value for p in plist if p.name in MONITORING_PARAMETERS}
        if mon_changes:
            try:
                config = self._monitoring_config(self.rt.params, mon_changes)
                self.rt.set_monitoring(config)
            except (*USER_ERRORS, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc)[:300])
            self._make_imu_sink()
            self._event('info', f'monitoring set: {sorted(mon_changes)}')
            self._publish_description()
            # now, so a recording has the new thresholds at the bridge time they start
            self._publish_diagnostics()
        for p in plist:
            if p.name == 'real_time_factor':
                self.pacer.real_time_factor = float(p.value)
                self._event('info', f'real_time_factor set to {p.value:g}')
            elif p.name == 'max_wind_speed':
                self.rt.set_max_wind_speed(p.value)
            elif p.name == 'marker_exaggeration':
                self.out.marker_exaggeration = float(p.value)
            elif p.name == 'sensor_remove_gravity' and self.imu is not None:
                self.imu.include_gravity = not p.value
                self._event('info', f'sensor_remove_gravity set to {p.value}')
                self._publish_diagnostics()  # readers of a recording learn it from here
        return SetParametersResult(successful=True)

    def _on_recording_error(self, text: str):
        self.recording_error = text
        self.get_logger().error(f'{text}; the simulation goes on without recording')
        self._event('error', text)
        self._publish_diagnostics()

    # --- the tick -------------------------------------------------------------------------
    def _tick(self):
        self.ticks += 1
        seconds, budget = self.pacer.plan()
        n = 0
        done = None
        if self.follower is not None:  # lockstep: up to the clock's time, never past it
            follow = self.follower.steps(self.get_clock().now().nanoseconds,
                                         self.rt.sim_time_s)
            self.start_ns = self.follower.origin_ns or 0
        if not self.paused and not self.rt.diverged:
            t0 = self.pacer.perf()
            try:
                if self.follower is None:
                    done = self.rt.advance(seconds, max_steps=budget)
                else:
                    k = min(follow, budget)
                    done = self.rt.advance_steps(k) if k > 0 else Advanced()
                    done.wanted = follow
                n, wanted = done.steps, done.wanted
            except IntegrationError as exc:
                n, wanted = 0, 0
                self.get_logger().error(
                    f'integration stopped: {exc}. Call ~/reset (std_srvs/Trigger) to restart '
                    'from the initial condition.')
                self._event('error', f'integration diverged: {exc}')
                self._publish_diagnostics()
            if self.pacer.done(n, wanted, self.pacer.perf() - t0, self.rt.sim_time_s):
                self.get_logger().warning(
                    f'cannot keep up with real_time_factor {self.rtf:g}: {wanted} steps '
                    f'wanted in a {self.pacer.period_s * 1e3:.0f} ms tick, {budget} fit '
                    f'(achieved factor {self.pacer.achieved_rtf:.0f}); the physics is '
                    'unchanged, simulated time lags', throttle_duration_sec=WARN_THROTTLE_S)
        if n > 0 and self.publish_clock:
            self.out.clock(self.stamp_ns())  # first: no sample is stamped ahead of /clock
        if done is not None:
            self._publish_sensors(done)
        if n > 0 and not self.rt.diverged:
            self._publish_frame()
        elif self._diag_due.due():
            self._publish_diagnostics()

    def _publish_sensors(self, done):
        if self.imu is not None:
            for batch in done.samples:
                self.imu.publish(batch, epoch_ns=self.start_ns)
        for ch in done.alarms:
            level = {'ok': 'info'}.get(ch.new.name.lower(), ch.new.name.lower())
            text = f'alarm {ch.old.name} -> {ch.new.name}: {ch.reason}'
            if level == 'info':  # rclpy fixes one severity per call site
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)
            self._event(level, text)
        if done.alarms:
            self._publish_diagnostics()

    def stamp_ns(self) -> int:
        return self.start_ns + int(round(self.rt.sim_time_s * 1e9))

    def _publish_frame(self):
        stamp = self.stamp_ns()
        if stamp == self._last_stamp:  # sub-nanosecond step: nothing new to stamp
            return
        self._last_stamp = stamp
        frame = self.rt.frame(stamp)
        self.out.frame(frame)
        for sink in self.sinks:
            sink.frame(frame)
        regime = frame.regime
        if regime != self._last_regime:
            level = 'warn' if regime.level == 'warn' else 'info'
            self._event(level, f'regime {self._last_regime} -> {regime} at wind '
                               f'{frame.wind_speed:.2f} m/s')
            if regime == Regime.BEYOND:
                self.get_logger().warning(
                    f'wind {frame.wind_speed:.1f} m/s is past the single-mode limit '
                    f'{self.rt.single_mode_limit:.1f} m/s ({self.rt.single_mode_source}): '
                    'the one-mode MSM prediction no longer describes the FD model: msm/* '
                    'topics pause until the wind drops below it')
            self._last_regime = regime
            self._publish_diagnostics()
        elif self._diag_due.due():
            self._publish_diagnostics()

    def _event(self, level, text):
        ev = Event(self.stamp_ns(), level, text)
        for sink in self.sinks:
            sink.event(ev)

    # --- diagnostics ----------------------------------------------------------------------
    def _check_clock_publishers(self):
        n = self.count_publishers(T.CLOCK)
        if self.use_sim_time:
            self.clock_publishers = n
            return
        if n > 1 and n != self.clock_publishers:
            self.get_logger().warning(
                f'{n} publishers on /clock: another node publishes a clock on this graph, so '
                'use_sim_time nodes see time jump back and forth. Keep one clock per ROS '
                'graph: publish_clock:=true on one bridge only, or give each bridge its own '
                'ROS_DOMAIN_ID')
            self._event('warn', f'{n} publishers on /clock (one clock per graph)')
        self.clock_publishers = n

    def diagnostics(self) -> Diagnostics:
        """The node's status, composed by ``sim.diagnostics.compose`` (the one place)."""
        state = NodeState(
            paused=self.paused,
            recording=('off' if self.recorder is None else
                       'stopped' if self.recording_error else 'on'),
            recording_error=self.recording_error,
            publish_clock=self.publish_clock, clock_publishers=self.clock_publishers,
            real_time_factor=self.rtf, use_sim_time=self.use_sim_time,
            sensor_gravity=(None if self.imu is None else
                            STANDARD_GRAVITY if self.imu.include_gravity else 0.0),
            peer_failures=self.guard.total, peer_failure=self.guard.last)
        return compose(self.rt, self.pacer, state)

    def _publish_diagnostics(self):
        self._diag_due.mark()
        self._check_clock_publishers()
        d = self.diagnostics()
        vals, level, message = d.values, d.level, d.message
        fqn = self.get_fully_qualified_name()
        stamp = self.stamp_ns()
        msg = rm.diagnostics_msg(stamp, f'bridge_sim: {fqn}', fqn, level, message, vals)
        self.out.send(T.DIAGNOSTICS, msg, stamp)

    # --- shutdown -------------------------------------------------------------------------
    def _close_outputs(self):
        for sink in self.sinks:
            sink.close()
        self.sinks = []
        out = getattr(self, 'out', None)
        if out is not None:
            out.close()
        elif getattr(self, 'recorder', None) is not None:
            self.recorder.close()

    def close(self):
        """Close every sink and finalise an in-process recording (idempotent)."""
        self._close_outputs()


def make_node(context=None, node_name: str = 'bridge_sim', namespace: str | None = None,
              parameter_overrides=None, sinks=(), cli_args=None) -> BridgeNode:
    """A BridgeNode (rclpy must be initialised on ``context``)."""
    return BridgeNode(context=context, node_name=node_name, namespace=namespace,
                      parameter_overrides=parameter_overrides, sinks=sinks, cli_args=cli_args)


def run(argv_ros: list[str], rerun_args=None, exaggeration: float = 1.0,
        foxglove_port: int | None = None) -> int:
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
            return 0  # SIGINT/SIGTERM while the node was being built: a clean stop
        session.add(node)
        if foxglove_port is not None:
            from bridge_sim.ros.foxglove_server import FoxgloveSink

            fox = FoxgloveSink(foxglove_port)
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
                                        else list(zip(*node.fd_branch))))
        session.spin()
    finally:
        if node is not None:
            node.close()
        session.__exit__(None, None, None)
    return 0


def main(argv=None) -> int:
    """`ros2 run bridge_sim bridge_node [--ros-args ...]` (through cli.main.node_main)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] != '--ros-args':
        argv = ['--ros-args'] + argv if any(a.startswith('-p') for a in argv) else argv
    try:
        return run(argv)
    except USER_ERRORS as exc:
        print(f'bridge_node: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
