"""MCAP recordings in rosbag2's layout: round trips, independent readers, damaged files.

Real rclpy messages and serialisation, real files in tmp_path; the bags written here are
read back by three independent readers (ours, rosbags, mcap's own reader with mcap_ros2's
schema-driven decoder), so a layout or schema mistake cannot cancel out.
"""
from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from bridge_sim.cli import main as cli
from msgs_adapter import mcap as mcap_io
from msgs_adapter import ros_msgs
from msgs_adapter.mcap import (
    BagExistsError,
    BagWriteError,
    BagWriter,
    McapFileError,
    read_messages,
    schema_text,
    summarize,
)
from support.bags import write_bag
from support.cli import run_cli

T0 = 1_750_000_000_000_000_000  # 2025-06-15, inside Rerun's 1990-2100 window


def sample_messages(n: int = 30):
    """(topic, type, msg, log_ns, pub_ns) for the bridge's message types, 50 Hz."""
    x = np.linspace(0.0, 1000.0, 129)
    out = []
    for k in range(n):
        t = T0 + k * 20_000_000
        z = 0.01 * np.sin(2 * np.pi * x / 1000.0 + 0.1 * k)
        out += [
            ('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
             ros_msgs.displacement_msg(z), t, t - 1000),
            ('/deck/points', 'sensor_msgs/msg/PointCloud2',
             ros_msgs.points_msg(x, z, t, 'deck'), t + 1, t - 900),
            ('/wind/speed', 'std_msgs/msg/Float64', ros_msgs.float64(12.0 + 0.01 * k),
             t + 2, t + 2),
            ('/clock', 'rosgraph_msgs/msg/Clock', ros_msgs.clock_msg(t), t + 3, t),
        ]
        if k % 10 == 0:
            out.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                        ros_msgs.diagnostics_msg(t, 'bridge', 'sim', 'warn', 'galloping',
                                                 {'amplitude_m': 0.25, 'steps': k}),
                        t + 4, t + 4))
    return out




@pytest.fixture
def bag(tmp_path) -> tuple[Path, list]:
    msgs = sample_messages()
    return write_bag(tmp_path / 'run1', msgs), msgs


# -- schema text ------------------------------------------------------------------------------

def _installed_msg(pkg: str, name: str) -> str:
    return (Path(sys.prefix) / 'share' / pkg / 'msg' / f'{name}.msg').read_text()


def test_schema_text_is_rosbag2s_concatenation():
    # rosbag2 (rosbag2_cpp LocalMessageDefinitionSource, docs/message_definition_encoding.md):
    # root .msg verbatim, then each dependency once, depth first, sorted, after a
    # '\n' + 80 '=' + '\nMSG: pkg/Type\n' delimiter.
    sep = '\n' + '=' * 80 + '\n'
    expected = (_installed_msg('std_msgs', 'Float64MultiArray')
                + sep + 'MSG: std_msgs/MultiArrayLayout\n'
                + _installed_msg('std_msgs', 'MultiArrayLayout')
                + sep + 'MSG: std_msgs/MultiArrayDimension\n'
                + _installed_msg('std_msgs', 'MultiArrayDimension'))
    assert schema_text('std_msgs/msg/Float64MultiArray') == expected
    assert schema_text('std_msgs/msg/Float64') == _installed_msg('std_msgs', 'Float64')


def test_schema_text_nested_dependencies_once_each():
    text = schema_text('visualization_msgs/msg/Marker')
    names = [line[5:] for line in text.split('\n') if line.startswith('MSG: ')]
    # ros-facts.md (measured on rosbag2 output): Marker pulls 11 types, each listed once
    assert len(names) == 11 and len(set(names)) == 11
    assert 'std_msgs/Header' in names and 'builtin_interfaces/Time' in names
    assert all('/msg/' not in n for n in names)
    pc = schema_text('sensor_msgs/msg/PointCloud2')
    assert [ln for ln in pc.split('\n') if ln.startswith('MSG: ')] == [
        'MSG: sensor_msgs/PointField', 'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']


def test_schema_text_unknown_type():
    with pytest.raises(mcap_io.SchemaNotFoundError, match='no_such_msgs/msg/Nope.msg'):
        schema_text('no_such_msgs/msg/Nope')


# -- round trips ------------------------------------------------------------------------------

def test_round_trip_ours(bag):
    path, msgs = bag
    reader = read_messages(path)
    got = list(reader)
    assert reader.finalized and not reader.problems
    assert [(m.topic, m.type_name, m.log_time_ns, m.publish_time_ns) for m in got] == [
        (t, typ, log, pub) for t, typ, _, log, pub in msgs]
    for m, (_, _, msg, _, _) in zip(got, msgs):
        assert m.decode() == msg
    diag = next(m for m in got if m.topic == '/diagnostics').decode()
    assert isinstance(diag, DiagnosticArray)
    assert ros_msgs.diagnostics_values(diag)['bridge']['amplitude_m'] == '0.25'
    # a bare .mcap file and a topic filter (leading slash optional)
    only = list(read_messages(path / 'run1_0.mcap', topics=['wind/speed']))
    assert [m.decode().data for m in only] == [m.data for t, _, m, _, _ in msgs
                                               if t == '/wind/speed']


def test_layout_and_metadata(bag):
    import yaml

    path, msgs = bag
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == len(msgs)
    assert meta['starting_time']['nanoseconds_since_epoch'] == T0
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {'/deck/displacement': 30, '/deck/points': 30, '/wind/speed': 30,
                      '/clock': 30, '/diagnostics': 3}


def test_rosbags_reads_bag_folder(bag):
    # rosbags (test-only dependency) needs metadata.yaml; it drops a topic silently when
    # the QoS there and in the MCAP channel differ, so every topic must yield its count.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path, msgs = bag
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            '/deck/displacement': 30, '/deck/points': 30, '/wind/speed': 30, '/clock': 30,
            '/diagnostics': 3}
        seen = []
        for conn, t, raw in reader.messages():
            seen.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
    assert [(s[0], s[1]) for s in seen] == [(m[0], m[3]) for m in msgs]
    disp = [s[2] for s in seen if s[0] == '/deck/displacement']
    want = [m[2] for m in msgs if m[0] == '/deck/displacement']
    for a, b in zip(disp, want):
        np.testing.assert_array_equal(a.data, np.asarray(b.data))
        assert a.layout.dim[0].size == 129
    cloud = next(s[2] for s in seen if s[0] == '/deck/points')
    assert cloud.width == 129 and cloud.point_step == 12
    diag = next(s[2] for s in seen if s[0] == '/diagnostics')
    assert diag.status[0].message == 'galloping'


def test_mcap_reader_and_ros2_decoder(bag):
    # mcap's own indexed reader, and mcap_ros2's decoder built from our schema text only
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, msgs = bag
    with open(path / 'run1_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(msgs)
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        decoded = list(reader.iter_decoded_messages())
    assert [(c.topic, m.log_time, m.publish_time) for _, c, m, _ in decoded] == [
        (t, log, pub) for t, _, _, log, pub in msgs]
    wind = [d.data for _, c, _, d in decoded if c.topic == '/wind/speed']
    assert wind == [m.data for t, _, m, _, _ in msgs if t == '/wind/speed']
    clock = [d.clock.sec * 10**9 + d.clock.nanosec for _, c, _, d in decoded
             if c.topic == '/clock']
    assert clock == [T0 + k * 20_000_000 for k in range(30)]


def test_summarize_fast_and_scanned_agree(bag):
    path, msgs = bag
    fast, full = summarize(path), summarize(path, scan=True)
    assert not fast.scanned and full.scanned
    for info in (fast, full):
        assert info.finalized and not info.problems and info.compression == 'zstd'
        assert info.message_count == len(msgs)
        assert info.start_ns == T0 and info.end_ns == T0 + 29 * 20_000_000 + 3
        rates = {t.topic: t.rate_hz for t in info.topics}
        # 30 messages 20 ms apart: exactly 50 Hz (first-to-last spacing)
        assert rates['/deck/displacement'] == pytest.approx(50.0, rel=1e-9)
        assert rates['/diagnostics'] == pytest.approx(5.0, rel=1e-9)
    assert fast.topics == full.topics


# -- misuse -----------------------------------------------------------------------------------

def test_refuses_to_overwrite(bag, tmp_path):
    path, _ = bag
    before = (path / 'run1_0.mcap').read_bytes()
    with pytest.raises(BagExistsError, match='already exists'):
        BagWriter(path)
    (tmp_path / 'plainfile').write_text('x')
    with pytest.raises(BagExistsError, match='refusing to overwrite'):
        BagWriter(tmp_path / 'plainfile')
    assert (path / 'run1_0.mcap').read_bytes() == before


def test_writer_misuse(tmp_path):
    with pytest.raises(BagWriteError, match='compression'):
        BagWriter(tmp_path / 'a', compression='gzip')
    with pytest.raises(BagWriteError, match='bag directory'):
        BagWriter(tmp_path / 'b.mcap')
    bag = BagWriter(tmp_path / 'c', chunk_flush_s=0.5)
    data = serialize_message(Float64(data=1.0))
    bag.add_topic('/wind/speed', 'std_msgs/msg/Float64')
    bag.add_topic('/wind/speed', 'std_msgs/msg/Float64')  # idempotent
    with pytest.raises(BagWriteError, match='already recorded as std_msgs/msg/Float64'):
        bag.write('/wind/speed', 'std_msgs/msg/Float32', data, T0)
    with pytest.raises(BagWriteError, match='fully qualified'):
        bag.write('wind/speed', 'std_msgs/msg/Float64', data, T0)
    bag.close()
    bag.close()  # idempotent
    with pytest.raises(BagWriteError, match='closed'):
        bag.write('/wind/speed', 'std_msgs/msg/Float64', data, T0)


def test_qos_from_rclpy_profiles_reaches_both_copies(tmp_path):
    import yaml
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    text = mcap_io.qos_yaml([qos])
    with BagWriter(tmp_path / 'q') as bag:
        bag.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', text)
    meta = yaml.safe_load((tmp_path / 'q' / 'metadata.yaml').read_text())
    offered = meta['rosbag2_bagfile_information']['topics_with_message_count'][0][
        'topic_metadata']['offered_qos_profiles']
    assert offered == yaml.safe_load(text)
    assert offered[0]['reliability'] == 'best_effort' and offered[0]['depth'] == 5
    assert summarize(tmp_path / 'q').topics[0].qos_yaml == text


# -- damaged files ----------------------------------------------------------------------------

def _chunked_bag(tmp_path, n=400) -> tuple[Path, list]:
    msgs = [('/wind/speed', 'std_msgs/msg/Float64', Float64(data=float(k)), T0 + k * 10**7,
             T0 + k * 10**7) for k in range(n)]
    path = write_bag(tmp_path / 'chunks', msgs, chunk_size=1024)  # many small chunks
    return path / 'chunks_0.mcap', msgs


def test_truncated_file_reads_valid_prefix(tmp_path):
    f, msgs = _chunked_bag(tmp_path)
    data = f.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[: len(data) // 2])
    reader = read_messages(cut)
    got = [m.decode().data for m in reader]
    assert not reader.finalized and reader.truncated
    assert any('truncated' in p for p in reader.problems)
    assert 0 < len(got) < len(msgs)
    assert got == [float(k) for k in range(len(got))]  # the prefix, in order, intact
    info = summarize(cut)
    assert not info.finalized and info.message_count == len(got)


@pytest.mark.parametrize('keep, match', [
    (0, 'is empty'), (5, 'only 5 bytes'), (12, 'truncated or corrupt MCAP header'),
])
def test_truncated_header_is_an_error(tmp_path, keep, match):
    f, _ = _chunked_bag(tmp_path)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(f.read_bytes()[:keep])
    with pytest.raises(McapFileError, match=match) as exc:
        list(read_messages(cut))
    assert str(cut) in str(exc.value)


def test_cut_inside_first_record_reads_as_empty_and_truncated(tmp_path):
    f, _ = _chunked_bag(tmp_path)
    data = f.read_bytes()
    (length,) = struct.unpack('<Q', data[9:17])
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:8 + 9 + length + 40])  # header record, then a cut-off record
    reader = read_messages(cut)
    assert list(reader) == []
    assert [d.kind for d in reader.damage] == ['truncated']
    assert reader.damage[0].offset == 8 + 9 + length
    info = summarize(cut)
    assert info.message_count == 0 and not info.finalized and info.lost_data


def test_corrupt_chunk_is_skipped_and_reported(tmp_path):
    from mcap.reader import make_reader

    f, msgs = _chunked_bag(tmp_path)
    with open(f, 'rb') as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) > 4
    victim = chunks[2]
    data = bytearray(f.read_bytes())
    mid = victim.chunk_start_offset + victim.chunk_length - 20  # inside compressed data
    data[mid:mid + 8] = b'\xff' * 8
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    reader = read_messages(bad)
    got = [m.decode().data for m in reader]
    assert any(f'corrupt chunk at byte {victim.chunk_start_offset}' in p
               for p in reader.problems)
    assert 0 < len(got) < len(msgs)
    assert set(got) < {float(k) for k in range(len(msgs))}
    assert got == sorted(got)
    # the footer is intact, so only a scan (info --check) reads the chunks and sees it
    checked = summarize(bad, scan=True)
    assert checked.problems and checked.message_count == len(got)


def test_not_mcap_and_missing(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(os.urandom(4096))
    with pytest.raises(McapFileError, match='not an MCAP file'):
        read_messages(junk)
    with pytest.raises(McapFileError, match='no such file'):
        read_messages(tmp_path / 'missing')
    (tmp_path / 'emptydir').mkdir()
    with pytest.raises(McapFileError, match='no .mcap file'):
        read_messages(tmp_path / 'emptydir')


def test_info_command_on_bad_file_exit_2(tmp_path, capsys):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'\x89MCAP0\r\n' + b'\x00' * 3)
    assert cli.main(['info', str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('bridge-sim info: error: ') and str(junk) in err
    assert 'Traceback' not in err


def test_info_command_output(bag, capsys):
    path, _ = bag
    assert cli.main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'finalised' in out and 'NOT FINALISED' not in out
    assert 'zstd' in out and 'Messages:    123' in out
    assert '/deck/points' in out and 'sensor_msgs/msg/PointCloud2' in out and '50.00 Hz' in out
    assert '2025' in out  # start/end with dates


# -- killed writer ----------------------------------------------------------------------------

KILLED_WRITER = """
import os, sys, time
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
from msgs_adapter.mcap import BagWriter
bag = BagWriter(sys.argv[1], chunk_flush_s=0.2)
k = 0
for rnd in range(2):
    for _ in range(300):
        bag.write('/wind/speed', 'std_msgs/msg/Float64',
                  serialize_message(Float64(data=float(k))), time.time_ns())
        k += 1
    size = os.path.getsize(bag.mcap_path)
    while os.path.getsize(bag.mcap_path) == size:  # the flush thread closes the chunk
        time.sleep(0.01)
    print('flushed', k, flush=True)
while True:
    bag.write('/wind/speed', 'std_msgs/msg/Float64',
              serialize_message(Float64(data=float(k))), time.time_ns())
    k += 1
    time.sleep(0.001)
"""


def test_sigkilled_writer_leaves_readable_file(tmp_path, subprocess_env):
    # The child writes, then stops and waits until the flush thread has grown the file (a
    # timed chunk flush, no close), prints how many it wrote, then writes on until killed.
    path = tmp_path / 'killed'
    proc = subprocess.Popen([sys.executable, '-c', KILLED_WRITER, str(path)],
                            stdout=subprocess.PIPE, text=True, env=subprocess_env)
    try:
        flushed = [int(proc.stdout.readline().split()[1]) for _ in range(2)]
        assert flushed[1] > flushed[0] > 0
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    assert not (path / 'metadata.yaml').exists()  # it never got to close()
    reader = read_messages(path)
    got = list(reader)
    assert not reader.finalized and not reader.truncated
    assert [d.kind for d in reader.damage] == ['not finalised']
    assert [m.decode().data for m in got] == [float(k) for k in range(len(got))]
    # every message written before the second observed timed flush is on disk
    assert len(got) >= flushed[1]
    res = run_cli('info', path, timeout=30)
    assert res.returncode == 0, res.stderr
    assert 'NOT FINALISED' in res.stdout and f'{len(got)} msgs' in res.stdout
    assert 'bridge-sim recover' in res.stdout

