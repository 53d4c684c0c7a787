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
