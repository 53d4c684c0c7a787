"""Recording -> frames: rebuild the node's ``Frame``s and ``Event``s from recorded topics.

The view of a recording goes through the same ``RerunSink`` as a live run, so it needs
the same frames (with the monitoring keys rebuilt from the recorded sensors by
``monitoring_replay``). Messages are decoded only as the bridge topics' own types
(``bridge_sim.sim.topics.TYPES``), never as whatever type a file names. /diagnostics
values are read by their ``Diag`` keys; what a recording says only as /diagnostics text
(older recordings: 6-digit numbers, the regime's name) is read by ``old_recordings``,
never by a regular expression here; numbers are compared within the precision they
were written with, never within a guessed tolerance.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

import numpy as np

from bridge_sim.io.paths import plain
from bridge_sim.sim import topics
from bridge_sim.sim.frame import Diag, Event, Frame, FrameExtra, Psd, Regime, Severity

from .old_recordings import parse_number, regime_of_status, wording

# a recording's Uc that differs from this bridge's by more than this relative amount was
# made with another bridge: far above the 6-digit rounding of old recordings (1e-5), far
# below what a change of deck section or mass does (several %)
ANOTHER_BRIDGE_REL = 5e-3

_TOPIC_KINDS = (
    (topics.POINTS, 'points'),
    (topics.DISPLACEMENT, 'disp'),
    (topics.WIND, 'wind'),
    (topics.MODAL_AMPLITUDE, 'modal'),
    (topics.MSM_AMPLITUDE, 'msm'),
    (topics.MSM_STEADY, 'steady'),
    (topics.REGIME, 'regime'),
    (topics.ALARM, 'alarm'),
    (topics.PSD, 'psd'),
    (topics.DESCRIPTION, 'description'),
)


def _number(d: dict, key: str) -> tuple[float, float] | None:
    return parse_number(d[key]) if key in d else None


def _match(topic: str, name: str):
    """Namespace prefix of ``topic`` if it is ``name`` (relative) in some namespace."""
    if name.startswith('/'):
        return '' if topic == name or topic.endswith(name) else None
    if topic == name or topic == '/' + name:
        return '/'
    if topic.endswith('/' + name):
        return topic[: -len(name)]
    return None


def _message_classes() -> dict:
    """type name -> rclpy class, for the types of the topics read here only."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64, Float64MultiArray, String, UInt8

    classes = {c.__module__.split('.')[0] + '/msg/' + c.__name__: c for c in (
        DiagnosticArray, Clock, PointCloud2, Float64, Float64MultiArray, String, UInt8)}
    read = [topics.DIAGNOSTICS, topics.CLOCK] + [name for name, _ in _TOPIC_KINDS]
    assert {topics.TYPES[t] for t in read} <= classes.keys()
    return classes


def frames_from_messages(messages: Iterable, params, *, namespace: str | None = None,
                         msm=None, next_uc: float | None = None) -> Iterator[Frame | Event]:
    """Rebuild the node's ``Frame``s (and ``Event``s) from recorded bridge topics.

    Parameters
    ----------
    messages : iterable
        Objects with ``topic``, ``type_name``, ``log_time_ns`` and ``data`` (CDR), in
        log-time order, e.g. ``msgs_adapter.mcap.read_messages(path)``.
    params : BridgeParams
        The bridge that was simulated (its span gives the x grid when only the
        displacement array was recorded; its MSM fills in what the recording lacks).
    namespace : str, optional
        The node's namespace ('/b1'). By default the first namespace in which a bridge
        topic appears; topics of other namespaces are skipped.
    msm : ModalMSM, optional
        The critical mode's MSM for ``params``, passed in (this module computes no
        physics): it fills in what an older recording lacks (steady amplitude, regime)
        and checks the recording's Uc. Without it nothing is filled in.
    next_uc : float, optional
        The next mode's Uc [m/s] for ``params`` (the single-mode limit of an older
        recording that does not carry it).

    Yields
    ------
    Frame, one per publish tick, and Event, where /diagnostics reports a new regime or a
    warn/error status (once per change of level or wording), once (warn) if the
    recording's Uc is not that of ``params`` (the node ran another bridge), and once per
    topic whose messages have another type than the bridge's or cannot be decoded.

    A tick is one deck sample (deck/points and/or deck/displacement with the same
    stamp); its stamp is the deck/points header stamp, else the /clock of that tick, else
    the log time. The node's scalar topics join the open tick until one of them repeats,
    so the order in which the node publishes within a tick does not matter. Scalars keep
    their last value across ticks; sim_time_s comes from the diagnostics' sim time.

    The wind comes from the wind topic where it was recorded. Otherwise (the node's own
    recorder keeps only what the node publishes) from /diagnostics' wind, the wind the
    node applied, sampled at 1 Hz (wall) and on every regime change: frames between two
    samples are held back and get the wind interpolated linearly between them
    (``extra.wind_interpolated``), so a fast run does not draw a staircase.
    Missing steady amplitude and regime are filled in from the MSM of ``params`` (regime
    None where there is no wind yet to judge by).

    The virtual accelerometers' sensors/<name>/imu topics, where recorded, give the frames
    the monitoring keys of a live run (acceleration, thresholds, alarm level, PSD; see
    ``monitoring_replay``); without them the frames carry none.

    Typed records (``bridge_sim.sim.description``): a recording made since they exist
    carries bridge/description (the stations, thresholds, code tables, Uc, next Uc),
    bridge/regime, monitoring/alarm and monitoring/psd. They are decoded, not
    re-derived: the frame's regime is bridge/regime's, its alarm keys monitoring/alarm's
    and its PSD monitoring/psd's. Older recordings are rebuilt as before.
    """
    from .monitoring_replay import SensorReplay

    conv = _Converter(params, namespace, msm, next_uc)
    sensors = SensorReplay(conv)
    for m in messages:
        yield from sensors.items(sensors.feed(m) if sensors.wants(m) else conv.feed(m))
    yield from sensors.finish(conv.finish())


class _Converter:
    """State of ``frames_from_messages``: the open tick, last values, held-back frames."""

    MAX_HELD = 5000  # frames held back waiting for a wind sample, at most

    def __init__(self, params, namespace, msm, next_uc=None):
        self.params = params
        self.span = float(params.span)
        ns = None if namespace is None else '/' + namespace.strip('/') + '/'
        self.ns = '/' if ns == '//' else ns
        self._msm = msm
        self._next_uc = next_uc
        self.description: dict | None = None  # the last bridge/description
        self.typed_regime = False  # bridge/regime seen: the frames' regime is its
        self.typed_alarm = False  # monitoring/alarm seen: the alarm is decoded, not rebuilt
        self.alarm = None  # its last value: (level, warn, error)
        self._classes = _message_classes()
        self.values = {'modal': math.nan, 'msm': math.nan, 'steady': math.nan}
        self.wind = math.nan
        self.wind_topic = False  # a wind topic is in the recording: no interpolation
        self.wind_sample = None  # (stamp_ns, U) of the last diagnostics sample
        self.held: list[Frame] = []
        self.regime: Regime | None = None
        self.clock_ns = None
        self.anchor = None  # (stamp_ns, sim time [s], resolution [s]) of the best sample
        self.first_ns = None
        self.uc_checked = False
        self.problem = None
        self.tick = None
        self.bad_topics: set[str] = set()
        self.skipped = 0
        self.on_status = None  # called with (stamp_ns, values) of this bridge's statuses

    def msm(self):
        """The MSM passed in, or None (then nothing is filled in)."""
        return self._msm

    def next_uc(self) -> float:
        return math.inf if self._next_uc is None else self._next_uc

    # --- dispatch -----------------------------------------------------------------------
    def _decode(self, m, topic_name: str, out: list):
        """The message as its topic's type, or None (and a warning, once per topic)."""
        want = topics.TYPES[topic_name]
        if m.type_name != want:
            self._bad(m, out, f'has type {plain(m.type_name)}, not {want}')
            return None
        from rclpy.serialization import deserialize_message
        try:
            return deserialize_message(m.data, self._classes[want])
        except Exception as exc:  # noqa: BLE001 - damaged CDR: skip it, say so
            self._bad(m, out, f'has a message that does not decode as {want} '
                      f'({plain(exc, 200)})')
            return None

    def _bad(self, m, out, what):
        self.skipped += 1
        if m.topic not in self.bad_topics:
            self.bad_topics.add(m.topic)
            out.append(Event(stamp_ns=int(m.log_time_ns), level=Severity.WARN,
                             text=f'topic {plain(m.topic)} {what}: skipped'))

    def feed(self, m) -> list:
        topic = m.topic
        out: list = []
        if _match(topic, topics.DIAGNOSTICS) is not None:
            msg = self._decode(m, topics.DIAGNOSTICS, out)
            return out + (self._diagnostics(msg, m) if msg is not None else [])
        if _match(topic, topics.CLOCK) is not None:
            msg = self._decode(m, topics.CLOCK, out)
            return out + (self._clock(msg) if msg is not None else [])
        for name, kind in _TOPIC_KINDS:
            prefix = _match(topic, name)
            if prefix is None:
                continue
            if self.ns is None:
                self.ns = prefix
            if prefix != self.ns:
                return []
            msg = self._decode(m, name, out)
            if msg is None:
                return out
            if kind == 'wind':
                return out + self._wind_msg(float(msg.data))
            if kind in ('description', 'regime', 'alarm', 'psd'):
                return out + self._typed(kind, msg, m)
            if kind in ('points', 'disp'):
                return out + self._deck(kind, msg, m)
            return out + self._scalar(kind, float(msg.data))
        return []

    def finish(self) -> list:
        out = self._close_tick()
        return out + self._release(self.held)

    # --- ticks --------------------------------------------------------------------------
    def _has_deck(self) -> bool:
        t = self.tick
        return t is not None and (t['z'] is not None or t['z_disp'] is not None)

    def _new_tick(self):
        self.tick = {'seen': set(), 'x': None, 'z': None, 'z_disp': None, 'stamp_ns': None,
                     'header': False, 'psd': None}

    def _deck(self, kind, msg, m) -> list:
        from msgs_adapter.ros_msgs import displacement_from_msg, ns_from_time, points_from_msg

        out = []
        stamp = ns_from_time(msg.header.stamp) if kind == 'points' else None
        if self.tick is None:
            self._new_tick()
        t = self.tick
        new_stamp = stamp is not None and t['header'] and stamp != t['stamp_ns']
        if self._has_deck() and (kind in t['seen'] or new_stamp):
            out = self._close_tick()
            self._new_tick()
            t = self.tick
        if kind == 'points':
            try:
                t['x'], t['z'] = points_from_msg(msg)
            except ValueError as exc:
                self._bad(m, out, f'is not an x, y, z cloud ({exc})')
                return out
            t['stamp_ns'], t['header'] = stamp, True
        else:
            t['z_disp'] = np.array(displacement_from_msg(msg), dtype=np.float64)
            if not t['header']:
                t['stamp_ns'] = self.clock_ns if self.clock_ns is not None else int(
                    m.log_time_ns)
        t['seen'].add(kind)
        return out

    def _scalar(self, kind, value) -> list:
        out = []
        if self.tick is None:
            self._new_tick()
        if self._has_deck() and kind in self.tick['seen']:
            out = self._close_tick()
            self._new_tick()
        self.values[kind] = value
        self.tick['seen'].add(kind)
        return out

    def _clock(self, msg) -> list:
        from msgs_adapter.ros_msgs import ns_from_time

        self.clock_ns = ns_from_time(msg.clock)
        t = self.tick
        # the node publishes /clock after the deck in a tick: it dates an open tick that
        # has no header stamp (deck/displacement alone)
        if self._has_deck() and not t['header'] and 'clock' not in t['seen']:
            t['stamp_ns'] = self.clock_ns
            t['seen'].add('clock')
        return []

    def _sim_time(self, stamp: int) -> float:
        if self.anchor is not None:
            a_stamp, a_sim, _ = self.anchor
            return a_sim + (stamp - a_stamp) * 1e-9  # integer ns difference: exact
        return (stamp - self.first_ns) * 1e-9

    def _close_tick(self) -> list:
        if not self._has_deck():
            return []
        t = self.tick
        self.tick = None
        z = t['z_disp'] if t['z_disp'] is not None else t['z']
        x = t['x'] if t['x'] is not None and len(t['x']) == len(z) else np.linspace(
            0.0, self.span, len(z))
        stamp = int(t['stamp_ns'])
        if self.first_ns is None:
            self.first_ns = stamp
        regime = self.typed_value if self.typed_regime else self.regime
        f = Frame(stamp_ns=stamp, sim_time_s=self._sim_time(stamp), wind_speed=self.wind,
                  x_m=x, z_m=z, modal_amplitude_m=self.values['modal'],
                  msm_amplitude_m=self.values['msm'], steady_amplitude_m=self.values['steady'],
                  regime=regime, extra=FrameExtra(from_recording=True))
        if self.alarm is not None:
            level, warn, err = self.alarm
            f.extra.alarm_level = level
            f.extra.accel_warn_mps2, f.extra.accel_error_mps2 = warn, err
        if t['psd'] is not None:
            f.extra.psd = t['psd']
        if self.wind_topic:
            return self._release([f])
        self.held.append(f)
        if len(self.held) > self.MAX_HELD:  # no wind samples coming: hold the last one
            held, self.held = self.held, []
            return self._release(held)
        return []

    def _release(self, frames) -> list:
        """Fill in what the recording lacks, and hand the frames out."""
        for f in frames:
            U = f.wind_speed
            u = float(self.params.u_from_U(U)) if math.isfinite(U) and U >= 0 else math.nan
            if self._msm is None:
                continue  # nothing passed in to fill in with
            if not math.isfinite(f.steady_amplitude_m) and math.isfinite(u):
                f.steady_amplitude_m = self.msm().steady_amplitude(u) * self.span
            if f.regime is None and math.isfinite(u):
                f.regime = Regime.BEYOND if U > self.next_uc() else Regime(
                    self.msm().regime(u))
        if frames is self.held:
            self.held = []
        return list(frames)

    # --- typed records (bridge_sim.sim.description) --------------------------------------
    def _typed(self, kind, msg, m) -> list:
        from bridge_sim.sim import description as D
        from msgs_adapter.ros_msgs import labelled_array_from_msg, psd_from_msg

        out: list = []
        try:
            if kind == 'description':
                self.description = D.parse(msg.data)
                nuc = self.description.get('next_uc_m_per_s')
                if isinstance(nuc, (int, float)):
                    self._next_uc = float(nuc)
                return out
            if self.description is None:
                raise ValueError('comes before any bridge/description (its code table)')
            if kind == 'regime':
                value = D.regime_of(self.description, int(msg.data))
                out = self._scalar('regime', 0.0)
                self.typed_regime, self.typed_value = True, value
                if value != self.regime:
                    stamp = (self.tick or {}).get('stamp_ns') or int(m.log_time_ns)
                    at = f' at wind {self.wind:.2f} m/s' if math.isfinite(self.wind) else ''
                    text = (f'regime {value}{at}' if self.regime is None
                            else f'regime {self.regime} -> {value}{at}')
                    out.append(Event(stamp_ns=int(stamp), text=text,
                                     level=value.level))
                    self.regime = value
                return out
            if kind == 'alarm':
                v = labelled_array_from_msg(msg)
                levels = self.description['alarm_levels']
                code = int(v['level'])
                if not 0 <= code < len(levels):
                    raise ValueError(f'alarm level code {code} is not one of 0..{len(levels) - 1}')
                out = self._scalar('alarm', 0.0)
                self.typed_alarm = True
                self.alarm = (Severity.parse(levels[code]), float(v['warn_mps2']),
                              float(v['error_mps2']))
                return out
            f, psd = psd_from_msg(msg)  # kind == 'psd'
            if self.tick is None:
                self._new_tick()
            self.tick['psd'] = Psd(f, psd)
            return out
        except (ValueError, KeyError, TypeError) as exc:
            self._bad(m, out, f'is not a valid {kind} record ({exc})')
            return out

    # --- wind ---------------------------------------------------------------------------
    def _wind_msg(self, value) -> list:
        if not (math.isfinite(value) and value >= 0):
            return []  # the node rejected it (counted in /diagnostics); keep the last wind
        self.wind = value
        out = []
        if not self.wind_topic:
            self.wind_topic = True
            for f in self.held:  # frames before the first wind message: the last sample
                if not math.isfinite(f.wind_speed):
                    f.wind_speed = value
            out = self._release(self.held)
        return out

    def _wind_sample(self, stamp, U, resolution) -> list:
        """A diagnostics wind sample: interpolate the frames held since the last one."""
        if self.wind_topic:
            # keep the topic's value unless the node applied another wind (it rejects
            # winds above its max_wind_speed): the status value is known to +-resolution
            if abs(U - self.wind) > resolution:
                self.wind = U
            return []
        self.wind = U
        prev = self.wind_sample
        self.wind_sample = (stamp, U)
        ready = [f for f in self.held if f.stamp_ns <= stamp]
        self.held = [f for f in self.held if f.stamp_ns > stamp]
        for f in ready:
            if prev is None or stamp <= prev[0]:
                f.wind_speed = U
            else:
                w = (f.stamp_ns - prev[0]) / (stamp - prev[0])
                f.wind_speed = prev[1] + min(max(w, 0.0), 1.0) * (U - prev[1])
                f.extra.wind_interpolated = True
        for f in self.held:  # newer than this sample: hold it until the next one
            f.wind_speed = U
        return self._release(ready)

    # --- diagnostics ----------------------------------------------------------------------
    def _diagnostics(self, msg, m) -> list:
        from msgs_adapter.ros_msgs import diagnostics_values, ns_from_time

        stamp = ns_from_time(msg.header.stamp) or int(m.log_time_ns)
        out = []
        ns = self.ns
        for name, d in diagnostics_values(msg).items():
            # another node's status (a namespaced bridge names itself in it)
            if ns not in (None, '/') and ns.rstrip('/') + '/' not in name + '/':
                continue
            if self.on_status is not None:
                out += self.on_status(stamp, d)
            sim_t = _number(d, Diag.SIM_TIME)
            # stamp = start + sim time: one anchor for the run, the most precise sample
            # (a 6-digit value is most precise near the start; a repr'd one always is)
            if sim_t is not None and (self.anchor is None or sim_t[1] < self.anchor[2]):
                self.anchor = (stamp, sim_t[0], sim_t[1])
            self._check_uc(d, stamp, out)
            nuc = _number(d, Diag.NEXT_UC)
            if nuc is not None:
                self._next_uc = nuc[0]
            wind = _number(d, Diag.WIND)
            self._regime(d, stamp, wind, out)
            level = int(d.get('level', 0))
            # once per change of level or of the message's wording (not of its numbers:
            # 'behind real time: factor 180 of 200' changes every second)
            problem = (level, wording(d.get('message', ''))) if level in (1, 2) \
                else None
            if problem is not None and problem != self.problem:
                said = plain(d.get('message', ''), 300)
                out.append(Event(stamp_ns=stamp, level=Severity(level),
                                 text=f'{plain(name)}: {said}'.strip()))
            self.problem = problem
            if wind is not None:
                out += self._wind_sample(stamp, *wind)
        return out

    def _check_uc(self, d, stamp, out):
        uc = _number(d, Diag.UC)
        if uc is None or self.uc_checked or self._msm is None:
            return
        self.uc_checked = True
        ours = self.msm().Uc
        if not math.isclose(uc[0], ours, rel_tol=ANOTHER_BRIDGE_REL):
            out.append(Event(stamp_ns=stamp, level=Severity.WARN, text=(
                f'the recording says Uc = {uc[0]:.2f} m/s, this bridge has Uc = '
                f'{ours:.2f} m/s: the node ran another bridge (pass its --config); '
                'the diagram and filled-in values use this one')))

    def _regime(self, d, stamp, wind, out):
        text = d.get(Diag.REGIME)
        if text is None or self.typed_regime:
            return  # bridge/regime carries it, typed
        try:
            regime = regime_of_status(text)
        except ValueError as exc:
            if ('regime', text) not in self.bad_topics:
                self.bad_topics.add(('regime', text))
                out.append(Event(stamp_ns=stamp, level=Severity.WARN, text=f'/diagnostics: {exc}'))
            return
        if regime != self.regime:
            at = '' if wind is None else f' at wind {wind[0]:.2f} m/s'
            text = (f'regime {regime}{at}' if self.regime is None
                    else f'regime {self.regime} -> {regime}{at}')
            out.append(Event(stamp_ns=stamp, level=regime.level,
                             text=text))
        # frames held back up to this stamp keep the regime they were in
        for f in self.held:
            if f.regime is None and f.stamp_ns <= stamp:
                f.regime = self.regime if self.regime is not None else regime
        self.regime = regime
