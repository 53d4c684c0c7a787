"""The run's description: what a viewer of the stream or of a recording needs to know
about the bridge, as numbers at full precision, never re-derived from the model.

Published by the node on ``bridge/description`` (std_msgs/String holding one JSON
document; reliable, transient local, so a late subscriber and every recorder get the
current one) at start and whenever it changes (monitoring parameters, the single-mode
limit). JSON numbers are Python's shortest round-trip form (17 significant digits at
most), non-finite values are null. Keys, schema ``bridge-sim-description/1``:

    schema          'bridge-sim-description/1'
    bridge          {'kind': 'si' | 'dimensionless', 'inputs': the bridge file's values
                    (BridgeParams.inputs() / DimensionlessParams.inputs()), 'source'}
    span_m          the span [m]
    critical        {'mode', 'Uc_m_per_s', 'U_star_m_per_s', 'fold_U_m_per_s', 'kind'}
    tracked_mode    the mode the MSM amplitude follows
    next_uc_m_per_s the next mode's critical wind
    single_mode_limit_m_per_s, single_mode_limit_source
    mode_labels     the labels of deck/mode_amplitudes, in order
    regimes         the regime names in the order of their codes on bridge/regime
    alarm_levels    the level names in the order of their codes (monitoring/alarm)
    sensors         [{'name', 'position_m', 'fraction'}], the virtual accelerometers
    sensor_rate_hz  their sampling rate (0: none)
    alarm           {'warn_mps2', 'error_mps2'} or null (no sensors)
    psd             {'every_frames', 'window_s', 'sensor'}: monitoring/psd's cadence
    natural_frequencies_hz  {label: Hz} of the first modes (marked on the PSD plot)

The per-frame typed topics beside it: ``bridge/regime`` (std_msgs/UInt8, the regime's
code), ``monitoring/alarm`` (std_msgs/Float64MultiArray, labelled: level code, warn and
error thresholds [m/s^2]) and ``monitoring/psd`` (std_msgs/Float64MultiArray, layout
[2, n]: the frequencies [Hz] then the PSD [(m/s^2)^2/Hz] of the mid sensor).
"""
from __future__ import annotations

import json
import math

from bridge_sim.errors import SimError
from bridge_sim.sim.regime import Regime
from bridge_sim.sim.severity import Severity

SCHEMA = 'bridge-sim-description/1'
REGIMES = tuple(Regime)  # code -> Regime (bridge/regime)
ALARM_LEVELS = tuple(s.label for s in Severity)  # code (the Severity) -> its label
ALARM_LABELS = ('level', 'warn_mps2', 'error_mps2')  # monitoring/alarm's elements
MAX_TEXT = 1 << 20  # a description longer than this is refused (it is about 2 kB)


class DescriptionError(SimError, ValueError):
    """A bridge/description message that is not one this version reads."""


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def describe(rt) -> dict:
    """The description of a ``BridgeRuntime`` now."""
    from bridge_sim.physics.model.params import BridgeParams

    p, msm = rt.params, rt.msm
    doc = {
        'schema': SCHEMA,
        'bridge': {'kind': 'si' if isinstance(p, BridgeParams) else 'dimensionless',
                   'inputs': {k: _num(v) for k, v in p.inputs().items()},
                   'source': str(p.source)},
        'span_m': _num(p.span),
        'critical': {'mode': msm.mode.label, 'Uc_m_per_s': _num(msm.Uc),
                     'U_star_m_per_s': _num(msm.U_star), 'fold_U_m_per_s': _num(msm.fold_U),
                     'kind': msm.kind},
        'tracked_mode': rt.tracked.mode.label,
        'next_uc_m_per_s': _num(rt.next_uc),
        'single_mode_limit_m_per_s': _num(rt.single_mode_limit),
        'single_mode_limit_source': rt.single_mode_source,
        'mode_labels': list(rt.mode_labels),
        'regimes': [r.value for r in REGIMES],
        'alarm_levels': list(ALARM_LEVELS),
        'sensors': [], 'sensor_rate_hz': 0.0, 'alarm': None, 'psd': None,
        'natural_frequencies_hz': natural_frequencies_hz(p),
    }
    mon = rt.monitor
    if mon is not None and mon.names:
        from bridge_sim.sim.monitoring import PSD_EVERY

        doc['sensors'] = [{'name': st.name, 'position_m': _num(st.s_m),
                           'fraction': _num(st.s_m / p.span)} for st in mon.stations]
        doc['sensor_rate_hz'] = _num(mon.rate)
        doc['alarm'] = {'warn_mps2': _num(mon.alarm.p.accel_warn),
                        'error_mps2': _num(mon.alarm.p.accel_error)}
        doc['psd'] = {'every_frames': PSD_EVERY, 'window_s': _num(mon.config.psd_window),
                      'sensor': mon.names[mon.mid_index]}
    return doc


def natural_frequencies_hz(params, count: int = 4) -> dict:
    """{label: Hz} of the bridge's first ``count`` antisymmetric and symmetric modes."""
    from bridge_sim.physics.model.msm import analyse_modes

    return {m.mode.label: _num(m.frequency_hz) for m in analyse_modes(params, count)}


def dumps(doc: dict) -> str:
    return json.dumps(doc, allow_nan=False, separators=(',', ':'))


def parse(text: str) -> dict:
    """The description in ``text``; DescriptionError naming what is wrong."""
    if not isinstance(text, str) or len(text) > MAX_TEXT:
        raise DescriptionError('bridge/description: not a JSON text of at most 1 MiB')
    from bridge_sim.io.input import InputError, parse_json

    try:  # the input layer's JSON rules: strict, bounded depth (a 50000-deep text is one
        doc = parse_json(text, 'bridge/description')  # line), numbers checked
    except InputError as exc:
        raise DescriptionError(str(exc)) from None
    if not isinstance(doc, dict) or doc.get('schema') != SCHEMA:
        got = doc.get('schema') if isinstance(doc, dict) else type(doc).__name__
        raise DescriptionError(f'bridge/description: schema {str(got)[:60]!r}, this version '
                               f'reads {SCHEMA!r}')
    for key, kind in (('regimes', list), ('alarm_levels', list), ('mode_labels', list),
                      ('sensors', list), ('critical', dict), ('bridge', dict)):
        if not isinstance(doc.get(key), kind):
            raise DescriptionError(f'bridge/description: {key!r} missing or not a '
                                   f'{kind.__name__}')
    return doc


def regime_of(doc: dict, code: int) -> Regime:
    """The Regime of a bridge/regime code under this description."""
    names = doc['regimes']
    if not 0 <= code < len(names):
        raise DescriptionError(f'bridge/regime code {code} is not one of 0..{len(names) - 1}')
    return Regime.parse(names[code])


def params_from_description(doc: dict):
    """The bridge the description names (BridgeParams or DimensionlessParams)."""
    from bridge_sim.physics.model.dimensionless import DimensionlessParams
    from bridge_sim.physics.model.params import BridgeParams

    b = doc['bridge']
    inputs = b.get('inputs')
    if not isinstance(inputs, dict):
        raise DescriptionError("bridge/description: 'bridge.inputs' is not a mapping")
    source = f"{b.get('source', '?')} (from the recording's bridge/description)"
    try:
        if b.get('kind') == 'dimensionless':
            return DimensionlessParams.from_inputs(inputs, source=source)
        return BridgeParams.from_mapping(inputs, source=source)
    except (TypeError, ValueError) as exc:
        raise DescriptionError(f'bridge/description: its bridge is not valid ({exc})') from None
