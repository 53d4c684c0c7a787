"""Hostile inputs for tests/test_hostile.py, generated (never stored as large files).

Everything is seeded: the same ``SEED`` gives the same cases, so a failing case id names a
reproducible input. Files are made at run time in a temporary directory by ``make_files``
and ``make_damaged_bags``; a case refers to them as ``{name}`` placeholders.
"""
from __future__ import annotations

import os
import random
import shutil
from pathlib import Path

SEED = 12

# numbers as a user (or a script gone wrong) types them
NUMBERS = [
    'nan', 'NaN', '-nan', 'inf', '-inf', 'Infinity', '1e308', '-1e308', '1.8e308', '1e400',
    '-0.0', '0', '-0', '5e-324', '4.9e-324', '2.2250738585072014e-308', '1e-300', '-1e-300',
    '-1', '-5e-324', '', ' ', 'x', '0x10', '1_000', '3,5', '1e', '.', '+', '\u0663',
    '9' * 5000, '18446744073709551616', '-18446744073709551617', 'true', 'None',
    '\udcff\udcfe', 'é', '1e9', '1e-9', '100000000000', '-', '3.0',
]
# values invalid for every numeric option of every command (for commands whose valid runs
# are long: the case must fail fast)
INVALID_NUMBERS = ['nan', 'inf', '-inf', '1e400', '', 'x', '9' * 5000, '-1', '1e308',
                   '\udcff', '0x10', '-1e308']
NAMES = [
    'bad ns', '', '//', '/a/', '1abc', '/a/1b', 'a-b', '~', '/\u00fc', '/' + 'a' * 300,
    '{sub}', '/a b', '\udcff', '/a\nb', '/a\tb', '/ok_ns', 'relative_ok', '/',
]
# file placeholders: every one of them is a bad input file for every command
BAD_FILES = ['missing', 'empty', 'dir', 'fifo', 'binary', 'nonutf8', 'nonutf8_name',
             'dangling', 'loop', 'devnull', 'devzero', 'bigline', 'csv3', 'alias_bomb',
             'dir_with_file', 'text']


def make_files(d: Path) -> dict[str, str]:
    """Create the hostile files in ``d``; returns placeholder -> path."""
    d.mkdir(parents=True, exist_ok=True)
    f = {}

    def put(name, data: bytes, fname=None):
        p = d / (fname or name)
        p.write_bytes(data)
        f[name] = str(p)

    f['missing'] = str(d / 'does-not-exist')
    put('empty', b'')
    (d / 'dir').mkdir(exist_ok=True)
    f['dir'] = str(d / 'dir')
    (d / 'dir_with_file').mkdir(exist_ok=True)
    (d / 'dir_with_file' / 'notes.txt').write_text('not a bag\n')
    f['dir_with_file'] = str(d / 'dir_with_file')
    if not (d / 'fifo').exists():
        os.mkfifo(d / 'fifo')
    f['fifo'] = str(d / 'fifo')
    put('binary', bytes(random.Random(SEED).randrange(256) for _ in range(4096)))
    put('nonutf8', '0,10\n# caf\xe9 \xff\n1,20\n'.encode('latin-1'))
    name = os.fsdecode(b'wind-\xff\xfe.csv')  # a file name that is not UTF-8
    put('nonutf8_name', b'0,10\n1,20\n', fname=name)
    for link, target in (('dangling', d / 'nowhere'), ('loop', d / 'loop')):
        if not os.path.lexists(d / link):
            os.symlink(target, d / link)
        f[link] = str(d / link)
    f['devnull'] = '/dev/null'
    f['devzero'] = '/dev/zero'
    put('bigline', b'1' * (2 * 2**20))  # one 2 MiB line, no newline
    put('csv3', b'time,speed,dir\n0,10,3\n1,20,4\n')
    # a YAML alias bomb: 9 levels of 9 aliases, 389 bytes -> 387 million nodes if expanded
    lines = ['a0: &a0 ["lol"]'] + [
        f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 10)]
    put('alias_bomb', ('\n'.join(lines) + '\nspan: *a9\n').encode())
    put('text', b'hello\nworld\n')
    put('csv_good', b'time,speed\n0,20\n1,30\n2,25\n')
    put('csv_time_huge', b'time,speed\n0,20\n1e308,30\n')
    return f


# --- damaged recordings ---------------------------------------------------------------------
DAMAGE_KINDS = ['truncate', 'flip', 'zero', 'garble', 'no_metadata', 'metadata_binary',
                'metadata_bomb', 'metadata_types', 'metadata_empty', 'mcap_empty',
                'mcap_magic_only', 'mcap_text', 'bare_truncated', 'bare_flip', 'metadata_fifo']


def write_good_bag(path: Path, n: int = 120, compression: str = 'zstd') -> Path:
    """A real bag (msgs_adapter.mcap.BagWriter) with four topics and several chunks."""
    import numpy as np
    from rclpy.serialization import serialize_message

    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter

    t0 = 1_700_000_000_000_000_000
    with BagWriter(path, compression=compression, chunk_size=4096) as bag:
        for k in range(n):
            t = t0 + k * 20_000_000
            z = np.sin(np.linspace(0, np.pi, 129)) * 0.01 * k
            bag.write('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
                      serialize_message(rm.displacement_msg(z)), log_time_ns=t)
            bag.write('/deck/modal_amplitude', 'std_msgs/msg/Float64',
                      serialize_message(rm.float64(0.01 * k)), log_time_ns=t)
            bag.write('/clock', 'rosgraph_msgs/msg/Clock',
                      serialize_message(rm.clock_msg(t - t0)), log_time_ns=t)
            if k % 10 == 0:
                bag.write('/wind/speed', 'std_msgs/msg/Float64',
                          serialize_message(rm.float64(30.0 + k / 10)), log_time_ns=t)
    return path


def write_garbage_cdr_bag(path: Path) -> Path:
    """A finalised bag whose messages on every topic include CDR that does not decode
    (short, empty and random payloads between good ones): the container is sound, the
    contents are not."""
    from rclpy.serialization import serialize_message

    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter

    rng = random.Random(SEED)
    t0 = 1_700_000_000_000_000_000
    types = {'/deck/displacement': 'std_msgs/msg/Float64MultiArray',
             '/deck/modal_amplitude': 'std_msgs/msg/Float64', '/clock': 'rosgraph_msgs/msg/Clock',
             '/wind/speed': 'std_msgs/msg/Float64'}
    with BagWriter(path, compression='none') as bag:
        for k in range(40):
            t = t0 + k * 20_000_000
            for topic, type_name in types.items():
                if k % 4 == 1:
                    data = [b'', b'\x00\x01', bytes(rng.randrange(256) for _ in range(9)),
                            b'\x00\x01\x00\x00' + b'\xff' * 12][k // 4 % 4]
                elif type_name.endswith('MultiArray'):
                    data = serialize_message(rm.displacement_msg(__import__('numpy').zeros(129)))
                elif type_name.endswith('Clock'):
                    data = serialize_message(rm.clock_msg(t - t0))
                else:
                    data = serialize_message(rm.float64(30.0))
                bag.write(topic, type_name, data, log_time_ns=t)
    return path


def _damage(bag: Path, kind: str, rng: random.Random) -> Path:
    """Damage the bag directory ``bag`` in place; returns the path to give a command."""
    mcap = next(bag.glob('*.mcap'))
    meta = bag / 'metadata.yaml'
    data = bytearray(mcap.read_bytes())
    n = len(data)
    if kind in ('truncate', 'bare_truncated'):
        del data[rng.randrange(1, n):]
    elif kind in ('flip', 'bare_flip'):
        for _ in range(rng.choice([1, 3, 30])):
            data[rng.randrange(n)] ^= 1 << rng.randrange(8)
    elif kind == 'zero':
        a = rng.randrange(n)
        end = min(n, a + rng.randrange(1, 4096))
        data[a:end] = bytes(end - a)
    elif kind == 'garble':
        a = rng.randrange(n)
        k = rng.randrange(1, 512)
        data[a:a + k] = bytes(rng.randrange(256) for _ in range(len(data[a:a + k])))
    elif kind == 'no_metadata':
        meta.unlink()
    elif kind == 'metadata_binary':
        meta.write_bytes(bytes(rng.randrange(256) for _ in range(512)))
    elif kind == 'metadata_bomb':
        lines = ['a0: &a0 ["lol"]'] + [
            f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 10)]
        meta.write_text('\n'.join(lines) + '\nrosbag2_bagfile_information: *a9\n')
    elif kind == 'metadata_types':
        meta.write_text('rosbag2_bagfile_information:\n  version: [1]\n  files: 5\n'
                        '  storage_identifier: 7\n  relative_file_paths: {a: 1}\n')
    elif kind == 'metadata_empty':
        meta.write_text('')
    elif kind == 'metadata_fifo':
        meta.unlink()
        os.mkfifo(meta)
    elif kind == 'mcap_empty':
        data = bytearray()
    elif kind == 'mcap_magic_only':
        data = bytearray(b'\x89MCAP0\r\n')
    elif kind == 'mcap_text':
        data = bytearray(b'this is not an mcap file\n' * 40)
    mcap.write_bytes(bytes(data))
    return mcap if kind.startswith('bare_') else bag


def make_damaged_bags(d: Path, count: int) -> dict[str, str]:
    """``count`` damaged copies of two good bags (zstd and uncompressed): name -> path.
    The first len(DAMAGE_KINDS) cover every kind once; the rest are random kinds."""
    rng = random.Random(SEED)
    good = {c: write_good_bag(d / f'good_{c}', compression=c) for c in ('zstd', 'none')}
    out = {}
    kinds = DAMAGE_KINDS + [rng.choice(DAMAGE_KINDS[:4] + ['bare_truncated', 'bare_flip'])
                            for _ in range(max(0, count - len(DAMAGE_KINDS)))]
    for i, kind in enumerate(kinds[:count]):
        comp = 'none' if i % 2 else 'zstd'
        copy = d / f'bag{i:02d}_{kind}_{comp}'
        shutil.copytree(good[comp], copy)  # metadata.yaml names good_<comp>_0.mcap
        out[f'bag{i:02d}'] = str(_damage(copy, kind, rng))
    out['garbage_cdr'] = str(write_garbage_cdr_bag(d / 'garbage_cdr'))
    out['good_zstd'] = str(good['zstd'])
    out['good_none'] = str(good['none'])
    return out


def damaged_bag_names(count: int) -> list[tuple[str, str]]:
    """(placeholder, kind) for ``make_damaged_bags(d, count)``: known at collection time."""
    rng = random.Random(SEED)
    kinds = DAMAGE_KINDS + [rng.choice(DAMAGE_KINDS[:4] + ['bare_truncated', 'bare_flip'])
                            for _ in range(max(0, count - len(DAMAGE_KINDS)))]
    return [(f'bag{i:02d}', k) for i, k in enumerate(kinds[:count])]
