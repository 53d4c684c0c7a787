"""rosbag2's metadata: ``metadata.yaml`` (version 9) and the MCAP ``rosbag2`` record.

Written as rosbag2 (Jazzy) writes them: plain YAML (no anchors, ``~`` for null), and a
``rosbag2`` MCAP metadata record holding ``serialized_metadata`` (the same YAML) and
``ROS_DISTRO``. ``custom_data`` carries ``bridge_sim.log_time: sim|wall``: whether the
log times are simulation time (/clock) or wall-clock receive times; and, in a bridge
recording, ``bridge_sim.recording_format: N`` (``bridge_sim.sim.recording_format``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

METADATA_VERSION = 9  # rosbag2 Jazzy; rosbags 0.11 reads versions <= 9
ROS_DISTRO = 'jazzy'
MESSAGE_ENCODING = 'cdr'
LOG_TIME_KEY = 'bridge_sim.log_time'
LOG_TIME_KINDS = ('wall', 'sim')
#: custom_data key of a bridge recording's format number (bridge_sim.sim.recording_format)
FORMAT_KEY = 'bridge_sim.recording_format'
#: name of the MCAP metadata record with our custom data, written at the start of a bag
#: (and again at its close when an entry was noted since: the later one's entries count)
BRIDGE_RECORD = 'bridge_sim'
#: custom_data: how many messages the recorder did not record, each longer than a
#: recording holds (msgs_adapter.mcap.limits.MAX_MESSAGE_BYTES)
NOT_RECORDED_KEY = 'bridge_sim.not_recorded_oversize'
#: custom_data: how many messages the recorder did not record because its write queue was
#: full (the peers sent faster than the disk took)
QUEUE_FULL_KEY = 'bridge_sim.not_recorded_queue_full'
#: custom_data: how many topics were not recorded because their entries would have taken
#: metadata.yaml past MAX_METADATA_BYTES
TOPICS_REFUSED_KEY = 'bridge_sim.not_recorded_topics'


class _PlainDumper(yaml.SafeDumper):
    """SafeDumper with no anchors/aliases and ``~`` for None, as rosbag2 (yaml-cpp) writes."""

    def ignore_aliases(self, data) -> bool:
        return True


_PlainDumper.add_representer(
    type(None), lambda d, _: d.represent_scalar('tag:yaml.org,2002:null', '~'))


def dump_yaml(data) -> str:
    """Block-style YAML, keys in insertion order, no anchors, ``~`` for null."""
    return yaml.dump(data, Dumper=_PlainDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True)


@dataclass
class TopicRecord:
    """One topic's line in metadata.yaml."""

    name: str
    type_name: str
    qos: list
    type_hash: str
    count: int


def bag_information(file_name: str, topics: list[TopicRecord], start_ns: int | None,
                    end_ns: int | None, custom_data: dict[str, str] | None) -> dict:
    """The ``rosbag2_bagfile_information`` mapping for one MCAP file."""
    count = sum(t.count for t in topics)
    start = start_ns or 0
    duration = (end_ns - start_ns) if count and start_ns is not None else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': MESSAGE_ENCODING,
                    'offered_qos_profiles': t.qos,
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.count,
            }
            for t in topics
        ],
        # rosbag2's file/message compression; MCAP chunk compression is the storage's own
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': count,
        }],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def metadata_text(information: dict) -> str:
    """metadata.yaml's text for a ``rosbag2_bagfile_information`` mapping."""
    return dump_yaml({'rosbag2_bagfile_information': information})


def rosbag2_record(text: str) -> dict[str, str]:
    """The MCAP ``rosbag2`` metadata record as Jazzy writes it at close."""
    return {'serialized_metadata': text, 'ROS_DISTRO': ROS_DISTRO}


def write_metadata_file(bag_dir: Path, text: str) -> None:
    """Write ``bag_dir/metadata.yaml`` atomically (a temporary file, then a rename)."""
    tmp = bag_dir / 'metadata.yaml.tmp'
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, bag_dir / 'metadata.yaml')


#: metadata.yaml's size bound, checked on the open file before it is read: rosbag2 writes a
#: few kB (about 300 bytes a topic and a file), so 1 MiB is some 3000 split files; parsing
#: 1 MiB takes about 2.5 s on a loaded 2-core machine
MAX_METADATA_BYTES = 2**20

_last: tuple | None = None  # (identity of the file read, its information): read once


def read_metadata_file(bag_dir: Path) -> dict | None:
    """``rosbag2_bagfile_information`` of ``bag_dir/metadata.yaml``; None if absent, or
    its YAML broken or not rosbag2's. Read through the one input path (a regular file of
    at most MAX_METADATA_BYTES, checked before reading; no aliases; bounded depth and
    numbers), once: a second call for the same unchanged file returns the first's result.
    A file that is too big, special, or holds a ``custom_data`` that is not a mapping of
    names to text is McapFileError (one line)."""
    global _last
    from bridge_sim.io import InputError, read_text
    from bridge_sim.io.input import parse_yaml

    from .errors import McapFileError

    meta = Path(bag_dir) / 'metadata.yaml'
    try:
        st = os.stat(meta)
    except (OSError, ValueError):
        return None
    key = (str(meta), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    if _last is not None and _last[0] == key:
        return _last[1]
    try:
        text = read_text(meta, what='metadata', max_bytes=MAX_METADATA_BYTES)
    except InputError as exc:
        raise McapFileError(f"{exc}; rosbag2 writes a few kB there: give the bag's own "
                            'metadata.yaml, or remove it') from None
    try:
        doc = parse_yaml(text, f'metadata {meta}')
    except InputError as exc:
        if 'not valid YAML' not in str(exc):  # aliases, depth, numbers: refused
            raise McapFileError(str(exc)) from None
        doc = None  # a broken metadata.yaml is treated as absent
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        info = None
    else:
        custom = info.get('custom_data')
        if custom is not None and not (
                isinstance(custom, dict) and all(
                    isinstance(k, str) and not isinstance(v, (dict, list)) for k, v in
                    custom.items())):
            what = type(custom).__name__ if not isinstance(custom, dict) else \
                'a mapping with a value that is not text'
            raise McapFileError(f'{meta}: custom_data is {what}, not a mapping of names to '
                                'text; correct or remove it')
        if custom:  # rosbag2's custom_data is text to text: an unquoted 3 is '3'
            info['custom_data'] = {k: v if isinstance(v, str) else str(v)
                                   for k, v in custom.items()}
    _last = (key, info)
    return info


def not_recorded(custom_data, key: str = NOT_RECORDED_KEY) -> int:
    """How many messages the recorder said it did not record, for ``key``'s reason (0 when
    the bag does not say, or says it in a form that is not a plain count of at most 18
    digits)."""
    v = custom_data.get(key) if isinstance(custom_data, dict) else None
    if isinstance(v, str) and v.isascii() and v.isdigit() and len(v) <= 18:
        return int(v)
    return 0


def log_time_kind(custom_data) -> str | None:
    """'sim' or 'wall' from a bag's custom data; None when the bag does not say."""
    if isinstance(custom_data, dict):
        v = custom_data.get(LOG_TIME_KEY)
        if v in LOG_TIME_KINDS:
            return v
    return None
