"""Run the bridge node: the galloping simulation in real time (or faster), on ROS 2.

    bridge-sim run                                  # real time, case-study bridge
    bridge-sim run --ros-args -p real_time_factor:=100.0 -p initial_wind_speed:=38.0
    bridge-sim run --rerun save out.rrd             # also log to Rerun
    bridge-sim run --ros-args --params-file config/params.yaml -r __ns:=/bridge1

Subscribes wind/speed (std_msgs/Float64, m/s). Publishes deck/displacement,
deck/points, deck/modal_amplitude, msm/amplitude, msm/steady_amplitude (SI units),
/diagnostics (1 Hz and on every regime change) and /clock (publish_clock:=true).
Services ~/reset (std_srvs/Trigger) and ~/pause (std_srvs/SetBool). With colcon the
same node is `ros2 run bridge_sim bridge_node`. DDS stays on this machine when
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (run.sh sets it).
"""
from __future__ import annotations

import os
import sys
import time

from bridge_sim.errors import BridgeSimError
from bridge_sim.physics.fd import IntegrationError
from bridge_sim.physics.params import load_params
from bridge_sim.sim import topics
from bridge_sim.sim.config import PARAMETERS, RuntimeConfig
from bridge_sim.sim.frame import Event
from bridge_sim.sim.runtime import BEYOND, BridgeRuntime, WindRejected


def _declare(node):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    for name, (default, desc, rng, ro) in PARAMETERS.items():
        d = ParameterDescriptor(description=desc, read_only=ro)
        if rng is not None and isinstance(default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                         to_value=float(rng[1]), step=0.0)]
        elif rng is not None:
            d.integer_range = [IntegerRange(from_value=rng[0], to_value=rng[1], step=1)]
        node.declare_parameter(name, default, d)


def make_node(context=None, node_name: str = 'bridge_sim', namespace: str | None = None,
              parameter_overrides=None, sinks=(), cli_args=None):
    """Create the bridge node (rclpy must be initialised on ``context``)."""
    from rclpy.node import Node

    class BridgeNode(Node):
        """Wires the runtime to ROS: parameters, subscriptions, timer, publishers."""

        def __init__(self):
            kw = {'context': context, 'parameter_overrides': parameter_overrides or [],
                  'cli_args': cli_args}
            if namespace is not None:
                kw['namespace'] = namespace
            super().__init__(node_name, **kw)
            _declare(self)
            self._build()

        # --- set-up -----------------------------------------------------------------------
        def _build(self):
            from diagnostic_msgs.msg import DiagnosticArray
            from rclpy.clock import Clock, ClockType
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock as ClockMsg
            from sensor_msgs.msg import PointCloud2
            from std_msgs.msg import Float64, Float64MultiArray
            from std_srvs.srv import SetBool, Trigger

            g = self.get_parameter
            params = load_params(g('config_file').value or None)
            cfg = RuntimeConfig(
                n_intervals=g('n_intervals').value,
                time_step=g('time_step').value,
                initial_mode=g('initial_mode').value,
                initial_amplitude=g('initial_amplitude').value,
                initial_wind_speed=g('initial_wind_speed').value,
                max_wind_speed=g('max_wind_speed').value,
            )
            self.rt = BridgeRuntime(params, cfg)
            self.rtf = g('real_time_factor').value
            self.rate = g('publish_rate').value
            self.frame_id = g('frame_id').value
            self.publish_clock = g('publish_clock').value
            self.sinks = list(sinks)
            self.recorder = None
            if g('record_path').value:
                from msgs_adapter.mcap.io import BagWriter

                self.recorder = BagWriter(g('record_path').value)
            qos = QoSProfile(depth=10)
            self.pub = {
                topics.DISPLACEMENT: self.create_publisher(Float64MultiArray,
                                                           topics.DISPLACEMENT, qos),
                topics.POINTS: self.create_publisher(PointCloud2, topics.POINTS, qos),
                topics.MODAL_AMPLITUDE: self.create_publisher(Float64,
                                                              topics.MODAL_AMPLITUDE, qos),
                topics.MSM_AMPLITUDE: self.create_publisher(Float64, topics.MSM_AMPLITUDE,
                                                            qos),
                topics.MSM_STEADY: self.create_publisher(Float64, topics.MSM_STEADY, qos),
                topics.DIAGNOSTICS: self.create_publisher(DiagnosticArray,
                                                          topics.DIAGNOSTICS, qos),
            }
            if self.publish_clock:
                self.pub[topics.CLOCK] = self.create_publisher(ClockMsg, topics.CLOCK, qos)
            self.create_subscription(Float64, topics.WIND, self._on_wind, QoSProfile(depth=50))
            self.create_service(Trigger, '~/reset', self._on_reset)
            self.create_service(SetBool, '~/pause', self._on_pause)
            self.add_on_set_parameters_callback(self._on_set_parameters)
            self.paused = False
            self.overruns = 0
            self.step_cost = 5e-6  # s per integrator step, measured as we go
            self.last_tick_cost = 0.0
            self.start_ns = time.time_ns()  # stamps = this epoch + simulated time
            self._window = [time.monotonic(), self.rt.sim_time_s]
            self.achieved_rtf = 0.0
            self._last_diag = 0.0
            self._last_regime = self.rt.regime()
            self._pending_wind = None
            self._last = None  # set by the first tick: start-up time is not simulated
            self.timer = self.create_timer(1.0 / self.rate, self._tick,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
            s = self.rt.summary()
            self.get_logger().info(
                f"bridge ready: {s['critical_mode']} mode critical, Uc = "
                f"{s['Uc [m/s]']:.2f} m/s, U* = {s['U* [m/s]']:.2f} m/s; N = "
                f'{cfg.n_intervals}, dt = {cfg.time_step:g} s, real_time_factor = '
                f'{self.rtf:g}, publishing at {self.rate:g} Hz'
            )
            self._publish_diagnostics(time.monotonic())

        # --- callbacks --------------------------------------------------------------------
        def _on_wind(self, msg):
            self._record(topics.WIND, msg)  # the input history, rejected values included
            try:
                U = self.rt.set_wind(msg.data)
            except WindRejected as exc:
                self.get_logger().warning(
                    f'rejected wind message ({self.rt.rejected} so far): {exc}; keeping '
                    f'{self.rt.wind:g} m/s', throttle_duration_sec=1.0)
                self._event('warn', f'rejected wind: {exc}')
                return
            del U

        def _on_reset(self, request, response):
            self.rt.reset()
            self._event('info', 'reset to the initial condition')
            response.success = True
            response.message = 'state reset to the initial condition'
            return response

        def _on_pause(self, request, response):
            self.paused = bool(request.data)
            self._last = time.monotonic()
            response.success = True
            response.message = 'paused' if self.paused else 'running'
            self._event('info', response.message)
            return response

        def _on_set_parameters(self, plist):
            from rcl_interfaces.msg import SetParametersResult

            for p in plist:
                if p.name == 'real_time_factor':
                    self.rtf = float(p.value)
                    self._event('info', f'real_time_factor set to {self.rtf:g}')
                elif p.name == 'max_wind_speed':
                    self.rt.set_max_wind_speed(p.value)
            return SetParametersResult(successful=True)

        # --- the tick ---------------------------------------------------------------------
        def _tick(self):
            now = time.monotonic()
            wall_dt = 1.0 / self.rate if self._last is None else now - self._last
            self._last = now
            if not self.paused and not self.rt.diverged:
                period = 1.0 / self.rate
                budget = max(1, int(0.8 * period / self.step_cost))
                t0 = time.perf_counter()
                try:
                    n, wanted = self.rt.advance(wall_dt * self.rtf, max_steps=budget)
                    if wanted > n:
                        self.overruns += 1
                        self.get_logger().warning(
                            f'cannot keep up with real_time_factor {self.rtf:g}: '
                            f'{wanted} steps wanted in a {period * 1e3:.0f} ms tick, '
                            f'{budget} fit (achieved factor {self.achieved_rtf:.0f}); '
                            'the physics is unchanged, simulated time lags',
                            throttle_duration_sec=5.0)
                except IntegrationError as exc:
                    n = 0
                    self.get_logger().error(
                        f'integration stopped: {exc}. Call ~/reset (std_srvs/Trigger) '
                        'to restart from the initial condition.')
                    self._event('error', f'integration diverged: {exc}')
                    self._publish_diagnostics(now)
                if n:
                    cost = (time.perf_counter() - t0) / n
                    self.step_cost = 0.9 * self.step_cost + 0.1 * cost
                self.last_tick_cost = time.perf_counter() - t0
            if now - self._window[0] >= 1.0:
                self.achieved_rtf = (self.rt.sim_time_s - self._window[1]) / (
                    now - self._window[0])
                self._window = [now, self.rt.sim_time_s]
            if self.rt.diverged:
                if now - self._last_diag >= 1.0:
                    self._publish_diagnostics(now)
                return
            self._publish_frame(now)

        def stamp_ns(self) -> int:
            return self.start_ns + int(round(self.rt.sim_time_s * 1e9))

        def _publish_frame(self, now):
            from msgs_adapter import ros_msgs as rm

            stamp = self.stamp_ns()
            frame = self.rt.frame(stamp)
            out = [
                (topics.DISPLACEMENT, rm.displacement_msg(frame.z_m)),
                (topics.POINTS, rm.points_msg(frame.x_m, frame.z_m, stamp, self.frame_id)),
                (topics.MODAL_AMPLITUDE, rm.float64(frame.modal_amplitude_m)),
            ]
            if frame.regime != BEYOND:  # past the next mode's Uc the MSM does not apply
                out += [(topics.MSM_AMPLITUDE, rm.float64(frame.msm_amplitude_m)),
                        (topics.MSM_STEADY, rm.float64(frame.steady_amplitude_m))]
            if self.publish_clock:
                out.append((topics.CLOCK, rm.clock_msg(stamp)))
            for topic, msg in out:
                self.pub[topic].publish(msg)
                self._record(topic, msg)
            for sink in self.sinks:
                sink.frame(frame)
            regime = frame.regime
            if regime != self._last_regime:
                level = 'warn' if regime in ('galloping', BEYOND) else 'info'
                self._event(level, f'regime {self._last_regime} -> {regime} at wind '
                                   f'{frame.wind_speed:.2f} m/s')
                if regime == BEYOND:
                    self.get_logger().warning(
                        f"wind {frame.wind_speed:.1f} m/s is past the next mode's critical "
                        f'speed {self.rt.next_uc:.1f} m/s: the single-mode MSM prediction '
                        'no longer describes the FD model (several modes gallop): msm/* '
                        'topics pause until the wind drops below it')
                self._last_regime = regime
                self._publish_diagnostics(now)
            elif now - self._last_diag >= 1.0:
                self._publish_diagnostics(now)

        def _record(self, topic, msg):
            if self.recorder is None:
                return
            from rclpy.serialization import serialize_message

            name = topics.resolve(topic, self.get_namespace())
            t = time.time_ns()
            self.recorder.write(name, topics.TYPES[topic], serialize_message(msg), t, t)

        def _event(self, level, text):
            ev = Event(self.stamp_ns(), level, text)
            for sink in self.sinks:
                sink.event(ev)

        def diagnostics_values(self) -> dict:
            rt = self.rt
            qs = rt.msm.quasi_steady(rt.wind)
            vals = {
                'regime': rt.regime(),
                'status': 'diverged' if rt.diverged else ('paused' if self.paused
                                                          else 'running'),
                'wind_speed [m/s]': rt.wind,
                'Uc [m/s]': rt.msm.Uc,
                'U* [m/s]': rt.msm.U_star,
                'next mode Uc [m/s]': rt.next_uc,
                'critical_mode': rt.msm.mode.label,
                'modal_amplitude [m]': rt.modal_amplitude() * rt.params.span,
                'msm_amplitude [m]': rt.amp.a * rt.params.span,
                'steady_amplitude [m]': rt.steady_amplitude_m(),
                'sim_time [s]': rt.sim_time_s,
                'real_time_factor requested': self.rtf,
                'real_time_factor achieved': self.achieved_rtf,
                'step_time [us]': self.step_cost * 1e6,
                'tick_time [ms]': self.last_tick_cost * 1e3,
                'overruns': self.overruns,
                'rejected_wind': rt.rejected,
                'quasi_steady_ratio': qs['ratio'],
                'quasi_steady_valid': qs['valid'],
                'n_intervals': rt.config.n_intervals,
                'time_step [s]': rt.config.time_step,
            }
            if rt.diverged:
                vals['error'] = rt.error
            return vals

        def _publish_diagnostics(self, now):
            from msgs_adapter import ros_msgs as rm

            self._last_diag = now
            vals = self.diagnostics_values()
            if self.rt.diverged:
                level, message = 'error', f'integration stopped: {self.rt.error}; call ~/reset'
            elif vals['regime'] == BEYOND:
                level, message = 'warn', "past the next mode's Uc: MSM prediction invalid"
            elif self.overruns and self.achieved_rtf < 0.9 * self.rtf:
                level, message = 'warn', (f'behind real time: factor {self.achieved_rtf:.0f} '
                                          f'of {self.rtf:g} requested')
            else:
                level, message = 'ok', f"{vals['regime']} at {self.rt.wind:.2f} m/s"
            fqn = self.get_fully_qualified_name()
            msg = rm.diagnostics_msg(self.stamp_ns(), f'bridge_sim: {fqn}', fqn, level,
                                     message, vals)
            self.pub[topics.DIAGNOSTICS].publish(msg)
            self._record(topics.DIAGNOSTICS, msg)

        def close(self):
            for sink in self.sinks:
                sink.close()
            if self.recorder is not None:
                self.recorder.close()
                self.recorder = None

    return BridgeNode()


def run(argv_ros: list[str], rerun_args=None, exaggeration: float = 1.0) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    rclpy.init(args=['bridge-sim'] + list(argv_ros))
    node = None
    try:
        sinks = []
        try:
            node = make_node()
        except BridgeSimError as exc:
            print(f'bridge-sim run: error: {exc}', file=sys.stderr)
            return 2
        if rerun_args:
            from msgs_adapter.rerun.view import RerunSink, start_viewer

            rec = start_viewer(rerun_args[0], *rerun_args[1:])
            sinks.append(RerunSink(rec, node.rt.params, node.rt.msm,
                                   exaggeration=exaggeration))
            node.sinks.extend(sinks)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        try:
            ex.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            # SIGTERM/SIGINT shut the context down while a callback was publishing:
            # that is a clean stop, anything else is a real error
            if rclpy.ok():
                raise
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    """The ``bridge_node`` console script: ``ros2 run bridge_sim bridge_node [--ros-args ...]``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] != '--ros-args':
        argv = ['--ros-args'] + argv if any(a.startswith('-p') for a in argv) else argv
    return run(argv)


if __name__ == '__main__':
    sys.exit(main())
