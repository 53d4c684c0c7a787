"""Crafted files for every format bridge-sim reads (issue 22), generated at run time:
bridge files (YAML), wind CSVs, branch JSONs, bridge lists (YAML), sweep cache chunks
(npz). Recordings are damaged by tests/hostile/__init__.py. Every crafted file here is
invalid: a command given it must refuse it (exit 2) in one line, or, for a cache chunk,
recompute the chunk."""
from __future__ import annotations

import json

DEEP = 200  # nesting levels of the deep documents (the readers stop at 32)

BRIDGE_FIELDS = ('span: 195\nEbIb: 2.4e9\nEcAc: 4.75e9\nmb: 917.86\nmc: 177.6\nsag: 19.5\n'
                 'eta_b: 0.0044\nce_b: 55.88\neta_c: 0.00022\nce_c: 6.29\ndepth: 1.0\n'
                 'A1: -3.47\nA3: -490.25\nA5: 44744.21\nair_density: 1.25\nstrouhal: 0.06\n'
                 'width: 2.0\ng: 9.81\n')


def _bridge_with(line: str) -> bytes:
    return (BRIDGE_FIELDS.replace('span: 195\n', line + '\n')).encode()


def bridge_files() -> dict[str, bytes]:
    alias = ['a0: &a0 ["x"]'] + [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']'
                                 for i in range(1, 9)]
    return {
        'empty': b'',
        'list': b'- 1\n- 2\n',
        'scalar': b'42\n',
        'deep': b'span: ' + b'[' * DEEP + b']' * DEEP + b'\n',
        'deep_map': ''.join(f'{"  " * i}k{i}:\n' for i in range(DEEP)).encode() + b'  x: 1\n',
        'alias_bomb': ('\n'.join(alias) + '\n').encode(),
        'span_string': _bridge_with('span: "long"'),
        'span_list': _bridge_with('span: [195]'),
        'span_map': _bridge_with('span: {m: 195}'),
        'span_bool': _bridge_with('span: true'),
        'span_nan': _bridge_with('span: .nan'),
        'span_inf': _bridge_with('span: .inf'),
        'span_1e400': _bridge_with('span: 1e400'),
        'span_negative': _bridge_with('span: -195'),
        # numbers from outside (issue 31): beyond int64, past Python's 4300-digit limit,
        # subnormal as a YAML float and as a string the physics converts
        'span_400_digits': _bridge_with('span: ' + '9' * 400),
        'span_5000_digits': _bridge_with('span: ' + '9' * 5000),
        'span_subnormal': _bridge_with('span: 1.0e-320'),
        'span_subnormal_string': _bridge_with('span: "1e-320"'),
        'dimensionless_400_digits': b'dimensionless:\n  rho2: ' + b'9' * 400 + b'\n',
        'span_null': _bridge_with('span:'),
        'missing_fields': b'span: 195\n',
        'unknown_key': BRIDGE_FIELDS.encode() + b'colour: red\n',
        'duplicate_key': BRIDGE_FIELDS.encode() + b'span: 200\n',
        'non_utf8': _bridge_with('span: 195 # caf\xe9'.encode('latin-1').decode('latin-1'))
        .replace(b'caf\xc3\xa9', b'caf\xe9'),
        'nul': BRIDGE_FIELDS.encode() + b'\0',
        'huge': b'# pad\n' * 20000 + BRIDGE_FIELDS.encode(),
        'bridge_not_map': b'bridge: 5\n',
        'dimensionless_wrong': b'dimensionless: [1, 2]\nscale: {}\n',
        'python_tag': b'span: !!python/object/apply:os.system ["true"]\n',
    }


def wind_csvs() -> dict[str, bytes]:
    return {
        'empty': b'', 'header_only': b'time,speed\n', 'nan_time': b'nan,10\n1,20\n',
        'decreasing': b'0,10\n0,20\n', 'three_columns': b'0,10,1\n1,20,2\n',
        'negative_speed': b'0,-10\n1,20\n', 'huge_speed': b'0,1e308\n1,20\n',
        'inf_time': b'0,10\ninf,20\n', 'text': b'hello\nworld\n', 'nul': b'0,10\n\0\n',
        'non_utf8': b'0,10\n# caf\xe9\n1,20\n', 'long_span': b'-9e8,10\n9e8,20\n',
    }


def _branch(points) -> bytes:
    return json.dumps({'hopf': {}, 'branch': points}).encode()


GOOD_POINT = {'u': 0.7, 'U_m_per_s': 35.0, 'amplitude': 0.001, 'amplitude_m': 0.2,
              'stable': True}


def branch_files() -> dict[str, bytes]:
    return {
        'empty': b'', 'not_json': b'{"branch": [', 'list_top': b'[1, 2]',
        'branch_number': b'{"branch": 3}', 'branch_missing': b'{"hopf": {}}',
        'deep': b'{"branch": ' + b'[' * DEEP + b']' * DEEP + b'}',
        'point_not_map': _branch([1, 2]),
        'stable_no': _branch([dict(GOOD_POINT, stable='no')]),
        'stable_int': _branch([dict(GOOD_POINT, stable=1)]),
        'amplitude_nan': b'{"branch": [{"U_m_per_s": 35, "amplitude_m": NaN, "stable": true}]}',
        'amplitude_null': _branch([dict(GOOD_POINT, amplitude_m=None)]),
        'amplitude_negative': _branch([dict(GOOD_POINT, amplitude_m=-1.0)]),
        'amplitude_string': _branch([dict(GOOD_POINT, amplitude_m='0.2')]),
        'amplitude_list': _branch([dict(GOOD_POINT, amplitude_m=[0.2])]),
        'wind_1e400': b'{"branch": [{"U_m_per_s": 1e400, "amplitude_m": 0.2, "stable": true}]}',
        'wind_400_digits': b'{"branch": [{"U_m_per_s": ' + b'9' * 400 +
                           b', "amplitude_m": 0.2, "stable": true}]}',
        'amplitude_subnormal': _branch([dict(GOOD_POINT, amplitude_m=1e-320)]),
        'wind_negative': _branch([dict(GOOD_POINT, U_m_per_s=-5.0)]),
        'key_missing': _branch([{'U_m_per_s': 35.0, 'stable': True}]),
        'non_utf8': b'{"branch": [], "note": "caf\xe9"}',
        'nul': b'{"branch": []}\0',
    }


def bridge_lists() -> dict[str, bytes]:
    return {
        'empty': b'', 'not_list': b'a: 1\n', 'numbers': b'- 1\n- 2\n',
        'nested': b'- [a.yaml]\n', 'missing_file': b'- no-such-bridge.yaml\n',
        'deep': b'- ' + b'[' * DEEP + b']' * DEEP + b'\n', 'fifo_entry': b'- fifo\n',
        'bad_bridge': b'- bad.yaml\n',
    }


# format -> (crafted files, command lines that read such a file: '{f}' is the file)
def formats():
    return {
        'bridge': (bridge_files(), [
            ['analyze', '--config', '{f}'], ['validate', '--quick', '--config', '{f}'],
            ['continue', '--config', '{f}'], ['sweep', '--out', '{scratch}/s', '--config', '{f}'],
            ['spectrum', '{good_bag}', '--config', '{f}'],
            ['view', '{good_bag}', '--save', '{scratch}/v.rrd', '--config', '{f}']]),
        'wind_csv': (wind_csvs(), [['wind', 'csv', '{f}', '--dry-run']]),
        'branch': (branch_files(), [
            ['sweep', '--out', '{scratch}/s', '--branch', '{f}'],
            ['view', '{good_bag}', '--save', '{scratch}/v.rrd', '--branch', '{f}']]),
        'bridge_list': (bridge_lists(), [['sweep', '--out', '{scratch}/s', '--bridges', '{f}']]),
    }


def crafted_cases():
    """[(case id, format, crafted name, argv, content)]."""
    out = []
    for fmt, (files, lines) in formats().items():
        for name, data in files.items():
            for argv in lines:
                cid = f'{fmt}-{name}-{argv[0]}'
                out.append((cid, fmt, name, argv, data))
    return out
