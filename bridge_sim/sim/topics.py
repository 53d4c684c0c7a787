"""The node's topics, in one table: name, ROS type, who publishes it, and its QoS kind.

Names without a leading slash are relative, so a namespaced node (``-r __ns:=/b1``)
publishes ``/b1/deck/displacement``; ``/diagnostics`` and ``/clock`` are global by ROS
convention. ``TYPES`` (topic -> type, as rosbag2 writes it) and ``PATTERNS`` (the
per-sensor topics) are derived from ``TOPICS``; the node's publishers are made from it.
"""
from __future__ import annotations

from dataclasses import dataclass

WIND = 'wind/speed'
DISPLACEMENT = 'deck/displacement'
POINTS = 'deck/points'
MODAL_AMPLITUDE = 'deck/modal_amplitude'
MODE_AMPLITUDES = 'deck/mode_amplitudes'
MARKERS = 'deck/markers'
MSM_AMPLITUDE = 'msm/amplitude'
MSM_STEADY = 'msm/steady_amplitude'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
# typed records of the run (sim/description.py): what a viewer needs, never re-derived
DESCRIPTION = 'bridge/description'
REGIME = 'bridge/regime'
ALARM = 'monitoring/alarm'
PSD = 'monitoring/psd'
#: the virtual accelerometers' topics, one per sensor name
IMU = 'sensors/*/imu'
#: each accelerometer's pose in the deck frame (geometry_msgs/TransformStamped, latched)
SENSOR_POSE = 'sensors/*/transform'


@dataclass(frozen=True)
class Topic:
    """One topic of the bridge node. ``role``: 'frame' (published from each frame or
    status, QoS depth 10), 'latched' (state: reliable, transient local, depth 1),
    'clock' (published only with publish_clock), 'monitoring' (as 'frame', advertised
    only while the sensors are on), 'input' (the node subscribes) or 'sensor' (a
    pattern: one topic per accelerometer, published by ros.sensors)."""

    name: str
    type_name: str  # as rosbag2 writes it: 'std_msgs/msg/Float64'
    role: str = 'frame'

    @property
    def pattern(self) -> bool:
        return '*' in self.name


TOPICS = (
    Topic(WIND, 'std_msgs/msg/Float64', 'input'),
    Topic(DISPLACEMENT, 'std_msgs/msg/Float64MultiArray'),
    Topic(POINTS, 'sensor_msgs/msg/PointCloud2'),
    Topic(MODAL_AMPLITUDE, 'std_msgs/msg/Float64'),
    Topic(MODE_AMPLITUDES, 'std_msgs/msg/Float64MultiArray'),
    Topic(MARKERS, 'visualization_msgs/msg/MarkerArray'),
    Topic(MSM_AMPLITUDE, 'std_msgs/msg/Float64'),
    Topic(MSM_STEADY, 'std_msgs/msg/Float64'),
    Topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray'),
    Topic(CLOCK, 'rosgraph_msgs/msg/Clock', 'clock'),
    Topic(DESCRIPTION, 'std_msgs/msg/String', 'latched'),
    Topic(REGIME, 'std_msgs/msg/UInt8'),
    Topic(ALARM, 'std_msgs/msg/Float64MultiArray', 'monitoring'),
    Topic(PSD, 'std_msgs/msg/Float64MultiArray', 'monitoring'),
    Topic(IMU, 'sensor_msgs/msg/Imu', 'sensor'),
    Topic(SENSOR_POSE, 'geometry_msgs/msg/TransformStamped', 'sensor'),
)

#: topic -> ROS type name, as rosbag2 writes it (the named topics)
TYPES = {t.name: t.type_name for t in TOPICS if not t.pattern}
#: the per-sensor topics: pattern -> type
PATTERNS = {t.name: t.type_name for t in TOPICS if t.pattern}


def resolve(topic: str, namespace: str = '/') -> str:
    """Fully qualified name of ``topic`` in ``namespace`` ('/b1' + 'deck/points').

    The one implementation of topic-name qualification (node, recorder, replay, view)."""
    if topic.startswith('/'):
        return topic
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{topic}'
