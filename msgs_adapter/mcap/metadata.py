"""rosbag2's metadata: ``metadata.yaml`` (version 9) and the MCAP ``rosbag2`` record.

Written as rosbag2 (Jazzy) writes them: plain YAML (no anchors, ``~`` for null), and a
``rosbag2`` MCAP metadata record holding ``serialized_metadata`` (the same YAML) and
``ROS_DISTRO``. ``custom_data`` carries ``bridge_sim.log_time: sim|wall``: whether the
log times are simulation time (/clock) or wall-clock receive times.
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
#: name of the MCAP metadata record with our custom data, written at the start of a bag
BRIDGE_RECORD = 'bridge_sim'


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


def read_metadata_file(bag_dir: Path) -> dict | None:
    """``rosbag2_bagfile_information`` of ``bag_dir/metadata.yaml``; None if absent/broken."""
    meta = bag_dir / 'metadata.yaml'
    if not meta.is_file():
        return None
    try:
        info = yaml.safe_load(meta.read_text(encoding='utf-8'))
        info = info['rosbag2_bagfile_information']
    except Exception:  # noqa: BLE001 (a broken metadata.yaml is treated as absent)
        return None
    return info if isinstance(info, dict) else None


def log_time_kind(custom_data) -> str | None:
    """'sim' or 'wall' from a bag's custom data; None when the bag does not say."""
    if isinstance(custom_data, dict):
        v = custom_data.get(LOG_TIME_KEY)
        if v in LOG_TIME_KINDS:
            return v
    return None
