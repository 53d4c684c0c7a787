"""rosbag2 interoperability: metadata.yaml and the MCAP rosbag2 record as Jazzy writes them,
sqlite3 bags converted by rosbags' own converter, and bags with sim-time log times.

Every check reads the files with an independent reader (PyYAML, rosbags, the mcap library)
or compares against what was put in; no expected text is hard-coded beyond rosbag2's keys.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from bridge_sim.cli import main as cli
from msgs_adapter import ros_msgs
from msgs_adapter.mcap import BagWriter, read_messages, summarize
from support.ros import spin_until

T0 = 1_750_000_000_000_000_000
TOPICS = ('/a', '/b', '/c', '/d')


def four_topic_bag(path: Path, **kw) -> Path:
    """4 Float64 topics with rclpy's default QoS: the repeated QoS that made YAML anchors."""
    with BagWriter(path, **kw) as bag:
        for k in range(20):
            for i, topic in enumerate(TOPICS):
                t = kw.get('_t0', T0) + k * 20_000_000 + i
                bag.write(topic, 'std_msgs/msg/Float64',
                          serialize_message(Float64(data=k + i / 10)), t)
    return path


def test_metadata_yaml_is_plain_and_says_the_log_time(tmp_path):
    path = four_topic_bag(tmp_path / 'plain')
    text = (path / 'metadata.yaml').read_text()
    assert '&id' not in text and '*id' not in text  # no anchors or aliases
    assert 'null' not in text
    info = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['ros_distro'] == 'jazzy'
    assert info['custom_data'] == {'bridge_sim.log_time': 'wall'}
    assert [t['message_count'] for t in info['topics_with_message_count']] == [20] * 4
    qos = [t['topic_metadata']['offered_qos_profiles'] for t in info['topics_with_message_count']]
    assert all(q == qos[0] for q in qos)  # equal values, written out each time


def test_null_is_written_as_tilde():
    from msgs_adapter.mcap.metadata import bag_information, metadata_text

    text = metadata_text(bag_information('x_0.mcap', [], None, None, None))
    assert 'custom_data: ~\n' in text and 'null' not in text
    assert yaml.safe_load(text)['rosbag2_bagfile_information']['custom_data'] is None


def test_mcap_rosbag2_record_has_serialized_metadata(tmp_path):
    from mcap.reader import make_reader

    path = four_topic_bag(tmp_path / 'rec')
    with open(path / 'rec_0.mcap', 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    rosbag2 = records['rosbag2']
    assert rosbag2['ROS_DISTRO'] == 'jazzy'
    # the record holds the same metadata as metadata.yaml
    assert yaml.safe_load(rosbag2['serialized_metadata']) == yaml.safe_load(
        (path / 'metadata.yaml').read_text())
    assert records['bridge_sim'] == {'bridge_sim.log_time': 'wall'}


def convert_to_sqlite(src: Path, dst: Path, env) -> Path:
    exe = shutil.which('rosbags-convert', path=os.path.dirname(os.sys.executable))
    res = subprocess.run([exe, '--src', str(src), '--dst', str(dst), '--dst-storage', 'sqlite3'],
                         capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert any(dst.glob('*.db3'))
    return dst


def test_sqlite3_bag_converted_by_rosbags_reads_like_the_mcap(tmp_path, subprocess_env):
    src = four_topic_bag(tmp_path / 'src')
    db = convert_to_sqlite(src, tmp_path / 'db', subprocess_env)
    want = [(m.topic, m.type_name, m.log_time_ns, m.data) for m in read_messages(src)]
    got = read_messages(db)
    assert got.storage == 'sqlite3'
    assert sorted((m.topic, m.type_name, m.log_time_ns, m.data) for m in got) == sorted(want)
    assert [m.decode().data for m in read_messages(db, topics=['/b'])] == [
        k + 0.1 for k in range(20)]
    a, b = summarize(src), summarize(db)
    assert b.storage == 'sqlite3' and b.message_count == a.message_count
    assert (b.start_ns, b.end_ns) == (a.start_ns, a.end_ns)
    assert [(t.topic, t.type_name, t.message_count) for t in b.topics] == [
        (t.topic, t.type_name, t.message_count) for t in a.topics]


def test_info_on_sqlite3_bag(tmp_path, subprocess_env, capsys):
    db = convert_to_sqlite(four_topic_bag(tmp_path / 'src'), tmp_path / 'db', subprocess_env)
    assert cli.main(['info', str(db)]) == 0
    out = capsys.readouterr().out
    assert 'sqlite3' in out and 'Messages:    80' in out and '/d' in out


@pytest.mark.ros
def test_replay_of_sqlite3_bag(ros_context, tmp_path, subprocess_env):
    from rclpy.executors import SingleThreadedExecutor

    from bridge_sim.ros.replayer import Replayer

    ns = f'/sq{os.getpid()}'
    src = tmp_path / 'src'
    with BagWriter(src) as bag:
        for k in range(10):
            bag.write(f'{ns}/x', 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), T0 + k * 10_000_000)
    db = convert_to_sqlite(src, tmp_path / 'db', subprocess_env)
    sub = rclpy.create_node('sub', context=ros_context)
    rep_node = rclpy.create_node('rep', context=ros_context)
    got = []
    sub.create_subscription(Float64, f'{ns}/x', lambda m: got.append(m.data), 10)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sub)
    ex.add_node(rep_node)
    rep = Replayer(rep_node, db, rate=10.0, executor=ex)
    assert rep.wait_for_subscribers(5.0)
    rep.run()
    assert spin_until(ex, lambda: len(got) == 10, timeout=5)
    assert got == [float(k) for k in range(10)]


def test_sim_time_bag_is_marked_and_shown(tmp_path, capsys):
    # a 200x run: 1 s of sim time per 5 ms; log times are sim time from 0
    path = tmp_path / 'sim'
    with BagWriter(path, log_time='sim') as bag:
        for k in range(50):
            bag.write('/wind/speed', 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), k * 1_000_000_000)
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data'] == {'bridge_sim.log_time': 'sim'}
    for scan in (False, True):
        s = summarize(path, scan=scan)
        assert s.log_time == 'sim' and s.duration_ns == 49 * 1_000_000_000
    bare = summarize(path / 'sim_0.mcap')  # no metadata.yaml: the MCAP record says it
    assert bare.log_time == 'sim'
    assert cli.main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'sim time (/clock)' in out and '49.000000000 s sim time' in out
    assert summarize(four_topic_bag(tmp_path / 'wall')).log_time == 'wall'


@pytest.mark.ros
def test_recorder_use_sim_time_stamps_with_clock(ros_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from bridge_sim.ros.recorder import Recorder

    ns = f'/st{os.getpid()}'
    pub_node = rclpy.create_node('bridge', namespace=ns, context=ros_context)
    rec_node = rclpy.create_node('recorder', context=ros_context,
                                 parameter_overrides=[Parameter('use_sim_time', value=True)])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(pub_node)
    ex.add_node(rec_node)
    writer = BagWriter(tmp_path / 'bag', log_time='sim')
    rec = Recorder(rec_node, writer, topics=['wind/speed'], namespaces=[ns],
                   use_sim_time=True, discovery_period_s=0.05)
    clock = pub_node.create_publisher(Clock, '/clock', 10)
    wind = pub_node.create_publisher(Float64, f'{ns}/wind/speed', 10)
    assert spin_until(ex, lambda: wind.get_subscription_count() > 0
                      and clock.get_subscription_count() > 0, timeout=10)
    wind.publish(Float64(data=-1.0))  # before any /clock: stamped with the first one
    assert spin_until(ex, lambda: len(rec._pending) == 1, timeout=5)
    stamps = [3_000_000_000 + k * 250_000_000 for k in range(5)]  # sim time [ns]
    for k, t in enumerate(stamps):
        clock.publish(ros_msgs.clock_msg(t))
        assert spin_until(ex, lambda t=t: rec_node.get_clock().now().nanoseconds == t,
                          timeout=5)
        wind.publish(Float64(data=float(k)))
        assert spin_until(ex, lambda k=k: writer.message_count == k + 2, timeout=5)
    rec.destroy()
    writer.close()
    msgs = list(read_messages(tmp_path / 'bag'))
    assert [m.decode().data for m in msgs] == [-1.0] + [float(k) for k in range(5)]
    assert [m.log_time_ns for m in msgs] == [stamps[0]] + stamps
    assert summarize(tmp_path / 'bag').log_time == 'sim'
