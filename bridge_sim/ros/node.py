"""The bridge node: the galloping simulation in real time (or faster), on ROS 2.

``BridgeNode`` only wires: it declares the parameters (ranges from ``sim.config``),
builds a ``BridgeRuntime`` (the physics), a ``SimLoop`` (``sim.loop``: the tick loop and
its pacing, without ROS) and a ``PublisherSink`` (messages, serialised once, published
and recorded as the same bytes). On each timer tick the loop advances the runtime and
returns what to publish, in order (the clock, sensor samples, log lines and events with
their severity, the new ``Frame``, "diagnostics now"); the node converts it and hands
every ``Frame`` to every sink (publishers, the Rerun view, ...). A tick with no new
integrator step publishes no deck message, so no two deck messages carry the same stamp.

Subscribes wind/speed (std_msgs/Float64, m/s; best effort, so both reliable and
sensor-data publishers are heard). Services ~/reset (std_srvs/Trigger), ~/pause
(std_srvs/SetBool). ``ros.process`` runs it as a process (`bridge-sim run`; with colcon
`ros2 run bridge_sim bridge_node`).
"""
from __future__ import annotations

import math
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bridge_sim.failures import USER_ERRORS
from bridge_sim.io.bridge import load_params
from bridge_sim.io.work import inputs_checked
from bridge_sim.ros.guard import (
    MAX_BYTES,
    WIND_DEPTH,
    PeerGuard,
    no_type_description,
    parameter_services,
    parameters_fallback,
    service_fallback,
)
from bridge_sim.ros.parameters import (
    MONITORING_PARAMETERS,
    clock_choice,
    declare_all,
    monitoring_config,
    runtime_config,
)
from bridge_sim.ros.sinks import (
    GuardedRecorder,
    PublisherSink,
    RecorderSink,
    Tee,
    decode_wind,
)
from bridge_sim.sim import topics as T
from bridge_sim.sim.description import describe
from bridge_sim.sim.diagnostics import Diagnostics, NodeState, compose
from bridge_sim.sim.frame import Event, Frame
from bridge_sim.sim.loop import DIAGNOSTICS, Clock, Log, Samples, SimLoop
from bridge_sim.sim.pacer import ClockFollower, RealTimePacer
from bridge_sim.sim.runtime import BridgeRuntime
from bridge_sim.sim.severity import Severity
from msgs_adapter import ros_msgs as rm
from msgs_adapter.ros_msgs import STANDARD_GRAVITY


class BridgeNode(Node):
    """The bridge simulation node; see the module docstring."""

    def __init__(self, *, context=None, node_name: str = 'bridge_sim',
                 namespace: str | None = None, parameter_overrides=None, sinks=(),
                 cli_args=None):
        kw = {'context': context,
              'parameter_overrides': no_type_description(parameter_overrides or []),
              'cli_args': cli_args, 'start_parameter_services': False}
        if namespace is not None:
            kw['namespace'] = namespace
        super().__init__(node_name, **kw)
        self._parameter_service = parameter_services(self)  # bounded (guard.py)
        self.sinks = list(sinks)
        declare_all(self)
        try:
            self._build()
        except Exception:
            self._close_outputs()
            raise

    # --- set-up ---------------------------------------------------------------------------
    def _build(self):
        from std_msgs.msg import Float64
        from std_srvs.srv import SetBool, Trigger

        g = lambda name: self.get_parameter(name).value  # noqa: E731
        params = load_params(g('config_file') or None)
        self.rt = BridgeRuntime(params, runtime_config(g),
                                monitoring=monitoring_config(self, params))
        cfg = self.rt.config  # with the time step actually used
        self.fd_branch = None
        if g('branch_file'):
            from bridge_sim.io.branch import load_branch

            self.fd_branch = load_branch(g('branch_file'))
            how = self.rt.use_branch(self.fd_branch.wind_m_per_s, self.fd_branch.stable)
            self.get_logger().info(f"branch file {g('branch_file')}: {how}")
        if self.rt.step.note:
            self._log(Log(self.rt.step.severity, self.rt.step.note))
        self.rate = g('publish_rate')
        self.frame_id = g('frame_id')
        self.use_sim_time, self.publish_clock = clock_choice(g)
        # stamps = an epoch + bridge time: the wall clock at start with the node's own
        # /clock, the first clock time received when it follows another node's
        self.loop = SimLoop(self.rt, RealTimePacer(self.rate, g('real_time_factor')),
                            follower=ClockFollower(cfg.time_step) if self.use_sim_time
                            else None, publish_clock=self.publish_clock,
                            start_ns=time.time_ns())
        if g('record_path'):
            from msgs_adapter.mcap import check_new_bag

            check_new_bag(g('record_path'))
        # every parameter and file has passed: BRIDGE_SIM_CHECK_ONLY stops here, before
        # anything is created, published or recorded (`run --ros-args ...`, bridge_node)
        inputs_checked('run')
        self.recorder = RecorderSink(g('record_path')) if g('record_path') else None
        self.out = PublisherSink(self, frame_id=self.frame_id, publish_clock=self.publish_clock,
                                 params=params, recorder=self.recorder,
                                 frame_rate_hz=self.rate)
        self.out.marker_exaggeration = g('marker_exaggeration')
        self.out.on_recording_error = self._on_recording_error
        self.recording_error: str | None = None
        self.imu = None
        self._make_imu_sink()
        # best effort hears reliable and best-effort (sensor-data) publishers alike; deep
        # enough for the executor to fall behind for a while (guard.WIND_DEPTH)
        wind_qos = QoSProfile(depth=WIND_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
        guard = self.guard = PeerGuard(self.get_logger(), alive=self.context.ok,
                                       on_failure=lambda source, text:
                                       self._event(Severity.WARN, f'{source}: dropped: {text}'))
        self.create_subscription(Float64, T.WIND, guard.wrap(
            T.WIND, self._on_wind, max_bytes=MAX_BYTES['std_msgs/msg/Float64']),
            wind_qos, raw=True)
        self.create_service(Trigger, '~/reset', guard.wrap('~/reset', self._on_reset,
                                                            service_fallback))
        self.create_service(SetBool, '~/pause', guard.wrap('~/pause', self._on_pause,
                                                            service_fallback))
        self.add_on_set_parameters_callback(guard.wrap('parameters', self._on_set_parameters,
                                                       parameters_fallback))
        # the live parameters besides the monitoring ones: name -> apply(value) -> outputs
        self._live = {'real_time_factor': self.loop.set_real_time_factor,
                      'max_wind_speed': lambda v: self.rt.set_max_wind_speed(v) or [],
                      'marker_exaggeration': self._set_exaggeration,
                      'sensor_remove_gravity': self._set_remove_gravity}
        self.timer = self.create_timer(1.0 / self.rate, guard.wrap('tick', self._tick),
                                       clock=self._steady_clock())
        s = self.rt.summary()
        u_star = (f'{s.u_star_m_per_s:.2f} m/s' if math.isfinite(s.u_star_m_per_s)
                  else f'none ({self.rt.msm.kind})')
        new_rate = min(self.rate, self.pacer.real_time_factor / cfg.time_step)
        self.get_logger().info(
            f'bridge ready: {s.critical_mode} mode critical, Uc = {s.uc_m_per_s:.2f} m/s, '
            f'U* = {u_star}; N = {s.n_intervals}, dt = {s.time_step_s:.4g} s, '
            f'real_time_factor = {self.pacer.real_time_factor:g}, ticking at {self.rate:g} Hz; '
            f'deck topics carry each new state once (about {new_rate:g} Hz at this factor)')
        self._publish_description()
        self._publish_diagnostics()

    def _publish_description(self):
        """bridge/description now (at start, and when what it says changes)."""
        self.out.describe(describe(self.rt), self.stamp_ns())

    def _make_imu_sink(self):
        from bridge_sim.ros.sensors import ImuSink

        mon = self.rt.monitor
        self.out.set_monitoring(mon is not None and bool(mon.names))
        if self.imu is not None:
            self.imu.destroy(self)
            self.imu = None
        if mon is not None and mon.names:
            per_tick = mon.rate * self.pacer.real_time_factor / self.rate
            # the bytes also go to the recorder and the taps, when there are any
            copies = [*([] if self.recorder is None else
                        [GuardedRecorder(self.recorder, self._on_recording_error)]),
                      *self.out.taps]
            self.imu = ImuSink(self, mon.names, qos_depth=max(10, int(2 * per_tick) + 10),
                               recorder=Tee(*copies) if copies else None,
                               include_gravity=not self.get_parameter(
                                   'sensor_remove_gravity').value,
                               frame_id=self.frame_id, stations=mon.stations)

    def add_tap(self, tap) -> None:
        """Give every message's bytes also to ``tap`` (``write(topic, type_name, cdr,
        log_time_ns)``, ``close()``; a FoxgloveSink), the accelerometers' included."""
        self.out.add_tap(tap)
        self._make_imu_sink()

    @staticmethod
    def _steady_clock():
        from rclpy.clock import Clock as RosClock
        from rclpy.clock import ClockType

        return RosClock(clock_type=ClockType.STEADY_TIME)

    # --- the loop's state, read by tools and tests ----------------------------------------
    pacer = property(lambda self: self.loop.pacer)
    follower = property(lambda self: self.loop.follower)
    ticks = property(lambda self: self.loop.ticks)
    paused = property(lambda self: self.loop.paused)
    start_ns = property(lambda self: self.loop.start_ns)
    clock_publishers = property(lambda self: self.loop.clock_publishers)

    def stamp_ns(self) -> int:
        return self.loop.stamp_ns()

    # --- callbacks ------------------------------------------------------------------------
    def _on_wind(self, cdr: bytes):
        self.out.record(T.WIND, cdr, self.stamp_ns())  # the input, rejected values included
        self._emit(self.loop.wind(decode_wind(cdr)))

    def _on_reset(self, request, response):
        self._emit(self.loop.reset())
        response.success = True
        response.message = 'state reset to the initial condition'
        return response

    def _on_pause(self, request, response):
        self._emit(self.loop.pause(request.data))
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        return response

    def _on_set_parameters(self, plist):
        from rcl_interfaces.msg import SetParametersResult

        mon_changes = {p.name: p.value for p in plist if p.name in MONITORING_PARAMETERS}
        if mon_changes:
            try:
                self.rt.set_monitoring(monitoring_config(self, self.rt.params, mon_changes))
            except (*USER_ERRORS, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc)[:300])
            self._make_imu_sink()
            self._event(Severity.OK, f'monitoring set: {sorted(mon_changes)}')
            self._publish_description()
            # now, so a recording has the new thresholds at the bridge time they start
            self._publish_diagnostics()
        for p in plist:
            if p.name in self._live:
                self._emit(self._live[p.name](p.value))
        return SetParametersResult(successful=True)

    def _set_exaggeration(self, value) -> list:
        self.out.marker_exaggeration = float(value)
        return []

    def _set_remove_gravity(self, value) -> list:
        if self.imu is None:
            return []
        self.imu.include_gravity = not value
        # readers of a recording learn it from /diagnostics
        return [self.loop.event(Severity.OK, f'sensor_remove_gravity set to {value}'),
                DIAGNOSTICS]

    def _on_recording_error(self, text: str):
        self.recording_error = text
        self._emit([Log(Severity.ERROR, f'{text}; the simulation goes on without recording'),
                    self.loop.event(Severity.ERROR, text), DIAGNOSTICS])

    # --- the tick: the loop decides, the node converts and publishes ---------------------
    def _tick(self):
        now = self.get_clock().now().nanoseconds if self.loop.follower is not None else 0
        self._emit(self.loop.tick(now))

    def _emit(self, outputs) -> None:
        """Publish the loop's outputs, in their order (``sim.loop``)."""
        for o in outputs:
            if isinstance(o, Frame):
                self.out.frame(o)
                for sink in self.sinks:
                    sink.frame(o)
            elif isinstance(o, Event):
                for sink in self.sinks:
                    sink.event(o)
            elif isinstance(o, Log):
                self._log(o)
            elif isinstance(o, Clock):
                self.out.clock(o.stamp_ns)  # first: no sample is stamped ahead of /clock
            elif isinstance(o, Samples):
                if self.imu is not None:
                    self.imu.publish_all(o.batches, epoch_ns=o.epoch_ns)
            elif o is DIAGNOSTICS:
                self._publish_diagnostics()

    def _log(self, log: Log) -> None:
        # one call site per severity: rclpy fixes the severity of each call site
        logger = self.get_logger()
        if log.severity == Severity.ERROR:
            logger.error(log.text)
        elif log.severity == Severity.WARN:
            logger.warning(log.text)
        else:
            logger.info(log.text)

    def _event(self, severity: Severity, text: str):
        self._emit([self.loop.event(severity, text)])

    # --- diagnostics ----------------------------------------------------------------------
    def diagnostics(self) -> Diagnostics:
        """The node's status, composed by ``sim.diagnostics.compose`` (the one place)."""
        state = NodeState(
            paused=self.paused,
            recording=('off' if self.recorder is None else
                       'stopped' if self.recording_error else 'on'),
            recording_error=self.recording_error,
            publish_clock=self.publish_clock, clock_publishers=self.loop.clock_publishers,
            real_time_factor=self.pacer.real_time_factor, use_sim_time=self.use_sim_time,
            sensor_gravity=(None if self.imu is None else
                            STANDARD_GRAVITY if self.imu.include_gravity else 0.0),
            peer_failures=self.guard.total, peer_failure=self.guard.last,
            **({} if self.loop.follower is None else
               self.loop.follower.state(self.rt.sim_time_s)))
        return compose(self.rt, self.pacer, state)

    def _publish_diagnostics(self):
        self.loop.diagnostics_due.mark()
        self._emit(self.loop.clock_publishers_seen(self.count_publishers(T.CLOCK)))
        d = self.diagnostics()
        fqn = self.get_fully_qualified_name()
        stamp = self.stamp_ns()
        msg = rm.diagnostics_msg(stamp, f'bridge_sim: {fqn}', fqn, d.level, d.message,
                                 d.values)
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
