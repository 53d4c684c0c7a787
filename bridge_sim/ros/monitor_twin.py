"""The monitor's calibrated twin (issue 32.4): with ``config_file`` (the design bridge
file), after each identified window the monitor recalibrates the design from every window
kept so far (``bridge_sim.calibration.live.LiveTwin``) in its worker thread, never in the
executor's, and publishes the calibrated forecast beside the data-only one:

- ``monitor/twin`` (std_msgs/String, JSON 'bridge-sim-twin/1', latched): the
  TwinForecast's dict (``forecast``), the calibrated parameters and the misfits
  (``calibration``), the operating point, or why there is none yet (``reason``);
- keys in the monitor's /diagnostics (``TwinPart.values``): twin_critical_wind_m_per_s,
  twin_band_low_m_per_s, twin_band_high_m_per_s, twin_fold_wind_m_per_s, twin_mode,
  twin_bifurcation (or twin_reason).

The sensors' positions (for the MAC of each identified mode against the model's) come
from ``bridge/description`` (the bridge node's latched JSON: its ``sensors`` with
``position_m``), matched to the channels by name (``sensors/<name>/imu``). Without it
(a bridge that publishes none, a channel it does not name) modes are matched by
frequency alone, and the document's ``stations_why`` says so. A calibration that fails
(two winds are needed, a mode matching the model, ...) leaves the data-only forecast
and its warning as they are; its reason is in the document and /diagnostics.

The WARN rule: the twin's Uc band lower end counts as one more wind at which the deck
may gallop; the monitor warns on the earliest of that and the data-only warning wind
(``Outlook.earliest_m_per_s``). So the twin can make a warning earlier, never later.
"""
from __future__ import annotations

import json
import math
import time

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from bridge_sim.sim.description import MAX_TEXT

TWIN_SCHEMA = 'bridge-sim-twin/1'
#: the longest bridge/description CDR taken [bytes]: the description's own bound
#: (sim.description.MAX_TEXT, 1 MiB of JSON; a node's is about 2 kB) and the CDR framing
MAX_DESCRIPTION_BYTES = MAX_TEXT + 64
#: a new bridge/description is parsed at most once every this many seconds [s]; the newest
#: one waiting is parsed when due (``TwinPart.poll``), a repeat of the last is not parsed
#: again. A peer's flood of distinct 1 MiB descriptions took about 1 s of the executor's
#: thread each (the input layer's depth and number checks), starving the Imu subscriptions;
#: now it costs at most one parse a period. A bridge publishes its description once.
DESCRIPTION_PERIOD_S = 5.0


def load_twin(path: str, flag: str = 'config_file'):
    """The LiveTwin of the design bridge file ``path``: one-line errors (BridgeSimError)
    naming ``flag`` for a file that cannot be read or is not an SI bridge."""
    from bridge_sim.calibration.live import LiveTwin
    from bridge_sim.errors import BridgeSimError, CliError, RosError
    from bridge_sim.io.bridge import load_params

    try:
        return LiveTwin(load_params(path, flag), source=str(path))
    except BridgeSimError as exc:  # one line that names the option or parameter
        text = str(exc)
        if flag in text:
            raise
        raise (CliError if flag.startswith('--') else RosError)(
            f'{flag}: {text}') from None


def window_rms(win) -> dict:
    """{channel: RMS acceleration about its mean [m/s^2]} of a gridded window (NaN gaps
    left out)."""
    if win is None:
        return {}
    with np.errstate(all='ignore'):
        acc = np.asarray(win.acc, float)
        rms = np.sqrt(np.nanmean((acc - np.nanmean(acc, axis=0)) ** 2, axis=0))
    return {c: float(r) for c, r in zip(win.channels, rms) if math.isfinite(r)}


def _recalibrate(twin, windows, stations, rms, wind):
    t = time.thread_time()
    try:
        doc = twin.update(windows, stations, rms_mps2=rms, wind_m_per_s=wind)
    except Exception as exc:  # noqa: BLE001 - the data-only monitor goes on, whatever
        doc = dict(twin.doc, reason=f'the calibration failed: {type(exc).__name__}: {exc}',
                   stale=twin.forecast is not None)
    return doc, time.thread_time() - t


class TwinPart:
    """The twin inside a MonitorNode (see the module docstring); ``twin`` None: off."""

    def __init__(self, node, twin, on_twin=None):
        from std_msgs.msg import String

        self.node, self.twin, self.on_twin = node, twin, on_twin
        self.doc = None if twin is None else dict(twin.doc)
        self.stations: dict | None = None
        self.stations_why = 'no bridge/description received yet'
        self._job = None
        self._due = None  # (windows, rms, wind) of the newest window not yet calibrated
        self.cpu_s = 0.0
        self.recalibrations = 0
        self.description_period_s = DESCRIPTION_PERIOD_S
        self.descriptions_parsed = 0
        self._description = None  # the last description's CDR parsed
        self._waiting = None  # the newest one not yet parsed
        self._next_parse = -math.inf
        if twin is None:
            return
        self._parse = node.guard.wrap('bridge/description', self._parse_description)
        self._String = String
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = node.create_publisher(String, 'monitor/twin', latched)
        # raw: a message longer than a description may be is refused unread, an
        # undecodable or unreadable one counted by the guard (peer_failures)
        node.create_subscription(String, 'bridge/description', node.guard.wrap(
            'bridge/description', self._on_description,
            max_bytes=MAX_DESCRIPTION_BYTES), latched, raw=True)
        self._publish()

    def _on_description(self, cdr: bytes):
        """A bridge/description received: kept as the newest, parsed now or when due
        (DESCRIPTION_PERIOD_S)."""
        cdr = bytes(cdr)
        if cdr != self._description:
            self._waiting = cdr
            self._parse_due()

    def _parse_due(self) -> None:
        if self._waiting is None or time.monotonic() < self._next_parse:
            return
        cdr, self._waiting = self._waiting, None
        self._description = cdr
        self._next_parse = time.monotonic() + self.description_period_s
        self.descriptions_parsed += 1
        self._parse(cdr)

    def _parse_description(self, cdr: bytes):
        """A bridge/description's sensor positions; what cannot be used (not a String,
        not a description, a position off the deck) leaves the positions unknown, says
        why (stations_why) and is raised for the guard to count."""
        from rclpy.serialization import deserialize_message

        from bridge_sim.ros.guard import describe
        from bridge_sim.sim import description as D

        try:
            doc = D.parse(deserialize_message(cdr, self._String).data)
        except Exception as exc:
            self.stations = None
            self.stations_why = f'bridge/description unreadable: {describe(exc)}'
            raise
        from bridge_sim.calibration.observations import CalibrationError, check_stations

        got = {s['name']: s['position_m'] for s in doc.get('sensors') or []
               if isinstance(s, dict) and isinstance(s.get('name'), str)
               and isinstance(s.get('position_m'), (int, float))
               and not isinstance(s.get('position_m'), bool)}
        try:  # a position off the deck (a hostile or damaged description): none is used
            got = check_stations(got, self.twin.design.span, 'bridge/description')
        except CalibrationError as exc:
            self.stations, self.stations_why = None, str(exc)
            raise
        self.stations = got or None
        self.stations_why = None if got else 'bridge/description names no sensor position'

    def _stations_for(self, windows):
        """The positions of the channels in ``windows``, or None (and why)."""
        if self.stations is None:
            return None, self.stations_why + ': modes matched by frequency alone'
        chans = {c for w in windows for m in w.modes for c in m.channels}
        missing = sorted(chans - set(self.stations))
        if missing:
            from bridge_sim.calibration.observations import MIN_SHAPE_CHANNELS

            placed = len(chans) - len(missing)
            if placed < MIN_SHAPE_CHANNELS:
                return None, (f'bridge/description has no position for '
                              f'{", ".join(missing)}: modes matched by frequency alone')
            # observations_from_windows leaves the unplaced out of the shapes
            return dict(self.stations), (
                f'bridge/description has no position for {", ".join(missing)}: left out '
                f'of the mode shapes (MAC on the {placed} placed)')
        return dict(self.stations), None

    def window_done(self, win, result, windows, wind) -> None:
        """After each window (executor thread): a new identified window makes the twin
        due; it runs when the worker is free of the last one."""
        if self.twin is None or result is None:
            return
        self._due = (list(windows), window_rms(win), wind)
        self.start()

    @property
    def idle(self) -> bool:
        """No recalibration running or due (every identified window calibrated)."""
        return self._job is None and self._due is None

    def start(self) -> None:
        if self._job is not None or self._due is None:
            return
        windows, rms, wind = self._due
        self._due = None
        stations, why = self._stations_for(windows)
        self._job = (why, self.node._pool.submit(_recalibrate, self.twin, windows,
                                                 stations, rms, wind))

    def poll(self) -> bool:
        """Publish a finished recalibration (executor thread); True when one was. A
        bridge/description waiting is parsed first when due."""
        if self.twin is not None:
            self._parse_due()
        if self._job is None or not self._job[1].done():
            return False
        why, fut = self._job
        self._job = None
        doc, cpu = fut.result()
        self.cpu_s += cpu
        self.recalibrations += 1
        self.doc = dict(doc, stations_why=why)
        self._publish()
        if self.on_twin is not None:
            self.on_twin(self.doc)
        self.start()
        return True

    def _publish(self):
        self.pub.publish(self._String(data=json.dumps(self.doc, allow_nan=False)))

    def critical_low_m_per_s(self) -> float | None:
        """The twin's Uc band lower end (its value without a band), or None."""
        fc = None if self.doc is None else self.doc.get('forecast')
        if not fc:
            return None
        b = fc['critical_wind_m_per_s']
        x = b['low'] if b['low'] is not None else b['value']
        return float(x) if x is not None else None

    def values(self) -> dict:
        """The twin's /diagnostics keys ({} when off)."""
        if self.twin is None:
            return {}
        doc = self.doc or {}
        fc = doc.get('forecast')
        vals = {'twin_windows': doc.get('calibrated_windows', 0),
                'twin_recalibrations': self.recalibrations,
                'twin_cpu_s': round(self.cpu_s, 3)}
        if doc.get('reason'):
            vals['twin_reason'] = doc['reason']
        if doc.get('stations_why'):
            vals['twin_stations'] = doc['stations_why']
        if fc:
            c, f = fc['critical_wind_m_per_s'], fc['fold_wind_m_per_s']
            vals.update({'twin_critical_wind_m_per_s': _v(c['value']),
                         'twin_band_low_m_per_s': _v(c['low']),
                         'twin_band_high_m_per_s': _v(c['high']),
                         'twin_fold_wind_m_per_s': _v(f['value']),
                         'twin_mode': fc['mode'], 'twin_bifurcation': fc['bifurcation'],
                         'twin_stale': bool(doc.get('stale'))})
        return vals

    def text(self) -> str:
        """The twin's part of the /diagnostics message."""
        if self.twin is None:
            return ''
        doc = self.doc or {}
        fc = doc.get('forecast')
        if not fc:
            return f"twin: none ({doc.get('reason') or 'not calibrated yet'})"
        return (twin_summary(fc, 1)
                + (' from an earlier calibration' if doc.get('stale') else ''))


def twin_summary(fc: dict, digits: int) -> str:
    """'twin Uc m/s [low, high] (mode, kind)' of a twin forecast document, for the
    /diagnostics message and the monitor's console. A calibrated model whose central
    estimate never gallops (Uc none: e.g. a design with A1 > 0, whose sign the fit keeps)
    says so instead of a kind, and a band of the samples that do gallop is still shown."""
    c = fc['critical_wind_m_per_s']

    def num(x):
        return 'none' if x is None else f'{x:.{digits}f}'
    band = '' if c['low'] is None else f" [{num(c['low'])}, {num(c['high'])}]"
    if c['value'] is None:
        return f"twin none{band} ({fc['mode']}: no critical wind at the central estimate)"
    return f"twin {num(c['value'])} m/s{band} ({fc['mode']}, {fc['bifurcation']})"


def _v(x):
    return 'none' if x is None else float(x)


__all__ = ['TWIN_SCHEMA', 'TwinPart', 'load_twin', 'window_rms']
