"""The node's monitoring (issue 16) on real DDS: virtual accelerometers as sensor_msgs/Imu,
alarms on /diagnostics, turbulence that buffets a deck at rest, and bad monitoring
parameters refused with a reason while the node keeps its old values."""
from __future__ import annotations

import numpy as np
import pytest

from bridge_sim.sim.severity import Severity
from support.ros import bridge_node, spin_until

pytestmark = pytest.mark.ros
G = 9.80665  # m/s^2, standard gravity (REP 145)


_node = bridge_node


def test_accelerometers_publish_imu_at_their_rate(ros_context):
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from msgs_adapter.ros_msgs import ns_from_time

    node, ex = _node(ros_context, sensors=True, initial_wind_speed=30.0,
                     initial_amplitude=0.5, real_time_factor=5.0)
    assert node.rt.time_step == pytest.approx(0.01)  # divides the 100 Hz sampling
    lis = Node('imu_listener', context=ros_context)
    ex.add_node(lis)
    got = {n: [] for n in ('quarter', 'mid', 'three_quarter')}
    for name, box in got.items():
        lis.create_subscription(Imu, f'sensors/{name}/imu', box.append, 1000)
    assert spin_until(ex, lambda: all(len(b) > 200 for b in got.values()), timeout=20)
    m = got['mid'][-1]
    assert m.header.frame_id == 'bridge/sensor_mid'  # the node's frame_id, then the sensor
    assert m.orientation_covariance[0] == -1.0 and m.angular_velocity_covariance[0] == -1.0
    # honest covariance: white noise of density D sampled at f_s has variance
    # D^2 f_s / 2 (the Nyquist bandwidth); the bias is 0 here
    assert m.linear_acceleration_covariance[8] == pytest.approx((2.5e-4) ** 2 * 100.0 / 2,
                                                                rel=1e-9)
    stamps = np.array([ns_from_time(x.header.stamp) for x in got['mid']])
    gaps = np.diff(stamps) / 1e9
    # 100 Hz of bridge time, stamps exact to the nanosecond rounding; the sensor QoS is
    # best effort, so a loaded machine may drop samples in transit: a gap is then a whole
    # number of sampling periods, never anything else
    periods = np.round(gaps / 0.01)
    assert np.all(periods >= 1) and np.all(np.abs(gaps - 0.01 * periods) < 2e-9 * periods), \
        gaps[:10]
    # A1 at 0.35 Hz from a 0.5 m start: |a| ~ omega^2 a = 2.4 m/s^2 near mid-span of A1's
    # quarter points; mid-span is A1's node, so the quarter sensors see far more
    # (the readings carry +g, REP 145: the dynamics are the reading less STANDARD_GRAVITY)
    q = np.abs([x.linear_acceleration.z - G for x in got['quarter'][-100:]]).max()
    mid = np.abs([x.linear_acceleration.z - G for x in got['mid'][-100:]]).max()
    assert q > 1.0 and mid < 0.1 * q
    node.close()


def test_alarm_reaches_diagnostics_and_bad_parameters_are_refused(ros_context):
    from rclpy.parameter import Parameter

    from bridge_sim.sim.config import PARAMETERS
    from bridge_sim.sim.frame import Diag

    node, ex = _node(ros_context, sensors=True, initial_wind_speed=30.0,
                     initial_amplitude=0.5, real_time_factor=5.0)
    assert spin_until(ex, lambda: node.rt.monitor.level.name == 'WARN', timeout=20)
    d = node.diagnostics()
    vals = d.values
    assert vals['alarm_level'] == 'warn'
    level, message = d.level, d.message
    assert level == Severity.WARN and 'acceleration' in message
    before = node.rt.monitor
    for name, value, match in [
            ('sensor_stations', [0.5, 1.5], 'strictly between 0 and 1'),
            ('sensor_stations', [1e-320], 'from a support'),  # was a topic name error
            ('turbulence_intensity', -0.1, 'out of range'),
            ('sensor_rate', 1000.0, 'above the integrator step rate'),
            ('alarm_accel_error', 0.1, 'must be above'),
            ('turbulence_spectrum', 'gaussian', "'kaimal' or 'von_karman'")]:
        res = node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and match in res.reason, (name, res.reason)
        assert node.rt.monitor is before  # still running on the old values
    # ... and /diagnostics still says so: the thresholds the alarm runs (the defaults)
    vals = node.diagnostics().values
    assert (vals[Diag.ALARM_WARN], vals[Diag.ALARM_ERROR]) == (
        PARAMETERS['alarm_accel_warn'][0], PARAMETERS['alarm_accel_error'][0])
    ticks = node.ticks
    assert spin_until(ex, lambda: node.ticks > ticks + 5, timeout=5)
    node.close()


def test_turbulence_buffets_a_deck_at_rest(ros_context):
    """Steady wind leaves a deck at rest at rest; turbulence (I = 0.1) moves it."""
    node, ex = _node(ros_context, initial_wind_speed=25.0, initial_amplitude=0.0,
                     real_time_factor=200.0, turbulence_intensity=0.1)
    assert spin_until(ex, lambda: node.rt.sim_time_s > 300.0, timeout=30)
    assert node.rt.modal_amplitude() * node.rt.params.span > 1e-3  # metres: buffeted
    assert node.diagnostics().values['turbulence_intensity'] == 0.1
    node.close()
    still, ex2 = _node(ros_context, initial_wind_speed=25.0, initial_amplitude=0.0,
                       real_time_factor=200.0)
    assert spin_until(ex2, lambda: still.rt.sim_time_s > 300.0, timeout=30)
    assert still.rt.modal_amplitude() == 0.0
    still.close()


def test_record_takes_the_sensor_topics_by_default(ros_context, tmp_path):
    """`bridge-sim record` without --topics records the sensors' sensors/<name>/imu, whose
    names depend on the node's configuration (and not a look-alike of another depth)."""
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.recorder import Recorder
    from msgs_adapter.mcap import BagWriter, read_messages

    node, ex = _node(ros_context, sensors=True, sensor_rate=25.0, initial_wind_speed=30.0,
                     real_time_factor=5.0)
    rec_node = Node('recorder', context=ros_context)
    other = rec_node.create_publisher(Imu, 'sensors/a/b/imu', 10)  # not a sensor topic
    ex.add_node(rec_node)
    writer = BagWriter(tmp_path / 'bag')
    seen = []
    rec = Recorder(rec_node, writer, discovery_period_s=0.05,
                   on_new_topic=lambda t, typ: seen.append((t, typ)))
    assert spin_until(ex, lambda: len(seen) >= 3 and writer.message_count > 300, timeout=20)
    other.publish(Imu())
    rec.destroy()
    writer.close()
    node.close()
    topics = {m.topic for m in read_messages(tmp_path / 'bag')}
    assert {'/sensors/quarter/imu', '/sensors/mid/imu', '/sensors/three_quarter/imu'} <= topics
    assert '/sensors/a/b/imu' not in topics
    assert ('/sensors/mid/imu', 'sensor_msgs/msg/Imu') in seen


def test_imu_frames_follow_frame_and_namespace_and_poses_are_data(ros_context, tmp_path):
    """Issue 29.6: in namespace /b1 with frame_id 'deck' the Imu frames are
    'b1/deck/sensor_<name>', and each sensor's pose in the deck frame is a latched
    geometry_msgs/TransformStamped on sensors/<name>/transform: parent 'deck', child the
    Imu frame, x = the station the description gives [m], identity rotation. A
    subscriber that joins late gets them (transient local), and the bag has them (read
    back with rosbags)."""
    import json

    from geometry_msgs.msg import TransformStamped
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import Imu
    from std_msgs.msg import String

    bag = tmp_path / 'run'
    node, ex = _node(ros_context, ns='/b1', sensors=True, frame_id='deck',
                     sensor_stations=[0.3, 0.45], real_time_factor=5.0,
                     record_path=str(bag))
    lis = Node('frames_listener', namespace='/b1', context=ros_context)
    ex.add_node(lis)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    desc, imu = [], {}
    lis.create_subscription(String, 'bridge/description', lambda m: desc.append(m.data),
                            latched)
    names = list(node.imu.names)
    for n in names:
        lis.create_subscription(Imu, f'sensors/{n}/imu',
                                lambda m, n=n: imu.setdefault(n, m), 100)
    assert spin_until(ex, lambda: desc and len(imu) == len(names), timeout=20)
    stations = {s['name']: s['position_m'] for s in json.loads(desc[-1])['sensors']}
    assert set(stations) == set(names) and len(names) == 2
    for n, m in imu.items():
        assert m.header.frame_id == f'b1/deck/sensor_{n}'
    poses = {}  # subscribed after the poses went out: transient local delivers them
    for n in names:
        lis.create_subscription(TransformStamped, f'sensors/{n}/transform',
                                lambda m, n=n: poses.setdefault(n, m), latched)
    assert spin_until(ex, lambda: len(poses) == len(names), timeout=10), poses
    for n, t in poses.items():
        assert (t.header.frame_id, t.child_frame_id) == ('deck', f'b1/deck/sensor_{n}')
        tr, q = t.transform.translation, t.transform.rotation
        assert (tr.x, tr.y, tr.z) == (stations[n], 0.0, 0.0)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    node.close()
    node.destroy_node()
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith('/transform')]
        got = {reader.deserialize(raw, c.msgtype).child_frame_id
               for c, _, raw in reader.messages(connections=conns)}
    assert got == {f'b1/deck/sensor_{n}' for n in names}
