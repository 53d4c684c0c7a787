"""What ``bridge-sim identify``, ``calibrate``, ``spectrum`` and ``view`` read: a
recording's accelerometers, wind and bridge, from an MCAP bag or any text file (a CSV,
read by ``bridge_sim.identification.read_csv``); the one argument group of identify and
calibrate that says how (``add_recording_args``) and the one reader it drives
(``read_record``)."""
from __future__ import annotations

import fnmatch
import json
import math
import sys

from bridge_sim.errors import CliError
from bridge_sim.io.paths import plain
from bridge_sim.sim import topics

IMU_TYPE = topics.PATTERNS[topics.IMU]
WIND_TYPE = topics.TYPES[topics.WIND]
DIAG_TYPE = topics.TYPES[topics.DIAGNOSTICS]
#: rosbag2 custom_data key of the first recordings' bridge (JSON of the SI inputs), still
#: read; recordings now carry the bridge/description topic (bridge_sim.sim.description)
BRIDGE_KEY = 'bridge_sim.bridge'


def _is_text(path) -> bool:
    """A regular file that does not start with the MCAP magic (a bag is a directory or an
    .mcap file)."""
    try:  # a name too long, a loop of links...: not text; the reader says what is wrong
        if not path.is_file() or path.suffix.lower() == '.mcap':
            return False
        with open(path, 'rb') as fh:  # a regular file: opening it cannot block
            return fh.read(5) != b'\x89MCAP'
    except (OSError, ValueError):
        return False


def bridge_description(params) -> str:
    """The text the first recordings stored under BRIDGE_KEY in their custom_data: JSON
    of the SI inputs (BridgeParams.inputs()); kept to write such bags in tests."""
    return json.dumps({k: float(v) for k, v in params.inputs().items()}, sort_keys=True)


def recorded_params(description: str | dict | None, custom: dict, prog: str):
    """The recorded bridge: its bridge/description (text or parsed), else the legacy
    custom_data BRIDGE_KEY, else None; an unreadable one is one warning line and None."""
    from bridge_sim.sim import description as D

    if description is not None:
        try:
            doc = D.parse(description) if isinstance(description, str) else description
            return D.params_from_description(doc)
        except D.DescriptionError as exc:
            print(f'{prog}: warning: {exc}; no model', file=sys.stderr)
            return None
    text = custom.get(BRIDGE_KEY)
    if not text:
        return None
    from bridge_sim.io.input import parse_json
    from bridge_sim.physics.model.params import BridgeParams

    try:  # the input layer's JSON rules (a 50000-deep text is one line, not a traceback)
        return BridgeParams.from_mapping(parse_json(text, f'custom_data {BRIDGE_KEY}'),
                                         source=f'{BRIDGE_KEY} in the recording')
    except (ValueError, TypeError) as exc:
        print(f"{prog}: warning: the recording's bridge description is unreadable "
              f'({exc}); no model', file=sys.stderr)
        return None


def _window(text):
    """An argparse type: a window [s] (``cli.common.window_seconds``)."""
    from bridge_sim.cli.common import window_seconds

    return window_seconds(text)


def _hz(text):
    """An argparse type: a frequency [Hz] (``cli.common.frequency_hz``)."""
    from bridge_sim.cli.common import frequency_hz

    return frequency_hz(text)


def add_recording_args(parser) -> None:
    """The recording options of ``identify`` and ``calibrate``: the windows, the sensors,
    the band and the CSV's columns (one group: both read a recording the same way)."""
    g = parser.add_argument_group('how the recording is read and identified')
    g.add_argument('--window', metavar='SECONDS', type=_window, default=None,
                   help='identification window [s]; a tail under half a window is left '
                   'out (default: with a wind record, windows at the changes of the mean '
                   'wind, none over 3600 s, or of 1800 s where it does not change; without '
                   'one, the whole record)')
    g.add_argument('--sensors', metavar='PATTERN', default=None,
                   help="sensor names to use, a shell pattern (e.g. 'mid*')")
    g.add_argument('--fmin', metavar='HZ', type=_hz, default=None,
                   help='lowest frequency searched [Hz] (default 0.1, or higher for a '
                   'window too short for it: about 40 periods of fmin a window; a note '
                   'says so)')
    g.add_argument('--fmax', metavar='HZ', type=_hz, default=None,
                   help='highest frequency searched [Hz] (default 0.4 x the sampling rate; '
                   'where lags spanning half a period of fmin cannot reach it, the band is '
                   'identified in two parts and a note says so); a low one decimates the '
                   'record first')
    g.add_argument('--time-column', metavar='NAME', default='time_s',
                   help='CSV: the time column, seconds or ISO 8601 date-times (default '
                   'time_s)')
    g.add_argument('--wind-column', metavar='NAME', default='wind_m_per_s',
                   help='CSV: the anemometer column [m/s] (default wind_m_per_s)')
    g.add_argument('--resample', action='store_true',
                   help='interpolate unevenly spaced stamps instead of refusing them')


def read_record(path, args, progress=None):
    """(prepared Record, custom_data, bridge/description text or None) of one recording
    read with ``add_recording_args``' options: a CSV (any text file) by its columns, or a
    bag; --sensors applied (CliError naming the channels when none matches). The notes
    of the preparation are in ``Record.notes``: the caller prints them."""
    from bridge_sim.identification import prepare, read_csv

    if _is_text(path):  # a CSV (any name: .csv, .txt, .dat, ...), not an MCAP file
        rec = read_csv(path, time_column=args.time_column, wind_column=args.wind_column)
        keep = None
        if args.sensors:
            keep = [c for c in rec.channels if fnmatch.fnmatchcase(c, args.sensors)]
            if not keep:
                raise CliError(f'{plain(path)}: no column matches --sensors '
                               f"'{plain(args.sensors)}' ({', '.join(map(plain, rec.channels))})")
        return prepare(rec, resample=args.resample, channels=keep), {}, None
    raw, custom, description = read_bag(path, args.sensors, progress)
    return prepare(raw, resample=args.resample), custom, description


def check_band(args, fs: float | None = None, path=None) -> None:
    """--fmin below --fmax (before any work), and, given the record's rate ``fs``, --fmin
    below its Nyquist frequency (nothing can be identified beyond it): CliError."""
    from bridge_sim.identification.window import DEFAULT_FMIN

    if fs is None:
        if args.fmin is not None and args.fmax is not None and args.fmin >= args.fmax:
            raise CliError(f'--fmin {args.fmin:g} Hz is not below --fmax {args.fmax:g} Hz: '
                           'the band searched would be empty; give fmin < fmax')
        if args.fmin is None and args.fmax is not None and args.fmax <= DEFAULT_FMIN:
            # the default band starts at DEFAULT_FMIN or higher: every window was skipped
            raise CliError(f'--fmax {args.fmax:g} Hz is not above the lowest frequency '
                           f'searched by default ({DEFAULT_FMIN:g} Hz): the band would be '
                           'empty; give --fmin below it')
    elif args.fmin is not None and args.fmin >= fs / 2:
        of = 'the record' if path is None else plain(path)
        raise CliError(f'--fmin {args.fmin:g} Hz is at or beyond the Nyquist frequency '
                       f'{fs / 2:g} Hz of {of} ({fs:g} Hz): nothing can be identified '
                       'there; lower --fmin')
    elif args.fmin is not None and args.fmax is None and args.fmin >= 0.4 * fs:
        of = 'the record' if path is None else plain(path)
        raise CliError(f'--fmin {args.fmin:g} Hz is not below the highest frequency '
                       f'searched by default (0.4 x the rate of {of}, {0.4 * fs:g} Hz): the '
                       'band would be empty; give --fmax between them')


#: a note repeated window after window ('window 0-50 s skipped: ...') is shown this many
#: times, then counted
REPEATS_SHOWN = 3


def collapse_notes(notes) -> list:
    """The notes with each window's repeat of the same reason ('window A-B s skipped:
    REASON', 'window A-B s: REASON') shown REPEATS_SHOWN times, then one line counting
    the rest: a 50 s --window over a day would print thousands of the same line."""
    import re

    out, seen, extra = [], {}, {}
    for note in notes:
        # a window's span is seconds ('0-50 s') or a clock's ('2026-12-24 16:30:12.5-
        # 16:35:12.5 UTC': colons inside, which ended the span too early: no collapse)
        m = re.match(r'window (?:[-\d: .]*? UTC|[^:]*?)( skipped)?: (.*)$', str(note))
        key = None if m is None else (m.group(1), re.sub(r'[-+]?\d[\d.e+-]*', '#',
                                                         m.group(2)))
        if key is None or seen.get(key, 0) < REPEATS_SHOWN:
            out.append(note)
            if key is not None:
                seen[key] = seen.get(key, 0) + 1
        else:
            extra[key] = extra.get(key, 0) + 1
    for (skipped, _), n in extra.items():
        out.append(f'... and {n} more window(s) {"skipped" if skipped else "noted"} for the '
                   'same reason')
    return out


#: Imu messages of one sensor that may repeat a header stamp (kept: the first) before
#: the sensor's stamps are refused as not saying when its samples were taken
MAX_REPEATED_STAMPS = 0.01


class _ImuRows:
    """The Imu readings of a bag as it is read: (stamp ns, z) per topic; a message that
    cannot be decoded is skipped and counted (as replay does), not the whole bag
    refused (issue 31.6)."""

    def __init__(self):
        self.rows: dict[str, list] = {}
        self.bad = 0
        self.first_bad = ''

    def add(self, m) -> None:
        from msgs_adapter.ros_msgs import imu_stamp_ns_z, ns_from_time

        row = imu_stamp_ns_z(m.data)
        if row is None:
            try:
                msg = m.decode()
                row = (int(ns_from_time(msg.header.stamp)), float(msg.linear_acceleration.z))
            except Exception as exc:  # noqa: BLE001 - garbage bytes: any decoder error
                self.skip(m, exc)
                return
        self.rows.setdefault(m.topic, []).append((int(row[0]), row[1]))

    def skip(self, m, exc) -> None:
        self.bad += 1
        if not self.first_bad:
            self.first_bad = (f'{plain(m.topic)} at log time {m.log_time_ns / 1e9:.3f} s: '
                              f'{type(exc).__name__}')

    def by_sensor(self, path, notes: list) -> dict:
        """{sensor name: [(ns, z)] sorted by stamp}: the name is the topic's part before
        /imu; topics that would share a name (``/a/mid/imu`` and ``/b/mid/imu``,
        ``/sensors//imu`` and ``/imu``) are kept apart under their whole topic names, with
        a note. A repeated header stamp keeps the first reading, with a note; more than
        MAX_REPEATED_STAMPS of them is refused (20 Hz data stamped in pairs would be
        analysed at 10 Hz)."""
        if self.bad:
            notes.append(f'{self.bad} Imu message(s) that cannot be decoded skipped (first: '
                         f'{self.first_bad})')
        short = {t: t.rstrip('/').split('/')[-2] if t.count('/') >= 2 else '' for t in self.rows}
        seen: dict[str, list] = {}
        for t, n in short.items():
            seen.setdefault(n, []).append(t)
        out = {}
        for n, group in seen.items():
            if len(group) > 1 or not n:
                if len(group) > 1:
                    notes.append(f'topics {", ".join(map(plain, group))} would all be sensor '
                                 f'{plain(n) or "(empty)"}: kept apart under their topic names')
                for t in group:
                    out[t] = self.rows[t]
            else:
                out[n] = self.rows[group[0]]
        for n, rows in out.items():
            rows.sort(key=lambda r: r[0])
            ns = [r[0] for r in rows]
            rep = sum(1 for a, b in zip(ns, ns[1:]) if a == b)
            if not rep:
                continue
            first = next(a for a, b in zip(ns, ns[1:]) if a == b)
            if rep > MAX_REPEATED_STAMPS * len(rows):
                raise CliError(
                    f'{path}: sensor {plain(n)}: {rep} of {len(rows)} Imu messages repeat '
                    f'the header stamp of another (first {first / 1e9:.9f} s): the stamps do '
                    'not say when the samples were taken (a clock too coarse for the rate?); '
                    "fix the sensor's stamps before identifying")
            notes.append(f'sensor {plain(n)}: {rep} Imu message(s) repeat a header stamp '
                         f'(first {first / 1e9:.9f} s): the first reading of each kept')
            keep = [r for i, r in enumerate(rows) if i == 0 or rows[i - 1][0] != r[0]]
            rows[:] = keep
        return out


def damage_note(reader) -> str | None:
    """One note for what a recording's reader skipped (corrupt chunks and records, a
    cut-off end, channels it cannot read), or None: identify and spectrum said nothing
    of 100 000 skipped chunks, where replay, view and info list them."""
    lost = [d for d in reader.damage if d.lost_data]
    if not lost:
        return None
    n = reader.skipped_messages
    count = f'{n} message(s) known lost' if n else 'how many messages is not known'
    return (f'the recording is damaged: {sum(d.parts for d in lost)} part(s) skipped '
            f'({count}; bridge-sim info lists them); first: {lost[0]}')


def read_bag(path, pattern=None, progress=None):
    """(Record, custom_data, bridge/description text or None) from an MCAP/sqlite3 bag:
    Imu z per sensor on common stamps (a sensor missing a stamp the others have gets NaN
    there), wind/speed readings, the first bridge/description."""
    import numpy as np

    from bridge_sim.identification import Record
    from msgs_adapter.mcap import MessageReader

    imu = _ImuRows()
    wt, wv = [], []
    wind_bad = 0
    description = None
    reader = MessageReader(path)
    count = 0
    for m in reader:
        if m.type_name == IMU_TYPE and m.topic.endswith('/imu'):
            name = m.topic.rstrip('/').split('/')[-2] if m.topic.count('/') >= 2 else ''
            if pattern and not fnmatch.fnmatchcase(name, pattern):
                continue
            imu.add(m)
            count += 1
            if progress and count % 200_000 == 0:
                progress(count)
        elif m.topic.endswith('wind/speed') and m.type_name == WIND_TYPE:
            try:
                u = float(m.decode().data)
            except Exception:  # noqa: BLE001 - garbage bytes: skipped and counted
                wind_bad += 1
                continue
            wt.append(m.log_time_ns)
            wv.append(u)
        elif description is None and m.topic.endswith(topics.DESCRIPTION) and \
                m.type_name == topics.TYPES[topics.DESCRIPTION]:
            description = m.decode().data
    custom = dict(reader.custom_data)
    for s in reader.states:
        for k, v in s.custom.items():
            custom.setdefault(k, v)
    damaged = damage_note(reader)
    if not imu.rows:
        which = f' matching {pattern!r}' if pattern else ''
        bad = f' ({imu.bad} undecodable: {imu.first_bad})' if imu.bad else ''
        raise CliError(f'{plain(path)}: no accelerometer ({IMU_TYPE} topics '
                       f'sensors/<name>/imu{which}){bad}; nothing to identify'
                       + (f'; {damaged}' if damaged else ''))
    early: list = [damaged] if damaged else []
    if wind_bad:
        early.append(f'{wind_bad} wind/speed message(s) that cannot be decoded skipped')
    data = {n: dict(rows) for n, rows in imu.by_sensor(path, early).items()}
    notes = early + _not_accelerations(data)
    if not data:
        raise CliError(f'{path}: no accelerometer left: {notes[0]}')
    names = sorted(data)
    stamps = np.array(sorted(set().union(*[d.keys() for d in data.values()])), np.int64)
    acc = np.full((len(stamps), len(names)), np.nan)
    for j, n in enumerate(names):
        d = data[n]
        idx = np.searchsorted(stamps, np.fromiter(d.keys(), np.int64))
        acc[idx, j] = np.fromiter(d.values(), float)
    t0 = stamps[0]
    t = (stamps - t0) / 1e9  # the start subtracted in integer ns, then seconds
    wind = None
    if wt:
        wind = ((np.array(wt, np.int64) - t0) / 1e9, np.array(wv))  # exact: ints first
    rec = Record(t, acc, tuple(names), *(wind if wind else (None, None)),
                 notes=tuple(notes))
    return rec, custom, description


def _not_accelerations(data: dict) -> list:
    """Drop from ``data`` the sensors whose names carry a unit or quantity that is not an
    acceleration's ('strain_ue', 'force_kN': ``identification.units``); the note."""
    from bridge_sim.identification.units import left_out_note, non_accelerations

    other = non_accelerations(data)
    for n in other:
        del data[n]
    return [left_out_note(other, 'sensor')] if other else []


def read_sensors(path, names=None, progress=None):
    """{name: (stamps_s (m,), accel (m,))} of the Imu topics of a recording, sorted by
    stamp, gravity taken off (REP 145 readings and older gravity-free ones alike; see
    ``_gravity``), and the mean of wind/speed (nan if absent). Stamps and readings are read from
    the CDR bytes (``ros_msgs.imu_stamp_ns_z``, 50x faster than rclpy, which decodes any
    other encoding)."""
    import numpy as np

    from msgs_adapter.mcap import read_messages

    imu = _ImuRows()
    wind = []
    gravity: list[tuple[int, float]] = []  # (stamp [ns], sensor_gravity [m/s^2])
    count = 0
    skipped = {'wind/speed': 0, '/diagnostics': 0}  # undecodable messages: counted, said
    reader = read_messages(path)
    for m in reader:
        if m.type_name == IMU_TYPE and m.topic.endswith('/imu'):
            name = m.topic.rstrip('/').split('/')[-2] if m.topic.count('/') >= 2 else ''
            if names and name not in names and m.topic not in names:
                continue
            imu.add(m)
            count += 1
            if progress and count % 100_000 == 0:
                progress(count)
        elif m.topic.endswith('wind/speed') and m.type_name == WIND_TYPE:
            try:
                wind.append(float(m.decode().data))
            except Exception:  # noqa: BLE001 - garbage bytes: skipped and counted
                skipped['wind/speed'] += 1
                continue
        elif m.topic == '/diagnostics' and m.type_name == DIAG_TYPE:
            try:
                gravity += _gravity_statuses(m.decode())
            except Exception:  # noqa: BLE001 - garbage bytes: this status is skipped
                skipped['/diagnostics'] += 1
                continue
    notes: list = [f'{n} {plain(topic)} message(s) that cannot be decoded skipped'
                   for topic, n in skipped.items() if n]
    damaged = damage_note(reader)
    if damaged:
        notes.insert(0, damaged)
    from bridge_sim.identification.record import MAX_WIND_M_PER_S as top

    bad_wind = [w for w in wind if not (math.isfinite(w) and 0 <= w <= top)]
    if bad_wind:  # as prepare does for identify: a NaN, negative or > 200 m/s is no wind
        notes.append(f'wind: {len(bad_wind)} reading(s) NaN, infinite, negative or above '
                     f'{top:g} m/s (not a wind): ignored')
        wind = [w for w in wind if math.isfinite(w) and 0 <= w <= top]
    data = imu.by_sensor(path, notes)
    for note in notes + _not_accelerations(data):
        print(f'bridge-sim spectrum: {note}', file=sys.stderr)
    # stamps from the first in integer nanoseconds, then seconds: exact, whatever the origin
    t0 = min((min(r[0] for r in rows) for rows in data.values()), default=0)
    gravity = [((g_ns - t0) / 1e9, g) for g_ns, g in gravity]
    out = {}
    for name, rows in data.items():
        ns = np.array([r[0] for r in rows], np.int64)
        order = np.argsort(ns, kind='stable')
        t = (ns[order] - t0) / 1e9
        z = np.array([r[1] for r in rows], float)[order]
        out[name] = (t, z - _gravity(t, z, gravity))
    return out, (float(np.mean(wind)) if wind else math.nan)


def _gravity_statuses(msg) -> list[tuple[float, float]]:
    """(stamp [ns], gravity [m/s^2]) of the statuses of a DiagnosticArray that say what
    the Imu readings carry (``Diag.SENSOR_GRAVITY``)."""
    from bridge_sim.sim.frame import Diag
    from msgs_adapter.ros_msgs import diagnostics_values, ns_from_time

    out = []
    for d in diagnostics_values(msg).values():
        try:
            g = float(d[Diag.SENSOR_GRAVITY])
        except (KeyError, ValueError):
            continue
        out.append((ns_from_time(msg.header.stamp), g))
    return out


def _gravity(stamps, accel, statuses):
    """The gravity in each reading: from the recording's /diagnostics where it says (the
    value in force at each stamp, the first one before it), else decided from the
    readings (``ros_msgs.gravity_of``: recordings from before issue 23 carry none)."""
    import numpy as np

    from msgs_adapter.ros_msgs import gravity_of

    if not statuses:
        return gravity_of(accel)
    statuses = sorted(statuses)
    t = np.array([s[0] for s in statuses])
    g = np.array([s[1] for s in statuses])
    return g[np.clip(np.searchsorted(t, stamps, side='right') - 1, 0, None)]


def read_csv_sensors(path, names=None, *, time_column: str = 'time_s',
                     wind_column: str = 'wind_m_per_s', prog: str = 'bridge-sim spectrum'):
    """As ``read_sensors``, from a CSV (``identification.read_csv`` and ``prepare``: the
    data rules of ``identify``, each note one line on stderr): {name: (stamps_s,
    accel)} on the record's regular grid (NaN where a sample is missing), offsets
    removed, and the mean wind (nan without one)."""

    from bridge_sim.identification import prepare, read_csv

    rec = read_csv(path, time_column=time_column, wind_column=wind_column)
    if names:
        missing = [n for n in names if n not in rec.channels]
        if missing:
            raise CliError(f'{path}: no column {", ".join(map(plain, missing))} (columns: '
                           f'{", ".join(map(plain, rec.channels))})')
    rec = prepare(rec, channels=names or None)
    for note in rec.notes:
        print(f'{prog}: {note}', file=sys.stderr)
    wind = rec.mean_wind(float(rec.time_s[0]), float(rec.time_s[-1]) + 1.0)
    return ({n: (rec.time_s, rec.acc[:, j]) for j, n in enumerate(rec.channels)},
            math.nan if wind is None else float(wind))


def recorded_description(src, limit: int = 200, prog: str = 'bridge-sim view',
                         fallback: str = 'using --config or the case study'):
    """The first bridge/description of the recording (a dict), or None: it is among the
    first messages of a recording made since it exists (published at the node's start).
    An unreadable one is one warning line (``prog``: ..., ``fallback``) and None."""
    from bridge_sim.sim import description as D
    from msgs_adapter.mcap import read_messages

    reader = read_messages(src)
    try:
        for k, m in enumerate(reader):
            if k >= limit:
                return None
            if m.topic.endswith(topics.DESCRIPTION) and m.type_name == topics.TYPES[
                    topics.DESCRIPTION]:
                try:
                    return D.parse(m.decode().data)
                except D.DescriptionError as exc:
                    print(f'{prog}: warning: {exc}; {fallback}', file=sys.stderr)
                    return None
    finally:
        reader.close()
    return None
