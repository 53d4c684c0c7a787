"""Summarise a recording, like 'ros2 bag info': topics, types, counts, rates, times, size.

FILE is a bag directory (as written by 'bridge-sim record' or 'ros2 bag record -s mcap') or
a bare .mcap file. A recording whose recorder was killed has no summary or footer: it is
read chunk by chunk and reported as NOT FINALISED, with what is readable. A file that is not
MCAP, or is cut off before any complete chunk, is an error (exit code 2).

examples:
  bridge-sim info recordings/run1
  bridge-sim info recordings/run1/run1_0.mcap
  bridge-sim info --check recordings/run1      # also read and CRC-check every chunk
"""
from __future__ import annotations

import datetime as _dt


def add_arguments(parser) -> None:
    parser.add_argument('file', metavar='FILE', help='bag directory or .mcap file')
    parser.add_argument('--check', action='store_true',
                        help='read every chunk and check its CRC, even in a finalised file')


def _when(ns: int | None) -> str:
    if ns is None:
        return '-'
    t = _dt.datetime.fromtimestamp(ns / 1e9).astimezone()
    return (f'{t:%b %d %Y %H:%M:%S}.{(ns // 1000) % 1_000_000:06d} {t:%Z} '
            f'({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})')


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.0f} {unit}' if unit == 'B' else f'{n:.1f} {unit}'
        n /= 1024
    return f'{n} B'


def format_info(info) -> str:
    """The text 'bridge-sim info' prints for a BagInfo."""
    lines = []
    files = ', '.join(str(f.name) for f in info.files)
    state = 'finalised' if info.finalized else (
        'NOT FINALISED (no summary or footer: the recorder was killed or is still running; '
        'shown is what could be read)')
    rows = [
        ('Files', files),
        ('Bag size', _size(info.size_bytes)),
        ('Storage id', 'mcap' + (f' (profile {info.profile})' if info.profile else '')),
        ('State', state),
        ('Compression', f'{info.compression} (per MCAP chunk, {info.chunk_count} chunks)'),
        ('Duration', f'{info.duration_ns / 1e9:.3f} s'),
        ('Start', _when(info.start_ns)),
        ('End', _when(info.end_ns)),
        ('Messages', str(info.message_count)),
    ]
    w = max(len(k) for k, _ in rows) + 1
    lines += [f'{k + ":":<{w}} {v}' for k, v in rows]
    lines.append(f'{"Topics:":<{w}} {len(info.topics)}')
    if info.topics:
        tw = max(len(t.topic) for t in info.topics)
        yw = max(len(t.type_name) for t in info.topics)
        cw = max(len(str(t.message_count)) for t in info.topics)
        for t in info.topics:
            rate = f'{t.rate_hz:9.2f} Hz' if t.rate_hz is not None else '        - Hz'
            lines.append(f'  {t.topic:<{tw}}  {t.type_name:<{yw}}  '
                         f'{t.message_count:>{cw}} msgs  {rate}  cdr')
    if info.problems:
        lines.append('Problems:')
        lines += [f'  {p}' for p in info.problems]
    if not info.finalized:
        lines.append('Note: the messages above are readable (bridge-sim replay/view read them); '
                     'tools that need the MCAP summary (rosbags, ros2 bag) do not open this '
                     'file.')
    return '\n'.join(lines)


def main(args) -> int:
    from msgs_adapter.mcap.io import summarize

    info = summarize(args.file, scan=args.check)
    print(format_info(info))
    return 0
