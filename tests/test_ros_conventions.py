"""ROS 2 conventions, second step (issue 23), on real rclpy and DDS: live parameter types,
REP 145 accelerometers, remapped names in the in-process recording."""
from __future__ import annotations

from pathlib import Path

import pytest

from support.ros import bridge_node, spin_until

pytestmark = pytest.mark.ros


def _set_over_service(ctx, ex, node_fqn: str, name: str, value):
    """What `ros2 param set NODE NAME VALUE` does: a SetParameters request over DDS with
    the value's own type (an integer stays INTEGER). Returns the SetParametersResult."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.node import Node

    cli_node = Node('param_cli', context=ctx)
    ex.add_node(cli_node)
    client = cli_node.create_client(SetParameters, f'{node_fqn}/set_parameters')
    assert spin_until(ex, client.service_is_ready, timeout=10)
    if isinstance(value, bool):
        pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, int):
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    elif isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                           value=pv)]))
    assert spin_until(ex, future.done, timeout=10)
    ex.remove_node(cli_node)
    cli_node.destroy_node()
    return future.result().results[0]


def test_live_integer_for_a_float_parameter_is_taken_as_that_float(ros_context):
    """Issue 23.3: `ros2 param set /bridge_sim real_time_factor 20` sends an INTEGER; it
    is taken as 20.0 (as at start), range checks still apply, a string is still refused
    and an integer parameter keeps its type."""
    from rclpy.parameter import Parameter

    node, ex = bridge_node(ros_context)
    try:
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 20)
        assert res.successful, res.reason
        assert node.pacer.real_time_factor == 20.0
        p = node.get_parameter('real_time_factor')
        assert p.type_ == Parameter.Type.DOUBLE and p.value == 20.0
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'marker_exaggeration', 3)
        assert res.successful and node.out.marker_exaggeration == 3.0
        # still range-checked once converted: 0 is below 0.001
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 0)
        assert not res.successful and node.pacer.real_time_factor == 20.0
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 'fast')
        assert not res.successful and 'type' in res.reason.lower()
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'turbulence_seed', 7)
        assert res.successful
        assert node.get_parameter('turbulence_seed').type_ == Parameter.Type.INTEGER
    finally:
        node.close()


def _imu_listener(ctx, ex, topic, box):
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    lis = Node('imu_listener', context=ctx)
    lis.create_subscription(Imu, topic, box.append, 1000)
    ex.add_node(lis)
    return lis


def test_imu_carries_gravity_by_default_and_a_parameter_removes_it(ros_context):
    """Issue 23.4, REP 145: at rest (no wind, no initial amplitude) the mid-span reading
    is +9.80665 m/s^2 on z up; `sensor_remove_gravity` (live) gives the dynamics alone,
    near 0; /diagnostics says which, so readers of a recording subtract the right value.
    Tolerance 0.01 m/s^2: the sensor noise at 100 Hz is sqrt(D^2 f/2) = 1.8e-3 m/s^2
    (D = 2.5e-4 m/s^2/sqrt(Hz)), so 0.01 is 5.6 sigma of one sample."""
    from rclpy.parameter import Parameter

    from bridge_sim.sim.frame import Diag
    from msgs_adapter.ros_msgs import ns_from_time

    node, ex = bridge_node(ros_context, sensors=True, sensor_stations=[0.5],
                           initial_amplitude=0.0, real_time_factor=10.0)
    got: list = []
    _imu_listener(ros_context, ex, '/sensors/mid/imu', got)
    try:
        assert spin_until(ex, lambda: len(got) >= 50, timeout=20)
        z = [m.linear_acceleration.z for m in got]
        assert max(abs(v - 9.80665) for v in z) < 0.01, z[:5]
        assert node.diagnostics().values[Diag.SENSOR_GRAVITY] == 9.80665
        res = node.set_parameters([Parameter('sensor_remove_gravity', value=True)])[0]
        assert res.successful, res.reason
        assert node.diagnostics().values[Diag.SENSOR_GRAVITY] == 0.0
        switch_ns = node.stamp_ns()  # samples stamped after this are published after it
        after = lambda: [m.linear_acceleration.z for m in got  # noqa: E731
                         if ns_from_time(m.header.stamp) > switch_ns]
        assert spin_until(ex, lambda: len(after()) >= 50, timeout=20)
        assert max(abs(v) for v in after()) < 0.01, after()[:5]
    finally:
        node.close()


def _recorded_topics(bag) -> dict[str, int]:
    """{topic: messages} of a bag, read with the mcap package's own reader."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    (f,) = bag.glob('*.mcap')
    with open(f, 'rb') as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def test_in_process_recording_stores_remapped_and_namespaced_names(ros_context, tmp_path):
    """Issue 23.6: `-r deck/points:=/cloud` (and an Imu remap) under namespace /b1: the
    recording stores the names on the wire, /cloud and /b1/deck/displacement, as a
    `ros2 bag record` of the graph would; a subscriber on /cloud gets the points."""
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64

    bag = tmp_path / 'remapped'
    node, ex = bridge_node(
        ros_context, ns='/b1', record_path=str(bag), sensors=True, sensor_stations=[0.5],
        real_time_factor=5.0,
        cli_args=['--ros-args', '-r', 'deck/points:=/cloud',
                  '-r', 'sensors/mid/imu:=accel/mid', '-r', 'wind/speed:=/weather/wind'])
    lis = Node('cloud_listener', context=ros_context)
    got = []
    lis.create_subscription(PointCloud2, '/cloud', got.append, 10)
    ex.add_node(lis)
    wind = lis.create_publisher(Float64, '/weather/wind', 10)
    assert spin_until(ex, lambda: len(got) >= 5, timeout=20)

    def blow():
        wind.publish(Float64(data=30.0))
        return node.rt.wind == 30.0

    assert spin_until(ex, blow, timeout=10)
    node.close()
    topics = _recorded_topics(bag)
    assert topics.get('/cloud', 0) >= 5
    assert '/b1/deck/points' not in topics
    assert topics.get('/b1/deck/displacement', 0) >= 5
    assert topics.get('/b1/accel/mid', 0) > 0 and '/b1/sensors/mid/imu' not in topics
    assert '/diagnostics' in topics and topics.get('/weather/wind', 0) >= 1


def test_lockstep_with_an_external_clock(ros_context):
    """Issue 23.2: with use_sim_time:=true the node follows another node's /clock (a real
    rosgraph_msgs/Clock publisher on DDS): after each clock time it has advanced exactly
    to it (the times are whole steps from the first, so to the nanosecond), no message
    carries a stamp past the latest clock time, it waits while the clock stands still,
    ignores a clock that goes back, and puts no /clock of its own on the graph."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2

    from msgs_adapter import ros_msgs as rm

    node, ex = bridge_node(ros_context, use_sim_time=True, real_time_factor=1.0)
    ext = Node('external_sim', context=ros_context)
    clock = ext.create_publisher(Clock, '/clock', 10)
    stamps: list[int] = []
    ext.create_subscription(PointCloud2, 'deck/points',
                            lambda m: stamps.append(rm.ns_from_time(m.header.stamp)), 100)
    ex.add_node(ext)
    dt_ns = round(node.rt.time_step * 1e9)
    t0 = 1_000 * 10**9
    try:
        assert spin_until(ex, lambda: clock.get_subscription_count() > 0, timeout=10)
        assert node.count_publishers('/clock') == 1  # only the external one
        latest = 0
        for k in (0, 25, 26, 100, 100, 400):  # 0.5 s, then one step, a long stride, ...
            latest = t0 + k * dt_ns
            clock.publish(rm.clock_msg(latest))
            assert spin_until(ex, lambda t=latest: node.stamp_ns() == t, timeout=10), \
                (k, node.stamp_ns() - latest)
            ticks = node.ticks
            assert spin_until(ex, lambda n=ticks: node.ticks > n + 5, timeout=5)
            assert node.stamp_ns() == latest  # the clock stood still: so did the bridge
            assert max(stamps, default=0) <= latest
        clock.publish(rm.clock_msg(t0 + 50 * dt_ns))  # back: a restarted replay
        ticks = node.ticks
        assert spin_until(ex, lambda: node.ticks > ticks + 5, timeout=5)
        assert node.stamp_ns() == latest and node.follower.went_back >= 1
        assert stamps and max(stamps) <= latest and stamps == sorted(set(stamps))
        node._publish_diagnostics()  # counts the /clock publishers
        vals = node.diagnostics().values
        assert vals['clock'].startswith('following') and vals['clock_publishers'] == 1
    finally:
        node.close()


def test_clock_is_published_by_default_and_stamps_are_on_it(ros_context):
    """Issue 23.2: by default the node publishes /clock, and every deck stamp is a time
    that /clock carried no later than the message (the tick's clock goes out first)."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2

    from msgs_adapter import ros_msgs as rm

    node, ex = bridge_node(ros_context, real_time_factor=10.0)
    lis = Node('timeline_listener', context=ros_context)
    clocks: list[int] = []
    late: list[int] = []

    def on_points(m):
        s = rm.ns_from_time(m.header.stamp)
        if clocks and s > clocks[-1]:
            late.append(s - clocks[-1])

    lis.create_subscription(Clock, '/clock', lambda m: clocks.append(rm.ns_from_time(m.clock)),
                            100)
    lis.create_subscription(PointCloud2, 'deck/points', on_points, 100)
    ex.add_node(lis)
    try:
        assert spin_until(ex, lambda: len(clocks) > 50, timeout=20)
        assert node.count_publishers('/clock') == 1
        assert not late, late[:5]
        assert clocks == sorted(clocks)
    finally:
        node.close()


def test_publish_clock_false_without_use_sim_time_is_refused(ros_context):
    from bridge_sim.errors import BridgeSimError

    with pytest.raises(BridgeSimError, match=r'publish_clock:=false .* use_sim_time:=true'):
        bridge_node(ros_context, publish_clock=False)


def _sockets(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address:port) of every UDP and TCP socket of process ``pid``."""
    from support.ros import sockets_of

    return sockets_of(pid)


def test_a_running_node_has_every_socket_on_loopback(subprocess_env, ros_context):
    """Issue 23.8: `bridge-sim run` under the shipped profile and LOCALHOST (what run.sh
    sets): every UDP and TCP socket of the process, discovery, data and send sockets
    alike, is bound to 127.0.0.1 (none on 0.0.0.0, an external address or a multicast
    group), and a LOCALHOST node in this process still discovers it and gets its data."""
    import shutil
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    if shutil.which('ss') is None:
        pytest.skip('ss (iproute2) is not installed')
    env = dict(subprocess_env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    assert 'fastdds_localhost.xml' in env['FASTDDS_DEFAULT_PROFILES_FILE']
    proc = subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'run'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lis = Node('loopback_listener', context=ros_context)
    got = []
    lis.create_subscription(PointCloud2, '/deck/points', got.append, 10)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(lis)
    try:
        assert spin_until(ex, lambda: len(got) >= 5, timeout=60), 'no data from the node'
        time.sleep(0.5)  # every transport is up once data flows
        socks = _sockets(proc.pid)
        assert len(socks) >= 3, socks  # discovery and data, at least
        off = [s for s in socks if not s[1].startswith('127.0.0.1:')]
        assert not off, f'sockets off loopback: {off} (all: {socks})'
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
        lis.destroy_node()
    assert proc.returncode == 130  # the signal rule (docs/hardening.md)


def test_loopback_discovery_only_replaces_localhost_under_the_shipped_profile(tmp_path):
    from bridge_sim.ros.lifecycle import loopback_discovery

    profile = Path(__file__).resolve().parent.parent / 'bridge_sim' / 'config' / \
        'fastdds_localhost.xml'

    other = tmp_path / 'other.xml'
    other.write_text('<dds/>')
    cases = [({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)}, 'SYSTEM_DEFAULT'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile),
               'FASTDDS_DEFAULT_PROFILES_FILE': str(profile)}, 'SYSTEM_DEFAULT'),
             # Fast DDS 2.14 does not read FASTDDS_: that one alone opens nothing
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'FASTDDS_DEFAULT_PROFILES_FILE': str(profile)}, 'LOCALHOST'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'FASTRTPS_DEFAULT_PROFILES_FILE': str(other),
               'FASTDDS_DEFAULT_PROFILES_FILE': str(profile)}, 'LOCALHOST'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'FASTDDS_DEFAULT_PROFILES_FILE': str(other)}, 'LOCALHOST'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
               'FASTDDS_DEFAULT_PROFILES_FILE': str(profile)}, 'SUBNET'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'RMW_IMPLEMENTATION':
               'rmw_cyclonedds_cpp', 'FASTDDS_DEFAULT_PROFILES_FILE': str(profile)},
              'LOCALHOST'),
             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, 'LOCALHOST')]
    for env, want in cases:
        env = dict(env)
        changed = want != env['ROS_AUTOMATIC_DISCOVERY_RANGE']
        assert loopback_discovery(env) == changed
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == want


def test_a_keep_last_5_sensor_data_subscriber_gets_the_samples_at_the_defaults(
        subprocess_env, ros_context):
    """Issue 23.5: at the defaults (100 Hz sensors, 50 Hz ticks, factor 1: two samples per
    sensor per tick) a standard sensor-data subscriber (best effort, keep last 5) in
    another process receives the samples: over 3 s, in order, none twice, each on the
    10 ms grid of bridge time. What share of them it receives depends on how busy the
    machine is (best effort: 100 % idle at factor 1 and 2, 64 % at 5, 44 % at 10; the
    fresh-clone suite run under load 15-21 saw less than 99 % at factor 1), so it is
    benchmarks/bench_sensor_delivery.py's figure (docs/ros-conventions.md), not this
    test's."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    from msgs_adapter.ros_msgs import ns_from_time

    assert qos_profile_sensor_data.depth == 5
    proc = subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'run',
                             '--ros-args', '-p', 'sensors:=true'], env=subprocess_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lis = Node('sensor_data_listener', context=ros_context)
    stamps: list[int] = []
    lis.create_subscription(Imu, '/sensors/mid/imu',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)),
                            qos_profile_sensor_data)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(lis)
    try:
        assert spin_until(ex, lambda: len(stamps) > 10, timeout=60)
        first = len(stamps)
        end = time.monotonic() + 3.0
        spin_until(ex, lambda: time.monotonic() > end, timeout=10)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
        lis.destroy_node()
    got = stamps[first:]
    assert len(got) > 10 and got == sorted(set(got))
    assert all((s - got[0]) % 10_000_000 == 0 for s in got)  # one sample per 10 ms
