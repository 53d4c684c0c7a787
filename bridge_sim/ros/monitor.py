"""The early-warning monitor: a separate node that sees only what a real bridge would give.

Subscribes every ``sensors/*/imu`` topic it finds in the graph (matched by name under its
namespace and by type sensor_msgs/msg/Imu; looked for every second, so sensors that
appear later join), with sensor-data QoS (best effort, which hears reliable publishers
too), and ``wind/speed`` (std_msgs/Float64, m/s; a reading holds until the next, on the
node's clock: run it with use_sim_time:=true beside a simulated bridge that publishes
/clock faster than real time, as the sensors' stamps are that clock). It never reads the
model.

Every ``hop_s`` of sensor time it identifies the last ``window_s`` (SSI-cov,
``bridge_sim.identification``) in a worker thread (nice +10 where the OS allows), so the
executor and a simulation in the same process keep their pace; a window that comes due
while the worker is busy waits for it (never two at once). Publishes:

- ``monitor/modes`` (std_msgs/String, JSON 'bridge-sim-modes/1'): each identified window,
  its modes (frequency, damping, stds, shape by channel), its mean wind;
- ``monitor/forecast`` (std_msgs/String, JSON 'bridge-sim-forecast/1', latched): the
  forecast critical wind, its band, the margin, or why there is none, the governing
  track (and why), every track and every trend;
- ``/diagnostics``: 'bridge_sim_monitor: <node>' at 1 Hz; WARN when the lowest wind at
  which any tracked mode may reach zero damping at the band's confidence (the governing
  track's: the band's lower end, or, lower still, where the band of a falling trend not
  yet significant reaches zero; ``Outlook.governing``, with or without a forecast) is
  less than ``margin_warn_m_per_s`` above the highest wind seen, and WARN while it
  identifies nothing (the last window failed or gave no mode: a blind monitor never
  reassures); OK otherwise (with or without a forecast), STALE while no sensor topic is
  found. Samples lost on the way (best effort, at high real-time factors) are gaps the
  identification skips (``identify_window``), not windows lost.

With ``config_file`` (a design bridge file) the monitor also runs the calibrated twin
(``bridge_sim.ros.monitor_twin``): recalibrated after each window in the worker, on
``monitor/twin`` and in /diagnostics (twin_*); WARN is then on the earlier of the twin's
Uc band lower end and the data-only warning wind (the twin never makes it later).

In process (``in_process=True``): a bridge node in the same process hands the monitor the
bytes it publishes (``node.add_tap(monitor.tap())``, as it hands them to its in-process
recorder and to a Foxglove server): every Imu sample, in order, and each wind/speed
reading at the bridge time the node received it, whatever the load. The monitor then
subscribes to neither. Over DDS no QoS gives that: a subscriber whose executor stalls
loses what the publisher's history no longer holds, best effort or reliable (measured:
a 2 s stall lost 60-75 % of 8000 messages with keep-last 1000, best effort and reliable
alike, and 25 % with keep-all on both sides; Fast DDS, one process).

JSON in a String rather than Float64MultiArray: a window carries a variable number of
modes, each with per-channel shapes keyed by sensor name, and a forecast may be absent
with a reason; a labelled MultiArray layout can name dimensions but not channels, None or
reasons. The schema name is in every message ('schema').
"""
from __future__ import annotations

import collections
import concurrent.futures as cf
import fnmatch
import math
import os
import threading
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from bridge_sim.identification import IdentificationError
from bridge_sim.identification.live import SlidingWindows
from bridge_sim.identification.times import span
from bridge_sim.io.output import json_text
from bridge_sim.ros.guard import (
    MAX_BYTES,
    WIND_DEPTH,
    PeerGuard,
    no_type_description,
    parameter_services,
)
from bridge_sim.sim.config import PARAMETERS as NODE_PARAMETERS
from msgs_adapter import ros_msgs as rm

#: a wind/speed reading above this [m/s] (the bridge node's largest max_wind_speed), NaN,
#: infinite or negative is a peer's failure: counted, not windowed (a 1e308 m/s reading
#: made a window's mean wind and the twin's fit absurd)
MAX_WIND_M_PER_S = NODE_PARAMETERS['max_wind_speed'][2][1]

IMU_TYPE = 'sensor_msgs/msg/Imu'
WIND_TYPE = 'std_msgs/msg/Float64'
MODES_SCHEMA = 'bridge-sim-modes/1'
FORECAST_SCHEMA = 'bridge-sim-forecast/1'

#: name -> (default, description, (low, high) or None)
PARAMETERS = {
    'window_s': (1800.0, 'length of each identified window [s of sensor time]',
                 (10.0, 1e6)),
    'hop_s': (600.0, 'sensor time between the ends of two windows [s]', (1.0, 1e6)),
    'margin_warn_m_per_s': (5.0, "WARN when the forecast band's lower end (or a cautioned "
                            "mode's zero crossing) is less than this above the highest "
                            'wind seen [m/s]', (0.0, 1e3)),
    'fmin_hz': (0.1, 'lowest frequency searched [Hz]', (1e-3, 1e3)),
    'fmax_hz': (0.0, "highest frequency searched [Hz]; 0 = identify's default (0.4 x the "
                'sensor rate, lower where the lags could not span half a period of fmin)',
                (0.0, 1e3)),
    'start_delay_s': (0.0, 'sensor time skipped before the first window [s]', (0.0, 1e9)),
    'max_windows': (100, 'identified windows kept for the forecast', (3, 100000)),
    'topic_pattern': ('sensors/*/imu', 'accelerometer topics, a glob relative to the '
                      'node namespace', None),
    'confidence': (0.9, 'confidence of the forecast band', (0.5, 0.999)),
    'config_file': ('', 'design bridge file (YAML) of the calibrated twin: recalibrated from '
                    'every window after each one, published on monitor/twin; empty = no '
                    'twin (bridge_sim.ros.monitor_twin)', None),
}


def _params_declared(node):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    for name, (default, desc, rng) in PARAMETERS.items():
        d = ParameterDescriptor(description=desc)
        if rng is not None and isinstance(default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                         to_value=float(rng[1]), step=0.0)]
        elif rng is not None:
            d.integer_range = [IntegerRange(from_value=rng[0], to_value=rng[1], step=1)]
        node.declare_parameter(name, default, d)
    return {n: node.get_parameter(n).value for n in PARAMETERS}


def check_band(fmin_hz: float, fmax_hz: float, names=('fmin_hz', 'fmax_hz')) -> None:
    """RosError for a band that holds nothing (0 < fmax <= fmin: every window would
    identify nothing); fmax 0 is identify's default."""
    if 0 < fmax_hz <= fmin_hz:
        from bridge_sim.errors import RosError

        raise RosError(f'{names[1]} {fmax_hz:g} Hz is not above {names[0]} {fmin_hz:g} Hz: '
                       'the band searched would be empty; give fmin < fmax (fmax 0: the '
                       'default)')


def _worker_init():
    try:  # Linux: a thread's niceness is its own (setpriority on its thread id)
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
    except (AttributeError, OSError):
        pass


class _Pending:
    """One topic's subscription callback: keeps the CDR bytes until the next flush."""

    def __init__(self):
        self.raw: list = []

    def __call__(self, data: bytes):
        self.raw.append(data)

    def take(self) -> list:
        raw, self.raw = self.raw, []
        return raw


class _Tap:
    """What ``MonitorNode.tap`` returns: a writer (``write(topic, type_name, cdr,
    log_time_ns)``, ``close()``, as a node's taps are) that queues the accelerometers'
    bytes and the wind readings for the monitor; thread-safe (the node writes from its
    own thread, the monitor reads from its executor's)."""

    def __init__(self, pattern: str, wind_topic: str):
        self.pattern, self.wind_topic = pattern, wind_topic
        self.queue: collections.deque = collections.deque()

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        if type_name == IMU_TYPE and fnmatch.fnmatchcase(topic, self.pattern):
            self.queue.append((topic, cdr, None))
        elif topic == self.wind_topic and type_name == WIND_TYPE:
            self.queue.append((topic, cdr, int(log_time_ns)))

    def close(self) -> None:
        pass


class MonitorNode(Node):
    """See the module docstring. ``on_update(result, outlook, reason)`` is called in the
    executor's thread after each window (result None: it failed, ``reason`` why).
    ``in_process``: the samples and the wind come only from ``tap()`` (no subscription
    to either)."""

    def __init__(self, *, context=None, namespace=None, cli_args=None,
                 parameter_overrides=None, on_update=None, node_name='bridge_monitor',
                 on_twin=None, in_process: bool = False):
        super().__init__(node_name, context=context, namespace=namespace,
                         cli_args=cli_args,
                         parameter_overrides=no_type_description(parameter_overrides or []),
                         start_parameter_services=False)
        self._parameter_service = parameter_services(self)  # bounded (guard.py)
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64, String

        p = self.p = _params_declared(self)
        from bridge_sim.io.work import inputs_checked
        from bridge_sim.ros.monitor_twin import TwinPart, load_twin

        check_band(p['fmin_hz'], p['fmax_hz'])
        twin = load_twin(p['config_file']) if p['config_file'] else None
        # every parameter and file has passed: BRIDGE_SIM_CHECK_ONLY stops here, before
        # anything is created or published (`monitor --ros-args -p config_file:=...`)
        inputs_checked('monitor')
        self.live = SlidingWindows(window_s=p['window_s'], hop_s=p['hop_s'],
                                   max_windows=p['max_windows'], confidence=p['confidence'],
                                   start_delay_s=p['start_delay_s'])
        self.on_update = on_update
        self.wind: float | None = None
        self.subscribed: dict[str, str] = {}  # full topic -> channel name
        self.outlook = None
        self.identified = 0
        self.blind = 0  # windows in a row that identified no mode
        self._origin_ns = None  # see _origin
        self.blind_why = ''
        self.cpu_s = 0.0  # worker CPU spent identifying [s]
        self._job = None
        self._pending: dict[str, _Pending] = {}
        self._pool = cf.ThreadPoolExecutor(1, thread_name_prefix='identify',
                                           initializer=_worker_init)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_modes = self.create_publisher(String, 'monitor/modes', 10)
        self.pub_forecast = self.create_publisher(String, 'monitor/forecast', latched)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._String = String
        # what peers send never stops the node
        self.guard = PeerGuard(self.get_logger(), alive=self.context.ok)
        self.twin = TwinPart(self, twin, on_twin)
        guard = self.guard.wrap
        self._wind_in = guard('wind/speed', self._on_wind,
                              max_bytes=MAX_BYTES['std_msgs/msg/Float64'])
        self._tap = None
        if in_process:
            self._tap = _Tap(self._pattern(), self.resolve_topic_name('wind/speed'))
        else:
            wind_qos = QoSProfile(depth=WIND_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
            self.create_subscription(Float64, 'wind/speed', self._wind_in, wind_qos,
                                     raw=True)
        # wall-clock timers: with use_sim_time the ROS clock may run 100s of times faster
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if not in_process:
            self.create_timer(1.0, guard('discovery', self._discover), clock=steady)
        self.create_timer(0.1, guard('identification', self._poll), clock=steady)
        self.create_timer(1.0, guard('diagnostics', self._publish_diagnostics), clock=steady)
        if not in_process:
            self._discover()
        self.get_logger().info(
            f"monitor ready: windows of {p['window_s']:g} s every {p['hop_s']:g} s on "
            f"'{p['topic_pattern']}', WARN below a {p['margin_warn_m_per_s']:g} m/s margin")

    # --- inputs -----------------------------------------------------------------------------
    def tap(self) -> _Tap:
        """The writer a bridge node in this process hands its bytes to (``node.add_tap``):
        the only source of a monitor made with ``in_process=True``."""
        if self._tap is None:
            raise RuntimeError('tap() needs a MonitorNode made with in_process=True (else '
                               'its samples come over DDS and would be counted twice)')
        return self._tap

    def _pattern(self) -> str:
        pattern = self.p['topic_pattern']
        if not pattern.startswith('/'):  # relative, as ROS names are (a glob cannot resolve)
            pattern = self.get_namespace().rstrip('/') + '/' + pattern
        return pattern

    def _channel(self, topic: str) -> str:
        """The channel of an Imu topic (its sensor's name), registered on first use."""
        channel = self.subscribed.get(topic)
        if channel is None:
            channel = topic.rsplit('/', 2)[-2] if topic.count('/') >= 2 else topic
            self.subscribed[topic] = channel
            self._pending[channel] = _Pending()
            self.get_logger().info(f'accelerometer {channel}: {topic}')
        return channel

    def _discover(self):
        from sensor_msgs.msg import Imu

        pattern = self._pattern()
        for name, types in self.get_topic_names_and_types():
            if name in self.subscribed or IMU_TYPE not in types:
                continue
            if not fnmatch.fnmatchcase(name, pattern):
                continue
            channel = self._channel(name)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
            # raw: the stamp and z are read from the CDR bytes (0.5 us, not 50 us a sample)
            # a message larger than an Imu can be is refused before it is kept
            self.create_subscription(Imu, name, self.guard.wrap(
                f'sensor {channel}', self._pending[channel],
                max_bytes=MAX_BYTES[IMU_TYPE]), qos, raw=True)

    def _drain_tap(self):
        """Hand what the tap queued (in the node's order) to the channels and the wind."""
        q = self._tap.queue
        while q:
            topic, cdr, wind_ns = q.popleft()
            if wind_ns is None:
                self._pending[self._channel(topic)](cdr)
            else:
                self._wind_in(cdr, wind_ns)

    def _on_wind(self, cdr: bytes, at_ns: int | None = None):
        """A wind reading, put at ``at_ns`` (the tap's: when the bridge node received it)
        or else now on the node's clock."""
        from bridge_sim.ros.sinks import decode_wind

        v = float(decode_wind(cdr))
        if not (math.isfinite(v) and 0 <= v <= MAX_WIND_M_PER_S):  # counted by the guard
            self.wind = None
            raise ValueError(f'wind {v:g} m/s is not a wind (0 to {MAX_WIND_M_PER_S:g} m/s, '
                             "the bridge node's largest max_wind_speed): not used")
        self.wind = v
        now = self.get_clock().now().nanoseconds if at_ns is None else at_ns
        if now == 0:  # use_sim_time before the first /clock: no time to put it at
            return
        t = (now - self._origin(now)) * 1e-9
        try:
            self.live.add_wind(t, v)
        except IdentificationError:  # the clock went back (a replay restarted): anew
            self.live.wind_t.clear()
            self.live.wind_u.clear()
            self.live.add_wind(t, v)

    def _flush(self):
        """Hand the samples received since the last call to the windows (as arrays)."""
        if self._tap is not None:
            self._drain_tap()
        for channel, pending in self._pending.items():
            if pending.raw:
                st = [got for got in (self._decode_imu(channel, b) for b in pending.take())
                      if got is not None]
                if st:
                    ns = np.array([s[0] for s in st], np.int64)
                    rel = (ns - self._origin(int(ns[0]))) * 1e-9  # exact to 1e-13 s
                    self.live.add(channel, rel, np.array([s[1] for s in st]))

    def _origin(self, first_ns: int) -> int:
        """The windows' origin [ns]: the whole second of the first stamp or reading (or
        the one ``align`` set)."""
        if self._origin_ns is None:
            self._origin_ns = first_ns // 10**9 * 10**9
            self.live.origin_s = float(self._origin_ns // 10**9)
        return self._origin_ns

    def align(self, origin_ns: int) -> None:
        """Put the windows' origin at ``origin_ns`` (a bridge node's epoch, its stamps at
        bridge time 0), before any sample: windows then start at the same bridge times in
        every run, whatever fraction of a second the node's wall-clock epoch holds (with
        the whole second of the first stamp, two runs' windows were up to 1 s apart in
        bridge time, so their samples and modes differed)."""
        if self._origin_ns is not None:
            raise RuntimeError('align() must come before the first sample or reading')
        self._origin_ns = int(origin_ns)
        self.live.origin_s = self._origin_ns * 1e-9

    def _decode_imu(self, channel: str, cdr: bytes):
        """(stamp [ns], z) of one message, or None (counted, warned) if it is undecodable
        or not finite: one bad message drops itself, never the window."""
        try:
            got = _stamp_z(cdr)
            if not (math.isfinite(got[1]) and 0 <= got[0] < 2**63):
                raise ValueError(f'non-finite or out-of-range sample {got!r}')
            return got
        except Exception as exc:  # noqa: BLE001 - rclpy's RMWError, struct, ...
            self.guard.failed(f'sensor {channel}', exc)
            return None

    # --- identification -------------------------------------------------------------------
    def _maybe_start(self):
        if self._job is not None:
            return
        self._flush()
        win = self.live.next_window()
        if win is None:
            return
        opts = {'fmin_hz': self.p['fmin_hz']}
        if self.p['fmax_hz'] > 0:
            opts['fmax_hz'] = self.p['fmax_hz']
        self._job = (win, self._pool.submit(_identify, win, opts))

    def _poll(self):
        if self.twin.poll():
            self._publish_diagnostics()
        if self._job is None:
            self._maybe_start()
            return
        if not self._job[1].done():
            return
        win, fut = self._job
        self._job = None
        result, reason, cpu = fut.result()
        self.cpu_s += cpu
        self.identified += result is not None
        # windows in a row, up to the last, that identified no mode (failed or empty)
        self.blind = 0 if result is not None and result.modes else self.blind + 1
        self.blind_why = reason if result is None else (
            result.notes[-1] if result.notes else 'no stable mode')
        self.outlook = self.live.accept(result, reason)
        if result is not None:
            self.pub_modes.publish(self._String(data=json_text(modes_doc(win, result))))
        elif self.on_update is None:  # else the caller says it (once, not twice)
            self.get_logger().warning(reason)
        self.pub_forecast.publish(self._String(data=json_text(
            forecast_doc(self.outlook, len(self.live.windows)))))
        if self.on_update is not None:
            self.on_update(result, self.outlook, reason)
        self.twin.window_done(win, result, self.live.windows, None if result is None
                              else result.wind_m_per_s)
        self._publish_diagnostics()
        self._maybe_start()

    # --- status ---------------------------------------------------------------------------
    def status(self) -> tuple[str, str, dict]:
        """(level, message, values) of /diagnostics (pure of ROS; see the module doc)."""
        vals = {'sensor_topics': len(self.subscribed), 'windows': len(self.live.windows),
                'windows_failed': self.live.skipped, 'worker_cpu_s': round(self.cpu_s, 3),
                'wind_m_per_s': self.wind if self.wind is not None else 'none',
                'peer_failures': self.guard.total}
        if self.guard.last is not None:
            vals['peer_failure_last'] = self.guard.last
        vals.update(self.twin.values())
        if not self.subscribed:
            return 'stale', f"no topic matches '{self.p['topic_pattern']}' yet", vals
        level, text, guard = self._data_status(vals)
        # the twin (monitor_twin): its Uc band's lower end is one more wind the deck may
        # gallop at; the earlier of it and the data-only one governs (an early warning
        # errs early, never late)
        twin_low = self.twin.critical_low_m_per_s()
        seen = [w.wind_m_per_s for w in self.live.windows if w.wind_m_per_s is not None]
        if self.twin.twin is not None:
            text = f'{text}; {self.twin.text()}'
        if twin_low is not None and seen:
            twin_guard = twin_low - max(seen)
            vals['twin_band_margin_m_per_s'] = twin_guard
            if twin_guard < guard:
                guard = twin_guard
                vals['warning_from'] = 'twin'
            else:
                vals['warning_from'] = 'data'
        blind = ''
        if self.blind:  # a monitor that identifies nothing sees nothing: never OK
            blind = (f'identifies nothing: the last {self.blind} window(s) gave no mode '
                     f'({self.blind_why})')
        if guard < self.p['margin_warn_m_per_s']:
            text = f"{text}: margin {guard:.1f} m/s below {self.p['margin_warn_m_per_s']:g}"
            return 'warn', f'{blind}; {text}' if blind else text, vals
        if blind:
            return 'warn', f'{blind}; {level}{text}', vals
        return 'ok', text, vals

    def _data_status(self, vals) -> tuple[str, str, float]:
        """The data-only forecast's part of status(): ('last ' or '', its text, the
        margin its warning is on [m/s]: inf without a forecast or a governing track)."""
        out = self.outlook
        fc = None if out is None else out.forecast
        gov = None if out is None else out.governing
        if gov is not None:  # the track the warning is on (issue 27): cautions included
            vals.update({'governing_mode_frequency_hz': gov.frequency_hz,
                         'governing_status': gov.status, 'governing_why': gov.why,
                         'governing_bound_mode_frequency_hz': gov.bound_frequency_hz,
                         'governing_p_first': (math.nan if gov.p_first is None
                                               else gov.p_first),
                         'earliest_m_per_s': gov.earliest_m_per_s,
                         'tracks': json_text([t.to_dict() for t in out.tracks])})
        vals['windows_blind'] = self.blind
        if fc is None and gov is None:
            why = 'no window identified yet' if out is None else out.reason
            return '', why if why.startswith('no forecast') else f'no forecast: {why}', \
                math.inf
        if fc is None:
            text = f"no forecast ({out.reason.removeprefix('no forecast: ')})"
            guard = math.inf
        else:
            guard = fc.low_m_per_s - fc.max_wind_m_per_s
            vals.update({'critical_wind_m_per_s': fc.critical_wind_m_per_s,
                         'band_low_m_per_s': fc.low_m_per_s,
                         'band_high_m_per_s': fc.high_m_per_s,
                         'max_wind_m_per_s': fc.max_wind_m_per_s,
                         'margin_m_per_s': fc.margin_m_per_s, 'band_margin_m_per_s': guard,
                         'mode_frequency_hz': fc.mode_frequency_hz})
            text = (f'galloping forecast {fc.critical_wind_m_per_s:.1f} m/s '
                    f'[{fc.low_m_per_s:.1f}, {fc.high_m_per_s:.1f}] '
                    f'({fc.mode_frequency_hz:.3g} Hz), highest wind '
                    f'{fc.max_wind_m_per_s:.1f} m/s')
        vals['cautions'] = len(out.cautions)
        if out.cautions:  # a refused trend heading to zero first: it counts too
            text += '; caution: ' + '; '.join(c.text for c in out.cautions)
        if gov is not None:
            guard = min(guard, gov.earliest_m_per_s - out.max_wind_m_per_s)
            vals['earliest_margin_m_per_s'] = guard
            if fc is None or gov.frequency_hz != fc.mode_frequency_hz or out.cautions:
                text += f'; {gov.headline()} ({gov.bound_status or gov.status})'
        return 'last ', text, guard

    def _publish_diagnostics(self):
        level, message, vals = self.status()
        fqn = self.get_fully_qualified_name()
        self.pub_diag.publish(rm.diagnostics_msg(self.get_clock().now().nanoseconds,
                                                 f'bridge_sim_monitor: {fqn}', fqn, level,
                                                 message, vals))

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)


def _stamp_z(cdr: bytes) -> tuple[int, float]:
    """(stamp [ns], z [m/s^2]) of an Imu's CDR bytes: read in place (about 1 us, against
    rclpy's 50), or decoded where they are not plain little-endian CDR."""
    got = rm.imu_stamp_ns_z(cdr)
    if got is None:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Imu

        m = deserialize_message(cdr, Imu)
        got = rm.ns_from_time(m.header.stamp), float(m.linear_acceleration.z)
    return got


def _identify(win, opts):
    t = time.thread_time()
    try:
        if win is None:
            return None, 'a window held too few samples to put on a grid', 0.0
        res = win.identify(**opts)
        return res, None, time.thread_time() - t
    except IdentificationError as exc:  # its text names the window, or it is added
        why = str(exc)
        if not why.startswith('window '):
            why = f'window {span(win.start_s, win.end_s)}: {why}'
        return None, f'skipped {why}', time.thread_time() - t


def modes_doc(win, result) -> dict:
    d = result.to_dict()
    d.update(schema=MODES_SCHEMA, fs_hz=win.fs, channels=list(win.channels),
             wind_std_m_per_s=win.wind_std_m_per_s, off_grid_samples=win.off_grid)
    return d


def forecast_doc(outlook, windows: int) -> dict:
    return {'schema': FORECAST_SCHEMA, 'windows': windows,
            'forecast': None if outlook.forecast is None else outlook.forecast.to_dict(),
            'reason': outlook.reason,
            'cautions': [c.to_dict() for c in outlook.cautions],
            'governing': None if outlook.governing is None else outlook.governing.to_dict(),
            'tracks': [t.to_dict() for t in outlook.tracks],
            'trends': [t.to_dict() for t in outlook.trends]}
