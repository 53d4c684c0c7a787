"""Summary of a recording, for ``bridge-sim info``: topics, counts, rates, times, damage."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from . import metadata as md
from .errors import McapFileError
from .limits import MAX_CHUNK_BYTES, MAX_RECORD_BYTES
from .reader import Damage, MessageReader


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    type_name: str
    message_count: int
    first_ns: int | None
    last_ns: int | None
    qos_yaml: str = ''

    @property
    def rate_hz(self) -> float | None:
        """Mean rate [Hz] between this topic's first and last message; None if < 2."""
        if self.message_count < 2 or not self.last_ns or self.last_ns <= self.first_ns:
            return None
        return (self.message_count - 1) * 1e9 / (self.last_ns - self.first_ns)


@dataclass(frozen=True)
class BagInfo:
    """What ``bridge-sim info`` shows. Times in ns (since the epoch for wall-clock log
    times, sim time for ``log_time == 'sim'``), size in bytes."""

    path: Path
    files: tuple[Path, ...]
    size_bytes: int
    finalized: bool
    problems: tuple[str, ...]
    compression: str
    chunk_count: int
    message_count: int
    start_ns: int | None
    end_ns: int | None
    topics: tuple[TopicInfo, ...]
    profile: str = ''
    scanned: bool = False  # every chunk was read and its CRC checked
    damage: tuple[Damage, ...] = ()
    log_time: str | None = None  # 'sim', 'wall' or None (the bag does not say)
    recording_format: str | None = None  # the format number it stores (text), or None
    storage: str = 'mcap'
    not_recorded: int = 0  # messages the recorder did not record: too long (custom_data)
    queue_full: int = 0  # messages the recorder did not record: its write queue was full
    topics_refused: int = 0  # topics not recorded: metadata.yaml would pass its bound

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    @property
    def skipped_messages(self) -> int:
        """Messages known to be lost in skipped chunks."""
        return sum(d.messages or 0 for d in self.damage if d.lost_data)

    @property
    def lost_data(self) -> bool:
        return any(d.lost_data for d in self.damage)


def summarize(path: str | os.PathLike, *, scan: bool = False) -> BagInfo:
    """Topics, types, counts, rates, start/end, size and state of a recording.

    A finalised MCAP file is summarised from its summary section and message indexes (the
    mcap library's seeking reader: fast, no decompression) unless ``scan``; an unfinalised
    or damaged one, a sqlite3 bag, or any with ``scan=True``, is read in full (CRCs
    checked), as far as it goes. Raises McapFileError when the file cannot be read at all.
    """
    reader = MessageReader(path)
    if reader.finalized and not scan and reader.storage == 'mcap':
        try:
            return _summarize_indexed(reader)
        except Exception:  # noqa: BLE001 (a damaged summary: read the chunks instead)
            reader = MessageReader(path)
    return _summarize_scan(reader)


def _summarize_scan(reader: MessageReader) -> BagInfo:
    per: dict[str, list] = {}  # topic -> [type, count, first, last]
    for m in reader:
        e = per.get(m.topic)
        if e is None:
            per[m.topic] = [m.type_name, 1, m.log_time_ns, m.log_time_ns]
        else:
            e[1] += 1
            if m.log_time_ns < e[2]:
                e[2] = m.log_time_ns
            if m.log_time_ns > e[3]:
                e[3] = m.log_time_ns
    channels: dict[str, tuple[str, str]] = {}
    for s in reader.states:
        for topic, meta in s.channel_meta.items():
            channels.setdefault(topic, meta)
    for topic, typ in channels.items():
        per.setdefault(topic, [typ[0], 0, None, None])
    comp = set().union(*(s.compression for s in reader.states)) - {'none'}
    return _bag_info(reader, per, channels, comp, sum(s.chunks for s in reader.states),
                     reader.states[0].profile if reader.states else '', True,
                     reader.custom)


def _bag_info(reader, per, channels, comp, chunks, profile, scanned, custom) -> BagInfo:
    topics = tuple(
        TopicInfo(t, e[0], e[1], e[2], e[3], channels.get(t, ('', ''))[1])
        for t, e in sorted(per.items()))
    firsts = [t.first_ns for t in topics if t.first_ns is not None]
    lasts = [t.last_ns for t in topics if t.last_ns is not None]
    return BagInfo(
        path=reader.path, files=tuple(reader.files),
        size_bytes=sum(f.stat().st_size for f in reader.files),
        finalized=reader.finalized, problems=tuple(reader.problems),
        compression=', '.join(sorted(comp)) or 'none', chunk_count=chunks,
        message_count=sum(t.message_count for t in topics),
        start_ns=min(firsts) if firsts else None, end_ns=max(lasts) if lasts else None,
        topics=topics, profile=profile, scanned=scanned, damage=tuple(reader.damage),
        log_time=md.log_time_kind(custom), storage=reader.storage,
        not_recorded=md.not_recorded(custom),
        queue_full=md.not_recorded(custom, md.QUEUE_FULL_KEY),
        topics_refused=md.not_recorded(custom, md.TOPICS_REFUSED_KEY),
        recording_format=None if custom.get(md.FORMAT_KEY) is None
        else str(custom[md.FORMAT_KEY]))


def _summarize_indexed(reader: MessageReader) -> BagInfo:
    """BagInfo from the summary sections; first/last times from the message indexes."""
    from mcap.reader import make_reader

    per: dict[str, list] = {}
    channels: dict[str, tuple[str, str]] = {}
    comp: set[str] = set()
    custom = dict(reader.custom_data)
    chunks = 0
    profile = ''
    for path in reader.files:
        with open(path, 'rb') as f:
            mr = make_reader(f)
            profile = profile or mr.get_header().profile
            summary = mr.get_summary()
            if summary is None or summary.statistics is None:
                raise McapFileError(f'{path}: no summary statistics')
            for rec in mr.iter_metadata():
                if rec.name == md.BRIDGE_RECORD:
                    for k, v in rec.metadata.items():
                        custom.setdefault(k, v)
            counts = summary.statistics.channel_message_counts
            if any(ci.uncompressed_size > MAX_CHUNK_BYTES or ci.chunk_length > MAX_RECORD_BYTES
                   for ci in summary.chunk_indexes):  # the readers skip or refuse it:
                raise McapFileError(f'{path}: a chunk past the bounds')  # say so (scan)
            if any((ch.message_encoding or '').lower() != 'cdr'
                   for ch in summary.channels.values()):  # the readers skip those: say so
                raise McapFileError(f'{path}: a channel whose messages are not CDR')
            _check_counts(f, summary, path)
            chunks += len(summary.chunk_indexes)
            comp.update(ci.compression or 'none' for ci in summary.chunk_indexes)
            order = sorted(summary.chunk_indexes, key=lambda ci: ci.message_start_time)
            by_channel: dict[int, list] = {}  # one pass: channels x chunks took hours
            for ci in order:
                for cid in ci.message_index_offsets:
                    by_channel.setdefault(cid, []).append(ci)
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                type_name = schema.name if schema is not None else ''
                channels.setdefault(
                    ch.topic, (type_name, ch.metadata.get('offered_qos_profiles', '')))
                n = counts.get(cid, 0)
                with_ch = by_channel.get(cid, [])
                first = last = None
                if n and with_ch:
                    first = min(_index_times(f, with_ch[0].message_index_offsets[cid]))
                    last = max(_index_times(f, with_ch[-1].message_index_offsets[cid]))
                e = per.setdefault(ch.topic, [type_name, 0, first, last])
                if e[1]:
                    e[2] = min(x for x in (e[2], first) if x is not None)
                    e[3] = max(x for x in (e[3], last) if x is not None)
                e[1] += n
    return _bag_info(reader, per, channels, comp - {'none'}, chunks, profile, False, custom)


def _check_counts(f, summary, path) -> None:
    """McapFileError (info then reads the chunks) unless the summary's message counts are
    those of the file's message indexes: a summary can say anything (10^12 messages of a
    file that holds 5061 were shown as they stood). One 15-byte read per chunk and
    channel: a MessageIndex record's header and the byte length of its (time, offset)
    pairs, 16 bytes each."""
    import struct

    stats = summary.statistics
    from_index: dict[int, int] = {}
    for ci in summary.chunk_indexes:
        for cid, offset in ci.message_index_offsets.items():
            f.seek(offset)
            head = f.read(15)
            if len(head) < 15 or head[0] != 0x07:
                raise McapFileError(f'{path}: no message index at byte {offset}')
            (n,) = struct.unpack_from('<I', head, 11)
            from_index[cid] = from_index.get(cid, 0) + n // 16
    counts = {c: n for c, n in stats.channel_message_counts.items() if n}
    if counts != {c: n for c, n in from_index.items() if n} or \
            stats.message_count != sum(counts.values()):
        raise McapFileError(f'{path}: the summary counts messages its indexes do not hold')


def _index_times(f, offset: int) -> list[int]:
    """Log times of the MessageIndex record at ``offset`` (read with the library)."""
    from mcap.records import MessageIndex
    from mcap.stream_reader import StreamReader

    f.seek(offset)
    rec = next(iter(StreamReader(f, skip_magic=True).records))
    if not isinstance(rec, MessageIndex):
        raise McapFileError(f'no message index at byte {offset}')
    return [t for t, _ in rec.records]
