"""Recorded accelerometers -> the monitoring keys of ``Frame.extra`` (issue 16).

A recording with the typed records (``bridge_sim.sim.description``, issue 20) carries
the node's own alarm state and thresholds (monitoring/alarm), PSD frames
(monitoring/psd) and station positions (bridge/description): the frames get those,
decoded by ``frames._Converter``, and only the mid sensor's latest reading comes from
the Imu topics here; nothing below is re-run. What follows is how an older recording,
which has none of them, is rebuilt.

A live run draws its monitoring row from ``Monitor.frame_extra`` (``bridge_sim.sim.
monitoring``); the view of a recording rebuilds the same keys from the recorded
``sensors/<name>/imu`` topics (sensor_msgs/Imu, ``linear_acceleration.z`` [m/s²], header
stamps = the node's epoch + bridge time, the same clock as deck/points), so the same
``MonitoringView`` draws them. Gravity is taken off the readings: the value of the
recording's ``Diag.SENSOR_GRAVITY`` (9.80665 by REP 145, or 0 with
sensor_remove_gravity), or, where the recording has none before a sensor's first
sample (recordings from before issue 23 carry no gravity), that sample decides
(``ros_msgs.gravity_of``):

- ``accel_mid_mps2``: the latest reading (stamp <= the frame's) of the sensor nearest
  mid-span, the one the live run draws. Its position comes from its name as the node
  names stations (``sim.monitoring.station_fraction``, the inverse of the node's
  ``station_name``: mid 0.5, quarter 0.25, three_quarter 0.75, at_<percent>_pct, or
  s<metres> from ``make_stations``); with no known position, the first sensor recorded;
- ``alarm_level``: ``sim.alarms.AlarmMonitor`` fed, per sample time, the peak |a| over
  every sensor, the galloping flag of the frame before (as the runtime feeds it), so the
  hysteresis is the live one. Thresholds: ``Diag.ALARM_WARN`` / ``ALARM_ERROR`` from
  the recording's /diagnostics (the node writes them at the start and at each change);
  a change restarts the monitor from the first sample after its stamp, as the node
  does; without them, the node's defaults (``sim.config.PARAMETERS``);
- ``psd``: ``physics.observation.spectra.welch_psd`` of the mid sensor's last
  ``psd_window`` seconds (``MonitoringConfig``), on every ``sim.monitoring.PSD_EVERY``-th frame, as
  ``BridgeRuntime.frame``.

Equal to the live keys up to one sample at the edges of the alarm's window and hold (the
live sample times are floats; recorded stamps are rounded to the nanosecond). Where the
recording has the node's own alarm_level, the rebuilt timeline is checked against it and
a disagreement is reported once (the node may have run thresholds it did not record).

Frames wait (in order, with the events) until every sensor has a sample at or after their
stamp, at most ``MAX_HELD`` frames. Bad sensor messages (another type, undecodable CDR, a
non-finite reading, a stamp that does not increase, a topic that is not
``sensors/<name>/imu``) are counted and skipped, with a warning event once per topic and
kind, and a summary at the end. A recording without sensors passes through unchanged.
"""
from __future__ import annotations

import bisect
import collections
import math
import re
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.io.paths import plain
from bridge_sim.sim import topics
from bridge_sim.sim.alarms import AlarmError, AlarmMonitor, AlarmParams
from bridge_sim.sim.config import PARAMETERS
from bridge_sim.sim.frame import Diag, Event, Frame, Regime, Severity
from msgs_adapter.ros_msgs import gravity_of, imu_stamp_ns_z

IMU_TYPE = topics.PATTERNS['sensors/*/imu']
#: a frame's samples: stamp <= the frame's + this (the node's frame and sample stamps are
#: rounded from two float sums of the same steps, so may differ by a few ns; 1 us is far
#: below the shortest sample period, the integrator's minimum step of 100 us)
SLACK_NS = 1000
PSD_MIN_SAMPLES = 64  # as Monitor.frame_extra
MAX_HELD = 1000  # frames held waiting for a late sensor, at most
MAX_STATUSES = 100_000  # recorded alarm levels kept for the consistency check
#: /diagnostics keys of the node's alarm thresholds [m/s^2] and level (written by
#: BridgeNode.diagnostics_values)
WARN_KEY, ERROR_KEY, LEVEL_KEY = Diag.ALARM_WARN, Diag.ALARM_ERROR, Diag.ALARM_LEVEL
WINDOW_KEY, HOLD_KEY = Diag.ALARM_WINDOW, Diag.ALARM_HOLD
#: the alarm's window and hold [s] of a recording from before they were recorded
LEGACY_WINDOW_S, LEGACY_HOLD_S = 5.0, 10.0

_TOPIC = re.compile(r'^(/(?:[^/]+/)*)?sensors/([A-Za-z0-9_]+)/imu$')


def _rclpy_stamp_ns_z(cdr: bytes) -> tuple[int, float]:
    """The same with rclpy (any valid encoding); raises on bytes that do not decode."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    msg = deserialize_message(cdr, Imu)
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec, float(msg.linear_acceleration.z)


def default_alarm() -> AlarmParams:
    """The node's default thresholds (its parameters' defaults), with the window and
    hold of recordings that do not say theirs (before issue 27)."""
    return AlarmParams(accel_warn=PARAMETERS['alarm_accel_warn'][0],
                       accel_error=PARAMETERS['alarm_accel_error'][0],
                       window=LEGACY_WINDOW_S, hold=LEGACY_HOLD_S)


@dataclass
class _Sensor:
    prefix: str  # namespace prefix of the topic ('/' or '/b1/')
    name: str
    fraction: float | None
    pending: collections.deque = field(default_factory=collections.deque)  # (ns, a)
    last_ns: int | None = None
    gravity: float | None = None  # [m/s^2] subtracted from its readings; None: not known


class SensorReplay:
    """Wraps ``frames._Converter``: takes the sensor messages (``wants``/``feed``) and
    the converter's output (``items``), yields the same items with the monitoring keys
    added to the frames (see the module docstring)."""

    def __init__(self, conv, psd_window: float | None = None):
        self.conv = conv
        conv.on_status = self._status
        self.span = float(conv.params.span)
        self.psd_window = psd_window  # [s]; None: MonitoringConfig's, looked up when needed
        self.sensors: dict[str, _Sensor] = {}
        self.queue: collections.deque = collections.deque()
        self.held = 0
        self.done_ns = None  # samples up to here are processed
        self.t0_ns = None
        self.alarm = AlarmMonitor(default_alarm())
        self.thresholds = collections.deque()  # (stamp_ns, AlarmParams) from /diagnostics
        self.mid_latest = None
        self.hist: collections.deque = collections.deque()  # mid sensor: (ns, a)
        self.frames = 0
        self.galloping, self.amp_m = False, 0.0
        self.changes: list[tuple[int, str]] = []  # rebuilt levels: (stamp_ns, level)
        self.recorded: list[tuple[int, str]] = []  # the node's: (stamp_ns, level)
        self.skipped = collections.Counter()
        self._mid_key = None
        self._mid_sensor = None
        self.gravity: float | None = None  # the node's sensor_gravity, from /diagnostics

    # --- input ------------------------------------------------------------------------
    @staticmethod
    def wants(m) -> bool:
        """True for a message this replay reads (or refuses): an Imu type or an */imu
        topic."""
        return m.type_name == IMU_TYPE or m.topic.endswith('/imu')

    def _skip(self, m, kind: str, what: str, out: list) -> None:
        self.skipped[kind] += 1
        self.conv.skipped += 1
        key = (m.topic, 'sensor ' + kind)
        if key not in self.conv.bad_topics:
            self.conv.bad_topics.add(key)
            out.append(Event(stamp_ns=int(m.log_time_ns), level=Severity.WARN,
                             text=f'topic {plain(m.topic)} {what}: skipped'))

    def feed(self, m) -> list:
        """Read one sensor message; returns warning events."""
        out: list = []
        match = _TOPIC.match(m.topic)
        if match is None:
            self._skip(m, 'topic', 'is not a sensors/<name>/imu topic (name: letters, '
                       'digits, _)', out)
            return out
        if m.type_name != IMU_TYPE:
            self._skip(m, 'type', f'has type {plain(m.type_name)}, not {IMU_TYPE}', out)
            return out
        row = imu_stamp_ns_z(m.data)
        if row is None:
            try:
                row = _rclpy_stamp_ns_z(m.data)
            except Exception as exc:  # noqa: BLE001 - damaged CDR: skip it, say so
                self._skip(m, 'decode', f'has a message that does not decode as {IMU_TYPE} '
                           f'({plain(exc, 200)})', out)
                return out
        stamp, a = row
        if not math.isfinite(a):
            self._skip(m, 'nan', f'has a non-finite acceleration ({a})', out)
            return out
        s = self.sensors.get(m.topic)
        if s is None:
            name = match.group(2)
            s = self.sensors[m.topic] = _Sensor(match.group(1) or '/', name,
                                                self._fraction(name))
        if s.last_ns is not None and stamp <= s.last_ns:
            self._skip(m, 'order', f'has a stamp that does not increase ({stamp} ns after '
                       f'{s.last_ns} ns)', out)
            return out
        if self.done_ns is not None and stamp <= self.done_ns:
            self._skip(m, 'late', 'has a sample older than frames already drawn '
                       f'({stamp} ns <= {self.done_ns} ns)', out)
            return out
        if s.gravity is None:
            # what the recording says, else (a recording from before issue 23, or one
            # that starts without /diagnostics) the first reading: near +g or near 0
            s.gravity = self.gravity if self.gravity is not None else gravity_of([a])
        s.pending.append((stamp, a - s.gravity))
        s.last_ns = stamp
        return out

    def _fraction(self, name: str) -> float | None:
        """Where sensor ``name`` is (span fraction): the description's position, else
        (an older recording) the node's naming read back."""
        desc = self.conv.description
        if desc is not None:
            for st in desc.get('sensors', ()):
                if isinstance(st, dict) and st.get('name') == name and isinstance(
                        st.get('fraction'), (int, float)):
                    return float(st['fraction'])
        from bridge_sim.sim.monitoring import station_fraction  # the node's naming

        return station_fraction(name, self.span)

    def _status(self, stamp: int, d: dict) -> list:
        """One /diagnostics status of the bridge: thresholds, the node's alarm level."""
        out = []
        g = d.get(Diag.SENSOR_GRAVITY)
        if g is not None:
            try:
                g = float(g)
            except ValueError:
                g = None
        if g is not None and math.isfinite(g) and g != self.gravity:
            self.gravity = g  # Imu readings carry this from here on (a live change)
            for sensor in self.sensors.values():
                sensor.gravity = g
        level = d.get(LEVEL_KEY)
        if level in ('ok', 'warn', 'error') and len(self.recorded) < MAX_STATUSES:
            self.recorded.append((int(stamp), level))
        warn, err = d.get(WARN_KEY), d.get(ERROR_KEY)
        window, hold = d.get(WINDOW_KEY), d.get(HOLD_KEY)
        if warn is None and err is None and window is None and hold is None:
            return out
        last = self.thresholds[-1][1] if self.thresholds else self.alarm.p
        try:
            p = AlarmParams(accel_warn=float(last.accel_warn if warn is None else warn),
                            accel_error=float(last.accel_error if err is None else err),
                            window=float(last.window if window is None else window),
                            hold=float(last.hold if hold is None else hold))
        except (AlarmError, ValueError) as exc:
            if ('alarm', 'thresholds') not in self.conv.bad_topics:
                self.conv.bad_topics.add(('alarm', 'thresholds'))
                out.append(Event(stamp_ns=int(stamp), level=Severity.WARN,
                                 text=f'/diagnostics: {exc}; the alarm keeps '
                                      f'{last.accel_warn:g} / {last.accel_error:g} m/s^2'))
            return out
        if p != last:
            self.thresholds.append((int(stamp), p))
        return out

    # --- output -----------------------------------------------------------------------
    def _ours(self) -> list:
        ns = self.conv.ns
        return [s for s in self.sensors.values() if ns is None or s.prefix == ns]

    def items(self, outs):
        """The converter's items, frames held until their sensor samples are read."""
        for it in outs:
            if isinstance(it, Frame) and (self.queue or any(
                    s.last_ns is not None for s in self._ours())):
                self.queue.append(it)
                self.held += 1
            elif self.queue:
                self.queue.append(it)
            else:
                yield it
        yield from self._drain()

    def finish(self, outs):
        """The converter's last items, every held frame, then a summary of what was
        skipped and of the check against the node's recorded alarm level."""
        yield from self.items(outs)
        yield from self._drain(force=True)
        yield from self._summary()

    def _drain(self, force: bool = False):
        while self.queue:
            it = self.queue[0]
            if isinstance(it, Frame):
                cut = int(it.stamp_ns) + SLACK_NS
                ours = self._ours()
                if not (force or self.held > MAX_HELD
                        or all(s.last_ns is not None and s.last_ns >= cut for s in ours)):
                    return
                self._process(cut, ours)
                self._extras(it)
                self.held -= 1
            self.queue.popleft()
            yield it

    def _mid(self, ours):
        key = tuple(s.name for s in ours)
        if key != self._mid_key:
            self._mid_key = key
            known = [s for s in ours if s.fraction is not None]
            self._mid_sensor = min(known, key=lambda s: abs(s.fraction - 0.5)) if known \
                else (ours[0] if ours else None)
        return self._mid_sensor

    def _process(self, cut: int, ours) -> None:
        """Feed the alarm every sample time up to ``cut``; keep the mid sensor's."""
        ns = self.conv.ns
        for s in self.sensors.values():
            if ns is not None and s.prefix != ns:
                s.pending.clear()  # another bridge's sensor
        mid = self._mid(ours)
        rows: dict[int, list] = {}
        for s in ours:
            while s.pending and s.pending[0][0] <= cut:
                stamp, a = s.pending.popleft()
                rows.setdefault(stamp, []).append(a)
                if s is mid:
                    self._keep_mid(stamp, a)
        if not self.conv.typed_alarm:  # an older recording: rebuild the alarm
            for stamp in sorted(rows):
                self._sample(stamp, rows[stamp])
        self.done_ns = cut if self.done_ns is None else max(self.done_ns, cut)

    def _keep_mid(self, stamp, a):
        self.mid_latest = a
        h = self.hist
        h.append((stamp, a))
        if h.maxlen is None and len(h) >= 16:
            # as Monitor: room for psd_window seconds at the sensor rate
            fs = 1e9 / float(np.median(np.diff([t for t, _ in h])))
            if self.psd_window is None:  # imported here: a view without sensors skips it
                from bridge_sim.sim.monitoring import MonitoringConfig
                self.psd_window = MonitoringConfig().psd_window
            self.hist = collections.deque(h, maxlen=max(16, int(self.psd_window * fs + 1e-6)))

    def _sample(self, stamp: int, values: list) -> None:
        first = self.t0_ns is None
        if first:
            self.t0_ns = stamp
        # the node publishes new thresholds at the bridge time it takes them, after the
        # samples up to that time: a sample at the status's stamp is the old monitor's
        # (up to the ns rounding); the thresholds of the start apply from the first sample
        limit = stamp + SLACK_NS if first else stamp - SLACK_NS - 1
        while self.thresholds and self.thresholds[0][0] <= limit:
            # new thresholds: the node builds a new monitor (level OK, history empty)
            self.alarm = AlarmMonitor(self.thresholds.popleft()[1])
            self.hist = collections.deque()
            if self.changes and self.changes[-1][1] != 'ok':
                self.changes.append((stamp, 'ok'))
        t = (stamp - self.t0_ns) * 1e-9
        ch = self.alarm.update(t, max(abs(a) for a in values), self.galloping, self.amp_m)
        if ch is not None or not self.changes:
            self.changes.append((stamp, self.alarm.level.name.lower()))

    def _extras(self, f: Frame) -> None:
        if self.conv.typed_alarm:  # decoded: the alarm and PSD are the frame's already
            if self.mid_latest is not None:
                f.extra.accel_mid_mps2 = self.mid_latest
            return
        if self.t0_ns is None:
            return  # no sample yet
        from bridge_sim.sim.monitoring import PSD_EVERY  # as the live run (with sensors)

        p = self.alarm.p
        f.extra.accel_warn_mps2, f.extra.accel_error_mps2 = p.accel_warn, p.accel_error
        f.extra.alarm_level = self.alarm.level
        if self.mid_latest is not None:
            f.extra.accel_mid_mps2 = self.mid_latest
        self.frames += 1
        if self.frames % PSD_EVERY == 1 and len(self.hist) >= PSD_MIN_SAMPLES:
            psd = self._psd()
            if psd is not None:
                f.extra.psd = psd
        # the runtime gives the alarm the state before each advance: this frame's
        self.galloping = f.regime == Regime.GALLOPING
        amp = float(f.modal_amplitude_m)
        self.amp_m = amp if math.isfinite(amp) else 0.0

    def _psd(self):
        from bridge_sim.sim.monitoring import psd_of  # the live run's PSD (older recordings)

        t = np.fromiter((s for s, _ in self.hist), dtype=np.int64, count=len(self.hist))
        x = np.fromiter((a for _, a in self.hist), dtype=float, count=len(self.hist))
        return psd_of(x, 1e9 / float(np.median(np.diff(t))))

    # --- the end ------------------------------------------------------------------------
    def level_at(self, stamp: int) -> str | None:
        """The rebuilt alarm level at ``stamp`` (None before the first sample)."""
        i = bisect.bisect_right(self.changes, (int(stamp), '~')) - 1
        return self.changes[i][1] if i >= 0 else None

    def _summary(self):
        stamp = self.done_ns or 0
        if self.skipped:
            what = ', '.join(f'{n} {k}' for k, n in sorted(self.skipped.items()))
            yield Event(stamp_ns=stamp, level=Severity.WARN,
                        text=f'sensors: {sum(self.skipped.values())} messages skipped '
                             f'({what})')
        if not self.changes or not self.recorded or self.conv.typed_alarm:
            return
        # a recorded status next to a rebuilt change may see the other side of it (the
        # one-sample edge effect of the module docstring)
        tol = 2 * self._sample_period_ns()
        times = [ct for ct, _ in self.changes]
        bad = [(t, lv) for t, lv in self.recorded if t >= times[0]
               and self.level_at(t) != lv and not self._near(times, t, tol)]
        if bad:
            t, lv = bad[0]
            p = self.alarm.p
            yield Event(stamp_ns=int(t), level=Severity.WARN, text=(
                f'the alarm rebuilt here (thresholds {p.accel_warn:g} / {p.accel_error:g} '
                f'm/s^2) differs from the recorded alarm_level at {len(bad)} of '
                f'{len(self.recorded)} statuses (first: {lv}, rebuilt '
                f'{self.level_at(t)}): the node may have run thresholds this recording '
                'does not carry'))

    @staticmethod
    def _near(times, t, tol) -> bool:
        i = bisect.bisect_left(times, t - tol)
        return i < len(times) and times[i] <= t + tol

    def _sample_period_ns(self) -> int:
        if len(self.hist) >= 2:
            return int(np.median(np.diff([t for t, _ in self.hist])))
        return SLACK_NS
