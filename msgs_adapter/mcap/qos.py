"""QoS profiles as rosbag2 writes them (metadata version 9) and the keep-last QoS builder."""
from __future__ import annotations

from collections.abc import Iterable

from .errors import BagWriteError

_INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # rmw's "infinite" duration, INT64_MAX ns
#: rclpy's default publisher QoS as rosbag2 (metadata version 9) writes it
DEFAULT_QOS = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'deadline': dict(_INFINITE), 'lifespan': dict(_INFINITE), 'liveliness': 'automatic',
    'liveliness_lease_duration': dict(_INFINITE), 'avoid_ros_namespace_conventions': False,
}


def default_qos() -> dict:
    """A fresh copy of DEFAULT_QOS (no shared sub-dicts: no YAML anchors when dumped)."""
    return {k: dict(v) if isinstance(v, dict) else v for k, v in DEFAULT_QOS.items()}


def _duration(d) -> dict:
    ns = int(getattr(d, 'nanoseconds', d))
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy(p) -> str:
    return str(getattr(p, 'name', p)).lower()


def qos_dicts(profiles: Iterable | None = None) -> list[dict]:
    """rclpy ``QoSProfile``s (or dicts in rosbag2's layout) -> rosbag2's dicts (fresh copies).

    None or empty gives rclpy's default publisher profile (reliable, keep_last 10, volatile).
    """
    import copy

    out = []
    for p in profiles or ():
        if isinstance(p, dict):
            out.append(copy.deepcopy(p))
            continue
        out.append({
            'history': _policy(p.history), 'depth': int(p.depth),
            'reliability': _policy(p.reliability), 'durability': _policy(p.durability),
            'deadline': _duration(p.deadline), 'lifespan': _duration(p.lifespan),
            'liveliness': _policy(p.liveliness),
            'liveliness_lease_duration': _duration(p.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(p.avoid_ros_namespace_conventions),
        })
    return out or [default_qos()]


def qos_yaml(profiles: Iterable | None = None) -> str:
    """``offered_qos_profiles`` YAML text (metadata version 9) for rclpy QoSProfiles.

    ``profiles``: rclpy ``QoSProfile`` objects (for example the ``qos_profile`` of each
    ``node.get_publishers_info_by_topic(topic)`` entry) or dicts in rosbag2's layout. None or
    empty gives rclpy's default publisher profile (reliable, keep_last 10, volatile).
    """
    from .metadata import dump_yaml

    return dump_yaml(qos_dicts(profiles)).strip()


def parse_qos_yaml(text: str) -> list:
    """The profiles of an ``offered_qos_profiles`` text; BagWriteError if it is not a list."""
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


def keep_last_qos(depth: int, *, best_effort: bool, transient_local: bool):
    """rclpy QoSProfile, keep-last ``depth``: reliable/best effort, volatile/transient."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local
        else DurabilityPolicy.VOLATILE)
