"""Summarise a recording, like 'ros2 bag info': topics, types, counts, rates, times, size.

FILE is a bag directory (as written by 'bridge-sim record' or 'ros2 bag record -s mcap') or
a bare .mcap file. A recording whose recorder was killed has no summary or footer: it is
read chunk by chunk and reported as NOT FINALISED, with what is readable. A file that is not
MCAP (or not a regular file) is an error (exit code 2). A killed bag can be finalised into a
copy that every tool opens with 'bridge-sim recover'. rosbag2 sqlite3 bags are read too.
Format: the bridge recording format (docs/recordings.md 'Format versions'), as the bag
states it or, in a bag that does not, inferred from its topics.

examples:
  bridge-sim info recordings/run1
  bridge-sim info recordings/run1/run1_0.mcap
  bridge-sim info --check recordings/run1      # also read and CRC-check every chunk
"""
from __future__ import annotations

import datetime as _dt

from bridge_sim.io.paths import controls_escaped, plain
from bridge_sim.sim import recording_format
from msgs_adapter.mcap.limits import MAX_MESSAGE_BYTES

#: topics listed one by one: more than a recorder writes (metadata.yaml's bound holds
#: about 1400); a hostile file's 60 000 channels printed 60 000 lines
MAX_TOPICS_LISTED = 2000


def add_arguments(parser) -> None:
    parser.add_argument('file', metavar='FILE', help='bag directory or .mcap file')
    parser.add_argument('--check', action='store_true',
                        help='read every chunk and check its CRC, even in a finalised file')


def _when(ns: int | None, log_time: str | None = None) -> str:
    if ns is None:
        return '-'
    if log_time == 'sim':
        return f'{ns / 1e9:.9f} s sim time'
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
    files = ', '.join(plain(f.name) for f in info.files)
    state = 'finalised' if info.finalized else (
        'NOT FINALISED (no summary or footer: the recorder was killed or is still running; '
        'shown is what could be read)')
    if info.lost_data:
        n = info.skipped_messages
        state += f'; DAMAGED ({n} messages known lost)' if n else '; DAMAGED'
    log_time = {'sim': 'sim time (/clock)', 'wall': 'wall clock (receive time)'}.get(
        info.log_time, 'not stated (wall clock assumed)')
    rows = [
        ('Files', files),
        ('Bag size', _size(info.size_bytes)),
        ('Storage id', info.storage + (f' (profile {info.profile})'
                                       if info.profile and info.storage == 'mcap' else '')),
        ('State', state),
        ('Compression', f'{info.compression} (per MCAP chunk, {info.chunk_count} chunks)'
         if info.storage == 'mcap' else 'none (sqlite3 storage, read through rosbags)'),
        ('Duration', f'{info.duration_ns / 1e9:.3f} s'),
        ('Log time', log_time),
        ('Start', _when(info.start_ns, info.log_time)),
        ('End', _when(info.end_ns, info.log_time)),
        ('Messages', str(info.message_count)),
        ('Format', recording_format.infer(info.recording_format,
                                          (t.topic for t in info.topics)).describe()),
    ]
    skipped = []
    if info.not_recorded:
        skipped.append(f'{info.not_recorded} messages longer than a recording holds '
                       f'({MAX_MESSAGE_BYTES} bytes)')
    if info.queue_full:
        skipped.append(f'{info.queue_full} messages that found the write queue full (the '
                       'peers sent faster than the disk took)')
    if info.topics_refused:
        skipped.append(f'{info.topics_refused} topics (with them metadata.yaml would pass '
                       'what the readers take)')
    if skipped:
        rows.append(('Not recorded', '; '.join(skipped) + ': the recorder skipped them'))
    w = max(len(k) for k, _ in rows) + 1
    lines += [f'{k + ":":<{w}} {v}' for k, v in rows]
    lines.append(f'{"Topics:":<{w}} {len(info.topics)}')
    if info.topics:
        tw = max(len(plain(t.topic, None)) for t in info.topics[:MAX_TOPICS_LISTED])
        yw = max(len(plain(t.type_name, None)) for t in info.topics[:MAX_TOPICS_LISTED])
        cw = max(len(str(t.message_count)) for t in info.topics)
        shown = info.topics[:MAX_TOPICS_LISTED]
        for t in shown:
            rate = f'{t.rate_hz:9.2f} Hz' if t.rate_hz is not None else '        - Hz'
            lines.append(f'  {plain(t.topic, None):<{tw}}  {plain(t.type_name, None):<{yw}}  '
                         f'{t.message_count:>{cw}} msgs  {rate}  cdr')
        rest = info.topics[MAX_TOPICS_LISTED:]
        if rest:
            lines.append(f'  ... and {len(rest)} more topics '
                         f'({sum(t.message_count for t in rest)} msgs), not listed')
    if info.problems:
        lines.append('Problems:')
        lines += [f'  {controls_escaped(p)}' for p in info.problems]
    if not info.finalized or info.lost_data:
        lines.append('Note: the messages above are readable (bridge-sim replay/view read them); '
                     'for tools that need the MCAP summary (rosbags, ros2 bag), write a '
                     f'finalised copy with: bridge-sim recover {plain(info.path)}')
    return '\n'.join(lines)


def main(args) -> int:
    from msgs_adapter.mcap import EmptyBagError, summarize

    try:
        info = summarize(args.file, scan=args.check)
    except EmptyBagError as exc:  # not an error: a bag that holds nothing, and says why
        print(f'State:       EMPTY ({controls_escaped(str(exc))})')
        return 0
    print(format_info(info))
    return 0
