"""bridge_sim.ros.cdr against rclpy: the bytes built from numpy have the length of
serialize_message's for the msgs_adapter.ros_msgs message, equal it byte for byte except
in alignment padding (which Fast-CDR leaves uninitialised: 'node\\0s_:' seen; ours are
zero), and deserialise to an equal message, for sizes, labels and frame ids that exercise
every alignment."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from bridge_sim.ros import cdr
from msgs_adapter import ros_msgs as rm


def same(ours: bytes, msg) -> None:
    theirs = serialize_message(msg)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, type(msg)) == msg
    diff = [i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b]
    assert all(ours[i] == 0 for i in diff), diff  # only padding differs, ours zero


STAMPS = [0, 1, 1_700_000_000_123_456_789, 2_000_000_000 * 10**9 + 999_999_999]


@pytest.mark.parametrize('v', [0.0, -0.0, 1.5e-300, -12.25, float('inf')])
def test_float64(v):
    same(cdr.float64(v), rm.float64(v))


@pytest.mark.parametrize('stamp', STAMPS)
def test_clock(stamp):
    same(cdr.clock(stamp), rm.clock_msg(stamp))


@pytest.mark.parametrize('n', [0, 1, 4, 9, 129, 2049])
@pytest.mark.parametrize('label', ['node', '', 'A1,S1,A2,S2', 'abc'])
def test_float64_array(n, label):
    v = np.random.default_rng(n).normal(size=n)
    labelled = label.count(',') == n - 1 and n > 1
    same(cdr.float64_array(v, label), rm.labelled_array_msg(v, label.split(',')) if labelled
         else rm.displacement_msg(v, label))


@pytest.mark.parametrize('n', [1, 2, 129, 4097])
@pytest.mark.parametrize('frame', ['bridge', '', 'b', 'abcdefg'])
@pytest.mark.parametrize('stamp', STAMPS[:3])
def test_points(n, frame, stamp):
    from sensor_msgs.msg import PointCloud2

    x = np.linspace(0.0, 195.0, n)
    z = np.sin(x) * 1.7
    got = cdr.points(x, z, stamp, frame)
    same(got, rm.points_msg(x, z, stamp, frame))
    back = deserialize_message(got, PointCloud2)
    np.testing.assert_array_equal(rm.points_from_msg(back)[1], z.astype(np.float32))


@pytest.mark.parametrize('frame', ['b1/bridge/sensor_mid', '', 'b', 'abcdefg',
                                   'bridge/sensor_quarter'])
@pytest.mark.parametrize('gravity', [True, False])
def test_imu_batch(frame, gravity):
    """Every row of a batch equals serialize_message of the node's Imu message
    (``sensors.imu_msg``) at that stamp and reading, but in the padding; the z column
    carries the float64 sum the sink forms (reading + g), bit for bit."""
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.sensors import UNMEASURED_VARIANCE, imu_msg
    from msgs_adapter.ros_msgs import STANDARD_GRAVITY, imu_stamp_ns_z

    rng = np.random.default_rng(len(frame))
    stamps = np.array(STAMPS[:3] + [1_798_151_153_886_411_568], dtype=np.int64)
    z = rng.normal(size=stamps.size) * 0.3
    g = STANDARD_GRAVITY if gravity else 0.0
    variance = 1.7e-6
    rows = cdr.imu_batch(stamps, z + g, frame, cdr.imu_fixed(variance, UNMEASURED_VARIANCE))
    assert rows.shape[0] == stamps.size
    for i, stamp in enumerate(stamps.tolist()):
        msg = imu_msg(stamp, frame, z[i], variance, include_gravity=gravity)
        same(rows[i].tobytes(), msg)
        back = deserialize_message(rows[i].tobytes(), Imu)
        assert back.linear_acceleration.z == z[i] + g
        if frame:
            assert imu_stamp_ns_z(rows[i].tobytes()) == (stamp, z[i] + g)
