"""Recordings in rosbag2's MCAP layout: write, read back (also killed recordings), summarise.

A bag is a directory ``<dir>/<dir-name>_0.mcap`` plus ``metadata.yaml``, as ``ros2 bag record
-s mcap`` writes it (profile ``ros2``, schemas ``ros2msg``, messages ``cdr``), so rosbags,
the mcap tools, Foxglove and Rerun open it. Messages go in and come out as CDR bytes:

    with BagWriter('recordings/run1') as bag:
        bag.write('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
                  serialize_message(msg), log_time_ns=t_ns)
    for m in read_messages('recordings/run1', topics=['/deck/displacement']):
        z = m.decode().data

A recorder that is killed (SIGKILL, power cut) leaves a file with no summary or footer; the
writer closes a chunk at least every ``chunk_flush_s`` seconds, and the reader reads such a
file chunk by chunk up to the last complete one and says that it was not finalised.

Pure library: no printing, no rclpy at import time (it is imported by ``decode()`` only).
"""
from __future__ import annotations

import importlib
import io
import os
import re
import struct
import sys
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from bridge_sim.errors import BridgeSimError

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
METADATA_VERSION = 9  # rosbag2 Jazzy; rosbags 0.11 reads versions <= 9
COMPRESSIONS = ('zstd', 'lz4', 'none')

# MCAP opcodes (https://mcap.dev/spec)
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_DATA_END = 0x0F
_FOOTER_RECORD = struct.pack('<BQ', _FOOTER, 20)  # opcode + length of the 20-byte footer
_FOOTER_SIZE = 9 + 20

_INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # rmw's "infinite" duration, INT64_MAX ns
#: rclpy's default publisher QoS as rosbag2 (metadata version 9) writes it
DEFAULT_QOS = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'deadline': dict(_INFINITE), 'lifespan': dict(_INFINITE), 'liveliness': 'automatic',
    'liveliness_lease_duration': dict(_INFINITE), 'avoid_ros_namespace_conventions': False,
}


class McapFileError(BridgeSimError):
    """A recording cannot be read: names the file and says what is wrong with it."""


class BagExistsError(BridgeSimError):
    """A recording would overwrite an existing file or directory."""


class BagWriteError(BridgeSimError):
    """A write that cannot be done (closed writer, type clash, bad argument)."""


class SchemaNotFoundError(BridgeSimError):
    """No installed .msg file for a message type."""


# --------------------------------------------------------------------------------------------
# Schemas: rosbag2's ros2msg text, from the installed .msg files
# --------------------------------------------------------------------------------------------

# As rosbag2_cpp's LocalMessageDefinitionSource: the type token at the start of each line.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'})
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')


def _split_type(type_name: str) -> tuple[str, str, str]:
    """'std_msgs/msg/Float64' or 'std_msgs/Float64' -> ('std_msgs', 'msg', 'Float64')."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise SchemaNotFoundError(
            f'message type {type_name!r} is not of the form pkg/msg/Type or pkg/Type')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(':') if p]
    dirs.append(Path(sys.prefix) / 'share')
    return dirs


def _interface_file(type_name: str, suffix: str) -> Path | None:
    pkg, ns, name = _split_type(type_name)
    for share in _share_dirs():
        p = share / pkg / ns / f'{name}{suffix}'
        if p.is_file():
            return p
    return None


@cache
def _msg_text(type_name: str) -> str:
    p = _interface_file(type_name, '.msg')
    if p is None:
        pkg, ns, name = _split_type(type_name)
        where = ', '.join(str(d) for d in _share_dirs())
        raise SchemaNotFoundError(
            f'no {pkg}/{ns}/{name}.msg for message type {type_name!r} under {where}: '
            'install the message package or set AMENT_PREFIX_PATH')
    return p.read_text(encoding='utf-8')


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)  # rosbag2 keeps them in a std::set


@cache
def schema_text(type_name: str) -> str:
    """rosbag2's ``ros2msg`` schema text for ``type_name`` ('std_msgs/msg/Float64MultiArray').

    The root .msg file as installed, then each dependency once, depth first in sorted order,
    each after ``'\\n' + '=' * 80 + '\\nMSG: pkg/Type\\n'``: rosbag2_cpp's
    LocalMessageDefinitionSource byte for byte. Raises SchemaNotFoundError when a .msg file
    is not installed.
    """
    seen: set[str] = set()

    def text_with_deps(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaNotFoundError(f'message type {type_name!r}: definitions nest too deep')
        text = _msg_text(name)
        out = [text]
        for dep in _msg_dependencies(text, _split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append('\n' + '=' * 80 + '\nMSG: ' + dep + '\n')
                out.append(text_with_deps(dep, depth - 1))
        return ''.join(out)

    return text_with_deps(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from the installed .json, or '' if not found."""
    import json

    try:
        p = _interface_file(type_name, '.json')
    except SchemaNotFoundError:
        return ''
    if p is None:
        return ''
    pkg, ns, name = _split_type(type_name)
    full = f'{pkg}/{ns}/{name}'
    try:
        for h in json.loads(p.read_text(encoding='utf-8')).get('type_hashes', []):
            if h.get('type_name') == full:
                return str(h.get('hash_string', ''))
    except (OSError, ValueError):
        pass
    return ''


# --------------------------------------------------------------------------------------------
# QoS profiles as rosbag2 writes them
# --------------------------------------------------------------------------------------------

def _duration(d) -> dict:
    ns = getattr(d, 'nanoseconds', d)
    ns = int(ns)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy(p) -> str:
    name = getattr(p, 'name', p)
    return str(name).lower()


def qos_yaml(profiles: Iterable | None = None) -> str:
    """``offered_qos_profiles`` YAML text (metadata version 9) for rclpy QoSProfiles.

    ``profiles``: rclpy ``QoSProfile`` objects (for example the ``qos_profile`` of each
    ``node.get_publishers_info_by_topic(topic)`` entry) or dicts in rosbag2's layout. None or
    empty gives rclpy's default publisher profile (reliable, keep_last 10, volatile).
    """
    import yaml

    dcts = []
    for p in profiles or ():
        if isinstance(p, dict):
            dcts.append(dict(p))
            continue
        dcts.append({
            'history': _policy(p.history), 'depth': int(p.depth),
            'reliability': _policy(p.reliability), 'durability': _policy(p.durability),
            'deadline': _duration(p.deadline), 'lifespan': _duration(p.lifespan),
            'liveliness': _policy(p.liveliness),
            'liveliness_lease_duration': _duration(p.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(p.avoid_ros_namespace_conventions),
        })
    if not dcts:
        dcts = [dict(DEFAULT_QOS)]
    return yaml.safe_dump(dcts, sort_keys=False, default_flow_style=False).strip()


def keep_last_qos(depth: int, *, best_effort: bool, transient_local: bool):
    """rclpy QoSProfile, keep-last ``depth``: reliable/best effort, volatile/transient."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local
        else DurabilityPolicy.VOLATILE)


def _parse_qos_yaml(text: str) -> list:
    import yaml

    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError as exc:
        raise BagWriteError(f'qos_yaml is not valid YAML: {exc}') from None
    if data is None:
        data = []
    if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
        raise BagWriteError('qos_yaml must be a YAML list of QoS profile mappings')
    return data


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos: list
    qos_text: str
    type_hash: str
    count: int = 0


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

    ``write`` may be called from rclpy callbacks; a lock guards the file, and a background
    thread closes chunks on time. Times are passed in (ns since the epoch); the writer
    reads the wall clock only to pace its flushes.
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = 'zstd',
                 chunk_flush_s: float = 1.0, chunk_size: int = 1024 * 1024) -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise BagWriteError(
                f'compression must be one of {", ".join(COMPRESSIONS)}, got {compression!r}')
        if not chunk_flush_s > 0:
            raise BagWriteError(f'chunk_flush_s must be > 0 s, got {chunk_flush_s!r}')
        if int(chunk_size) < 1024:
            raise BagWriteError(f'chunk_size must be >= 1024 bytes, got {chunk_size!r}')
        self.path = Path(path)
        if self.path.suffix == '.mcap':
            raise BagWriteError(
                f'{self.path}: BagWriter writes a bag directory (rosbag2 layout); give a '
                'directory name without .mcap, e.g. recordings/run1')
        if self.path.exists() or self.path.is_symlink():
            raise BagExistsError(
                f'{self.path} already exists: refusing to overwrite a recording; '
                'choose another path')
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagExistsError(
                f'{self.path} already exists: refusing to overwrite a recording') from None
        except OSError as exc:
            raise BagWriteError(f'cannot create bag directory {self.path}: {exc}') from None
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.compression = compression
        self.chunk_flush_s = float(chunk_flush_s)
        ctype = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}[compression]
        self._file = open(self.mcap_path, 'xb')  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, chunk_size=int(chunk_size), compression=ctype)
        self._writer.start(profile=PROFILE, library='bridge_sim mcap_io (mcap-python)')
        self._writer.add_metadata('rosbag2', {'ROS_DISTRO': 'jazzy'})
        self._file.flush()
        # fsync through a second descriptor, outside the lock, so callbacks never wait on it
        self._sync_fd = os.open(self.mcap_path, os.O_RDONLY)
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._dirty = False
        self._closed = False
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
    def message_count(self) -> int:
        return self._count

    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {t: v.count for t, v in self._topics.items()}

    def add_topic(self, topic: str, type_name: str, qos_yaml: str | None = None) -> None:
        """Declare ``topic`` of ROS type ``type_name`` (idempotent; write() also declares).

        ``qos_yaml``: the publishers' offered QoS profiles as YAML text (see ``qos_yaml()``);
        None gives rclpy's default profile. It goes into both the channel metadata and
        metadata.yaml, identically (rosbags drops topics whose two copies differ).
        """
        with self._lock:
            self._check_open()
            self._add_topic_locked(topic, type_name, qos_yaml)

    def _add_topic_locked(self, topic: str, type_name: str, qos_text: str | None) -> _Topic:
        t = self._topics.get(topic)
        if t is not None:
            if t.type_name != type_name:
                raise BagWriteError(
                    f'topic {topic!r} is already recorded as {t.type_name}, not {type_name}')
            return t
        if not topic.startswith('/'):
            raise BagWriteError(f'topic {topic!r} must be a fully qualified name (leading /)')
        qos = _parse_qos_yaml(qos_text) if qos_text is not None else [dict(DEFAULT_QOS)]
        text = qos_yaml(qos)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            data = schema_text(type_name).encode('utf-8')
            schema_id = self._writer.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=data)
            self._schemas[type_name] = schema_id
        thash = type_hash(type_name)
        meta = {'offered_qos_profiles': text}
        if thash:
            meta['topic_type_hash'] = thash
        cid = self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id, metadata=meta)
        t = _Topic(cid, type_name, qos, text, thash)
        self._topics[topic] = t
        self._dirty = True
        return t

    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialised message.

        ``data``: CDR bytes (``rclpy.serialization.serialize_message(msg)`` or a raw
        subscription's payload). ``log_time_ns``: receive time [ns since the epoch].
        ``publish_time_ns``: send time [ns]; defaults to ``log_time_ns``.
        """
        log_time_ns = int(log_time_ns)
        pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            t = self._topics.get(topic)
            if t is None or t.type_name != type_name:
                t = self._add_topic_locked(topic, type_name, None)
            self._writer.add_message(t.channel_id, log_time_ns, data, pub, sequence=t.count)
            t.count += 1
            self._count += 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            self._dirty = True

    def flush(self) -> None:
        """Close the current chunk, write it out and fsync the file."""
        with self._lock:
            if self._closed or not self._dirty:
                return
            self._writer.flush()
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
        """Write the summary and footer, fsync, then write metadata.yaml (idempotent)."""
        self._stop.set()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
        if self._flusher is not threading.current_thread():
            self._flusher.join()
        os.close(self._sync_fd)
        self._write_metadata()

    def _write_metadata(self) -> None:
        import yaml

        start = self._start_ns or 0
        duration = (self._end_ns - self._start_ns) if self._count else 0
        name = self.mcap_path.name
        info = {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': topic,
                        'type': t.type_name,
                        'serialization_format': MESSAGE_ENCODING,
                        'offered_qos_profiles': t.qos,
                        'type_description_hash': t.type_hash,
                    },
                    'message_count': t.count,
                }
                for topic, t in self._topics.items()
            ],
            # rosbag2's file/message compression; MCAP chunk compression is the storage's own
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [name],
            'files': [{
                'path': name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self._count,
            }],
            'custom_data': None,
            'ros_distro': 'jazzy',
        }
        text = yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False,
                              default_flow_style=False)
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        os.replace(tmp, self.path / 'metadata.yaml')


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

@cache
def message_class(type_name: str):
    """The rclpy message class for 'pkg/msg/Type' (imports ``pkg.msg``)."""
    pkg, ns, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.{ns}'), name)
    except (ImportError, AttributeError):
        raise McapFileError(
            f'message type {type_name} is not installed: no Python module {pkg}.{ns} '
            f'with {name}') from None


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One recorded message: CDR ``data`` plus its topic, type and times [ns since epoch]."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def decode(self):
        """The rclpy message (``rclpy.serialization.deserialize_message``)."""
        from rclpy.serialization import deserialize_message

        return deserialize_message(self.data, message_class(self.type_name))


def bag_files(path: str | os.PathLike) -> list[Path]:
    """The .mcap files of a recording: a bare .mcap file, or those of a bag directory."""
    p = Path(path)
    if p.is_dir():
        files: list[Path] = []
        meta = p / 'metadata.yaml'
        if meta.is_file():
            try:
                import yaml

                info = yaml.safe_load(meta.read_text(encoding='utf-8'))
                rel = info['rosbag2_bagfile_information']['relative_file_paths']
                files = [p / Path(r).name for r in rel]
                files = [f for f in files if f.is_file()]
            except Exception:  # noqa: BLE001 (a broken metadata.yaml: fall back to the files)
                files = []
        if not files:
            files = sorted(p.glob('*.mcap'))
        if not files:
            raise McapFileError(f'{p}: no .mcap file in this directory: not an MCAP bag')
        return files
    if not p.exists():
        raise McapFileError(f'{p}: no such file or directory')
    return [p]


def _check_start(path: Path) -> int:
    """Size of ``path`` after checking its magic and header; McapFileError if unreadable."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as f:
            head = f.read(8 + 9)
            if len(head) < 8:
                what = 'is empty' if not head else f'has only {len(head)} bytes'
                raise McapFileError(f'{path}: {what}: not an MCAP file (truncated?)')
            if head[:8] != MAGIC:
                raise McapFileError(f'{path}: not an MCAP file (bad magic bytes at the start)')
            if len(head) < 17:
                raise McapFileError(f'{path}: truncated inside the MCAP header ({size} bytes)')
            opcode, length = struct.unpack('<BQ', head[8:17])
            if opcode != _HEADER:
                raise McapFileError(
                    f'{path}: corrupt: first record is opcode 0x{opcode:02x}, not a header')
            if 17 + length > size:
                raise McapFileError(f'{path}: truncated inside the MCAP header ({size} bytes)')
    except OSError as exc:
        raise McapFileError(f'{path}: cannot read: {exc.strerror or exc}') from None
    return size


def _has_footer(path: Path, size: int) -> bool:
    if size < 8 + _FOOTER_SIZE + 8:
        return False
    with open(path, 'rb') as f:
        f.seek(size - _FOOTER_SIZE - 8)
        tail = f.read(_FOOTER_SIZE + 8)
    return tail[-8:] == MAGIC and tail[:9] == _FOOTER_RECORD


@dataclass
class _FileState:
    """What one sequential pass over an MCAP file found."""

    path: Path
    size: int
    profile: str = ''
    finalized: bool = False
    problems: list[str] = field(default_factory=list)
    compression: set[str] = field(default_factory=set)
    chunks: int = 0
    messages: int = 0
    valid_end: int = 0  # byte offset after the last record that could be read
    channel_meta: dict[str, tuple[str, str]] = field(default_factory=dict)  # topic -> type, QoS


def _stream(body: bytes):
    from mcap.data_stream import ReadDataStream

    return ReadDataStream(io.BytesIO(body))


def _scan(state: _FileState, want: set[str] | None) -> Iterator[RecordedMessage]:
    """Read ``state.path`` record by record; yield its messages; note problems in ``state``.

    Works without summary or footer. A record that runs past the end of the file ends the
    pass (truncated); a chunk that fails to decompress or its CRC is skipped (corrupt).
    """
    from mcap.records import Channel, Chunk, Header, Message, Schema
    from mcap.stream_reader import breakup_chunk

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}  # id -> (topic, type)
    path, size = state.path, state.size

    def take(records) -> list[RecordedMessage]:
        out = []
        for r in records:
            if isinstance(r, Schema):
                schemas[r.id] = r.name
            elif isinstance(r, Channel):
                channels[r.id] = (r.topic, schemas.get(r.schema_id, ''))
                state.channel_meta.setdefault(
                    r.topic, (channels[r.id][1], r.metadata.get('offered_qos_profiles', '')))
            elif isinstance(r, Message):
                ch = channels.get(r.channel_id)
                if ch is None:
                    state.problems.append(
                        f'message on unknown channel {r.channel_id} skipped')
                    continue
                state.messages += 1
                if want is None or ch[0] in want:
                    out.append(RecordedMessage(ch[0], ch[1], r.log_time, r.publish_time,
                                               bytes(r.data)))
        return out

    with open(path, 'rb') as f:
        f.seek(8)
        pos = 8
        in_summary = False
        while True:
            if pos == size:
                break  # clean end of a record, but no footer
            hdr = f.read(9)
            if len(hdr) < 9:
                state.problems.append(
                    f'truncated: {size - pos} stray bytes at byte {pos} (partial record)')
                break
            opcode, length = struct.unpack('<BQ', hdr)
            if pos + 9 + length > size:
                state.problems.append(
                    f'truncated or corrupt at byte {pos}: a record (opcode 0x{opcode:02x}) '
                    f'claims {length} bytes, only {size - pos - 9} remain')
                break
            body = f.read(length)
            start, pos = pos, pos + 9 + length
            if opcode == _FOOTER:
                tail = f.read(8)
                if tail == MAGIC and pos + 8 == size:
                    state.finalized = True
                else:
                    state.problems.append(f'corrupt: no closing magic after the footer at '
                                          f'byte {start}')
                state.valid_end = pos + len(tail)
                break
            state.valid_end = pos
            if in_summary:
                continue  # summary repeats schemas/channels and indexes: nothing new
            try:
                if opcode == _HEADER:
                    state.profile = Header.read(_stream(body)).profile
                elif opcode == _SCHEMA:
                    yield from take([Schema.read(_stream(body))])
                elif opcode == _CHANNEL:
                    yield from take([Channel.read(_stream(body))])
                elif opcode == _MESSAGE:
                    yield from take([Message.read(_stream(body), length)])
                elif opcode == _CHUNK:
                    chunk = Chunk.read(_stream(body))
                    state.compression.add(chunk.compression or 'none')
                    records = breakup_chunk(chunk, validate_crc=True)
                    state.chunks += 1
                    msgs = take(records)
                    # one writer: in time order already; a stable sort costs little if not
                    msgs.sort(key=lambda m: m.log_time_ns)
                    yield from msgs
                elif opcode == _DATA_END:
                    in_summary = True
            except GeneratorExit:
                raise
            except Exception as exc:  # noqa: BLE001 (any decoding failure = corrupt record)
                what = 'chunk' if opcode == _CHUNK else f'record (opcode 0x{opcode:02x})'
                reason = str(exc) or type(exc).__name__
                state.problems.append(f'corrupt {what} at byte {start} skipped: {reason}')


class MessageReader:
    """Iterator over a recording's messages, in file (log-time) order; see read_messages.

    Attributes, complete once iteration has finished:
    ``finalized`` (known at once): every file has its footer (the writer was closed);
    ``problems``: what was skipped or cut off (empty for a good file);
    ``truncated``: True if ``problems`` is not empty.
    """

    def __init__(self, path: str | os.PathLike, topics: Iterable[str] | None = None) -> None:
        self.path = Path(path)
        self.files = bag_files(self.path)
        self._sizes = [_check_start(f) for f in self.files]
        self.finalized = all(_has_footer(f, s) for f, s in zip(self.files, self._sizes))
        self.problems: list[str] = []
        self.states: list[_FileState] = []
        self.topics = None if topics is None else {_qualify(t) for t in topics}
        self._it = self._generate()

    @property
    def truncated(self) -> bool:
        return bool(self.problems)

    def __iter__(self) -> MessageReader:
        return self

    def __next__(self) -> RecordedMessage:
        return next(self._it)

    def close(self) -> None:
        self._it.close()

    def _generate(self) -> Iterator[RecordedMessage]:
        for f, size in zip(self.files, self._sizes):
            state = _FileState(f, size)
            self.states.append(state)
            yield from _scan(state, self.topics)
            if not state.finalized and not any('truncated' in p for p in state.problems):
                state.problems.append(
                    f'not finalised: no summary or footer after byte {state.valid_end} '
                    '(the recorder was killed or is still running)')
            self.problems.extend(f'{f.name}: {p}' for p in state.problems)
            if state.messages == 0 and state.problems and state.chunks == 0:
                raise McapFileError(
                    f'{f}: no readable messages: ' + '; '.join(state.problems))
        self.finalized = all(s.finalized for s in self.states)


def _qualify(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def read_messages(path: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> MessageReader:
    """Iterate over the messages of a bag directory or a bare .mcap file.

    Parameters
    ----------
    path : bag directory (rosbag2 layout) or .mcap file
    topics : topic names to keep (a missing leading '/' is added); None keeps all.

    Yields ``RecordedMessage(topic, type_name, log_time_ns, publish_time_ns, data)``, in the
    file's order (log-time order for bags written by BagWriter). Unfinalised files (a killed
    recorder) are read up to their last complete chunk; the returned reader then has
    ``finalized == False`` and its ``problems`` say what was cut off. Raises McapFileError,
    naming the file and the fault, when nothing can be read (not MCAP, truncated header,
    no complete chunk).
    """
    return MessageReader(path, topics)


# --------------------------------------------------------------------------------------------
# Summary, for `bridge-sim info`
# --------------------------------------------------------------------------------------------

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
    """What ``bridge-sim info`` shows. Times in ns since the epoch, size in bytes."""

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

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns


def summarize(path: str | os.PathLike, *, scan: bool = False) -> BagInfo:
    """Topics, types, counts, rates, start/end, size and state of a recording.

    A finalised file is summarised from its summary section and message indexes (fast, no
    decompression) unless ``scan``; an unfinalised or damaged one, or any with ``scan=True``,
    is read chunk by chunk (CRCs checked), as far as it goes. Raises McapFileError when
    nothing can be read.
    """
    reader = MessageReader(path)
    if reader.finalized and not scan:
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
                     reader.states[0].profile if reader.states else '', scanned=True)


def _bag_info(reader, per, channels, comp, chunks, profile, scanned) -> BagInfo:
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
        topics=topics, profile=profile, scanned=scanned)


def _summarize_indexed(reader: MessageReader) -> BagInfo:
    """BagInfo from the summary sections; first/last times from the message indexes."""
    from mcap.reader import make_reader
    from mcap.records import MessageIndex

    per: dict[str, list] = {}
    channels: dict[str, tuple[str, str]] = {}
    comp: set[str] = set()
    chunks = 0
    profile = ''
    for path in reader.files:
        with open(path, 'rb') as f:
            mr = make_reader(f)
            profile = profile or mr.get_header().profile
            summary = mr.get_summary()
            if summary is None or summary.statistics is None:
                raise McapFileError(f'{path}: no summary statistics')
            counts = summary.statistics.channel_message_counts
            chunks += len(summary.chunk_indexes)
            comp.update(ci.compression or 'none' for ci in summary.chunk_indexes)
            order = sorted(summary.chunk_indexes, key=lambda ci: ci.message_start_time)
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                type_name = schema.name if schema is not None else ''
                channels.setdefault(
                    ch.topic, (type_name, ch.metadata.get('offered_qos_profiles', '')))
                n = counts.get(cid, 0)
                with_ch = [ci for ci in order if cid in ci.message_index_offsets]
                first = last = None
                if n and with_ch:
                    first = min(_index_times(f, with_ch[0].message_index_offsets[cid],
                                             MessageIndex))
                    last = max(_index_times(f, with_ch[-1].message_index_offsets[cid],
                                            MessageIndex))
                e = per.setdefault(ch.topic, [type_name, 0, first, last])
                if e[1]:
                    e[2] = min(x for x in (e[2], first) if x is not None)
                    e[3] = max(x for x in (e[3], last) if x is not None)
                e[1] += n
    return _bag_info(reader, per, channels, comp - {'none'}, chunks, profile, scanned=False)


def _index_times(f, offset: int, message_index_cls) -> list[int]:
    f.seek(offset)
    opcode, length = struct.unpack('<BQ', f.read(9))
    if opcode != 0x07:
        raise McapFileError(f'no message index at byte {offset}')
    idx = message_index_cls.read(_stream(f.read(length)))
    return [t for t, _ in idx.records]
