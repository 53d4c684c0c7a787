"""What the twin is calibrated on: one identified mode in one window (``Observation``),
made from the identification's ``WindowResult`` objects."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import AnalysisError

#: the identification's finite-record bias constant c of c / (omega T) is subtracted
#: there (``identification.ssi.BIAS_DECAY`` = 1.0); its uncertainty, 0.23 (the weighted
#: fit of five truths, docs/identification.md 'Damping near Uc'), is added here to each
#: damping's std in quadrature: the correction's own error, the same sign in every window
BIAS_DECAY_STD = 0.23
#: a mode's shape is compared with the model's (MAC) on this many placed channels at
#: least: on one, every shape has a MAC of 1
MIN_SHAPE_CHANNELS = 2


class CalibrationError(AnalysisError, ValueError):
    """The twin cannot be calibrated as asked: the message names what is wrong."""


@dataclass(frozen=True)
class Observation:
    """One identified mode in one window.

    wind_m_per_s: the window's mean wind [m/s]; frequency_hz, frequency_std_hz [Hz];
    damping_ratio, damping_ratio_std [1] (the identification's, its finite-record bias
    already subtracted); shape: the mode's values at ``channels`` (max |.| = 1);
    stations_m: each channel's position along the span from the left tower [m], None
    when unknown (the modes are then matched by frequency alone); duration_s: the
    window's length [s]; start_s: where it starts [s] (names the window in messages);
    overlap: how many windows' worth of data the window shares with the others of its
    record, itself included (1: none; 3 for 1800 s windows every 600 s): the fit counts
    its frequency and damping with variances that many times larger, so overlapping
    windows (the live monitor's) carry no more weight than the data they hold.
    """

    wind_m_per_s: float
    frequency_hz: float
    frequency_std_hz: float
    damping_ratio: float
    damping_ratio_std: float
    shape: tuple
    channels: tuple
    stations_m: tuple | None
    duration_s: float
    start_s: float = 0.0
    overlap: float = 1.0

    def __post_init__(self):
        for name in ('wind_m_per_s', 'frequency_hz', 'frequency_std_hz', 'damping_ratio',
                     'damping_ratio_std', 'duration_s', 'start_s', 'overlap'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise CalibrationError(f'window at {self.start_s!r} s: {name} = '
                                       f'{value!r} is not a finite number')
            object.__setattr__(self, name, float(value))
        if self.wind_m_per_s < 0:
            raise CalibrationError(f'window at {self.start_s:g} s: wind '
                                   f'{self.wind_m_per_s:g} m/s is negative')
        if self.frequency_hz <= 0 or self.duration_s <= 0:
            raise CalibrationError(f'window at {self.start_s:g} s: frequency '
                                   f'{self.frequency_hz:g} Hz and duration '
                                   f'{self.duration_s:g} s must be > 0')
        if self.frequency_std_hz < 0 or self.damping_ratio_std < 0:
            raise CalibrationError(f'window at {self.start_s:g} s: a negative std')
        if self.overlap < 1:
            raise CalibrationError(f'window at {self.start_s:g} s: overlap '
                                   f'{self.overlap:g} below 1 (itself)')
        shape = tuple(float(v) for v in self.shape)
        channels = tuple(str(c) for c in self.channels)
        if len(shape) != len(channels) or not all(math.isfinite(v) for v in shape):
            raise CalibrationError(f'window at {self.start_s:g} s: the shape must be '
                                   'one finite value a channel')
        object.__setattr__(self, 'shape', shape)
        object.__setattr__(self, 'channels', channels)
        if self.stations_m is not None:
            st = tuple(float(v) for v in self.stations_m)
            if len(st) != len(channels) or not all(math.isfinite(v) for v in st):
                raise CalibrationError(f'window at {self.start_s:g} s: one finite '
                                       'station position a channel, or None')
            object.__setattr__(self, 'stations_m', st)

    @property
    def damping_std(self) -> float:
        """The damping's std as the fit uses it: the identification's, and the
        uncertainty of its finite-record correction, BIAS_DECAY_STD / (omega T), times
        sqrt(overlap)."""
        bias = BIAS_DECAY_STD / (2 * math.pi * self.frequency_hz * self.duration_s)
        return math.hypot(self.damping_ratio_std, bias) * math.sqrt(self.overlap)


    def to_dict(self) -> dict:
        return {'wind_m_per_s': self.wind_m_per_s, 'frequency_hz': self.frequency_hz,
                'frequency_std_hz': self.frequency_std_hz,
                'damping_ratio': self.damping_ratio,
                'damping_ratio_std': self.damping_ratio_std,
                'shape': dict(zip(self.channels, self.shape)),
                'stations_m': None if self.stations_m is None else
                dict(zip(self.channels, self.stations_m)),
                'duration_s': self.duration_s, 'start_s': self.start_s,
                'overlap': self.overlap}


def observations_from_windows(windows, stations_m=None) -> list[Observation]:
    """One Observation per mode of each identification window (``WindowResult``, what
    ``identify_window`` and ``identify_record`` return).

    stations_m: {channel: position along the span from the left tower [m]} (a
    recording's ``bridge/description`` sensors give it), or None: positions unknown.
    A channel missing from the mapping is left out of the mode's shape (its data still
    identified the mode): the MAC is taken on the channels placed, MIN_SHAPE_CHANNELS
    of them at least, else the window's positions are unknown (matched by frequency
    alone). Before, one unplaced channel threw away the positions of all the others. A window
    with no wind (None) is left out: it gives no point of damping against wind. A
    mode whose std is not finite (the jackknife failed) is left out too. Windows that
    overlap (the live monitor's sliding ones) get their ``overlap``: give one call the
    windows of one record (the windows of two records may share their times).
    Shapes are in m/s^2: a channel whose name carries an acceleration unit ('mid [mg]',
    'acc_g': ``identification.units.acceleration_scale``) is scaled to it, so a logger
    that mixes units matches the model's shapes (``unit_scales`` says which).
    """
    if stations_m is not None and not isinstance(stations_m, Mapping):
        raise CalibrationError('stations_m must map each channel name to its position '
                               'along the span [m]')
    from bridge_sim.identification.units import acceleration_scale as scale

    out = []
    spans = [(float(w.start_s), float(w.end_s)) for w in windows
             if w.wind_m_per_s is not None]
    for w in windows:
        if w.wind_m_per_s is None:
            continue
        duration = float(w.end_s) - float(w.start_s)
        shared = sum(max(0.0, min(b, float(w.end_s)) - max(a, float(w.start_s)))
                     for a, b in spans)
        overlap = max(1.0, shared / duration) if duration > 0 else 1.0
        for m in w.modes:
            if not (math.isfinite(m.frequency_std_hz) and math.isfinite(m.damping_ratio_std)):
                continue
            shape = np.asarray(m.shape, float) * [scale(c) for c in m.channels]
            st, channels = None, tuple(m.channels)
            if stations_m is not None:
                keep = [j for j, c in enumerate(channels) if c in stations_m]
                if len(keep) >= MIN_SHAPE_CHANNELS:  # the shape at the sensors placed
                    shape, channels = shape[keep], tuple(channels[j] for j in keep)
                    st = tuple(float(stations_m[c]) for c in channels)
            top = float(np.max(np.abs(shape))) if shape.size else 0.0
            shape = shape / top if top > 0 else shape
            out.append(Observation(float(w.wind_m_per_s), m.frequency_hz, m.frequency_std_hz,
                                   m.damping_ratio, m.damping_ratio_std, tuple(shape),
                                   channels, st, duration, float(w.start_s), overlap))
    return out


def unit_scales(channels) -> dict:
    """{channel: m/s^2 per its unit} of the channels whose names carry an acceleration
    unit other than m/s^2 (empty: every channel in m/s^2 or without a unit)."""
    from bridge_sim.identification.units import acceleration_scale

    return {c: k for c in channels if (k := acceleration_scale(c)) != 1.0}


def check_stations(stations: Mapping, span: float, source: str = '--stations') -> dict:
    """{channel: position [m]} of ``stations`` after the checks every source of positions
    passes (--stations, a recording's or a live bridge's bridge/description): each a
    number (not a bool), finite and strictly inside the span (0, span) from the left
    tower. A position outside it is no sensor on the deck (a hostile or damaged
    description, a position in other units) and would call every mode 'not the model's'
    or break the MAC: CalibrationError naming the first such channel and ``source``."""
    from bridge_sim.io.paths import plain

    out = {}
    for name, x in stations.items():
        number = not isinstance(x, bool) and isinstance(x, (int, float))
        try:
            v = float(x) if number else math.nan
        except OverflowError:  # an integer beyond a float
            v = math.inf
        if not (math.isfinite(v) and 0 < v < span):
            shown = f'{v:.6g} m' if number else plain(repr(x), 40)
            raise CalibrationError(f'{source}: sensor {plain(str(name))} at {shown} is not '
                                   f'inside the span (0 - {span:g} m from the left tower)')
        out[str(name)] = v
    return out
