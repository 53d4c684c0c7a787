"""Hostile conditions for recordings: a full disk, crafted message types, FIFOs, bad
arguments, very early kills, corrupt chunks during replay, and signals.

Each hostile input is generated here (small files, a 256 KiB tmpfs). The full disk is real:
a tmpfs mounted for the test when the test runs as root and mounting is permitted (it is on
the CI machine); otherwise RLIMIT_FSIZE in a subprocess gives EFBIG instead of ENOSPC.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from bridge_sim.cli import main as cli
from msgs_adapter.mcap import (
    BagWriter,
    McapFileError,
    UnsafeTypeError,
    read_messages,
    summarize,
)
from support import disk
from support.cli import run_cli

pytestmark = pytest.mark.slow

T0 = 1_750_000_000_000_000_000


@pytest.fixture
def small_disk(tmp_path):
    """(directory, how): a 256 KiB tmpfs ('tmpfs'), or a plain directory ('rlimit')."""
    d = tmp_path / 'disk'
    with disk.small_disk(d, '256k') as how:
        yield d, 'rlimit' if how == 'none' else how


FULL_DISK_WRITER = """
import json, os, resource, signal, sys
import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray
from msgs_adapter.mcap import BagWriteError, BagWriter
path, how = sys.argv[1], sys.argv[2]
if how == 'rlimit':
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))
rng = np.random.default_rng(0)
bag = BagWriter(path, chunk_size=16 * 1024)
ok, errors = 0, []
for k in range(2000):  # 2 MB of incompressible data: far more than the 256 KiB
    msg = Float64MultiArray(data=np.concatenate([[float(k)], rng.normal(size=128)]))
    try:
        bag.write('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
                  serialize_message(msg), 1_750_000_000_000_000_000 + k * 20_000_000)
        ok += 1 if not errors else 0
    except BagWriteError as exc:
        errors.append(str(exc))
bag.close()
bag.close()
print(json.dumps({'ok': ok, 'errors': errors, 'count': bag.message_count}))
"""


def test_full_disk_writer_raises_one_clear_error(small_disk, subprocess_env):
    disk, how = small_disk
    path = disk / 'bag'
    res = subprocess.run([sys.executable, '-c', FULL_DISK_WRITER, str(path), how],
                         capture_output=True, text=True, env=subprocess_env, timeout=120)
    assert res.returncode == 0, res.stderr  # close() after the failure did not raise
    out = json.loads(res.stdout)
    [err] = out['errors']  # one BagWriteError, then writes are no-ops
    assert ('No space left' if how == 'tmpfs' else 'too large') in err
    assert 'bridge-sim recover' in err and str(path) in err
    assert 0 < out['ok'] < 2000 and out['count'] == out['ok']
    reader = read_messages(path)
    got = [m.decode().data[0] for m in reader]
    assert 0 < len(got) <= out['ok']
    assert got == [float(k) for k in range(len(got))]  # a readable prefix, in order
    assert not reader.finalized


def test_full_disk_record_cli_exits_1_with_one_line(small_disk, ros_context,
                                                    subprocess_env):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from support.ros import spin_until

    disk, how = small_disk
    if how != 'tmpfs':
        pytest.skip('needs a mounted tmpfs (DDS shared memory breaks under RLIMIT_FSIZE)')
    ns = f'/fd{os.getpid()}'
    node = rclpy.create_node('bridge', namespace=ns, context=ros_context)
    pub = node.create_publisher(Float64MultiArray, 'deck/displacement', 100)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    out = disk / 'rec'
    proc = subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--namespace', ns,
                             '--progress', '0'], env=subprocess_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rng = np.random.default_rng(1)
    k = 0
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, timeout=20)

        def publish_until_exit() -> bool:
            nonlocal k
            for _ in range(20):  # ~1 KB each: about 100 KB/s at this pace
                pub.publish(Float64MultiArray(
                    data=np.concatenate([[float(k)], rng.normal(size=128)])))
                k += 1
            return proc.poll() is not None

        assert spin_until(ex, publish_until_exit, timeout=60, step=0.2)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stderr
    assert 'Traceback' not in stderr, stderr[-3000:]
    errors = [line for line in stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1 and 'No space left' in errors[0], stderr
    got = [m.decode().data[0] for m in read_messages(out)]
    assert 0 < len(got) < k
    assert got == sorted(got)


# -- crafted message types --------------------------------------------------------------------

def crafted_bag(path: Path, type_name: str) -> Path:
    """A finalised MCAP file whose only channel claims ``type_name``."""
    from mcap.writer import Writer

    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        sid = w.register_schema(name=type_name, encoding='ros2msg', data=b'float64 data\n')
        cid = w.register_channel(topic='/x', message_encoding='cdr', schema_id=sid,
                                 metadata={'offered_qos_profiles': ''})
        w.add_message(cid, log_time=T0, data=serialize_message(Float64(data=1.5)),
                      publish_time=T0)
        w.finish()
    return path


@pytest.mark.parametrize('type_name, why', [
    ('idlelib/idle/X', 'not a ROS message type name'),
    ('idlelib/msg/idle', 'not an installed ROS interface'),
    ('os/msg/path', 'not an installed ROS interface'),
    ('../../etc/msg/passwd', 'not a ROS message type name'),
])
def test_crafted_type_is_never_imported(tmp_path, type_name, why):
    mod = type_name.split('/')[0]
    before = {m for m in sys.modules if m.split('.')[0] == mod}
    [m] = list(read_messages(crafted_bag(tmp_path / 'x.mcap', type_name)))
    with pytest.raises(UnsafeTypeError, match=why):
        m.decode()
    assert {m for m in sys.modules if m.split('.')[0] == mod} == before
    # control: the same bytes under an installed type decode
    [ok] = list(read_messages(crafted_bag(tmp_path / 'ok.mcap', 'std_msgs/msg/Float64')))
    assert ok.decode().data == 1.5


def test_crafted_type_replay_refuses_without_importing(tmp_path, subprocess_env):
    bag = crafted_bag(tmp_path / 'x.mcap', 'idlelib/idle/X')
    code = ('import sys; from bridge_sim.cli.main import main; '
            f'rc = main(["replay", {str(bag)!r}, "--wait", "0"]); '
            "print('IMPORTED' if 'idlelib' in sys.modules else 'CLEAN'); sys.exit(rc)")
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=subprocess_env, timeout=60)
    assert res.returncode == 2 and res.stdout.strip() == 'CLEAN', res.stdout + res.stderr
    assert res.stderr.count('\n') == 1 and 'not a ROS message type name' in res.stderr


# -- FIFOs and other non-regular files --------------------------------------------------------

@pytest.mark.parametrize('argv', [['info'], ['info', '--check'], ['replay', '--wait', '0'],
                                  ['view'], ['recover']])
def test_fifo_is_refused_not_opened(tmp_path, argv):
    fifo = tmp_path / 'x.mcap'
    os.mkfifo(fifo)
    bagdir = tmp_path / 'bag'
    bagdir.mkdir()
    os.mkfifo(bagdir / 'bag_0.mcap')
    for target in (fifo, bagdir):
        cmd = [argv[0], str(target), *argv[1:]]
        res = run_cli(*cmd, timeout=60)  # a reader that opens a FIFO blocks: a timeout
        assert res.returncode == 2, (cmd, res.stdout, res.stderr)
        assert 'not a regular file' in res.stderr and 'Traceback' not in res.stderr
    assert not (tmp_path / 'x-recovered').exists()


def test_fifo_library_calls(tmp_path):
    fifo = tmp_path / 'x.mcap'
    os.mkfifo(fifo)
    for call in (read_messages, summarize):
        with pytest.raises(McapFileError, match='not a regular file'):
            call(fifo)


# -- arguments --------------------------------------------------------------------------------

@pytest.mark.parametrize('extra, option', [
    (['--namespace', 'bad ns'], '--namespace'),
    (['--topics', 'bad topic'], '--topics'),
    (['--topics', 'deck//x'], '--topics'),
    (['--duration', 'inf'], '--duration'),
    (['--duration', 'nan'], '--duration'),
    (['--duration', '0'], '--duration'),
    (['--progress', 'nan'], '--progress'),
    (['--progress', '1e308'], '--progress'),  # was an OverflowError in the timer
    (['--progress', '86401'], '--progress'),  # just past the bound (one day)
    (['--depth', '0'], '--depth'),
    (['--depth', '100001'], '--depth'),  # just past the bound
    (['--topics', '\udcff'], '--topics'),  # a non-UTF-8 byte from the command line
    (['--namespace', '/a\udcff'], '--namespace'),
])
def test_record_bad_arguments(tmp_path, capsys, extra, option):
    out = tmp_path / 'rec'
    assert cli.main(['record', '-o', str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('bridge-sim record: error: ' + option)
    assert not out.exists()  # validated before anything was created


def test_record_empty_output_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(['record', '-o', '']) == 2
    assert '-o/--output is empty' in capsys.readouterr().err
    assert not (tmp_path / 'recordings').exists()


@pytest.fixture
def small_bag(tmp_path) -> Path:
    with BagWriter(tmp_path / 'small') as bag:
        for k in range(5):
            bag.write(f'/hb{os.getpid()}/x', 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), T0 + k * 10**8)
    return tmp_path / 'small'


@pytest.mark.parametrize('extra, option', [
    (['--rate', '1e-300'], '--rate'), (['--rate', 'inf'], '--rate'),
    (['--rate', 'nan'], '--rate'), (['--rate', '0'], '--rate'), (['--rate', '1e9'], '--rate'),
    (['--start-offset', 'nan'], '--start-offset'), (['--start-offset', '-1'], '--start-offset'),
    (['--clock', '--clock-rate', '0'], '--clock-rate'), (['--wait', 'inf'], '--wait'),
    # past the end of the 0.4 s recording: 1e308 s overflowed int() in the replayer
    (['--start-offset', '1e308'], '--start-offset'), (['--start-offset', '0.5'], '--start-offset'),
])
def test_replay_bad_arguments(small_bag, capsys, extra, option):
    assert cli.main(['replay', str(small_bag), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('bridge-sim replay: error: ' + option)


# -- very early kills -------------------------------------------------------------------------

def test_writer_snapshot_before_any_message_is_readable(tmp_path, capsys):
    import shutil

    bag = BagWriter(tmp_path / 'live')
    snap = tmp_path / 'snap'
    snap.mkdir()
    shutil.copyfile(bag.mcap_path, snap / 'snap_0.mcap')  # what a kill right now leaves
    bag.close()
    reader = read_messages(snap)
    assert list(reader) == [] and not reader.truncated
    assert 'killed before any message' in reader.problems[0]
    assert cli.main(['info', str(snap)]) == 0
    assert 'killed before any message' in capsys.readouterr().out
    (tmp_path / 'partial').mkdir()
    (tmp_path / 'partial' / '.partial_0.mcap.part').write_bytes(b'')
    with pytest.raises(McapFileError, match='killed before it wrote anything'):
        read_messages(tmp_path / 'partial')
    assert cli.main(['info', str(tmp_path / 'partial')]) == 0  # empty, said so, no error
    assert 'EMPTY' in capsys.readouterr().out


def test_record_killed_right_after_start(tmp_path, subprocess_env):
    out = tmp_path / 'early'
    proc = subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--progress', '0'],
                            env=subprocess_env, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith('recording to')  # the bag exists now
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    res = run_cli('info', out, timeout=60)
    assert res.returncode == 0, res.stderr
    assert 'killed before any message' in res.stdout and 'NOT FINALISED' in res.stdout
    # what the recorder wrote first, read by the mcap library's stream reader: the
    # bridge_sim record stating the recording format (bridge_sim.sim.recording_format)
    from mcap.exceptions import EndOfFile
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    from bridge_sim.sim.recording_format import RECORDING_FORMAT
    from msgs_adapter.mcap.metadata import FORMAT_KEY

    (mcap,) = out.glob('*.mcap')
    records = []
    with open(mcap, 'rb') as f, contextlib.suppress(EndOfFile):  # a killed file just ends
        for r in StreamReader(f).records:
            if isinstance(r, Metadata):
                records.append(r)
    assert [r.metadata.get(FORMAT_KEY) for r in records if r.name == 'bridge_sim'] == [
        str(RECORDING_FORMAT)]


# -- replay of a damaged bag, and signals -----------------------------------------------------

def damaged_bag(tmp_path: Path) -> tuple[Path, int, int]:
    """A finalised bag with chunk 2 corrupted: (path, chunk offset, messages it held)."""
    from mcap.reader import make_reader

    path = tmp_path / 'dmg'
    with BagWriter(path, chunk_size=1024) as bag:
        for k in range(300):
            bag.write(f'/dm{os.getpid()}/x', 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), T0 + k * 10**6)
    f = path / 'dmg_0.mcap'
    with open(f, 'rb') as fh:
        victim = make_reader(fh).get_summary().chunk_indexes[2]
    data = bytearray(f.read_bytes())
    mid = victim.chunk_start_offset + victim.chunk_length - 20
    data[mid:mid + 8] = b'\xff' * 8
    f.write_bytes(bytes(data))
    readable = len(list(read_messages(path)))
    return path, victim.chunk_start_offset, 300 - readable


def test_replay_warns_about_skipped_chunks(tmp_path, subprocess_env, capsys):
    path, offset, lost = damaged_bag(tmp_path)
    assert lost > 0
    assert cli.main(['info', '--check', str(path)]) == 0  # info --check sees it too
    out = capsys.readouterr().out
    assert f'DAMAGED ({lost} messages known lost)' in out and f'recover {path}' in out
    res = subprocess.run(['bridge-sim', 'replay', str(path), '--rate', '1000', '--wait', '0',
                          '--progress', '0'], capture_output=True, text=True,
                         env=subprocess_env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert f'published {300 - lost} messages' in res.stdout
    assert f'{lost} messages were skipped in 1 damaged part' in res.stderr
    assert f'corrupt chunk at byte {offset}' in res.stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_replay_signal_stops_cleanly(small_bag, subprocess_env, sig):
    proc = subprocess.Popen(['bridge-sim', 'replay', str(small_bag), '--rate', '0.01',
                             '--wait', '0', '--progress', '0'], env=subprocess_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith('replaying')
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr  # the signal rule (docs/hardening.md)
    assert 'Traceback' not in stderr and 'RCLError' not in stderr, stderr
    assert 'published' in stdout


# -- recorded messages whose CDR is corrupt (the container is sound) --------------------------

# 16 bytes: longer than a Float64's 12-byte CDR, which the middleware refuses to publish
# ('Failed to publish: cannot publish data'); b'' and 2 bytes do not deserialize
UNPUBLISHABLE = b'\x00\x01\x00\x00' + b'\xff' * 12
UNDECODABLE = (b'', b'\x00\x01')


def corrupt_payload_bag(tmp_path: Path, bad: dict[int, bytes], n: int = 20) -> Path:
    """n Float64 messages 10 ms apart on one topic; message k carries ``bad[k]`` if given."""
    path = tmp_path / 'cdr'
    with BagWriter(path) as bag:
        for k in range(n):
            data = bad.get(k, serialize_message(Float64(data=float(k))))
            bag.write(f'/cdr{os.getpid()}/x', 'std_msgs/msg/Float64', data, T0 + k * 10**7)
    return path


def test_undecodable_cdr_raises_mcap_file_error_naming_topic_and_time(tmp_path):
    from msgs_adapter.mcap import UndecodableMessageError

    bad = {3: UNDECODABLE[0], 11: UNDECODABLE[1]}
    path = corrupt_payload_bag(tmp_path, bad)
    good, skipped = [], []
    for m in read_messages(path):  # a reader that iterates skips and counts them
        try:
            good.append(m.decode().data)
        except McapFileError as exc:
            assert isinstance(exc, UndecodableMessageError)
            skipped.append((m.log_time_ns, str(exc)))
    assert good == [float(k) for k in range(20) if k not in bad]  # exact: CDR round trip
    assert [t for t, _ in skipped] == [T0 + k * 10**7 for k in sorted(bad)]
    for t, text in skipped:
        assert f'/cdr{os.getpid()}/x' in text and f'{t / 1e9:.9f} s' in text
        assert 'std_msgs/msg/Float64' in text and '\n' not in text


def test_replay_skips_and_counts_unpublishable_messages(tmp_path, subprocess_env):
    bad = {2: UNPUBLISHABLE, 9: UNPUBLISHABLE, 15: UNPUBLISHABLE}
    path = corrupt_payload_bag(tmp_path, bad)
    res = subprocess.run(['bridge-sim', 'replay', str(path), '--rate', '100', '--wait', '0',
                          '--progress', '0'], capture_output=True, text=True,
                         env=subprocess_env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert 'Traceback' not in res.stderr and 'RCLError' not in res.stderr, res.stderr
    assert f'published {20 - len(bad)} messages' in res.stdout
    warning = [ln for ln in res.stderr.splitlines() if 'could not be published' in ln]
    assert len(warning) == 1 and warning[0].startswith('bridge-sim replay: warning: ')
    assert f'{len(bad)} recorded messages were skipped' in warning[0]
    assert f'/cdr{os.getpid()}/x: {len(bad)} (first at log time {(T0 + 2 * 10**7) / 1e9:.3f}' \
        in warning[0]
