"""Pure conversions between numpy state and ROS 2 messages (no node, no I/O).

Arrays go in through the buffer protocol (``array.frombytes``), never Python lists:
about 2 us per 4097-double message instead of 100-200 us.
"""
from __future__ import annotations

import struct

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Float64, Float64MultiArray, Header, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

#: standard gravity [m/s^2] (ISO 80000-3), what REP 145's Imu carries on z at rest
STANDARD_GRAVITY = 9.80665


def gravity_of(readings_z) -> float:
    """The gravity to subtract from a sensor's Imu ``linear_acceleration.z`` readings when
    the recording does not say (no ``sensor_gravity`` in its /diagnostics):
    STANDARD_GRAVITY if they carry it (REP 145, the node's default since issue 23), 0.0
    if not (recordings made before, or with sensor_remove_gravity). A structure's vibration
    has zero mean, so the median of the readings lies near +g or near 0; half of g
    between them decides."""
    z = np.asarray(readings_z, dtype=float)
    z = z[np.isfinite(z)]
    return STANDARD_GRAVITY if z.size and np.median(z) > 0.5 * STANDARD_GRAVITY else 0.0


LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
          'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}

_IMU_HEAD = struct.Struct('<iII')  # stamp sec, nanosec; frame_id length
_DOUBLE = struct.Struct('<d')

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


def labelled_array_msg(values, labels) -> Float64MultiArray:
    """A short array with one label per element: ``layout.dim[0].label`` holds the labels
    comma-separated (``'A1,S1,A2,S2'``), so plots can name each series."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    if len(labels) != v.size:
        raise ValueError(f'{v.size} values but {len(labels)} labels')
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=','.join(labels), size=v.size, stride=v.size)]
    m.data.frombytes(v.view(np.uint8))
    return m


def labelled_array_from_msg(msg: Float64MultiArray) -> dict:
    """{label: value} of a message written by ``labelled_array_msg``."""
    labels = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
    return dict(zip(labels, displacement_from_msg(msg).tolist()))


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


_DECK_COLOR = ColorRGBA(r=0.95, g=0.55, b=0.1, a=1.0)
_CABLE_COLOR = ColorRGBA(r=0.3, g=0.6, b=0.95, a=1.0)


def _points(x, z) -> list:
    return [Point(x=float(a), y=0.0, z=float(b)) for a, b in zip(x, z)]


def markers_msg(x_m, z_m, cable_rest_z, hangers, stamp_ns: int, frame_id: str,
                exaggeration: float = 1.0) -> MarkerArray:
    """Deck, cable and hangers for RViz / Foxglove: two LINE_STRIPs and a LINE_LIST.

    x_m, z_m, cable_rest_z : shape (N+1,) [m]; hangers : deck node indices.
    The displacement is multiplied by ``exaggeration`` (the deck marker's ``text`` and
    the namespace say so); the cable moves with the deck (inextensible hangers).
    """
    x = np.asarray(x_m, dtype=float)
    z = np.asarray(z_m, dtype=float) * float(exaggeration)
    zc = z + np.asarray(cable_rest_z, dtype=float)
    header = Header(stamp=time_from_ns(stamp_ns), frame_id=frame_id)
    label = 'deck' if exaggeration == 1.0 else f'deck (displacement x{exaggeration:g})'

    def marker(mid, kind, width, color, pts, text=''):
        m = Marker(header=header, ns='bridge', id=mid, type=kind, action=Marker.ADD,
                   color=color, points=pts, text=text, frame_locked=False)
        m.pose.orientation.w = 1.0
        m.scale.x = width
        return m

    span = float(x[-1] - x[0]) if x.size > 1 else 1.0
    hang = []
    for i in hangers:
        hang += [Point(x=float(x[i]), y=0.0, z=float(z[i])),
                 Point(x=float(x[i]), y=0.0, z=float(zc[i]))]
    return MarkerArray(markers=[
        marker(0, Marker.LINE_STRIP, 0.006 * span, _DECK_COLOR, _points(x, z), label),
        marker(1, Marker.LINE_STRIP, 0.003 * span, _CABLE_COLOR, _points(x, zc), 'cable'),
        marker(2, Marker.LINE_LIST, 0.0015 * span, _CABLE_COLOR, hang, 'hangers'),
    ])


def clock_msg(stamp_ns: int) -> Clock:
    return Clock(clock=time_from_ns(stamp_ns))


def diagnostics_msg(stamp_ns: int, name: str, hardware_id: str, level, message: str,
                    values: dict) -> DiagnosticArray:
    """One DiagnosticStatus in a DiagnosticArray; values are formatted as strings.
    ``level``: the status number (an int such as bridge_sim's Severity, whose numbers are
    DiagnosticStatus's) or its name in ``LEVELS``."""
    status = DiagnosticStatus(
        level=LEVELS[level] if isinstance(level, str) else bytes([int(level)]), name=name,
        hardware_id=hardware_id, message=message,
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
    """Floats with repr (shortest round-trip form), so readers get them back exactly."""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def imu_stamp_ns_z(cdr: bytes) -> tuple[int, float] | None:
    """(header stamp [ns], linear_acceleration.z) read straight from a sensor_msgs/Imu's
    CDR bytes, or None if they are not little-endian plain CDR of that layout (then decode
    them with rclpy). After the 4-byte encapsulation: stamp (int32 sec, uint32 nanosec),
    frame_id (uint32 length with the NUL, bytes), then 8-aligned doubles: orientation 4,
    covariance 9, angular velocity 3, covariance 9, linear_acceleration x y z (z at +216).

    About 1 us a message against rclpy's 55 us (measured here): the difference between
    seconds and a minute for the view of an hour of three 100 Hz sensors. The stamp stays
    an integer: float seconds since the epoch would round it to about 0.2 us."""
    if len(cdr) < 16 or cdr[0] != 0 or cdr[1] != 1:
        return None
    sec, nsec, n = _IMU_HEAD.unpack_from(cdr, 4)
    pos = (12 + n + 7) & ~7
    if n < 1 or nsec >= 1_000_000_000 or 4 + pos + 224 > len(cdr) or cdr[15 + n] != 0:
        return None
    return sec * 1_000_000_000 + nsec, _DOUBLE.unpack_from(cdr, 4 + pos + 216)[0]


# --- the run's typed records (bridge_sim.sim.description) ----------------------------------
PSD_ROWS = ('frequency [Hz]', 'psd [(m/s^2)^2/Hz]')


def string_msg(text: str):
    from std_msgs.msg import String

    return String(data=str(text))


def uint8_msg(value: int):
    from std_msgs.msg import UInt8

    return UInt8(data=int(value))


def psd_msg(f_hz, psd) -> Float64MultiArray:
    """A PSD as a 2 x n array: the frequencies [Hz], then the PSD, row-major, the rows
    named in ``layout.dim[0].label`` (PSD_ROWS, comma-separated)."""
    f = np.ascontiguousarray(f_hz, dtype=np.float64)
    s = np.ascontiguousarray(psd, dtype=np.float64)
    if f.shape != s.shape or f.ndim != 1:
        raise ValueError(f'frequencies {f.shape} and PSD {s.shape} must be one length')
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=','.join(PSD_ROWS), size=2, stride=2 * f.size),
                    MultiArrayDimension(label='bin', size=f.size, stride=f.size)]
    m.data.frombytes(np.concatenate([f, s]).view(np.uint8))
    return m


def psd_from_msg(msg: Float64MultiArray) -> tuple[np.ndarray, np.ndarray]:
    """(f_hz, psd) of a message written by ``psd_msg``; ValueError if it is not one."""
    dims = msg.layout.dim
    data = displacement_from_msg(msg)
    if len(dims) != 2 or dims[0].size != 2 or 2 * dims[1].size != data.size:
        raise ValueError('not a 2 x n PSD array (monitoring/psd)')
    n = dims[1].size
    return data[:n].copy(), data[n:].copy()
