"""Foxglove (issue 23.7): the layout generated for a bridge's namespace selects that
bridge's diagnostics and plots its accelerometers; checked against a real node's own
topics and /diagnostics status on DDS."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from support.ros import bridge_node, spin_until

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.ros


def _topics_of(layout: dict) -> set[str]:
    """Every topic a layout names (3D topics, plot paths, diagnostics)."""
    out = set()
    for cfg in layout['configById'].values():
        out |= set(cfg.get('topics', {}))
        for p in cfg.get('paths', []):
            out.add(re.match(r'^(/[^.]+)\.', p['value']).group(1))
        if 'topicToRender' in cfg:
            out.add(cfg['topicToRender'])
    return out


def test_shipped_layout_is_the_generated_one():
    from bridge_sim.ros.foxglove_layout import dumps, layout

    shipped = (REPO / 'bridge_sim' / 'config' / 'foxglove_layout.json').read_text()
    assert shipped == dumps(layout()), 'regenerate: python -m bridge_sim.ros.foxglove_layout'
    assert json.loads(shipped)['configById']['DiagnosticStatusPanel!bridge'][
        'selectedHardwareId'] == '/bridge_sim'


@pytest.mark.parametrize('ns', ['/', '/b1'])
def test_layout_matches_a_real_node_in_its_namespace(ros_context, ns):
    """The layout for ``ns`` names only topics the node publishes there (with sensors on)
    and selects the status the node publishes on /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from bridge_sim.ros.foxglove_layout import layout

    node, ex = bridge_node(ros_context, ns=ns, sensors=True, real_time_factor=5.0)
    lis = Node('layout_check', context=ros_context)
    diags = []
    lis.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    ex.add_node(lis)
    lay = layout(namespace=ns)
    want = _topics_of(lay)
    try:
        # the wind topic is subscribed, the rest published: all are on the graph
        def present():
            return want <= {name for name, _ in node.get_topic_names_and_types()}

        assert spin_until(ex, lambda: present() and diags, timeout=20), \
            want - {name for name, _ in node.get_topic_names_and_types()}
        status = diags[-1].status[0]
        panel = lay['configById']['DiagnosticStatusPanel!bridge']
        assert (panel['selectedHardwareId'], panel['selectedName']) == \
            (status.hardware_id, status.name)
        assert lay['configById']['DiagnosticSummary!bridge']['hardwareIdFilter'] == \
            status.hardware_id
        accel = lay['configById']['Plot!accelerometers']['paths']
        assert sorted(p['value'] for p in accel) == sorted(
            f'{node.resolve_topic_name(t)}.linear_acceleration.z'
            for t in node.imu.topics.values())
        if ns != '/':
            assert all(t.startswith(ns + '/') or t == '/diagnostics' for t in want)
    finally:
        node.close()


def test_layout_command_writes_a_namespaced_layout(tmp_path, capsys):
    from bridge_sim.ros.foxglove_layout import main

    out = tmp_path / 'b2.json'
    assert main(['--namespace', '/b2', '--stations', '0.5', '-o', str(out)]) == 0
    lay = json.loads(out.read_text())
    assert [p['value'] for p in lay['configById']['Plot!accelerometers']['paths']] == \
        ['/b2/sensors/mid/imu.linear_acceleration.z']
    assert main(['-o', str(out)]) == 2  # never overwrites
    assert 'cannot write' in capsys.readouterr().err
    assert main(['--stations', '1.5']) == 2


def test_run_serves_the_topics_to_a_foxglove_client(ros_context):
    """Issue 23.7: the node's topics on a Foxglove WebSocket on 127.0.0.1, with their ROS
    2 schemas: a client speaking the Foxglove protocol (support/foxglove_ws.py, stdlib)
    sees the channels advertised (ros2msg schema, cdr), subscribes, and decodes deck
    points, an accelerometer (+g, REP 145) and the bridge's diagnostics with the schema
    the server sent."""
    from bridge_sim.ros.foxglove_server import FoxgloveSink
    from support.foxglove_ws import SUBPROTOCOLS, FoxgloveClient

    node, ex = bridge_node(ros_context, sensors=True, sensor_stations=[0.5],
                           initial_amplitude=0.0, real_time_factor=2.0)
    fox = FoxgloveSink(port=0)  # any free port
    node.add_tap(fox)
    client = None
    try:
        assert fox.url.startswith('ws://127.0.0.1:')
        spin_until(ex, lambda: fox.messages > 50, timeout=10)
        client = FoxgloveClient('127.0.0.1', fox.port)
        want = {'/deck/points', '/sensors/mid/imu', '/diagnostics', '/clock'}
        assert spin_until(ex, lambda: want <= set(client.by_topic), timeout=10), \
            client.by_topic.keys()
        assert client.subprotocol in SUBPROTOCOLS and client.server_info is not None
        ch = client.by_topic['/deck/points']
        assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == \
            ('cdr', 'sensor_msgs/msg/PointCloud2', 'ros2msg')
        subs = {t: client.subscribe(t) for t in ('/deck/points', '/sensors/mid/imu',
                                                 '/diagnostics')}
        spin_until(ex, lambda: all(any(s == k for s, _, _ in client.messages)
                                   for k in subs.values()), timeout=15)
        points = client.decoded(subs['/deck/points'])
        assert points and points[-1].width == 129 and points[-1].header.frame_id == 'bridge'
        imu = client.decoded(subs['/sensors/mid/imu'])
        assert imu and abs(imu[-1].linear_acceleration.z - 9.80665) < 0.01
        diag = client.decoded(subs['/diagnostics'])
        assert diag and diag[-1].status[0].hardware_id == '/bridge_sim'
    finally:
        if client is not None:
            client.close()
        node.close()  # closes the Foxglove server with the other sinks


def test_description_reaches_late_foxglove_clients_and_ros_subscribers(ros_context):
    """Issue 29.5: bridge/description is state (transient local). It is published when
    the node starts, before `run --foxglove` attaches the Foxglove server (as
    ros/process.py does here), yet a Foxglove client that connects after many frames,
    and a second one later still, each get it on subscribing; so does a ROS
    subscriber (transient local, depth 1) that joins after the node has run a while."""
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from bridge_sim.ros.foxglove_server import FoxgloveSink
    from support.foxglove_ws import FoxgloveClient

    node, ex = bridge_node(ros_context, real_time_factor=20.0)
    fox = FoxgloveSink(port=0)
    node.add_tap(fox)
    clients, lis = [], None
    try:
        def late_client():
            assert spin_until(ex, lambda: False, timeout=1.0) is False  # time passes
            client = FoxgloveClient('127.0.0.1', fox.port)
            clients.append(client)
            assert spin_until(ex, lambda: '/bridge/description' in client.by_topic,
                              timeout=10), client.by_topic.keys()
            sub = client.subscribe('/bridge/description')
            assert spin_until(ex, lambda: client.decoded(sub), timeout=10), \
                'a late Foxglove client got no bridge/description'
            return json.loads(client.decoded(sub)[-1].data)

        first = late_client()
        assert first['schema'] == 'bridge-sim-description/1' and node.ticks > 10
        ticks = node.ticks
        second = late_client()
        assert second == first and node.ticks > ticks
        # a ROS subscriber that joins late, with the topic's QoS
        lis = Node('late_listener', context=ros_context)
        ex.add_node(lis)
        got = []
        lis.create_subscription(String, 'bridge/description', lambda m: got.append(m.data),
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                           durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert spin_until(ex, lambda: got, timeout=10), 'a late ROS subscriber got nothing'
        assert json.loads(got[-1]) == first
    finally:
        for c in clients:
            c.close()
        if lis is not None:
            lis.destroy_node()
        node.close()


def test_foxglove_port_in_use_is_one_clear_error():
    import socket

    from bridge_sim.ros.foxglove_server import FoxgloveError, FoxgloveSink

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        with pytest.raises(FoxgloveError, match=r'cannot serve Foxglove on 127\.0\.0\.1:\d+'):
            FoxgloveSink(port=s.getsockname()[1])


def test_replay_serves_a_recording_to_a_foxglove_client(tmp_path, subprocess_env):
    """`bridge-sim replay --foxglove`: the recorded messages reach a Foxglove client,
    decoded with the advertised ROS 2 schema, with their recorded values."""
    import re as _re
    import signal
    import subprocess
    import sys
    import threading
    import time

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from msgs_adapter.mcap import BagWriter
    from support.foxglove_ws import FoxgloveClient

    wind = f'/fx{os.getpid()}/wind/speed'  # this process's: no other run's messages
    path = tmp_path / 'bag'
    t0 = 1_750_000_000_000_000_000
    with BagWriter(path) as bag:
        for k in range(101):
            ns = t0 + k * 20_000_000
            bag.write(wind, 'std_msgs/msg/Float64', serialize_message(Float64(data=float(k))),
                      ns, ns)
    proc = subprocess.Popen([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'replay',
                             str(path), '--loop', '--wait', '0', '--progress', '0',
                             '--foxglove', '--foxglove-port', '0'], env=subprocess_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    client = None
    try:
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
        port, end = None, time.monotonic() + 60
        while port is None and time.monotonic() < end and proc.poll() is None:
            m = _re.search(r'ws://127\.0\.0\.1:(\d+)', ''.join(lines))
            port = int(m.group(1)) if m else None
            time.sleep(0.05)
        assert port, lines
        client = FoxgloveClient('127.0.0.1', port)
        assert client.wait_for(lambda: wind in client.by_topic, timeout=10), client.by_topic
        sub = client.subscribe(wind)
        assert client.wait_for(lambda: len(client.decoded(sub)) >= 20, timeout=15)
        values = [m.data for m in client.decoded(sub)]
        assert set(values) <= {float(k) for k in range(101)}  # the recorded winds
        assert all(b == a + 1 or b == 0.0 for a, b in zip(values, values[1:]))  # in order
    finally:
        if client is not None:
            client.close()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
    assert proc.returncode == 130, ''.join(lines)  # the signal rule (docs/hardening.md)
