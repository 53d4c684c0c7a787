"""A hostile ROS peer cannot stop a node (issue 31.1): raw CDR garbage on every topic the
bridge node and the monitor subscribe, published by a real rclpy peer (a publisher's
``publish(bytes)`` sends the bytes as they are), is dropped, counted in /diagnostics
('peer_failures') and warned about; the node goes on and still takes good messages.
On both executors (ros.lifecycle.make_executor)."""
import math
import re
import time

import pytest

from support.ros import wait_until

#: a deadline against a hang only: every wait below is for an event
HANG_S = 120

pytestmark = pytest.mark.ros
RAW = re.compile('[\x00-\x1f\x7f-\x9f]')

# b'' and 2 bytes do not deserialize as a Float64 or an Imu; a Float64 is 12 bytes of CDR
# and the middleware refuses longer ones, an Imu takes any length (frame_id is unbounded)
GARBAGE = (b'', b'\x00\x01', b'\x00\x01\x00\x00\xff\xff')
IMU_GARBAGE = GARBAGE + (b'\x00\x01\x00\x00' + b'\xff' * 400, b'\x01\x00\x00\x00' * 3)


class Peer:
    """A node on its own context (another participant, as another process would be)."""

    def __init__(self, domain_id):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node('hostile_peer', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.diag = []

    def listen_diagnostics(self):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 50)

    def last_values(self, prefix: str) -> dict | None:
        from msgs_adapter.ros_msgs import diagnostics_values

        for msg in reversed(self.diag):
            for name, vals in diagnostics_values(msg).items():
                if name.startswith(prefix):
                    return vals
        return None

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _session(domain_id, node_factory, executor):
    from bridge_sim.ros.lifecycle import RosSession, make_executor

    ros = RosSession(signals=False, domain_id=domain_id).__enter__()
    node = node_factory(ros.context)
    ros._executor = make_executor(ros.context, executor)  # the kind under test
    ros.add(node)
    return ros, node


def _send_until(ros, peer, sends, until, timeout=None):
    """Best-effort subscriptions may lose a message on a loaded machine: send again until
    ``until()``; each round sends every message of ``sends`` ((publisher, data) pairs)."""
    deadline = time.monotonic() + (HANG_S if timeout is None else timeout)
    while time.monotonic() < deadline and not until():
        for pub, data in sends:
            pub.publish(data)
        _spin_both(ros, peer, until, 0.3)
    return bool(until())


def _spin_both(ros, peer, until, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if until():
            return True
        assert ros.spin(timeout_s=0.05) == 'timeout', 'the node stopped'
        peer.ex.spin_once(timeout_sec=0.01)
    return bool(until())

def _goes_on_and_reports(ros, peer, mon, wind, sources):
    """After the garbage: the monitor takes a good wind, counted failures came from
    exactly ``sources``, and its /diagnostics report the guard's total."""
    from std_msgs.msg import Float64
    c = mon.guard.counts
    assert _send_until(ros, peer, [(wind, Float64(data=12.5))], lambda: mon.wind == 12.5)
    assert set(c) == sources, c
    assert _spin_both(ros, peer, lambda: (peer.last_values('bridge_sim_monitor') or {})
                      .get('peer_failures') == str(mon.guard.total), HANG_S), \
        peer.last_values('bridge_sim_monitor')



@pytest.mark.parametrize('executor', ['events', 'single'])
def test_garbage_on_wind_speed_is_counted_and_the_bridge_goes_on(domain_id, executor):
    from std_msgs.msg import Float64

    from bridge_sim.ros.lifecycle import executor_kind
    from bridge_sim.ros.node import BridgeNode

    peer = Peer(domain_id)
    ros, node = _session(domain_id, lambda ctx: BridgeNode(context=ctx), executor)
    assert executor_kind(ros.executor) == executor
    try:
        peer.listen_diagnostics()
        pub = peer.node.create_publisher(Float64, 'wind/speed', 10)
        assert wait_until(lambda: pub.get_subscription_count() > 0, HANG_S)
        assert _send_until(ros, peer, [(pub, d) for d in GARBAGE],
                           lambda: node.guard.total >= len(GARBAGE)), node.guard.counts
        assert set(node.guard.counts) == {'wind/speed'}
        assert 'wind/speed' in node.guard.last
        ticks = node.ticks
        # a good message after the garbage is heard
        assert _send_until(ros, peer, [(pub, Float64(data=37.0))],
                           lambda: node.rt.wind == 37.0)
        assert _spin_both(ros, peer, lambda: node.ticks > ticks + 5, HANG_S)
        node._publish_diagnostics()
        assert _spin_both(ros, peer, lambda: (peer.last_values('bridge_sim') or {}).get(
            'peer_failures') == str(node.guard.total), HANG_S), peer.last_values('bridge_sim')
        assert 'wind/speed' in peer.last_values('bridge_sim')['peer_failure_last']
    finally:
        node.close()
        ros.__exit__(None, None, None)
        peer.close()


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_garbage_on_clock_leaves_a_use_sim_time_bridge_following_the_clock(domain_id,
                                                                          executor):
    """rclpy decodes /clock itself (TimeSource): an undecodable one is dropped inside rclpy
    (an rcutils error line), the node follows the good ones that come next."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from bridge_sim.ros.node import BridgeNode

    peer = Peer(domain_id)
    ros, node = _session(domain_id, lambda ctx: BridgeNode(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('publish_clock', value=False)]),
        executor)
    try:
        pub = peer.node.create_publisher(Clock, '/clock', 10)
        assert wait_until(lambda: pub.get_subscription_count() > 0, HANG_S)
        for data in GARBAGE:
            pub.publish(data)
        for k in range(1, 40):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = 1000 + k // 10, (k % 10) * 100_000_000
            pub.publish(msg)
            _spin_both(ros, peer, lambda: False, 0.05)
        assert _spin_both(ros, peer, lambda: node.rt.sim_time_s > 2.0, HANG_S), \
            node.rt.sim_time_s
    finally:
        node.close()
        ros.__exit__(None, None, None)
        peer.close()


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_garbage_on_imu_and_wind_is_counted_and_the_monitor_goes_on(domain_id, executor):
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    from bridge_sim.ros.monitor import MonitorNode

    peer = Peer(domain_id)
    imu = peer.node.create_publisher(Imu, 'sensors/s1/imu', 10)
    ros, mon = _session(domain_id, lambda ctx: MonitorNode(context=ctx), executor)
    try:
        peer.listen_diagnostics()
        wind = peer.node.create_publisher(Float64, 'wind/speed', 10)
        assert _spin_both(ros, peer, lambda: imu.get_subscription_count() > 0
                          and wind.get_subscription_count() > 0, HANG_S)
        c = mon.guard.counts
        sends = [(imu, d) for d in IMU_GARBAGE] + [(wind, d) for d in GARBAGE]
        assert _send_until(ros, peer, sends, lambda: c.get('sensor s1', 0) >= len(IMU_GARBAGE)
                           and c.get('wind/speed', 0) >= len(GARBAGE)), c
        _goes_on_and_reports(ros, peer, mon, wind, {'wind/speed', 'sensor s1'})
    finally:
        mon.close()
        ros.__exit__(None, None, None)
        peer.close()


def test_monitoring_topics_are_advertised_only_with_the_sensors_on(ros_context):
    """Issue 29.9: publishers exist only for what the configuration publishes."""
    from rclpy.parameter import Parameter

    from support.ros import bridge_node

    def published(node):
        return {name for name, _ in node.get_publisher_names_and_types_by_node(
            node.get_name(), node.get_namespace())}

    node, ex = bridge_node(ros_context, time_step=0.005)  # a step rate above sensor_rate
    try:
        names = published(node)
        assert '/deck/displacement' in names
        assert not {'/monitoring/alarm', '/monitoring/psd'} & names, names
        assert node.set_parameters([Parameter('sensors', value=True)])[0].successful
        assert {'/monitoring/alarm', '/monitoring/psd'} <= published(node)
        assert node.set_parameters([Parameter('sensors', value=False)])[0].successful
        assert not {'/monitoring/alarm', '/monitoring/psd'} & published(node)
    finally:
        node.close()


# --- a hostile WebSocket client on the Foxglove server --------------------------------
def _ws_garbage():
    import json

    def j(doc):
        return 1, json.dumps(doc).encode()

    return {
        'text_not_json': (1, b'{"op": '),
        'text_not_utf8': (1, b'\xff\xfe\x00'),
        'json_not_an_object': (1, b'[1, 2, 3]'),
        'unknown_op': j({'op': 'selfDestruct'}),
        'subscribe_ids_of_every_type': j({'op': 'subscribe', 'subscriptions': [
            {'id': 'x', 'channelId': -1}, {'id': 2**70, 'channelId': 2**70},
            {'id': None}, 5]}),
        'subscribe_unknown_channel': j({'op': 'subscribe', 'subscriptions': [
            {'id': 1, 'channelId': 99999}]}),
        'subscribe_the_same_id_twice': j({'op': 'subscribe', 'subscriptions': [
            {'id': 3, 'channelId': 1}, {'id': 3, 'channelId': 1}]}),
        'unsubscribe_unknown': j({'op': 'unsubscribe', 'subscriptionIds': [12345, -1]}),
        'fetch_asset_etc_passwd': j({'op': 'fetchAsset', 'uri': 'file:///etc/passwd',
                                     'requestId': 1}),
        'json_nested_50000_deep': (1, b'[' * 50_000 + b']' * 50_000),
        'text_5_mb': (1, b'{"op": "subscribe", "subscriptions": [' + b', '.join(
            [b'{"id": 9, "channelId": 1}'] * 200_000) + b']}'),
        'binary_unknown_opcode': (2, b'\xff' + bytes(range(64))),
        'binary_message_on_unadvertised_channel': (2, b'\x01' + (7).to_bytes(4, 'little')
                                                   + b'junk'),
        'binary_empty': (2, b''),
    }


def test_a_hostile_websocket_client_leaves_the_foxglove_server_serving(capfd):
    """Issue 31.1 (WebSocket): a client that speaks the handshake and then sends garbage
    of every kind (frames that are not JSON, not UTF-8, unknown ops, ids of every type,
    JSON 50 000 deep, 5 MB, binary frames of unknown opcodes, fetchAsset of /etc/passwd),
    and a peer that is not a WebSocket client at all, leave the server up: a good client
    connecting after them is advertised the channel and receives the messages written; no
    asset is served, and no Python error escapes the server's callbacks."""
    import socket

    from bridge_sim.ros.foxglove_server import FoxgloveSink
    from support.foxglove_ws import FoxgloveClient

    class Recording(FoxgloveClient):
        def _frame(self):
            f = super()._frame()
            self.__dict__.setdefault('frames', []).append(f)
            return f

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    fox = FoxgloveSink(port=0)
    cdr = serialize_message(Float64(data=30.0))
    try:
        fox.write('/wind/speed', 'std_msgs/msg/Float64', cdr, 1)
        for raw in (b'\x00' * 4096, b'GET / HTTP/1.1\r\nHost: x\r\n\r\n',
                    b'GET / HTTP/1.1\r\nUpgrade: websocket\r\nSec-WebSocket-Key: !\r\n\r\n'):
            with socket.create_connection(('127.0.0.1', fox.port), timeout=5) as s:
                s.sendall(raw)
                try:
                    s.recv(4096)
                except OSError:
                    pass
        for name, (op, data) in _ws_garbage().items():
            bad = Recording('127.0.0.1', fox.port)
            try:
                bad.wait_for(lambda b=bad: b.by_topic, HANG_S)
                bad._send(op, data)
                bad.wait_for(lambda: False, 0.2)
                served = b''.join(d for _, d in getattr(bad, 'frames', []))
                assert b'root:' not in served, name  # /etc/passwd never served
            finally:
                bad.close()
        good = FoxgloveClient('127.0.0.1', fox.port)
        try:
            assert good.wait_for(lambda: '/wind/speed' in good.by_topic, HANG_S), good.by_topic
            sub = good.subscribe('/wind/speed')
            assert good.wait_for(lambda: fox.write('/wind/speed', 'std_msgs/msg/Float64',
                                                   cdr, 2) or any(
                s == sub for s, _, _ in good.messages), HANG_S), 'the server stopped serving'
            assert good.decoded(sub)[-1].data == 30.0
        finally:
            good.close()
    finally:
        fox.close()
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'Exception' not in err, err[-3000:]


def test_an_imu_message_larger_than_an_imu_can_be_is_refused_unkept(domain_id):
    """Issue 31.2: a 64 kB message on an Imu topic (an Imu is about 330 bytes and its frame
    id) is refused before the monitor keeps it (guard.MAX_BYTES), counted and warned
    about; a good sample after it is still taken."""
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.guard import MAX_BYTES
    from bridge_sim.ros.monitor import MonitorNode
    from bridge_sim.ros.sensors import imu_msg

    peer = Peer(domain_id)
    imu = peer.node.create_publisher(Imu, 'sensors/s1/imu', 10)
    ros, mon = _session(domain_id, lambda ctx: MonitorNode(context=ctx), 'single')
    try:
        assert _spin_both(ros, peer, lambda: imu.get_subscription_count() > 0, HANG_S)
        huge = b'\x00\x01\x00\x00' + bytes(64 * 1024)
        assert len(huge) > MAX_BYTES['sensor_msgs/msg/Imu']
        c = mon.guard.counts
        assert _send_until(ros, peer, [(imu, huge)], lambda: c.get('sensor s1', 0) >= 1), c
        assert f"more than the {MAX_BYTES['sensor_msgs/msg/Imu']}" in mon.guard.last
        assert not mon._pending['s1'].raw  # nothing of it kept
        good = imu_msg(5 * 10**9, 's1', 0.25, 1e-6)
        assert _send_until(ros, peer, [(imu, good)], lambda: mon._pending['s1'].raw), \
            'a good sample after the huge one was not taken'
    finally:
        mon.close()
        ros.__exit__(None, None, None)
        peer.close()


def test_garbage_on_clock_leaves_the_wind_publisher_and_the_recorder_going(domain_id,
                                                                           tmp_path):
    """Issue 31.1, the other /clock subscribers: `bridge-sim wind --follow-clock` (its own
    /clock subscription) and `bridge-sim record --use-sim-time` (rclpy's TimeSource) take
    raw CDR garbage on /clock and go on: the wind follows the good clock after it, and the
    recorder records a message stamped from it."""
    import rclpy
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from bridge_sim.physics.wind.profiles import constant
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.recorder import Recorder
    from bridge_sim.ros.wind_publisher import WindPublisher
    from msgs_adapter.mcap import BagWriter, read_messages

    peer = Peer(domain_id)
    ros = RosSession(signals=False, domain_id=domain_id, executor='single').__enter__()
    wind = WindPublisher(constant(20.0), 1e9, context=ros.context,
                         follow_clock=True, quiet=True, rate=50.0)
    ros.add(wind.node)
    wind.start()
    rec_node = ros.add(rclpy.create_node('bridge_recorder', context=ros.context,
                                         parameter_overrides=[Parameter('use_sim_time',
                                                                        value=True)]))
    writer = BagWriter(tmp_path / 'bag', log_time='sim')
    recorder = Recorder(rec_node, writer, topics=['probe'], use_sim_time=True)
    try:
        clock = peer.node.create_publisher(Clock, '/clock', 10)
        probe = peer.node.create_publisher(String, 'probe', 10)
        assert _spin_both(ros, peer, lambda: clock.get_subscription_count() >= 2
                          and 'probe' in str(recorder.subscriptions), HANG_S), \
            (clock.get_subscription_count(), recorder.subscriptions)
        for data in GARBAGE:
            clock.publish(data)
        _spin_both(ros, peer, lambda: False, 0.3)

        def tick(k):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = 1000 + k // 10, (k % 10) * 100_000_000
            return msg

        k = 0

        def more():
            nonlocal k
            k += 1
            clock.publish(tick(k))
            probe.publish(String(data=f'p{k}'))
            return wind.clock is not None and wind.sent > 0 and \
                writer.counts().get('/probe', 0) > 0

        assert _spin_both(ros, peer, more, HANG_S), (wind.clock, wind.sent, writer.counts())
        assert wind.clock >= 1000 * 10**9
    finally:
        recorder.destroy()
        writer.close()
        ros.__exit__(None, None, None)
        peer.close()
    stamps = [m.log_time_ns for m in read_messages(tmp_path / 'bag', topics=['/probe'])]
    assert stamps and min(stamps) >= 1000 * 10**9, stamps  # stamped from the good /clock


def test_hostile_remote_parameter_sets_and_service_storms_leave_the_bridge_going(domain_id):
    """Issue 31.1, services and parameters from another participant: parameter sets of
    the wrong type, NaN, inf, an int beyond int64's use, a 1 MB string, a 100 000-long
    array, unknown names, through the node's own parameter service (what `ros2 param set`
    sends), each refused with a reason; then 50 ~/pause and ~/reset calls, five at a
    time. The node answers every one and still ticks and takes a good set."""
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import SetBool, Trigger

    from bridge_sim.ros.node import BridgeNode

    def value(kind, **kw):
        return ParameterValue(type=kind, **kw)

    hostile = [
        ('real_time_factor', value(ParameterType.PARAMETER_STRING, string_value='fast')),
        ('real_time_factor', value(ParameterType.PARAMETER_DOUBLE, double_value=float('nan'))),
        ('real_time_factor', value(ParameterType.PARAMETER_DOUBLE, double_value=float('inf'))),
        ('max_wind_speed', value(ParameterType.PARAMETER_DOUBLE, double_value=-1e308)),
        ('n_intervals', value(ParameterType.PARAMETER_INTEGER, integer_value=2**63 - 1)),
        ('marker_exaggeration', value(ParameterType.PARAMETER_STRING,
                                      string_value='x' * 2**20)),
        ('marker_exaggeration', value(ParameterType.PARAMETER_DOUBLE_ARRAY,
                                      double_array_value=[1.0] * 100_000)),
        ('no such\nname\x1b[31m', value(ParameterType.PARAMETER_BOOL, bool_value=True)),
        ('sensor_remove_gravity', value(ParameterType.PARAMETER_BYTE_ARRAY,
                                        byte_array_value=[b'\xff'] * 1000)),
    ]
    peer = Peer(domain_id)
    ros, node = _session(domain_id, lambda ctx: BridgeNode(context=ctx), 'events')
    try:
        setp = peer.node.create_client(SetParameters, '/bridge_sim/set_parameters')
        pause = peer.node.create_client(SetBool, '/bridge_sim/pause')
        reset = peer.node.create_client(Trigger, '/bridge_sim/reset')
        assert _spin_both(ros, peer, lambda: setp.service_is_ready() and pause.service_is_ready()
                          and reset.service_is_ready(), HANG_S)

        def call(client, request):
            fut = client.call_async(request)
            assert _spin_both(ros, peer, fut.done, HANG_S), 'no answer'
            return fut.result()

        for name, v in hostile:
            res = call(setp, SetParameters.Request(parameters=[ParamMsg(name=name, value=v)]))
            assert len(res.results) == 1 and not res.results[0].successful, (name, res)
            assert res.results[0].reason, name
        assert node.get_parameter('real_time_factor').value == 1.0
        for k in range(10):  # in fives: a service keeps 10 requests (its QoS depth)
            futs = [pause.call_async(SetBool.Request(data=j % 2 == 0)) for j in range(3)]
            futs += [reset.call_async(Trigger.Request()) for _ in range(2)]
            assert _spin_both(ros, peer, lambda fs=futs: all(f.done() for f in fs), HANG_S), k
            assert all(f.result().success for f in futs)
        call(pause, SetBool.Request(data=False))
        ticks = node.ticks
        assert _spin_both(ros, peer, lambda: node.ticks > ticks + 5, HANG_S)
        good = ParamMsg(name='real_time_factor',
                        value=value(ParameterType.PARAMETER_DOUBLE, double_value=3.0))
        assert call(setp, SetParameters.Request(parameters=[good])).results[0].successful
        assert node.get_parameter('real_time_factor').value == 3.0
    finally:
        node.close()
        ros.__exit__(None, None, None)
        peer.close()


def _description(**sensor) -> str:
    """A bridge/description of the case study naming one sensor (``sensor``'s fields)."""
    import json

    from bridge_sim.physics.model.params import BridgeParams
    from support.sensors import description_text

    doc = json.loads(description_text(BridgeParams.case_study()))
    doc['sensors'] = [dict({'name': 'mid', 'position_m': 97.5, 'fraction': 0.5}, **sensor)]
    return json.dumps(doc)


#: what a hostile peer publishes on bridge/description (latched) to the monitor's twin:
#: raw CDR that is no String, a String declaring 2^31 bytes, one longer than a description
#: may be (refused unread), text that is no description, JSON nested 50 000 deep, and
#: sensor positions off the deck or absurd; each leaves the positions unknown, says why
#: (twin_stations) and is counted (peer_failures)
HOSTILE_DESCRIPTIONS = {
    'empty CDR': (b'', 'unreadable'),
    'two bytes': (b'\x00\x01', 'unreadable'),
    'length 2^31': (b'\x00\x01\x00\x00' + (2 ** 31).to_bytes(4, 'little') + b'abc\x00',
                    'unreadable'),
    'not JSON': ('bridge-sim: error: forged\n\x1b[31m', 'unreadable'),
    'nested 50 000 deep': ('[' * 50000 + ']' * 50000, 'unreadable'),
    'position 1e308': (_description(position_m=1e308), 'not inside the span'),
    'position -5 m': (_description(position_m=-5.0), 'not inside the span'),
    'position past the span': (_description(position_m=500.0), 'not inside the span'),
    'position 0 (a tower)': (_description(position_m=0.0), 'not inside the span'),
    'a newline in a name': (_description(name='mid\nbridge-sim: error: forged',
                                         position_m=-1.0), 'not inside the span'),
}


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_hostile_descriptions_and_winds_leave_the_monitors_twin_going(domain_id, executor,
                                                                       tmp_path):
    """The monitor with its twin (config_file) subscribes bridge/description too (the
    sensors' positions for the MAC): every hostile description above is counted, leaves
    the positions unknown with the reason in twin_stations (escaped: no raw control
    character), and a good one after them is used. A wind/speed reading that is no wind
    (NaN, negative, 250 m/s past every node's max_wind_speed, 1e308) is counted and not
    windowed; a good one is heard. The node goes on throughout."""
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64, String

    from bridge_sim.io.bridge import bridge_text
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.ros.monitor import MonitorNode

    design = tmp_path / 'design.yaml'
    design.write_text(bridge_text(BridgeParams.case_study(), ['the design']))
    peer = Peer(domain_id)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    desc = peer.node.create_publisher(String, 'bridge/description', latched)
    wind = peer.node.create_publisher(Float64, 'wind/speed', 10)
    ros, mon = _session(domain_id, lambda ctx: MonitorNode(context=ctx, parameter_overrides=[
        Parameter('config_file', value=str(design))]), executor)
    mon.twin.description_period_s = 0.0  # each parsed at once (the flood: the next test)
    try:
        peer.listen_diagnostics()
        assert _spin_both(ros, peer, lambda: desc.get_subscription_count() > 0
                          and wind.get_subscription_count() > 0, HANG_S)
        c = mon.guard.counts
        payloads = dict(HOSTILE_DESCRIPTIONS, oversize=('x' * (2 << 20), 'more than'))
        for k, (data, why) in enumerate(payloads.values()):
            msg = data if isinstance(data, bytes) else String(data=data)
            assert _send_until(ros, peer, [(desc, msg)],
                               lambda k=k: c.get('bridge/description', 0) > k), (k, c)
            if why != 'more than':  # refused unread: the positions are as they were
                assert mon.twin.stations is None and why in mon.twin.stations_why, \
                    (k, mon.twin.stations_why)
            assert not RAW.search(mon.guard.last) and not RAW.search(
                mon.twin.stations_why), mon.twin.stations_why
        assert _send_until(ros, peer, [(desc, String(data=_description()))],
                           lambda: mon.twin.stations == {'mid': 97.5}), mon.twin.stations_why
        bad_winds = (math.nan, -1.0, 250.0, 1e308)
        assert _send_until(ros, peer, [(wind, Float64(data=v)) for v in bad_winds],
                           lambda: c.get('wind/speed', 0) >= len(bad_winds)), c
        assert not mon.live.wind_u, 'a wind that is no wind was windowed'
        _goes_on_and_reports(ros, peer, mon, wind, {'bridge/description', 'wind/speed'})
    finally:
        mon.close()
        ros.__exit__(None, None, None)
        peer.close()


def test_a_flood_of_descriptions_costs_the_monitor_one_parse_a_period(domain_id, tmp_path):
    """A peer publishing distinct bridge/descriptions as fast as it can: a 1 MiB one took
    about 1 s of the executor's thread to check, so a flood starved the Imu subscriptions.
    The twin parses at most one every DESCRIPTION_PERIOD_S (5 s) and, when due, the newest
    one waiting: 40 descriptions in about a second are two parses, the second of them the
    last sent."""
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from bridge_sim.io.bridge import bridge_text
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.ros.monitor import MonitorNode
    from bridge_sim.ros.monitor_twin import DESCRIPTION_PERIOD_S

    design = tmp_path / 'design.yaml'
    design.write_text(bridge_text(BridgeParams.case_study(), ['the design']))
    peer = Peer(domain_id)
    desc = peer.node.create_publisher(String, 'bridge/description', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    ros, mon = _session(domain_id, lambda ctx: MonitorNode(context=ctx, parameter_overrides=[
        Parameter('config_file', value=str(design))]), 'single')
    try:
        assert _spin_both(ros, peer, lambda: desc.get_subscription_count() > 0, HANG_S)
        t0 = time.monotonic()
        for k in range(40):
            desc.publish(String(data=_description(position_m=50.0 + k)))
            _spin_both(ros, peer, lambda: False, 0.02)
        assert _spin_both(ros, peer, lambda: mon.twin.descriptions_parsed >= 1, 5)
        if time.monotonic() - t0 < DESCRIPTION_PERIOD_S:
            assert mon.twin.descriptions_parsed == 1, mon.twin.descriptions_parsed
        assert _spin_both(ros, peer, lambda: mon.twin.stations == {'mid': 89.0},
                          DESCRIPTION_PERIOD_S + 10), mon.twin.stations
        assert mon.twin.descriptions_parsed <= 2 + (time.monotonic() - t0) / \
            DESCRIPTION_PERIOD_S, mon.twin.descriptions_parsed
    finally:
        mon.close()
        ros.__exit__(None, None, None)
        peer.close()
