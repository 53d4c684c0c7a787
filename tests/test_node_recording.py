"""In-process recording by the node (parameter record_path): every published message
is in the bag, equal, in order, with the right stamps, and readable by mcap's reader."""
import numpy as np
import pytest

from support.disk import small_disk
from support.ros import spin_until

pytestmark = pytest.mark.ros


def test_node_records_what_it_publishes(ros_context, tmp_path):
    from mcap.reader import make_reader
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64, Float64MultiArray

    from bridge_sim.ros.node import make_node
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.ros_msgs import displacement_from_msg, ns_from_time

    bag = tmp_path / 'run'
    node = make_node(ros_context, parameter_overrides=[
        Parameter('record_path', value=str(bag)),
        Parameter('real_time_factor', value=200.0),
        Parameter('initial_wind_speed', value=39.0),
        Parameter('publish_clock', value=True)])
    lis = Node('listener', context=ros_context)
    got = {'disp': [], 'amp': [], 'pts': []}
    lis.create_subscription(Float64MultiArray, 'deck/displacement',
                            lambda m: got['disp'].append(displacement_from_msg(m).copy()), 50)
    lis.create_subscription(Float64, 'deck/modal_amplitude',
                            lambda m: got['amp'].append(m.data), 50)
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda m: got['pts'].append(ns_from_time(m.header.stamp)), 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(lis)
    assert spin_until(ex, lambda: len(got['amp']) > 60, timeout=20)
    node.timer.cancel()  # stop publishing, then let the last messages arrive
    from rclpy.serialization import deserialize_message

    last = deserialize_message(node.out.last['deck/modal_amplitude'], Float64).data
    assert spin_until(ex, lambda: got['amp'][-1] == last and len(got['pts']) == len(got['amp']),
                      timeout=5)
    start_ns = node.start_ns
    node.close()
    node.destroy_node()

    rec = {}
    for m in read_messages(bag):
        rec.setdefault(m.topic, []).append(m)
    amp = [m.decode().data for m in rec['/deck/modal_amplitude']]
    disp = [displacement_from_msg(m.decode()) for m in rec['/deck/displacement']]
    pts = [ns_from_time(m.decode().header.stamp) for m in rec['/deck/points']]
    clock = [ns_from_time(m.decode().clock) for m in rec['/clock']]
    # The listener may miss the first messages (before DDS matched it); what it got is
    # a contiguous run of what was recorded, bit for bit, in the same order.
    k = amp.index(got['amp'][0])
    assert amp[k:k + len(got['amp'])] == got['amp']
    for a, b in zip(disp[k:], got['disp']):
        np.testing.assert_array_equal(a, b)
    assert pts[k:k + len(got['pts'])] == got['pts']
    # stamps: epoch-anchored simulation time, strictly increasing, equal to /clock
    assert pts == clock
    assert np.all(np.diff(pts) > 0)
    assert pts[0] >= start_ns and 1.6e18 < pts[0] < 4.1e18
    log_times = [m.log_time_ns for m in rec['/deck/points']]
    assert np.all(np.diff(log_times) >= 0)
    assert '/diagnostics' in rec and '/msm/amplitude' in rec and '/msm/steady_amplitude' in rec

    # mcap's own reader agrees on the counts
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    by_topic = {summary.channels[c].topic: n
                for c, n in summary.statistics.channel_message_counts.items()}
    assert by_topic['/deck/points'] == len(pts)


def test_recorded_qos_is_what_each_publisher_offers(ros_context, tmp_path):
    """Issue 29.7: every topic's offered_qos_profiles in the bag is what its publisher
    offers in the graph (the Imu topics' depth follows the factor: 18 at factor 2, not
    rclpy's default 10), and wind/speed, which the node only subscribes to, carries the
    wind publisher's own profile, not one made up. Read back by mcap's and rosbags'
    readers, not ours."""
    import yaml
    from mcap.reader import make_reader
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from std_msgs.msg import Float64

    from bridge_sim.ros.node import make_node

    bag = tmp_path / 'run'
    node = make_node(ros_context, parameter_overrides=[
        Parameter('record_path', value=str(bag)), Parameter('sensors', value=True),
        Parameter('real_time_factor', value=2.0)])
    gust = Node('gust', context=ros_context)
    wind_qos = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    pub = gust.create_publisher(Float64, 'wind/speed', wind_qos)
    gust.create_timer(0.05, lambda: pub.publish(Float64(data=30.0)))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(gust)
    imu = dict(node.imu._full)  # sensor name -> its topic's full name
    assert spin_until(ex, lambda: node.imu.published > 30 and node.recorder.writer.counts()
                      .get('/wind/speed', 0) > 2, timeout=30)
    # reliability and durability as the graph shows them to another node; the depth is
    # not discovered (the graph says 0): the publisher's own
    offered = {}
    pubs = {**{t: node.imu._pubs[n] for n, t in imu.items()},
            **{node.out._fqn[t]: p for t, p in node.out.pub.items()}}
    for topic in [*imu.values(), '/deck/points', '/bridge/description', '/clock']:
        infos = gust.get_publishers_info_by_topic(topic)
        assert len(infos) == 1, (topic, infos)
        q = infos[0].qos_profile
        offered[topic] = (pubs[topic].qos_profile.depth, q.reliability.name.lower(),
                          q.durability.name.lower())
    wind_seen = node.get_publishers_info_by_topic('/wind/speed')[0].qos_profile
    node.close()
    node.destroy_node()
    gust.destroy_node()

    with open(next(bag.glob('*.mcap')), 'rb') as f:
        channels = make_reader(f).get_summary().channels.values()
    stored = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles']) for c in channels}
    for topic, q in offered.items():
        (got,) = stored[topic]
        assert (got['depth'], got['reliability'], got['durability']) == q, topic
    depths = {stored[t][0]['depth'] for t in imu.values()}
    # sensor_rate 100 Hz x factor 2 / publish_rate 50 Hz = 4 samples a tick: 2 x 4 + 10
    assert depths == {18}, depths
    assert stored['/bridge/description'][0]['durability'] == 'transient_local'
    # wind/speed: the gust node's profile as the graph gives it (rosbag2 stores the same),
    # depth and history undiscovered, not rclpy's reliable default
    (wind,) = stored['/wind/speed']
    assert (wind['reliability'], wind['durability']) == ('best_effort', 'volatile'), wind
    assert (wind['depth'], wind['history']) == (wind_seen.depth,
                                                wind_seen.history.name.lower()), wind
    with Reader(bag) as reader:  # rosbags: metadata.yaml and the channels agree
        by_topic = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert set(by_topic) == set(stored)
    assert by_topic['/wind/speed'][0].reliability.name.lower() == 'best_effort'
    assert {by_topic[t][0].depth for t in imu.values()} == {18}


@pytest.fixture
def full_disk(tmp_path):
    """A 512 KiB tmpfs (a real full disk); skipped where mounting is not permitted."""
    d = tmp_path / 'disk'
    with small_disk(d, '512k') as how:
        if how == 'none':
            pytest.skip('cannot mount a tmpfs here (needs root)')
        yield d


def test_full_disk_stops_recording_not_the_simulation(ros_context, full_disk):
    """Issue 12.2: the node keeps simulating and publishing, /diagnostics says ERROR and
    names the recording, and the bag stays readable up to its last chunk."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    from bridge_sim.ros.node import make_node
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.ros_msgs import diagnostics_values

    bag = full_disk / 'run'
    node = make_node(ros_context, parameter_overrides=[
        Parameter('record_path', value=str(bag)), Parameter('real_time_factor', value=200.0),
        Parameter('initial_wind_speed', value=39.0)])
    lis = Node('listener', context=ros_context)
    amp, diag = [], []
    lis.create_subscription(Float64, 'deck/modal_amplitude', lambda m: amp.append(m.data), 50)
    lis.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(lis)
    # the deck topics at 50 Hz (about 0.3 MB/s compressed) fill 512 KiB within seconds
    assert spin_until(ex, lambda: node.recording_error is not None, timeout=60)
    n = len(amp)
    assert spin_until(ex, lambda: len(amp) > n + 20, timeout=10)  # still publishing
    assert spin_until(ex, lambda: diag and next(iter(
        diagnostics_values(diag[-1]).values()))['level'] == 2, timeout=10)
    d = next(iter(diagnostics_values(diag[-1]).values()))
    assert d['recording'] == 'stopped' and str(bag) in d['message']
    assert not node.rt.diverged
    node.close()  # must not raise after the failure
    node.destroy_node()
    got = list(read_messages(bag))
    assert len(got) > 10 and all(m.topic.startswith('/') for m in got)
