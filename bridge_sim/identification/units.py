"""Which columns are not accelerations, by the unit or the quantity their name carries.

A logger's export mixes sensors: 'SG1 [ue]', 'cable_force_kN', 'Tilt (deg)', 'T_deck [degC]'
beside 'acc_mid [m/s^2]'. Read as accelerations they would give spurious modes and shapes
in mixed units, so they are left out, with a note naming them. Recognised conventions:
'name [unit]', 'name (unit)', 'name {unit}', 'name in unit', 'name_unit', 'name.unit',
'name-unit', 'name unit' (the unit is the last word or words); and a quantity word in the
name ('strain', 'force', 'tilt', 'temperature', ...). A name that carries an acceleration
unit (g, mg, m/s^2, gal, ...) is always kept, and so is one with no unit or quantity word.
A one-letter unit (m, N, V, K, C) counts only in brackets: as a suffix it is as often a
direction or a label ('acc_N', 'deck_m').
"""
from __future__ import annotations

import re

_ACCEL = {'g', 'mg', 'ug', 'ng', 'm/s^2', 'm/s2', 'm/s/s', 'ms^-2', 'ms-2', 'm*s^-2',
          'm.s^-2', 'm.s-2', 'ms2', 'mps2', 'mpss', 'ms^2', 'm/sec^2', 'm/sec2', 'gal',
          'mgal', 'cm/s^2', 'cm/s2', 'mm/s^2', 'mm/s2', 'in/s^2', 'in/s2', 'ft/s^2',
          'ft/s2', 'gn', 'gs', 'gee', 'm/s**2'}
_KINDS = {
    'strain': {'ue', 'uε', 'με', 'microstrain', 'microstrains', 'ustrain', 'strain', 'um/m',
               'mm/m', 'mstrain', 'nstrain', 'ppm', 'e-6'},
    'force': {'n', 'kn', 'mn', 'lbf', 'klbf', 'kip', 'kips', 'kgf', 'tf', 'dan', 'knewton',
              'newton', 'newtons'},
    'moment': {'nm', 'knm', 'kn*m', 'kn.m', 'kn-m', 'n*m', 'n.m', 'n-m', 'mnm', 'ftlb',
               'lbft', 'lbf*ft'},
    'angle': {'deg', 'degree', 'degrees', 'rad', 'mrad', 'urad', 'arcsec', 'arcmin',
              'grad', 'gon', 'mdeg'},
    'displacement': {'m', 'mm', 'cm', 'um', 'km', 'in', 'inch', 'inches', 'ft',
                     'mil', 'mils', 'micron', 'microns'},
    'velocity': {'m/s', 'mm/s', 'cm/s', 'km/h', 'kmh', 'kph', 'mph', 'knots', 'kt', 'kts',
                 'ms-1', 'ms^-1', 'm*s^-1', 'm.s-1', 'mps', 'm/sec', 'in/s', 'ft/s', 'ips'},
    'stress or pressure': {'pa', 'kpa', 'mpa', 'gpa', 'hpa', 'psi', 'ksi', 'bar', 'mbar',
                           'atm', 'torr', 'n/mm2', 'n/mm^2', 'n/m2', 'n/m^2'},
    'temperature': {'c', 'degc', 'degf', 'f', 'k', 'celsius', 'fahrenheit', 'kelvin',
                    'deg_c', 'deg_f'},
    'electrical': {'v', 'mv', 'uv', 'kv', 'a', 'ma', 'ua', 'ohm', 'kohm', 'w', 'kw'},
    'other': {'%', 'pct', 'percent', 'rh', '%rh', 'hz', 'khz', 'rpm', 'db', 'lux', 'ppb',
              'l/s', 'm3/s', 'kg', 't', 'lb', 's', 'ms', 'sec', 'h', 'min'},
}
_UNIT = {u: kind for kind, units in _KINDS.items() for u in units}
_WORDS = {
    'strain': 'strain', 'microstrain': 'strain', 'strains': 'strain',
    'force': 'force', 'forces': 'force', 'tension': 'force', 'load': 'force',
    'loadcell': 'force', 'moment': 'moment', 'torque': 'moment',
    'tilt': 'angle', 'incl': 'angle', 'inclination': 'angle', 'inclinometer': 'angle',
    'rotation': 'angle', 'angle': 'angle', 'pitch': 'angle', 'roll': 'angle',
    'disp': 'displacement', 'displacement': 'displacement', 'deflection': 'displacement',
    'elongation': 'displacement', 'lvdt': 'displacement', 'gnss': 'displacement',
    'gps': 'displacement', 'crack': 'displacement',
    'temp': 'temperature', 'temperature': 'temperature', 'thermocouple': 'temperature',
    'stress': 'stress or pressure', 'pressure': 'stress or pressure',
    'humidity': 'other', 'voltage': 'electrical', 'current': 'electrical',
    'velocity': 'velocity', 'speed': 'velocity', 'wind': 'velocity', 'anemometer':
    'velocity',
}
_ACCEL_WORDS = {'acc', 'accel', 'acceleration', 'accelerometer', 'accelerations', 'ax',
                'ay', 'az', 'imu'}
_BRACKET = re.compile(r'^(.*?)\s*[\[\(\{<]\s*([^\]\)\}>]*?)\s*[\]\)\}>]\s*$')
_IN = re.compile(r'^(.*\S)\s+in\s+(\S+)$', re.IGNORECASE)


def _norm(unit: str) -> str:
    u = unit.strip().lower().replace('µ', 'u').replace('μ', 'u').replace('°', 'deg')
    u = u.replace('²', '^2').replace('³', '^3').replace('⁻¹', '^-1').replace('⁻²', '^-2')
    u = u.replace('_per_', '/').replace(' per ', '/').replace(' ', '')
    return u.replace('deg_', 'deg').replace('microε', 'ue').replace('uε', 'ue')


def _words(text: str) -> list[str]:
    text = re.sub(r'([a-z])([A-Z])', r'\1 \2', text)  # camelCase -> words
    return [w for w in re.split(r'[^A-Za-z%]+', text.lower()) if w]


def kind_of(name: str) -> tuple[str, str] | None:
    """(quantity, what in the name says so) for a name that is not an acceleration's,
    or None (an acceleration, or nothing says otherwise)."""
    name = str(name).strip()
    m = _BRACKET.match(name) or _IN.match(name)
    if m:
        unit = _norm(m.group(2))
        if unit in _ACCEL:
            return None
        if unit in _UNIT:
            return _UNIT[unit], f'unit {m.group(2).strip()!r}'
        stem = m.group(1)
    else:
        stem = name
        parts = [p for p in re.split(r'[_\s.\-]+', name) if p]
        for k in (4, 3, 2, 1):  # the last words as a unit ('m_per_s2', 'kN', 'ue')
            if len(parts) <= k:
                continue
            raw = '_'.join(parts[-k:])
            forms = {_norm(raw), _norm(''.join(parts[-k:])), _norm('/'.join(parts[-k:]))}
            if forms & _ACCEL:
                return None
            unit = next((u for u in sorted(forms) if len(u) >= 2 and u in _UNIT), None)
            if unit is not None:
                return _UNIT[unit], f'unit {raw!r}'
    words = _words(stem)
    if any(w in _ACCEL_WORDS for w in words):
        return None
    for w in words:
        if w in _WORDS:
            return _WORDS[w], f'the word {w!r}'
    return None


def non_accelerations(names) -> dict:
    """{name: (quantity, why)} of the names that are not accelerations' (``kind_of``)."""
    return {n: k for n in names if (k := kind_of(n)) is not None}


def left_out_note(found: dict, what: str = 'column') -> str:
    """One note naming the left-out names, their quantity and why."""
    items = '; '.join(f'{n!r}: {k} ({why})' for n, (k, why) in found.items())
    return (f'{what}(s) left out, their names say they are not accelerations: {items} '
            '(rename a column to keep it)')


#: m/s^2 per unit of the acceleration units a name may carry (``acceleration_scale``)
_G = 9.80665
_ACCEL_SCALE = {'g': _G, 'gn': _G, 'gs': _G, 'gee': _G, 'mg': 1e-3 * _G, 'ug': 1e-6 * _G,
                'ng': 1e-9 * _G, 'gal': 1e-2, 'cm/s^2': 1e-2, 'cm/s2': 1e-2,
                'mgal': 1e-5, 'mm/s^2': 1e-3, 'mm/s2': 1e-3, 'in/s^2': 0.0254,
                'in/s2': 0.0254, 'ft/s^2': 0.3048, 'ft/s2': 0.3048}


#: an SI prefix on m/s^2 or on g ('um/s^2', 'mm s-2', 'milli-g', 'micro g'): the forms a
#: logger writes beyond the table above; read as 1.0 before, so a column in um/s^2 was
#: taken as m/s^2 (its shape 1e6 too large beside the others)
_PREFIX = {'': 1.0, 'k': 1e3, 'c': 1e-2, 'm': 1e-3, 'milli': 1e-3, 'u': 1e-6,
           'micro': 1e-6, 'n': 1e-9, 'nano': 1e-9}
_PREFIXED = re.compile(r'^(k|c|m|u|n|milli|micro|nano)?-?(?:'
                       r'(?P<si>m(?:/s\^?2|/s/s|/s\*\*2|/sec\^?2|[*.]?s\^?-2))'
                       r'|(?P<g>g|gn|gee))$')


def _prefixed_scale(unit: str) -> float | None:
    """m/s^2 per ``unit`` (normalised) of an SI prefix on m/s^2 or g, or None."""
    m = _PREFIXED.match(unit)
    if m is None:
        return None
    return _PREFIX[m.group(1) or ''] * (1.0 if m.group('si') else _G)


def acceleration_scale(name: str) -> float:
    """m/s^2 per unit of the acceleration unit the name carries ('mid [mg]', 'acc_g',
    'deck in gal': ``kind_of``'s conventions); 1.0 for m/s^2 or no unit. Shapes of
    channels in mixed units are compared once each is scaled by it."""
    name = str(name).strip()
    m = _BRACKET.match(name) or _IN.match(name)
    if m:
        unit = _norm(m.group(2))
        if unit in _ACCEL_SCALE:
            return _ACCEL_SCALE[unit]
        k = _prefixed_scale(unit)
        return 1.0 if k is None else k
    parts = [p for p in re.split(r'[_\s.\-]+', name) if p]
    for k in (3, 2, 1):
        if len(parts) <= k:
            continue
        for form in (_norm('_'.join(parts[-k:])), _norm(''.join(parts[-k:])),
                     _norm('/'.join(parts[-k:]))):
            if form in _ACCEL:
                return _ACCEL_SCALE.get(form, 1.0)
    return 1.0
