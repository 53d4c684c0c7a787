"""CDR bytes of the node's fixed-layout messages, built straight from numpy.

rclpy turns a message into CDR by converting the Python object into its C struct first
(``serialize_message``: 10-40 us per message here); for the messages the node sends on
every tick (std_msgs/Float64, Float64MultiArray, sensor_msgs/PointCloud2,
rosgraph_msgs/Clock) their little-endian plain CDR (XCDR1, encapsulation 00 01 00 00) is
written here directly: a few struct.pack calls and the array's own bytes. They equal
``serialize_message`` of the ``msgs_adapter.ros_msgs`` message byte for byte except in
the alignment padding, which Fast-CDR leaves uninitialised and these set to zero, and
deserialise to an equal message (tests/test_ros_cdr.py).

Alignment follows CDR: each primitive on a multiple of its size, counted from the end of
the 4-byte encapsulation header; a string is uint32 length (with the NUL), bytes, NUL.
"""
from __future__ import annotations

import functools
import struct

import numpy as np

_HEAD = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_TIME = struct.Struct('<iI')
#: PointField rows of ros_msgs.points_msg: (name, offset, datatype FLOAT32 = 7, count 1)
_XYZ = (('x', 0), ('y', 4), ('z', 8))


class _Writer:
    __slots__ = ('parts', 'pos')

    def __init__(self):
        self.parts = [_HEAD]
        self.pos = 0  # offset from the end of the encapsulation header

    def align(self, n: int) -> None:
        pad = -self.pos % n
        if pad:
            self.parts.append(b'\x00' * pad)
            self.pos += pad

    def raw(self, b: bytes) -> None:
        self.parts.append(b)
        self.pos += len(b)

    def u32(self, v: int) -> None:
        self.align(4)
        self.raw(_U32.pack(v))

    def string(self, s: str) -> None:
        b = s.encode() + b'\x00'
        self.u32(len(b))
        self.raw(b)

    def time(self, stamp_ns: int) -> None:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        self.align(4)
        self.raw(_TIME.pack(sec, nsec))

    def bytes(self) -> bytes:
        return b''.join(self.parts)


def float64(value: float) -> bytes:
    """std_msgs/Float64."""
    return _HEAD + _F64.pack(float(value))


def clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``stamp_ns``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return _HEAD + _TIME.pack(sec, nsec)


def float64_array(values, label: str) -> bytes:
    """std_msgs/Float64MultiArray with one dimension ``label`` of size = stride = n and
    data_offset 0 (``ros_msgs.displacement_msg`` and ``labelled_array_msg``)."""
    v = np.ascontiguousarray(values, dtype='<f8')
    return _array_head(label, v.size) + v.tobytes()


@functools.lru_cache(maxsize=64)
def _array_head(label: str, n: int) -> bytes:
    """Everything of ``float64_array`` before the elements: it depends on the label and
    the size only, so a topic's every message after the first reuses it."""
    w = _Writer()
    w.u32(1)
    w.string(label)
    w.u32(n)
    w.u32(n)
    w.u32(0)  # data_offset
    w.u32(n)
    w.align(8)  # Fast-CDR aligns the elements even of an empty sequence
    return w.bytes()


def points(x_m, z_m, stamp_ns: int, frame_id: str) -> bytes:
    """sensor_msgs/PointCloud2 of ``ros_msgs.points_msg``: x, y = 0, z as float32."""
    n = len(x_m)
    pts = np.zeros((n, 3), dtype='<f4')
    pts[:, 0] = x_m
    pts[:, 2] = z_m
    w = _Writer()
    w.time(stamp_ns)
    w.string(frame_id)
    w.u32(1)  # height
    w.u32(n)  # width
    w.u32(len(_XYZ))
    for name, offset in _XYZ:
        w.string(name)
        w.u32(offset)
        w.raw(b'\x07')  # datatype FLOAT32 (uint8)
        w.u32(1)  # count
    w.raw(b'\x00')  # is_bigendian
    w.u32(12)  # point_step
    w.u32(12 * n)  # row_step
    w.u32(12 * n)
    w.raw(pts.tobytes())
    w.raw(b'\x01')  # is_dense
    return w.bytes()


#: sensor_msgs/Imu after its header: orientation (4), orientation_covariance (9),
#: angular_velocity (3), its covariance (9), linear_acceleration (3), its covariance (9)
_IMU_DOUBLES = 37
#: linear_acceleration.z among them
_IMU_Z = 4 + 9 + 3 + 9 + 2


@functools.lru_cache(maxsize=256)
def _imu_template(frame_id: str, covariances: tuple) -> tuple[np.ndarray, int]:
    """(one Imu message's bytes with stamp 0 and z 0, the offset of z in them) for
    ``frame_id`` and the 37 doubles after the header (``covariances``: the fixed ones,
    z left 0): every field but the stamp and z is the same in each of a sensor's
    messages, so a batch is this row repeated with two columns written."""
    w = _Writer()
    w.time(0)
    w.string(frame_id)
    w.align(8)
    z_at = len(_HEAD) + w.pos + 8 * _IMU_Z
    w.raw(np.asarray(covariances, dtype='<f8').tobytes())
    return np.frombuffer(w.bytes(), dtype=np.uint8), z_at


def imu_fixed(variance: float, unmeasured: float) -> tuple:
    """The 37 doubles after an Imu header that do not change from message to message
    (``bridge_sim.ros.sensors.imu_msg``): orientation w = 1, the orientation's and the
    angular velocity's covariance element 0 = -1 (REP 145: not measured), the linear
    acceleration's covariance diagonal (``unmeasured``, ``unmeasured``, ``variance``)."""
    d = np.zeros(_IMU_DOUBLES)
    d[3] = 1.0                        # orientation.w
    d[4] = -1.0                       # orientation_covariance[0]
    d[4 + 9 + 3] = -1.0               # angular_velocity_covariance[0]
    cov = 4 + 9 + 3 + 9 + 3           # linear_acceleration_covariance
    d[cov] = d[cov + 4] = float(unmeasured)
    d[cov + 8] = float(variance)
    return tuple(d.tolist())


def imu_batch(stamps_ns, z, frame_id: str, fixed: tuple) -> np.ndarray:
    """sensor_msgs/Imu messages of one sensor, one row of bytes each (m, size) uint8:
    row i has stamp ``stamps_ns[i]`` (int64 ns) and linear_acceleration.z ``z[i]``, and
    ``frame_id`` and ``fixed`` (``imu_fixed``) in all. Equal, row by row, to
    serialize_message of ``sensors.imu_msg`` but in the padding (tests/test_ros_cdr.py).
    Built with numpy for the whole batch: no message object, no per-message pack."""
    row, z_at = _imu_template(frame_id, fixed)
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    out = np.empty((stamps.size, row.size), dtype=np.uint8)
    out[:] = row
    sec, nsec = np.divmod(stamps, 1_000_000_000)
    out[:, 4:8] = sec.astype('<i4').view(np.uint8).reshape(-1, 4)
    out[:, 8:12] = nsec.astype('<u4').view(np.uint8).reshape(-1, 4)
    out[:, z_at:z_at + 8] = np.ascontiguousarray(z, dtype='<f8').view(np.uint8).reshape(-1, 8)
    return out
