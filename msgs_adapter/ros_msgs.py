"""Pure conversions between numpy state and ROS 2 messages (no node, no I/O).

Arrays go in through the buffer protocol (``array.frombytes``), never Python lists:
about 2 us per 4097-double message instead of 100-200 us.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Float64, Float64MultiArray, Header, MultiArrayDimension

LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
          'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}

_POINT_FIELDS = [
    PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=1),
    PointField(name='y', offset=4, datatype=PointField.FLOAT32, count=1),
    PointField(name='z', offset=8, datatype=PointField.FLOAT32, count=1),
]


def time_from_ns(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ns_from_time(t) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def float64(value: float) -> Float64:
    return Float64(data=float(value))


def displacement_msg(z_m: np.ndarray, label: str = 'node') -> Float64MultiArray:
    """Deck displacement at the N+1 nodes [m], one named dimension of size N+1."""
    z = np.ascontiguousarray(z_m, dtype=np.float64)
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=label, size=z.size, stride=z.size)]
    m.layout.data_offset = 0
    m.data.frombytes(z.view(np.uint8))
    return m


def displacement_from_msg(msg: Float64MultiArray) -> np.ndarray:
    """The deck displacement array [m] (zero copy where the message allows)."""
    data = msg.data
    if hasattr(data, 'tobytes'):
        return np.frombuffer(data, dtype=np.float64)
    return np.asarray(data, dtype=np.float64)


def points_msg(x_m: np.ndarray, z_m: np.ndarray, stamp_ns: int, frame_id: str) -> PointCloud2:
    """Deck shape as an unorganised PointCloud2: x along the span, y = 0, z up [m]."""
    n = len(x_m)
    pts = np.zeros((n, 3), dtype=np.float32)
    pts[:, 0] = x_m
    pts[:, 2] = z_m
    m = PointCloud2()
    m.header = Header(stamp=time_from_ns(stamp_ns), frame_id=frame_id)
    m.height = 1
    m.width = n
    m.fields = _POINT_FIELDS
    m.is_bigendian = False
    m.point_step = 12
    m.row_step = 12 * n
    m.is_dense = True
    m.data.frombytes(pts.view(np.uint8))
    return m


def points_from_msg(msg: PointCloud2):
    """(x, z) arrays [m] from a cloud written by ``points_msg``."""
    names = [f.name for f in msg.fields]
    if names[:3] != ['x', 'y', 'z'] or msg.point_step != 12:
        raise ValueError(f'expected x, y, z float32 points, got fields {names}')
    raw = msg.data.tobytes() if hasattr(msg.data, 'tobytes') else bytes(msg.data)
    pts = np.frombuffer(raw, dtype=np.float32).reshape(-1, 3)
    return pts[:, 0].astype(np.float64), pts[:, 2].astype(np.float64)


def clock_msg(stamp_ns: int) -> Clock:
    return Clock(clock=time_from_ns(stamp_ns))


def diagnostics_msg(stamp_ns: int, name: str, hardware_id: str, level: str, message: str,
                    values: dict) -> DiagnosticArray:
    """One DiagnosticStatus in a DiagnosticArray; values are formatted as strings."""
    status = DiagnosticStatus(
        level=LEVELS[level], name=name, hardware_id=hardware_id, message=message,
        values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=Header(stamp=time_from_ns(stamp_ns)), status=[status])


def diagnostics_values(msg: DiagnosticArray) -> dict:
    """{status name: {key: value}} of a DiagnosticArray, plus 'level' and 'message'."""
    out = {}
    for st in msg.status:
        d = {kv.key: kv.value for kv in st.values}
        d['level'] = int.from_bytes(st.level, 'little') if isinstance(st.level, bytes) \
            else int(st.level)
        d['message'] = st.message
        out[st.name] = d
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)
