"""Names and types of the node's topics: the one place they are spelled out.

Names without a leading slash are relative, so a namespaced node (``-r __ns:=/b1``)
publishes ``/b1/deck/displacement``; ``/diagnostics`` and ``/clock`` are global by ROS
convention.
"""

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

#: topic -> ROS type name, as rosbag2 writes it
TYPES = {
    WIND: 'std_msgs/msg/Float64',
    DISPLACEMENT: 'std_msgs/msg/Float64MultiArray',
    POINTS: 'sensor_msgs/msg/PointCloud2',
    MODAL_AMPLITUDE: 'std_msgs/msg/Float64',
    MODE_AMPLITUDES: 'std_msgs/msg/Float64MultiArray',
    MARKERS: 'visualization_msgs/msg/MarkerArray',
    MSM_AMPLITUDE: 'std_msgs/msg/Float64',
    MSM_STEADY: 'std_msgs/msg/Float64',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK: 'rosgraph_msgs/msg/Clock',
}


#: the virtual accelerometers' topics (one per sensor name): pattern -> type
PATTERNS = {'sensors/*/imu': 'sensor_msgs/msg/Imu'}


def resolve(topic: str, namespace: str = '/') -> str:
    """Fully qualified name of ``topic`` in ``namespace`` ('/b1' + 'deck/points').

    The one implementation of topic-name qualification (node, recorder, replay, view)."""
    if topic.startswith('/'):
        return topic
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{topic}'

# typed records of the run (sim/description.py): what a viewer needs, never re-derived
DESCRIPTION = 'bridge/description'
REGIME = 'bridge/regime'
ALARM = 'monitoring/alarm'
PSD = 'monitoring/psd'
TYPES.update({
    DESCRIPTION: 'std_msgs/msg/String',
    REGIME: 'std_msgs/msg/UInt8',
    ALARM: 'std_msgs/msg/Float64MultiArray',
    PSD: 'std_msgs/msg/Float64MultiArray',
})
