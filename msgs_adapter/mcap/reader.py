"""Read a recording's messages: finalised, killed or damaged MCAP files, and sqlite3 bags.

MCAP files are read with the ``mcap`` library's StreamReader (records in file order, no
summary needed), chunk by chunk; a chunk that fails to decompress or its CRC is skipped and
reported in ``reader.damage`` with its offset, time range and (from the message indexes that
follow it) how many messages it held. A file cut off mid-record (a killed recorder) is read
up to its last complete record. rosbag2 sqlite3 bags are read through rosbags' reader.
"""
from __future__ import annotations

import os
import stat
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from bridge_sim.io.paths import plain

from . import metadata as md
from .errors import EmptyBagError, McapFileError, UndecodableMessageError
from .limits import MAX_CHUNK_BYTES, MAX_RECORD_BYTES
from .schemas import message_class

MAGIC = b'\x89MCAP0\r\n'
CHUNK_OPCODE = 0x06
#: damaged parts of a file listed one by one; the rest are folded into one entry that
#: counts them and their messages. A file of 100 000 corrupt chunks (or 300 000
#: messages on channels it never defines, each a part) made info, replay, view and
#: recover print 100 000 to 600 000 lines and view hold 500 MB of entries.
MAX_DAMAGE_LISTED = 20


class ChunkTooLargeError(McapFileError):
    """A chunk that declares or expands to more than MAX_CHUNK_BYTES: the file is refused."""


def _chunk_records(chunk, path, start: int, limit: int = MAX_CHUNK_BYTES):
    """The records of ``chunk``, decompressed into at most ``limit`` bytes: its declared
    uncompressed size is checked first, then the decompressor is read for at most
    limit + 1 bytes (a frame's own content size is never trusted for allocation)."""
    import dataclasses

    from mcap.stream_reader import breakup_chunk

    where = f'{path}: the chunk at byte {start}'
    if chunk.uncompressed_size > limit:
        raise ChunkTooLargeError(f'{where} declares {chunk.uncompressed_size} bytes '
                                 f'uncompressed, more than the {limit} bytes a chunk may '
                                 'hold: not a recording this reader takes')
    comp = chunk.compression or ''
    if comp in ('zstd', 'lz4'):
        if comp == 'zstd':
            import io

            import zstandard

            with zstandard.ZstdDecompressor().stream_reader(
                    io.BytesIO(chunk.data), read_across_frames=True) as r:
                data = r.read(limit + 1)
        else:
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data,
                                                               max_length=limit + 1)
        if len(data) > limit:
            raise ChunkTooLargeError(f'{where} declares {chunk.uncompressed_size} bytes '
                                     f'uncompressed but expands to more than the {limit} '
                                     'bytes a chunk may hold: not a recording this reader '
                                     'takes')
        if len(data) != chunk.uncompressed_size:
            raise ValueError(f'declares {chunk.uncompressed_size} bytes uncompressed, '
                             f'expands to {len(data)}')
        chunk = dataclasses.replace(chunk, compression='', data=data)
    return breakup_chunk(chunk, validate_crc=True)


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One recorded message: CDR ``data`` plus its topic, type and times [ns]."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def decode(self):
        """The rclpy message (``rclpy.serialization.deserialize_message``); the type must be
        an installed interface (UnsafeTypeError otherwise: nothing is imported). CDR that
        does not decode as that type (empty, short or garbled bytes) raises McapFileError
        naming the topic and log time: a reader that iterates can skip and count it."""
        from rclpy.serialization import deserialize_message

        cls = message_class(self.type_name)
        try:
            return deserialize_message(self.data, cls)
        except Exception as exc:  # noqa: BLE001 - rclpy raises RMWError, or others for odd CDR
            raise UndecodableMessageError(
                f'{plain(self.topic)} at log time {self.log_time_ns / 1e9:.9f} s: '
                f'{len(self.data)} bytes of CDR do not decode as {plain(self.type_name)} '
                f'({type(exc).__name__}: {_first_line(exc)}); the recorded message is '
                'corrupt: skip it') from None


def _first_line(exc: BaseException, limit: int = 120) -> str:
    lines = str(exc).strip().splitlines()
    text = lines[0] if lines else ''
    return text if len(text) <= limit else text[: limit - 3] + '...'


@dataclass
class Damage:
    """A part of a file that could not be read.

    ``kind``: 'corrupt chunk', 'corrupt record', 'truncated' (cut off mid-record) or
    'not finalised' (no summary/footer; nothing lost that was written). ``offset``: byte
    offset in ``file``; ``start_ns``/``end_ns``: the log-time range of a skipped chunk;
    ``messages``: how many messages were lost there, when the file says (None: unknown).
    """

    file: Path
    kind: str
    offset: int
    detail: str = ''
    start_ns: int | None = None
    end_ns: int | None = None
    messages: int | None = None
    parts: int = 1  # damaged parts this entry stands for (> 1: the rest, folded)

    @property
    def lost_data(self) -> bool:
        return self.kind != 'not finalised'

    def __str__(self) -> str:
        if self.parts > 1:
            lost = f', {self.messages} messages skipped' if self.messages else ''
            return (f'{plain(self.file.name)}: {self.parts} more damaged parts from byte '
                    f'{self.offset} on{lost} (not listed one by one)')
        where = f'{plain(self.file.name)}: {self.kind}' + (
            f' at byte {self.offset}' if self.offset >= 0 else '')  # -1: in no one place
        if self.start_ns is not None and self.end_ns is not None:
            where += f', log time {self.start_ns / 1e9:.3f}-{self.end_ns / 1e9:.3f} s'
        if self.messages is not None:
            where += f', {self.messages} messages skipped'
        return where + (f': {self.detail}' if self.detail else '')


@dataclass
class FileState:
    """What one pass over a file found."""

    path: Path
    size: int
    storage: str = 'mcap'
    profile: str = ''
    finalized: bool = False
    compression: set[str] = field(default_factory=set)
    chunks: int = 0
    messages: int = 0
    valid_end: int = 0  # byte offset after the last record that could be read
    channel_meta: dict[str, tuple[str, str]] = field(default_factory=dict)  # topic: type, QoS
    schemas: dict[str, tuple[str, bytes]] = field(default_factory=dict)  # type: encoding, data
    custom: dict[str, str] = field(default_factory=dict)  # the bridge_sim metadata record
    damage: list[Damage] = field(default_factory=list)

    listed: int = 0  # damage entries listed one by one (MAX_DAMAGE_LISTED at most)
    folded: Damage | None = None  # the one entry standing for the rest
    cut: bool = False  # a 'truncated' part was met (the file ends inside a record)

    def add_damage(self, d: Damage) -> Damage:
        """Note ``d``: listed while fewer than MAX_DAMAGE_LISTED are, else folded into one
        last entry that counts the parts and their messages. Returns the entry that now
        stands for ``d`` (the message indexes after a skipped chunk add to its count)."""
        if d.kind == 'not finalised':
            self.damage.append(d)
            return d
        self.cut = self.cut or d.kind == 'truncated'
        if self.listed < MAX_DAMAGE_LISTED:
            self.listed += 1
            self.damage.append(d)
            return d
        if self.folded is None:
            self.folded = d
            self.damage.append(d)
            return d
        self.folded.parts += 1
        if d.messages:
            self.folded.messages = (self.folded.messages or 0) + d.messages
        return self.folded


def _regular(p: Path) -> None:
    try:
        mode = p.stat().st_mode
    except OSError as exc:
        raise McapFileError(f'{p}: cannot read: {exc.strerror or exc}') from None
    if not stat.S_ISREG(mode):
        raise McapFileError(f'{p}: not a regular file (a FIFO, device or socket?): give a '
                            'bag directory or an .mcap file')


def bag_storage(path: str | os.PathLike) -> str:
    """'mcap' or 'sqlite3': the storage of a bag directory or file."""
    from bridge_sim.io import PathError, check_name

    try:  # the one input path's name rules (length, NUL): an overlong name is one line
        p = check_name(path, 'recording', utf8=False)
    except PathError as exc:
        raise McapFileError(str(exc)) from None
    if p.is_dir():
        info = md.read_metadata_file(p)
        if info is not None and info.get('storage_identifier') == 'sqlite3':
            return 'sqlite3'
        if not any(p.glob('*.mcap')) and any(p.glob('*.db3')):
            return 'sqlite3'
    elif p.suffix == '.db3':
        return 'sqlite3'
    return 'mcap'


def _once(files: list[Path]) -> list[Path]:
    """``files`` in order, each file once: a metadata.yaml that lists one file twice, or
    by a second name (a link), had its messages read, counted and replayed twice."""
    seen: set[tuple[int, int]] = set()
    out = []
    for f in files:
        try:
            st = f.stat()
        except OSError:
            continue
        if (st.st_dev, st.st_ino) not in seen:
            seen.add((st.st_dev, st.st_ino))
            out.append(f)
    return out


def bag_files(path: str | os.PathLike) -> list[Path]:
    """The storage files of a recording: a bare .mcap file, or those of a bag directory.

    Raises McapFileError for a missing path, an empty directory or a non-regular file
    (a FIFO would block a reader forever).
    """
    p = Path(path)
    if p.is_dir():
        ext = '.db3' if bag_storage(p) == 'sqlite3' else '.mcap'
        files: list[Path] = []
        info = md.read_metadata_file(p)
        if info is not None:
            try:
                files = [p / Path(r).name for r in info['relative_file_paths']]
                files = [f for f in files if f.exists()]
            except (KeyError, TypeError):
                files = []
        files = _once(files)  # a file listed twice (or by two names) is read once
        if not files:
            files = sorted(p.glob('*' + ext))
        if not files and any(p.glob('.*.mcap.part')):
            raise EmptyBagError(f'{p}: empty bag: the recorder was killed before it wrote '
                                'anything; there is nothing to read')
        if not files:
            raise McapFileError(f'{p}: no .mcap file in this directory: not an MCAP bag')
        for f in files:
            _regular(f)
        return files
    if not p.exists() and not p.is_symlink():
        raise McapFileError(f'{p}: no such file or directory')
    _regular(p)
    return [p]


def check_start(path: Path) -> int:
    """Size of ``path`` after checking its magic and header; McapFileError if unreadable."""
    _regular(path)
    try:
        size = path.stat().st_size
        with open(path, 'rb') as f:
            head = f.read(8 + 9)
    except OSError as exc:
        raise McapFileError(f'{path}: cannot read: {exc.strerror or exc}') from None
    if len(head) < 8:
        what = 'is empty' if not head else f'has only {len(head)} bytes'
        raise McapFileError(f'{path}: {what}: not an MCAP file (truncated?)')
    if head[:8] != MAGIC:
        raise McapFileError(f'{path}: not an MCAP file (bad magic bytes at the start)')
    if len(head) < 17 or head[8] != 0x01 or 17 + int.from_bytes(head[9:17], 'little') > size:
        raise McapFileError(f'{path}: truncated or corrupt MCAP header ({size} bytes)')
    return size


def has_footer(path: Path, size: int) -> bool:
    """True if the file ends in a footer record and the closing magic."""
    if size < 8 + 29 + 8:
        return False
    with open(path, 'rb') as f:
        f.seek(size - 37)
        tail = f.read(37)
    return tail[-8:] == MAGIC and tail[0] == 0x02 and tail[1:9] == (20).to_bytes(8, 'little')


def _records(f, start: int, size: int):
    """StreamReader records from byte ``start`` on (chunks not broken up), each with its
    start offset; ends (or raises) as the library does on a short or corrupt record."""
    from mcap.stream_reader import StreamReader

    f.seek(start)
    reader = StreamReader(f, skip_magic=True, emit_chunks=True,
                          record_size_limit=max(0, min(size - start, MAX_RECORD_BYTES)))
    pos = start
    for rec in reader.records:
        yield pos, rec
        pos = f.tell()


def _header_length(f, pos: int) -> tuple[int, int] | None:
    f.seek(pos)
    head = f.read(9)
    if len(head) < 9:
        return None
    return head[0], int.from_bytes(head[1:9], 'little')


def scan_mcap(state: FileState, want: set[str] | None) -> Iterator[RecordedMessage]:
    """Read ``state.path`` record by record; yield its messages; note damage in ``state``.

    After a record that does not parse the walk goes on at the next record where the
    damaged one's length allows (``_Scan.failed``); what each record means is
    ``_Scan.record``'s."""
    scan = _Scan(state, want)
    size = state.size
    with open(state.path, 'rb') as f:
        pos = 8
        while pos < size:
            try:
                for start, rec in _records(f, pos, size):
                    pos = f.tell()
                    state.valid_end = pos
                    msgs = scan.record(f, start, pos, rec)
                    if msgs is None:  # the footer: the end
                        pos = size
                        break
                    yield from msgs
                    f.seek(pos)
                break  # the footer, or the library's reader ended
            except (GeneratorExit, ChunkTooLargeError):
                raise
            except Exception as exc:  # noqa: BLE001 (a record that does not parse)
                pos = scan.failed(f, pos, exc)
                if pos is None:
                    break
    scan.finish()


class _Scan:
    """One pass over an MCAP file: what its records mean (into ``state``), the messages
    wanted, and the damage where a record or a chunk does not read."""

    def __init__(self, state: FileState, want: set[str] | None) -> None:
        from mcap import records

        self.R = records
        self.state = state
        self.want = want
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}  # id -> (topic, type)
        self.in_summary = False
        self.lost: Damage | None = None  # the last skipped chunk, counted by its indexes
        self.unknown: dict[int, Damage] = {}  # messages on a channel id never defined
        self.unread: dict[int, str] = {}  # channel id -> why its messages are not read

    def record(self, f, start: int, pos: int, rec) -> list[RecordedMessage] | None:
        """The messages of one top-level record, in log-time order ([] for none), or None
        for the footer (the end: whether the file was finalised is noted)."""
        R, state = self.R, self.state
        if isinstance(rec, R.MessageIndex):
            if self.lost is not None:
                self.lost.messages = (self.lost.messages or 0) + len(rec.records)
            return []
        self.lost = None
        if isinstance(rec, R.Footer):
            f.seek(pos)
            state.finalized = f.read(8) == MAGIC and pos + 8 == state.size
            if not state.finalized:
                state.add_damage(Damage(state.path, 'corrupt record', start,
                                        'no closing magic after the footer'))
            state.valid_end = state.size
            return None
        if self.in_summary:
            return []  # the summary repeats schemas/channels and indexes
        if isinstance(rec, R.Header):
            state.profile = rec.profile
        elif isinstance(rec, R.Metadata):
            if rec.name == md.BRIDGE_RECORD:
                state.custom.update(rec.metadata)
        elif isinstance(rec, R.DataEnd):
            self.in_summary = True
        elif isinstance(rec, R.Chunk):
            return self.chunk(start, rec)
        else:
            return self.take([rec])
        return []

    def chunk(self, start: int, rec) -> list[RecordedMessage]:
        """A chunk's messages; a chunk that does not read is damage, and the message
        indexes after it count what it held."""
        state = self.state
        state.compression.add(rec.compression or 'none')
        try:
            msgs = self.take(_chunk_records(rec, state.path, start))
        except ChunkTooLargeError:
            raise
        except Exception as exc:  # noqa: BLE001 (bad data: a corrupt chunk)
            self.lost = state.add_damage(Damage(
                state.path, 'corrupt chunk', start, str(exc) or type(exc).__name__,
                rec.message_start_time, rec.message_end_time))
            return []
        state.chunks += 1
        # one writer: in time order already; a stable sort costs little
        msgs.sort(key=lambda m: m.log_time_ns)
        return msgs

    def take(self, records) -> list[RecordedMessage]:
        """Schemas and channels noted; the wanted messages of ``records``."""
        R, state = self.R, self.state
        out = []
        for r in records:
            if isinstance(r, R.Schema):
                self.schemas[r.id] = r.name
                state.schemas.setdefault(r.name, (r.encoding, bytes(r.data)))
            elif isinstance(r, R.Channel):
                self.channel(r)
            elif isinstance(r, R.Message):
                ch = self.channels.get(r.channel_id)
                why = self.unread.get(r.channel_id) if ch is None else None
                if ch is None:  # one entry per channel id, counting its messages
                    d = self.unknown.get(r.channel_id)
                    if d is None:
                        self.unknown[r.channel_id] = state.add_damage(Damage(
                            state.path, 'corrupt record', -1,
                            why or f'messages on unknown channel {r.channel_id}',
                            messages=1))
                    else:
                        d.messages = (d.messages or 0) + 1
                    continue
                state.messages += 1
                if self.want is None or ch[0] in self.want:
                    out.append(RecordedMessage(ch[0], ch[1], r.log_time, r.publish_time,
                                               bytes(r.data)))
        return out

    def channel(self, r) -> None:
        """A Channel record. Its messages are read only when the channel is one this
        reader can decode, and defined once: a channel whose message encoding is not CDR
        ('json', 'cbor', 'protobuf': a Foxglove or another tool's channel) was decoded as
        CDR; a channel id defined again as another topic or type had its later messages
        taken as the new topic's (one sensor's data under another's name). Either way
        the channel's messages are skipped and counted, with the reason."""
        typ = self.schemas.get(r.schema_id, '')
        enc = r.message_encoding or ''
        new = (r.topic, typ)
        old = self.channels.get(r.id)
        if r.id in self.unread:
            return
        if old is not None and old != new:
            del self.channels[r.id]
            self.unread[r.id] = (f'messages on channel {r.id}, defined as {plain(old[0])} '
                                 f'({plain(old[1])}) and again as {plain(r.topic)} '
                                 f'({plain(typ)}): skipped after the second definition')
            return
        if enc.lower() != 'cdr':
            self.unread[r.id] = (f'messages of {plain(r.topic)}: message encoding '
                                 f'{plain(enc)!r}, not CDR: skipped')
            self.state.channel_meta.setdefault(r.topic, (typ, ''))
            return
        self.channels[r.id] = new
        self.state.channel_meta.setdefault(
            r.topic, (typ, r.metadata.get('offered_qos_profiles', '')))

    def failed(self, f, pos: int, exc: Exception) -> int | None:
        """The damage of a record at ``pos`` that did not read: truncated (the file ends
        inside it) or corrupt (its length fits: skipped). Returns where to go on, or
        None to stop."""
        from mcap.exceptions import EndOfFile

        state, size = self.state, self.state.size
        hl = _header_length(f, pos)
        if isinstance(exc, EndOfFile):
            if pos >= size:
                return None  # ended cleanly between two records (no footer)
            what = (f'a record (opcode 0x{hl[0]:02x}) claims {hl[1]} bytes, only '
                    f'{size - pos - 9} remain' if hl else
                    f'{size - pos} stray bytes (a partial record header)')
            state.add_damage(Damage(state.path, 'truncated', pos, what))
            return None
        reason = str(exc) or type(exc).__name__
        if hl is None or pos + 9 + hl[1] > size:
            state.add_damage(Damage(state.path, 'truncated', pos, reason))
            return None
        if hl[1] > MAX_RECORD_BYTES:
            reason = (f'declares {hl[1]} bytes, more than the {MAX_RECORD_BYTES} a record '
                      'may hold: skipped unread')
        damage = state.add_damage(Damage(state.path, 'corrupt record', pos,
                                         f'opcode 0x{hl[0]:02x}: {reason}'))
        # a chunk skipped: the message indexes after it count what it held
        self.lost = damage if hl[0] == CHUNK_OPCODE else None
        return pos + 9 + hl[1]  # skip it and go on with the next record

    def finish(self) -> None:
        """A file without a footer that lost nothing is 'not finalised'."""
        state = self.state
        if not state.finalized and not state.cut:
            empty = ', empty: killed before any message' if state.messages == 0 else ''
            state.add_damage(Damage(
                state.path, 'not finalised', state.valid_end,
                f'no summary or footer (the recorder was killed or is still running{empty})'))


def _rosbags_qos(q) -> dict:
    """rosbags' Qos (enums, QosTime) -> rosbag2's QoS mapping."""
    def val(v):
        if hasattr(v, 'sec') and hasattr(v, 'nsec'):
            return {'sec': int(v.sec), 'nsec': int(v.nsec)}
        if hasattr(v, 'name'):
            return str(v.name).lower()
        return v

    if isinstance(q, dict):
        return q
    return {k: val(getattr(q, k)) for k in (
        'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions') if hasattr(q, k)}


def scan_sqlite(state: FileState, bag_dir: Path, want: set[str] | None
                ) -> Iterator[RecordedMessage]:
    """Messages of a rosbag2 sqlite3 bag, through rosbags' reader (log time = timestamp)."""
    from rosbags.rosbag2 import Reader

    try:
        reader = Reader(bag_dir)
        reader.open()
    except Exception as exc:  # noqa: BLE001 (rosbags' own errors: an unreadable bag)
        raise McapFileError(f'{bag_dir}: cannot read the sqlite3 bag: {exc}') from None
    try:
        state.finalized = True
        state.profile = 'rosbag2 sqlite3'
        for c in reader.connections:
            qos = getattr(c.ext, 'offered_qos_profiles', '')
            if not isinstance(qos, str):
                qos = md.dump_yaml([_rosbags_qos(q) for q in qos]).strip() if qos else ''
            state.channel_meta.setdefault(c.topic, (c.msgtype, qos))
        conns = [c for c in reader.connections if want is None or c.topic in want]
        if want is not None and not conns:
            return
        for c, t, raw in reader.messages(connections=conns):
            state.messages += 1
            yield RecordedMessage(c.topic, c.msgtype, t, t, bytes(raw))
    finally:
        reader.close()


class MessageReader:
    """Iterator over a recording's messages, in file (log-time) order; see read_messages.

    Attributes, complete once iteration has finished:
    ``finalized`` (known at once): every file has its footer (the writer was closed);
    ``damage``: list of Damage (skipped chunks, cut-off ends), structured;
    ``problems``: the same as text; ``truncated``: True if any data was lost;
    ``skipped_messages``: messages known to be lost in skipped chunks;
    ``log_time``: 'sim', 'wall' or None (the bag does not say); ``recording_format``:
    the format number it stores, or None.
    """

    def __init__(self, path: str | os.PathLike, topics: Iterable[str] | None = None) -> None:
        self.path = Path(path)
        self.storage = bag_storage(self.path)
        if self.storage == 'sqlite3' and not self.path.is_dir():
            raise McapFileError(f'{self.path}: a sqlite3 bag is read as a directory with its '
                                'metadata.yaml: give the bag directory')
        self.files = bag_files(self.path)
        self.topics = None if topics is None else {_qualify(t) for t in topics}
        if self.storage == 'sqlite3':
            for f in self.files:
                with open(f, 'rb') as fh:
                    if fh.read(16) != b'SQLite format 3\x00':
                        raise McapFileError(f'{f}: not a sqlite3 file')
            self._sizes = [f.stat().st_size for f in self.files]
            self.finalized = True
        else:
            self._sizes = [check_start(f) for f in self.files]
            self.finalized = all(has_footer(f, s) for f, s in zip(self.files, self._sizes))
        self.states: list[FileState] = []
        self.damage: list[Damage] = []
        meta = md.read_metadata_file(self.path) if self.path.is_dir() else None
        self.custom_data = dict((meta or {}).get('custom_data') or {})
        self._it = self._generate()

    @property
    def problems(self) -> list[str]:
        return [str(d) for d in self.damage]

    @property
    def truncated(self) -> bool:
        return any(d.lost_data for d in self.damage)

    @property
    def skipped_messages(self) -> int:
        return sum(d.messages or 0 for d in self.damage if d.lost_data)

    @property
    def custom(self) -> dict[str, str]:
        """The bag's custom data: metadata.yaml's, then what the files' bridge_sim
        records add (complete once iteration has finished)."""
        custom = dict(self.custom_data)
        for s in self.states:
            for k, v in s.custom.items():
                custom.setdefault(k, v)
        return custom

    @property
    def log_time(self) -> str | None:
        return md.log_time_kind(self.custom)

    @property
    def recording_format(self) -> str | None:
        """The recording format number the bag stores (text), None if it stores none."""
        v = self.custom.get(md.FORMAT_KEY)
        return None if v is None else str(v)

    def __iter__(self) -> MessageReader:
        return self

    def __next__(self) -> RecordedMessage:
        return next(self._it)

    def close(self) -> None:
        self._it.close()

    def _generate(self) -> Iterator[RecordedMessage]:
        if self.storage == 'sqlite3':
            state = FileState(self.path, sum(self._sizes), storage='sqlite3')
            self.states.append(state)
            yield from scan_sqlite(state, self.path, self.topics)
            return
        for f, size in zip(self.files, self._sizes):
            state = FileState(f, size)
            self.states.append(state)
            yield from scan_mcap(state, self.topics)
            self.damage.extend(state.damage)
        self.finalized = all(s.finalized for s in self.states)

    def read_all(self) -> int:
        """Read to the end (discarding messages): fills damage and states. Returns count."""
        return sum(1 for _ in self)


def _qualify(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def read_messages(path: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> MessageReader:
    """Iterate over the messages of a bag directory (MCAP or sqlite3) or a bare .mcap file.

    Parameters
    ----------
    path : bag directory (rosbag2 layout, mcap or sqlite3 storage) or .mcap file
    topics : topic names to keep (a missing leading '/' is added); None keeps all.

    Yields ``RecordedMessage(topic, type_name, log_time_ns, publish_time_ns, data)``, in the
    file's order (log-time order for bags written by BagWriter). Unfinalised files (a killed
    recorder) are read up to their last complete record, damaged chunks are skipped: the
    reader's ``damage`` lists both. Raises McapFileError, naming the file and the fault,
    when the file cannot be read at all (missing, not a regular file, not MCAP, bad header).
    """
    return MessageReader(path, topics)
