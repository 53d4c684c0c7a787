"""The node's two ROS-side sinks: publishers and the in-process recorder.

``PublisherSink`` turns each ``Frame`` into the node's messages, serialises each message
once, publishes those bytes and hands the same bytes to the ``RecorderSink`` (if any), so
the bag holds exactly what went on the wire. Log times in an in-process recording are the
messages' simulation stamps (epoch-anchored bridge time), so a bag of a 200x run puts
every topic, the stampless Float64 ones included, on the simulation timeline.
"""
from __future__ import annotations

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from bridge_sim.errors import RosError
from bridge_sim.failures import USER_ERRORS
from bridge_sim.sim import geometry
from bridge_sim.sim import topics as T
from bridge_sim.sim.description import ALARM_LABELS, ALARM_LEVELS, REGIMES, dumps
from bridge_sim.sim.frame import Event, Frame, Regime
from msgs_adapter import ros_msgs as rm

#: labels of deck/mode_amplitudes, in order
MODE_LABELS = ('A1', 'S1', 'A2', 'S2')
#: deck/markers is for the eye: at most this many points per line strip (every k-th node,
#: the towers included) and at most MARKER_RATE_HZ messages a second (every k-th frame);
#: building rclpy Point objects costs about 1 us each, the real data is on deck/points
REGIME_CODE = {r: i for i, r in enumerate(REGIMES)}
ALARM_CODE = {name: i for i, name in enumerate(ALARM_LEVELS)}
MARKER_POINTS = 129
MARKER_RATE_HZ = 10.0


class RecordingStopped(RosError):
    """The in-process recording failed (full disk, I/O error) and was stopped."""


class RecorderSink:
    """Writes serialised messages to a new rosbag2 MCAP bag at ``path``.

    On a write failure it closes the bag (what was written stays readable), keeps the
    error in ``error`` and raises RecordingStopped once; later writes are dropped.
    """

    def __init__(self, path: str):
        from msgs_adapter.mcap import BagWriter

        self.path = path
        self.writer = BagWriter(path, log_time='sim')
        self.error: str | None = None
        self.messages = 0

    @property
    def active(self) -> bool:
        return self.writer is not None

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        if self.writer is None:
            return
        try:
            self.writer.write(topic, type_name, cdr, log_time_ns, log_time_ns)
            self.messages += 1
        except (OSError, *USER_ERRORS) as exc:
            self.error = f'recording to {self.path} stopped after {self.messages} messages: {exc}'
            self._close_quietly()
            raise RecordingStopped(self.error) from None

    def declare(self, topic: str, type_name: str, profiles) -> None:
        """Add ``topic`` with the publisher's QoS (rclpy profiles) before its first
        message, so a replay offers it the same way (e.g. transient local)."""
        from msgs_adapter.mcap import qos_yaml

        if self.writer is not None:
            self.writer.add_topic(topic, type_name, qos_yaml(profiles))

    def _close_quietly(self) -> None:
        w, self.writer = self.writer, None
        if w is not None:
            try:
                w.close()
            except (OSError, *USER_ERRORS):
                pass

    def close(self) -> None:
        w, self.writer = self.writer, None
        if w is not None:
            w.close()


class GuardedRecorder:
    """A RecorderSink (or None) whose failure is reported to ``on_error(text)`` instead of
    raised: for sinks that write the recorder's bytes from inside a publishing loop."""

    def __init__(self, recorder: RecorderSink | None, on_error):
        self.recorder = recorder
        self.on_error = on_error

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        if self.recorder is None or not self.recorder.active:
            return
        try:
            self.recorder.write(topic, type_name, cdr, log_time_ns)
        except RecordingStopped as exc:
            self.on_error(str(exc))


class PublisherSink:
    """Publishes frames on the node's topics (Sink protocol) and feeds the recorder."""

    def __init__(self, node, *, frame_id: str, publish_clock: bool, params,
                 recorder: RecorderSink | None = None, qos_depth: int = 10,
                 frame_rate_hz: float = 50.0):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import Float64, Float64MultiArray, String, UInt8
        from visualization_msgs.msg import MarkerArray

        self.node = node
        self.frame_id = frame_id
        self.recorder = recorder
        self.on_recording_error = None  # callable(str), set by the node
        self.marker_exaggeration = 1.0
        self._params = params
        self._cable = None
        self._marker_every = max(1, round(frame_rate_hz / MARKER_RATE_HZ))
        self._frames = 0
        self.last: dict[str, bytes] = {}  # topic -> the last bytes published
        types = {T.DISPLACEMENT: Float64MultiArray, T.POINTS: PointCloud2,
                 T.MARKERS: MarkerArray, T.MODAL_AMPLITUDE: Float64,
                 T.MODE_AMPLITUDES: Float64MultiArray, T.MSM_AMPLITUDE: Float64,
                 T.MSM_STEADY: Float64, T.DIAGNOSTICS: DiagnosticArray,
                 T.REGIME: UInt8, T.ALARM: Float64MultiArray, T.PSD: Float64MultiArray}
        if publish_clock:
            types[T.CLOCK] = Clock
        self.pub = {t: node.create_publisher(cls, t, qos_depth) for t, cls in types.items()}
        # the description is state: a late subscriber (and every recorder) gets the last
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub[T.DESCRIPTION] = node.create_publisher(String, T.DESCRIPTION, latched)
        types[T.DESCRIPTION] = String
        ns = node.get_namespace()
        self._fqn = {t: T.resolve(t, ns) for t in (*types, T.WIND)}
        if recorder is not None:
            recorder.declare(self._fqn[T.DESCRIPTION], T.TYPES[T.DESCRIPTION], [latched])

    # --- Sink protocol ------------------------------------------------------------------
    def frame(self, f: Frame) -> None:
        stamp = f.stamp_ns
        self.send(T.DISPLACEMENT, rm.displacement_msg(f.z_m), stamp)
        self.send(T.POINTS, rm.points_msg(f.x_m, f.z_m, stamp, self.frame_id), stamp)
        if self._frames % self._marker_every == 0:
            self.send(T.MARKERS, self._markers(f), stamp)
        self._frames += 1
        self.send(T.MODAL_AMPLITUDE, rm.float64(f.modal_amplitude_m), stamp)
        modes = f.extra.get('mode_amplitudes_m')
        if modes is not None:
            self.send(T.MODE_AMPLITUDES, rm.labelled_array_msg(modes, MODE_LABELS), stamp)
        if f.regime != Regime.BEYOND:  # past the next mode's Uc the MSM does not apply
            self.send(T.MSM_AMPLITUDE, rm.float64(f.msm_amplitude_m), stamp)
            self.send(T.MSM_STEADY, rm.float64(f.steady_amplitude_m), stamp)
        # the typed records of this frame (sim/description.py): regime code, alarm, PSD
        self.send(T.REGIME, rm.uint8_msg(REGIME_CODE[f.regime]), stamp)
        level = f.extra.get('alarm_level')
        if level is not None:
            self.send(T.ALARM, rm.labelled_array_msg(
                (ALARM_CODE[level], f.extra['accel_warn_mps2'], f.extra['accel_error_mps2']),
                ALARM_LABELS), stamp)
        psd = f.extra.get('psd')
        if psd is not None:
            self.send(T.PSD, rm.psd_msg(psd['f_hz'], psd['psd']), stamp)
        if T.CLOCK in self.pub:
            self.send(T.CLOCK, rm.clock_msg(stamp), stamp)

    def describe(self, doc: dict, stamp_ns: int) -> None:
        """Publish (and record) the run's description (``sim.description``)."""
        self.send(T.DESCRIPTION, rm.string_msg(dumps(doc)), stamp_ns)

    def event(self, event: Event) -> None:
        pass  # events reach ROS as log lines and /diagnostics, written by the node

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()

    # --- messages -----------------------------------------------------------------------
    def _markers(self, f: Frame):
        n = len(f.x_m)
        if self._cable is None or self._n_nodes != n:
            self._n_nodes = n
            self._pick = np.unique(np.linspace(0, n - 1, min(n, MARKER_POINTS)).round()
                                   .astype(int))
            x = f.x_m[self._pick]
            span, sag = float(self._params.span), float(self._params.sag)
            self._cable = geometry.cable_rest_z(x, span, sag)
            self._hangers = geometry.hanger_nodes(len(x))
        k = self._pick
        return rm.markers_msg(f.x_m[k], f.z_m[k], self._cable, self._hangers, f.stamp_ns,
                              self.frame_id, self.marker_exaggeration)

    def send(self, topic: str, msg, stamp_ns: int) -> None:
        """Serialise ``msg`` once; publish and record the same bytes."""
        cdr = serialize_message(msg)
        self.pub[topic].publish(cdr)
        self.last[topic] = cdr
        self.record(topic, cdr, stamp_ns)

    def record(self, topic: str, cdr: bytes, stamp_ns: int) -> None:
        if self.recorder is None or not self.recorder.active:
            return
        try:
            self.recorder.write(self._fqn[topic], T.TYPES[topic], cdr, stamp_ns)
        except RecordingStopped as exc:
            if self.on_recording_error is not None:
                self.on_recording_error(str(exc))


def decode_wind(cdr: bytes) -> float:
    """The wind speed carried by a serialised std_msgs/Float64."""
    from std_msgs.msg import Float64

    return deserialize_message(cdr, Float64).data
