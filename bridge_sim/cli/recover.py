"""Write a finalised copy of a killed or damaged recording, which every tool opens.

A recorder killed by SIGKILL (or a power cut, or a full disk) leaves a bag with no
metadata.yaml and an .mcap with no summary: bridge-sim reads it, but rosbags and 'ros2 bag'
refuse it. 'recover' copies every message the file still holds (topics, types, schemas,
QoS and times unchanged) into a new bag with summary, statistics, message indexes and
metadata.yaml. The original is only read, never modified. It reports what was recovered
and what was lost (a cut-off last chunk, skipped corrupt chunks). A copy that cannot be
finished (a full disk: exit 1; Ctrl-C or SIGTERM: exit 130) is removed, never left to look
whole. The copy holds what every reader takes: a topic that would take its metadata.yaml
past 1 MiB (about 1400 topics) is left out and named.

examples:
  bridge-sim recover recordings/run1                # -> recordings/run1-recovered/
  bridge-sim recover recordings/run1 -o recordings/run1-fixed
  bridge-sim recover recordings/run1/run1_0.mcap    # a bare .mcap file works too
"""
from __future__ import annotations

import sys

from bridge_sim.io.paths import plain


def add_arguments(parser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory or .mcap file to recover')
    parser.add_argument('-o', '--output', metavar='OUT',
                        help='bag directory to create (default: BAG-recovered next to BAG); '
                        'never overwritten')
    parser.add_argument('--compression', choices=['zstd', 'lz4', 'none'], default='zstd',
                        help='MCAP chunk compression of the copy (default: zstd)')


def main(args) -> int:
    from pathlib import Path

    from bridge_sim.io import check_name, check_output_dir, inputs_checked
    from msgs_adapter.mcap import bag_files, recover
    from msgs_adapter.mcap.recover import check_recover, default_output

    src = check_name(args.bag, 'BAG', utf8=False)
    out = default_output(src) if args.output is None else Path(args.output)
    check_output_dir(out if args.output is None else args.output, '-o/--output',
                     create=False)  # names, links; recover itself refuses an existing one
    bag_files(src)  # a missing, empty or special source fails here, before any work
    check_recover(src, args.output)  # the source opens; the output is new, not inside it
    inputs_checked('recover')
    report = recover(args.bag, args.output, compression=args.compression,
                     on_progress=lambda n: print(f'  {n} messages copied', flush=True))
    state = 'was finalised' if report.was_finalized else 'was not finalised'
    print(f'recovered {report.message_count} messages from {report.source} ({state}) '
          f'into {report.output}', flush=True)
    for topic, n in sorted(report.counts.items()):
        print(f'  {plain(topic)}: {n}', flush=True)
    if report.start_ns is not None:
        print(f'  log time {report.start_ns / 1e9:.3f} to {report.end_ns / 1e9:.3f} s '
              f'({(report.end_ns - report.start_ns) / 1e9:.3f} s)', flush=True)
    lost = [d for d in report.damage if d.lost_data]
    if report.too_long:
        from msgs_adapter.mcap.limits import MAX_CHUNK_BYTES

        parts = ', '.join(f'{plain(t)} {n}' for t, n in sorted(report.too_long.items()))
        print(f'lost: {sum(report.too_long.values())} messages too long for a chunk of '
              f'{MAX_CHUNK_BYTES} bytes were not copied ({parts})', file=sys.stderr,
              flush=True)
    if report.unlisted:
        from msgs_adapter.mcap.metadata import MAX_METADATA_BYTES

        print(f'lost: {len(report.unlisted)} topics ({sum(report.unlisted.values())} '
              f"messages) were not copied: with them the copy's metadata.yaml would pass "
              f'the {MAX_METADATA_BYTES} bytes the readers take (first: '
              f'{plain(next(iter(report.unlisted)))})', file=sys.stderr, flush=True)
    if not lost and not report.too_long and not report.unlisted:
        print('lost: nothing readable was lost' + (
            '' if report.was_finalized else
            " (messages still in the recorder's memory when it died, at most its last "
            'chunk_flush_s of about 1 s, never reached the file)'), flush=True)
    for d in lost:
        print(f'lost: {d}', file=sys.stderr, flush=True)
    if report.lost_bytes:
        print(f'lost: {report.lost_bytes} bytes after byte {report.readable_bytes} could '
              'not be read (a cut-off record)', file=sys.stderr, flush=True)
    return 0
