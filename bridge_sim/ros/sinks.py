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
from bridge_sim.ros import cdr
from bridge_sim.sim import geometry
from bridge_sim.sim import topics as T
from bridge_sim.sim.description import ALARM_LABELS, REGIMES, dumps
from bridge_sim.sim.frame import Event, Frame, Regime
from bridge_sim.sim.pacer import Throttle
from bridge_sim.sim.runtime import MODE_LABELS
from msgs_adapter import ros_msgs as rm

#: deck/markers is for the eye: at most this many points per line strip (every k-th node,
#: the towers included) and at most MARKER_RATE_HZ messages a second (every k-th frame);
#: building rclpy Point objects costs about 1 us each, the real data is on deck/points
REGIME_CODE = {r: i for i, r in enumerate(REGIMES)}
MARKER_POINTS = 129
MARKER_RATE_HZ = 10.0
#: how often the deck topics' subscribers are counted [s]: a topic with none is not built
#: (a new subscriber waits at most this long for its first message)
SUBSCRIBERS_PERIOD_S = 0.5


class RecordingStopped(RosError):
    """The in-process recording failed (full disk, I/O error) and was stopped."""


class RecorderSink:
    """Writes serialised messages to a new rosbag2 MCAP bag at ``path``.

    On a write failure it closes the bag (what was written stays readable), keeps the
    error in ``error`` and raises RecordingStopped once; later writes are dropped.
    """

    def __init__(self, path: str):
        from bridge_sim.sim.recording_format import RECORDING_FORMAT
        from msgs_adapter.mcap import BagWriter

        self.path = path
        self.writer = BagWriter(path, log_time='sim', recording_format=RECORDING_FORMAT)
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
        """Add ``topic`` with its publishers' offered QoS (rclpy profiles) before its first
        message, so a replay offers it the same way (e.g. transient local). An empty
        ``profiles`` stores an empty list: no publisher was seen, no profile invented."""
        from msgs_adapter.mcap import qos_yaml

        if self.writer is None:
            return
        try:
            self.writer.add_topic(topic, type_name, qos_yaml(profiles) if profiles else '[]')
        except (OSError, *USER_ERRORS) as exc:
            self.error = f'recording to {self.path} stopped after {self.messages} messages: {exc}'
            self._close_quietly()
            raise RecordingStopped(self.error) from None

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

    def declare(self, topic: str, type_name: str, profiles) -> None:
        if self.recorder is None or not self.recorder.active:
            return
        try:
            self.recorder.declare(topic, type_name, profiles)
        except RecordingStopped as exc:
            self.on_error(str(exc))


class Tee:
    """Writes to every target that has a ``write(topic, type_name, cdr, log_time_ns)`` (the
    recorder, a Foxglove server, ...), in order."""

    def __init__(self, *targets):
        self.targets = [t for t in targets if t is not None]

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        for t in self.targets:
            t.write(topic, type_name, cdr, log_time_ns)

    def declare(self, topic: str, type_name: str, profiles) -> None:
        """The topic's offered QoS, to the targets that store it (a recorder)."""
        for t in self.targets:
            if hasattr(t, 'declare'):
                t.declare(topic, type_name, profiles)

    def latch(self, topic: str) -> None:
        """``topic`` is state: the targets that can (a FoxgloveSink) keep its latest."""
        for t in self.targets:
            if hasattr(t, 'latch'):
                t.latch(topic)


class PublisherSink:
    """Publishes frames on the node's topics (Sink protocol) and feeds the recorder."""

    def __init__(self, node, *, frame_id: str, publish_clock: bool, params,
                 recorder: RecorderSink | None = None, qos_depth: int = 10,
                 frame_rate_hz: float = 50.0):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from msgs_adapter.mcap import message_class  # the one type-name lookup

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
        self.taps: list = []  # more writers of the same bytes (a Foxglove server)
        self._qos_depth = qos_depth
        # the description is state: a late subscriber (and every recorder) gets the last
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        qos = {'frame': qos_depth, 'latched': latched, 'clock': qos_depth}
        self.pub = {t.name: node.create_publisher(message_class(t.type_name), t.name,
                                                  qos[t.role])
                    for t in T.TOPICS if t.role in qos and (publish_clock or t.role != 'clock')}
        # the names on the wire, after namespace and remapping (-r deck/points:=/cloud):
        # what the recording stores, as `ros2 bag record` of the same graph would
        self._fqn = {t: p.topic_name for t, p in self.pub.items()}
        self._fqn[T.WIND] = node.resolve_topic_name(T.WIND)
        self._all = frozenset(self.pub)
        self._with_subscribers = self._all
        self._subscribers_due = Throttle(SUBSCRIBERS_PERIOD_S)
        self._declared: set[str] = set()  # topics whose QoS the recorder has
        if recorder is not None:
            self._declare(T.DESCRIPTION)

    def set_monitoring(self, on: bool) -> None:
        """Advertise the 'monitoring' topics (monitoring/alarm, monitoring/psd) while the
        sensors are on, withdraw them when off: nothing else publishes them, and an idle
        publisher misleads `ros2 topic list` and recorders."""
        from msgs_adapter.mcap import message_class

        for t in T.TOPICS:
            if t.role != 'monitoring':
                continue
            topic = t.name
            if on and topic not in self.pub:
                self.pub[topic] = self.node.create_publisher(message_class(t.type_name),
                                                             topic, self._qos_depth)
                self._fqn[topic] = self.pub[topic].topic_name
            elif not on and topic in self.pub:
                self.node.destroy_publisher(self.pub.pop(topic))
        self._all = frozenset(self.pub)
        self._with_subscribers = self._with_subscribers & self._all

    # --- Sink protocol ------------------------------------------------------------------
    def frame(self, f: Frame) -> None:
        """The frame's messages, the frequent ones as CDR built from numpy (``ros.cdr``);
        a topic no one subscribes to is skipped unless a recorder or a tap takes every
        message."""
        stamp = f.stamp_ns
        want = self._wanted()
        if T.DISPLACEMENT in want:
            self.send_cdr(T.DISPLACEMENT, cdr.float64_array(f.z_m, 'node'), stamp)
        if T.POINTS in want:
            self.send_cdr(T.POINTS, cdr.points(f.x_m, f.z_m, stamp, self.frame_id), stamp)
        if self._frames % self._marker_every == 0 and T.MARKERS in want:
            self.send(T.MARKERS, self._markers(f), stamp)
        self._frames += 1
        if T.MODAL_AMPLITUDE in want:
            self.send_cdr(T.MODAL_AMPLITUDE, cdr.float64(f.modal_amplitude_m), stamp)
        modes = f.extra.mode_amplitudes_m
        if modes is not None and T.MODE_AMPLITUDES in want:
            self.send_cdr(T.MODE_AMPLITUDES,
                          cdr.float64_array(modes, ','.join(MODE_LABELS)), stamp)
        if f.regime != Regime.BEYOND:  # past the next mode's Uc the MSM does not apply
            if T.MSM_AMPLITUDE in want:
                self.send_cdr(T.MSM_AMPLITUDE, cdr.float64(f.msm_amplitude_m), stamp)
            if T.MSM_STEADY in want:
                self.send_cdr(T.MSM_STEADY, cdr.float64(f.steady_amplitude_m), stamp)
        # the typed records of this frame (sim/description.py): regime code, alarm, PSD
        if T.REGIME in want:
            self.send(T.REGIME, rm.uint8_msg(REGIME_CODE[f.regime]), stamp)
        x = f.extra
        if x.alarm_level is not None and T.ALARM in want and T.ALARM in self.pub:
            self.send_cdr(T.ALARM, cdr.float64_array(
                (int(x.alarm_level), x.accel_warn_mps2, x.accel_error_mps2),
                ','.join(ALARM_LABELS)), stamp)
        if x.psd is not None and T.PSD in want and T.PSD in self.pub:
            self.send(T.PSD, rm.psd_msg(x.psd.f_hz, x.psd.psd), stamp)

    def _wanted(self) -> frozenset:
        """The topics to build this frame: all of them for a recorder or a tap, else
        those with subscribers (counted at most every SUBSCRIBERS_PERIOD_S)."""
        if self.taps or (self.recorder is not None and self.recorder.active):
            return self._all
        if self._subscribers_due.due():
            self._with_subscribers = frozenset(
                t for t, p in self.pub.items() if p.get_subscription_count() > 0)
        return self._with_subscribers

    def clock(self, stamp_ns: int) -> None:
        """/clock at ``stamp_ns`` (the node calls it once a tick, before the tick's
        messages, so none carries a stamp ahead of the clock). Always sent: it is the
        graph's timeline."""
        if T.CLOCK in self.pub:
            self.send_cdr(T.CLOCK, cdr.clock(stamp_ns), stamp_ns)

    def describe(self, doc: dict, stamp_ns: int) -> None:
        """Publish (and record) the run's description (``sim.description``)."""
        self._description_ns = stamp_ns
        self.send(T.DESCRIPTION, rm.string_msg(dumps(doc)), stamp_ns)

    def add_tap(self, tap) -> None:
        """Give every later message's bytes also to ``tap`` (a FoxgloveSink), and the
        description now: it is state (transient local), published before the tap came,
        and a tap that can (``latch``) keeps it for its later subscribers."""
        self.taps.append(tap)
        fqn = self._fqn[T.DESCRIPTION]
        if hasattr(tap, 'latch'):
            tap.latch(fqn)
        if T.DESCRIPTION in self.last:
            tap.write(fqn, T.TYPES[T.DESCRIPTION], self.last[T.DESCRIPTION],
                      self._description_ns)

    def event(self, event: Event) -> None:
        pass  # events reach ROS as log lines and /diagnostics, written by the node

    def close(self) -> None:
        """The recording first (what was promised), then the taps (a Foxglove server's
        close waits a bounded time for its clients)."""
        taps, self.taps = self.taps, []
        try:
            if self.recorder is not None:
                self.recorder.close()
        finally:
            for tap in taps:
                tap.close()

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
        self.send_cdr(topic, serialize_message(msg), stamp_ns)

    def send_cdr(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Publish and record serialised bytes."""
        self.pub[topic].publish(data)
        self.last[topic] = data
        self.record(topic, data, stamp_ns)

    def record(self, topic: str, cdr: bytes, stamp_ns: int) -> None:
        for tap in self.taps:
            tap.write(self._fqn[topic], T.TYPES[topic], cdr, stamp_ns)
        if self.recorder is None or not self.recorder.active:
            return
        try:
            if topic not in self._declared:
                self._declare(topic)
            self.recorder.write(self._fqn[topic], T.TYPES[topic], cdr, stamp_ns)
        except RecordingStopped as exc:
            if self.on_recording_error is not None:
                self.on_recording_error(str(exc))


    def _declare(self, topic: str) -> None:
        """Give the recorder ``topic``'s offered QoS before its first message: the
        node's own publisher's profile, or for a topic the node only subscribes to
        (wind/speed) the profiles its publishers offer in the graph now (rosbag2's
        offered_qos_profiles), none if none is seen; never an invented one."""
        pub = self.pub.get(topic)
        if pub is not None:
            profiles = [pub.qos_profile]
        else:
            profiles = [i.qos_profile for i in
                        self.node.get_publishers_info_by_topic(self._fqn[topic])]
        self._declared.add(topic)
        self.recorder.declare(self._fqn[topic], T.TYPES[topic], profiles)


def decode_wind(cdr: bytes) -> float:
    """The wind speed carried by a serialised std_msgs/Float64."""
    from std_msgs.msg import Float64

    return deserialize_message(cdr, Float64).data
