"""BagWriter: a rosbag2-layout MCAP bag, on the ``mcap`` library's Writer.

What the library does not do and this adds: a chunk closed (and fsync'ed) at least every
``chunk_flush_s`` of wall time, so a killed recorder loses at most that; ros2msg schemas from
the installed interfaces; metadata.yaml and the ``rosbag2`` record; and one BagWriteError on
a failed write (disk full), after which the bag stays readable up to its last chunk.
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

from bridge_sim.io.paths import plain

from . import metadata as md
from .errors import BagExistsError, BagWriteError, MessageTooLargeError, TooManyTopicsError
from .limits import MAX_CHUNK_BYTES, MAX_MESSAGE_BYTES, MESSAGE_RECORD_HEADER
from .qos import default_qos, parse_qos_yaml, qos_yaml
from .schemas import schema_text, type_hash

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = md.MESSAGE_ENCODING
COMPRESSIONS = ('zstd', 'lz4', 'none')
LIBRARY = 'bridge_sim msgs_adapter.mcap (mcap-python)'


@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos: list
    qos_text: str
    type_hash: str
    count: int = 0


def _metadata_bytes(topic: md.TopicRecord, indent: int) -> int:
    """The bytes ``topic`` adds to metadata.yaml at most (its entry at ``indent``, with
    room for a message count of 20 digits)."""
    text = md.dump_yaml([{'topic_metadata': {
        'name': topic.name, 'type': topic.type_name,
        'serialization_format': MESSAGE_ENCODING, 'offered_qos_profiles': topic.qos,
        'type_description_hash': topic.type_hash}, 'message_count': 10**19}])
    return len(text.encode('utf-8')) + indent * text.count('\n')


def _name_bytes(name: str, indent: int) -> int:
    """The bytes of an entry holding only the topic's name, as ``_metadata_bytes`` counts
    them: the name is the entry's first key, emitted where it is in the whole entry and
    ending its own line(s), so an entry's bytes are these plus those of the rest."""
    text = md.dump_yaml([{'topic_metadata': {'name': name}}])
    return len(text.encode('utf-8')) + indent * text.count('\n')


#: room in metadata.yaml for what is not the topics: its fixed fields, times, counts and
#: the custom_data entries noted during the recording
METADATA_HEADROOM = 4096


def check_new_bag(path: str | os.PathLike) -> Path:
    """The checks a new bag directory passes before BagWriter creates it (also run by
    `record`, `recover` and the node's record_path before any work, so
    BRIDGE_SIM_CHECK_ONLY refuses what the real run refuses): not empty, no .mcap
    suffix, nothing there yet (not even a dangling link)."""
    from bridge_sim.io.paths import PathError, check_name

    p = Path(path)
    if not str(path).strip():
        raise BagWriteError('the bag path is empty: give a directory name')
    try:  # the rule for every name to create (length, UTF-8, no control character)
        check_name(path, 'the bag path')
    except PathError as exc:
        raise BagWriteError(str(exc)) from None
    if p.suffix == '.mcap':
        raise BagWriteError(
            f'{plain(str(p))}: BagWriter writes a bag directory (rosbag2 layout); give a '
            'directory name without .mcap, e.g. recordings/run1')
    if os.path.lexists(p):
        raise BagExistsError(
            f'{plain(str(p))} already exists: refusing to overwrite a recording; '
            'choose another path')
    return p


class BagWriter:
    """Write a rosbag2 MCAP bag directory: ``<path>/<name>_0.mcap`` + ``metadata.yaml``.

    Parameters
    ----------
    path : str or Path
        The bag directory to create. It must not exist: a writer never overwrites.
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression inside the MCAP file (rosbag2's ``storage`` compression).
    chunk_flush_s : float [s]
        A chunk is closed, written and fsync'ed at least this often (wall time) while
        messages arrive, so a killed recorder loses at most the last ``chunk_flush_s``.
    chunk_size : int [bytes]
        A chunk is also closed when it holds this many uncompressed bytes.
    log_time : {'wall', 'sim'}
        What the log times passed to ``write`` are: wall-clock receive times or simulation
        time (/clock). Stored as ``custom_data['bridge_sim.log_time']``.
    custom_data : dict of str to str, optional
        More rosbag2 ``custom_data`` entries.
    recording_format : int, optional
        The bridge recording format the bag holds (``bridge_sim.sim.recording_format``;
        the recorders pass ``RECORDING_FORMAT``), stored as
        ``custom_data['bridge_sim.recording_format']``; None stores none (a bag of other
        topics, or a copy of a bag that states none).

    Every chunk holds at most ``limits.MAX_CHUNK_BYTES`` (what the readers take): a
    message longer than ``limits.MAX_MESSAGE_BYTES`` is refused (MessageTooLargeError,
    nothing written, the bag goes on), and a message that would take the open chunk past
    the bound closes it first, so a big message lies in a chunk of its own.

    ``write`` may be called from rclpy callbacks; a lock guards the file, and a background
    thread closes chunks on time. Times are passed in (ns); the writer reads the wall clock
    only to pace its flushes. An OSError while writing (disk full, file size limit) raises
    one BagWriteError; later writes are no-ops, ``close()`` does not raise, and the file is
    readable up to its last complete chunk (``bridge-sim recover`` finalises it).
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = 'zstd',
                 chunk_flush_s: float = 1.0, chunk_size: int = 1024 * 1024,
                 log_time: str = 'wall', custom_data: dict[str, str] | None = None,
                 recording_format: int | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise BagWriteError(
                f'compression must be one of {", ".join(COMPRESSIONS)}, got {compression!r}')
        if not chunk_flush_s > 0:
            raise BagWriteError(f'chunk_flush_s must be > 0 s, got {chunk_flush_s!r}')
        if int(chunk_size) < 1024:
            raise BagWriteError(f'chunk_size must be >= 1024 bytes, got {chunk_size!r}')
        if log_time not in md.LOG_TIME_KINDS:
            raise BagWriteError(f"log_time must be 'wall' or 'sim', got {log_time!r}")
        self.path = check_new_bag(path)
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagExistsError(
                f'{self.path} already exists: refusing to overwrite a recording') from None
        except OSError as exc:
            raise BagWriteError(f'cannot create bag directory {self.path}: {exc}') from None
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.compression = compression
        self._chunk_size = int(chunk_size)
        self.chunk_flush_s = float(chunk_flush_s)
        self.log_time = log_time
        self.custom_data = {**(custom_data or {}), md.LOG_TIME_KEY: log_time}
        if recording_format is not None:
            self.custom_data[md.FORMAT_KEY] = str(int(recording_format))
        ctype = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}[compression]
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._dirty = False
        self._closed = False
        self.error: BagWriteError | None = None
        self._noted = False  # custom_data changed after the start (note())
        # metadata.yaml's bytes so far, at most: a topic that would take it past what the
        # readers take (md.MAX_METADATA_BYTES) is refused (TooManyTopicsError)
        self._meta_bytes = len(md.metadata_text(md.bag_information(
            self.mcap_path.name, [], 0, 0, self.custom_data)).encode('utf-8')) + \
            METADATA_HEADROOM
        self._refused: dict[str, int] = {}  # topics refused so: their entries' bytes
        self._kinds: dict[tuple, tuple] = {}  # (type, offered QoS text): _kind()
        self._raised = False
        self._sync_fd = -1
        # The .mcap name appears only once it holds the header and the bridge_sim record
        # (written under a temporary name, then linked): a recorder killed at once leaves
        # either no .mcap or a readable, empty one, never a zero-length file.
        part = self.path / f'.{self.mcap_path.name}.part'
        try:
            self._file = open(part, 'xb')  # noqa: SIM115 (closed in close())
            self._writer = Writer(self._file, chunk_size=int(chunk_size), compression=ctype)
            self._writer.start(profile=PROFILE, library=LIBRARY)
            # the library's open chunk (one object, reset per chunk), for its fill
            self._builder = getattr(self._writer, '_Writer__chunk_builder', None)
            self._writer.add_metadata(md.BRIDGE_RECORD, dict(self.custom_data))
            self._file.flush()
            os.fsync(self._file.fileno())
            os.link(part, self.mcap_path)
            os.unlink(part)
            # fsync through a second descriptor, outside the lock: callbacks never wait on it
            self._sync_fd = os.open(self.mcap_path, os.O_RDONLY)
        except OSError as exc:
            raise BagWriteError(f'cannot write {self.mcap_path}: {exc}') from None
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name='bag-flush', daemon=True)
        self._flusher.start()

    # -- context manager
    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def failed(self) -> bool:
        """True once an OSError stopped the bag (see ``error``)."""
        return self.error is not None

    @property
    def message_count(self) -> int:
        return self._count

    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {t: v.count for t, v in self._topics.items()}

    def note(self, key: str, value: str) -> None:
        """Set a custom_data entry after the start (e.g. how many messages a recorder did not
        record): at close it goes into metadata.yaml, the rosbag2 record and a second
        bridge_sim record in the file (a reader takes the last one's entries). Takes no
        lock (a dict item set is atomic), so a callback noting a count never waits on a
        write that the disk holds up."""
        self.custom_data[str(key)] = str(value)
        self._noted = True

    def add_topic(self, topic: str, type_name: str, qos_yaml: str | None = None, *,
                  schema: bytes | None = None) -> None:
        """Declare ``topic`` of ROS type ``type_name`` (idempotent; write() also declares).

        ``qos_yaml``: the publishers' offered QoS profiles as YAML text (see ``qos_yaml()``);
        None gives rclpy's default profile. It goes into both the channel metadata and
        metadata.yaml, identically (rosbags drops topics whose two copies differ).
        ``schema``: the ros2msg schema bytes to store (default: from the installed .msg).
        """
        with self._lock:
            self._check_open()
            if self.error is None:
                self._guard(self._add_topic_locked, topic, type_name, qos_yaml, schema)
            else:
                self._raise_once()

    def _add_topic_locked(self, topic: str, type_name: str, qos_text: str | None,
                          schema: bytes | None = None) -> _Topic:
        t = self._topics.get(topic)
        if t is not None:
            if t.type_name != type_name:
                raise BagWriteError(
                    f'topic {topic!r} is already recorded as {t.type_name}, not {type_name}')
            return t
        if not topic.startswith('/'):
            raise BagWriteError(f'topic {topic!r} must be a fully qualified name (leading /)')
        entry = self._refused.get(topic)
        if entry is None:
            qos, text, thash, rest = self._kind(type_name, qos_text)
            entry = rest + _name_bytes(topic, 4)
        if topic in self._refused or self._meta_bytes + entry > md.MAX_METADATA_BYTES:
            self._refused[topic] = entry
            raise TooManyTopicsError(
                f"{plain(topic)}: not recorded: with its {entry} bytes the bag's "
                f'metadata.yaml would pass the {md.MAX_METADATA_BYTES} bytes the readers '
                f'take ({len(self._topics)} topics recorded)')
        self._meta_bytes += entry
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            data = schema if schema is not None else schema_text(type_name).encode('utf-8')
            schema_id = self._writer.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=data)
            self._schemas[type_name] = schema_id
        meta = {'offered_qos_profiles': text}
        if thash:
            meta['topic_type_hash'] = thash
        cid = self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id, metadata=meta)
        t = _Topic(cid, type_name, qos, text, thash)
        self._topics[topic] = t
        self._dirty = True
        return t

    def _kind(self, type_name: str, qos_text: str | None) -> tuple:
        """(QoS profiles, their YAML text, type hash, metadata.yaml bytes of an entry
        without its name) of a topic of this type and offered QoS, worked out once per
        kind: a bag of thousands of topics (`record --all` on a crowded graph, `recover`
        of another writer's file) parsed and dumped YAML and read the type's .json for
        each, twice its metadata's worth of dumps (28 s for 1600 topics at load 13)."""
        key = (type_name, qos_text)
        kind = self._kinds.get(key)
        if kind is None:
            qos = parse_qos_yaml(qos_text) if qos_text is not None else [default_qos()]
            text = qos_yaml(qos) if qos else '[]'  # [] : no publisher's profile known
            thash = type_hash(type_name)
            rest = _metadata_bytes(md.TopicRecord('', type_name, qos, thash, 0), 4) - \
                _name_bytes('', 4)
            kind = self._kinds[key] = (qos, text, thash, rest)
        return kind

    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, *,
              max_bytes: int = MAX_MESSAGE_BYTES) -> None:
        """Append one CDR-serialised message.

        ``data``: CDR bytes (``rclpy.serialization.serialize_message(msg)`` or a raw
        subscription's payload). ``log_time_ns``: receive time [ns since the epoch], or sim
        time [ns] for a bag with ``log_time='sim'``. ``publish_time_ns``: send time [ns];
        defaults to ``log_time_ns``. Raises BagWriteError once if the file cannot be
        written (disk full); after that, writes do nothing. Raises MessageTooLargeError
        (nothing written, the bag goes on) for ``data`` longer than ``max_bytes``
        (MAX_MESSAGE_BYTES; `recover` passes the chunk bound, copying whatever a reader
        read that still fits in a chunk of its own) or than its chunk can hold.
        """
        if len(data) > max_bytes:
            raise MessageTooLargeError(
                f'{plain(topic)}: a message of {len(data)} bytes, more than the '
                f'{max_bytes} a recording holds: not written')
        log_time_ns = int(log_time_ns)
        pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            if self.error is not None:
                self._raise_once()
                return
            t = self._topics.get(topic)
            if t is None or t.type_name != type_name:
                t = self._add_topic_locked(topic, type_name, None)
            record = MESSAGE_RECORD_HEADER + len(data)
            if self._chunk_fill() + record > MAX_CHUNK_BYTES:
                self._guard(self._writer.flush)  # close the open chunk: this one's own
                if self.error is not None:
                    return
                if self._chunk_fill() + record > MAX_CHUNK_BYTES:  # (its records alone)
                    raise MessageTooLargeError(
                        f'{plain(topic)}: a message of {len(data)} bytes does not fit in a '
                        f'chunk of {MAX_CHUNK_BYTES} bytes beside the '
                        f'{self._chunk_fill()} bytes of schemas and channels registered '
                        'since the last one: not written')
            self._guard(self._writer.add_message, t.channel_id, log_time_ns, data, pub,
                        sequence=t.count)
            t.count += 1
            self._count += 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            self._dirty = True

    def _chunk_fill(self) -> int:
        """Bytes in the open chunk (the mcap Writer's chunk builder; without one known,
        a full chunk_size, so a big message still starts a chunk of its own)."""
        count = getattr(self._builder, 'count', None)
        return count if isinstance(count, int) else self._chunk_size

    def _guard(self, fn, *args, **kw):
        """Call ``fn``; an OSError becomes the bag's one BagWriteError (raised once)."""
        try:
            return fn(*args, **kw)
        except OSError as exc:
            self._fail(exc)
            self._raise_once()

    def _raise_once(self) -> None:
        """Raise ``error`` to the first caller after the failure; later calls return."""
        if not self._raised:
            self._raised = True
            raise self.error from None

    def _fail(self, exc: OSError) -> None:
        if self.error is None:
            why = exc.strerror or str(exc)
            self.error = BagWriteError(
                f'cannot write {self.mcap_path}: {why} (errno {exc.errno}); the bag is '
                f'readable up to its last complete chunk ({self._count} messages written): '
                f'free space, then run bridge-sim recover {self.path}')

    def flush(self) -> None:
        """Close the current chunk, write it out and fsync the file."""
        with self._lock:
            if self._closed or not self._dirty or self.error is not None:
                return
            try:
                self._writer.flush()
                self._file.flush()
            except OSError as exc:
                self._fail(exc)  # raised by the next write()
                return
            self._dirty = False
        try:
            os.fsync(self._sync_fd)
        except OSError:
            pass  # closed meanwhile, or a file system without fsync: the data is written

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.chunk_flush_s):
            self.flush()

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f'bag {self.path} is closed')

    def close(self) -> None:
        """Write the summary, the rosbag2 record and the footer, fsync, then metadata.yaml.

        Idempotent. After a failed write it only closes the file (never raises).
        """
        self._stop.set()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self.error is None:
                    if self._noted:
                        self._writer.add_metadata(md.BRIDGE_RECORD, dict(self.custom_data))
                    text = md.metadata_text(self._information())
                    self._writer.add_metadata('rosbag2', md.rosbag2_record(text))
                    self._writer.finish()
                    self._file.flush()
                    os.fsync(self._file.fileno())
            except OSError as exc:
                self._fail(exc)
            finally:
                try:
                    self._file.close()
                except OSError as exc:
                    self._fail(exc)
        if self._flusher is not threading.current_thread():
            self._flusher.join()
        if self._sync_fd >= 0:
            os.close(self._sync_fd)
            self._sync_fd = -1
        if self.error is None:
            try:
                md.write_metadata_file(self.path, text)
            except OSError as exc:
                self._fail(exc)

    def _information(self) -> dict:
        topics = [md.TopicRecord(name, t.type_name, t.qos, t.type_hash, t.count)
                  for name, t in self._topics.items()]
        return md.bag_information(self.mcap_path.name, topics, self._start_ns, self._end_ns,
                                  self.custom_data)
