"""What the recorder writes is what the readers read, and a hostile peer cannot exhaust it
(issue 31.2): every message is checked against the one bound a recording holds
(``msgs_adapter.mcap.limits.MAX_MESSAGE_BYTES``, shared with the readers' chunk bound), a
longer one is skipped, counted, warned about with its topic escaped and noted in the bag;
what waits to be written is bounded in bytes; a killed recorder's file still recovers.

Real rclpy/DDS peers publishing raw CDR (serialized bytes), the real `bridge-sim record`
process, and the result read back by the mcap library's own reader (and rosbags).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from msgs_adapter.mcap import BagWriter, read_messages
from msgs_adapter.mcap.errors import MessageTooLargeError
from msgs_adapter.mcap.limits import MAX_CHUNK_BYTES, MAX_MESSAGE_BYTES, MAX_RECORD_BYTES

NS = f'/rb{os.getpid()}'
BIG = f'{NS}/flood'
WIND = f'{NS}/wind/speed'
BYTES = 'std_msgs/msg/UInt8MultiArray'


def cdr_bytes(n: int, fill: bytes | None = None) -> bytes:
    """A UInt8MultiArray's CDR of exactly ``n`` bytes (header 4, empty layout 8, the
    sequence's length 4, then n - 16 data bytes): raw CDR, as a hostile peer sends it."""
    body = fill if fill is not None else bytes(n - 16)
    assert len(body) == n - 16
    return (b'\x00\x01\x00\x00' + (0).to_bytes(4, 'little') + (0).to_bytes(4, 'little')
            + (n - 16).to_bytes(4, 'little') + body)


def mcap_chunks_and_messages(bag):
    """(uncompressed chunk sizes, [(topic, length)]) read by the mcap library itself."""
    from mcap.reader import make_reader

    (f,) = sorted(bag.glob('*.mcap'))
    with open(f, 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        chunks = [ci.uncompressed_size for ci in summary.chunk_indexes]
        msgs = [(ch.topic, len(m.data)) for _, ch, m in reader.iter_messages()]
    return chunks, msgs


def test_writer_keeps_every_chunk_within_what_the_readers_take(tmp_path):
    """Small messages, then one of exactly MAX_MESSAGE_BYTES (incompressible): it closes
    the open chunk before it, so no chunk passes MAX_CHUNK_BYTES and no chunk record
    MAX_RECORD_BYTES; one byte more is refused, and the bag goes on."""
    bag = tmp_path / 'bag'
    with BagWriter(bag, compression='zstd') as w:
        for k in range(4):
            w.write('/small', BYTES, cdr_bytes(400_000), 10 + k)
        w.write(BIG, BYTES, cdr_bytes(MAX_MESSAGE_BYTES, os.urandom(MAX_MESSAGE_BYTES - 16)),
                20)
        with pytest.raises(MessageTooLargeError, match=f'more than the {MAX_MESSAGE_BYTES}'):
            w.write('/x\nbridge-sim info: error: forged', BYTES,
                    cdr_bytes(MAX_MESSAGE_BYTES + 1), 21)
        w.write('/small', BYTES, cdr_bytes(1000), 22)
    chunks, msgs = mcap_chunks_and_messages(bag)
    assert max(chunks) <= MAX_CHUNK_BYTES
    assert [n for _, n in msgs] == [400_000] * 4 + [MAX_MESSAGE_BYTES, 1000]
    ours = read_messages(bag)
    assert [len(m.data) for m in ours] == [n for _, n in msgs]
    assert not ours.damage
    with open(next(bag.glob('*.mcap')), 'rb') as fh:
        from mcap.reader import make_reader

        compressed = [ci.compressed_size for ci in make_reader(fh).get_summary().chunk_indexes]
    assert max(compressed) <= MAX_RECORD_BYTES


def test_the_refusal_names_the_topic_escaped(tmp_path):
    with BagWriter(tmp_path / 'bag') as w:
        with pytest.raises(MessageTooLargeError) as e:
            w.write('/x\n\x1b[31mred', BYTES, cdr_bytes(MAX_MESSAGE_BYTES + 1), 1)
    text = str(e.value)
    assert '\n' not in text and '\x1b' not in text and r'/x\n\x1b[31mred' in text


class Lines:
    """A subprocess's stdout lines, collected on a thread."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._t = threading.Thread(target=lambda: self.lines.extend(stream), daemon=True)
        self._t.start()

    def has(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))


def _recorder(env, out, *extra):
    return subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--progress', '0.3',
                             '--topics', BIG, WIND, *extra], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _peer(ctx):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64, UInt8MultiArray

    node = rclpy.create_node('hostile', namespace=NS, context=ctx)
    big = node.create_publisher(UInt8MultiArray, BIG, 10)
    wind = node.create_publisher(Float64, WIND, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return node, ex, big, wind


@pytest.mark.ros
def test_record_skips_counts_and_notes_messages_longer_than_a_recording_holds(
        ros_context, tmp_path, subprocess_env):
    """A peer publishes raw CDR on a recorded topic: two messages longer than a recording
    holds (one byte over the bound, and 80 MB), one of exactly the bound, and small ones
    on another topic between. The recorder skips the two, warns with the topic, notes the
    count in the bag, and records the rest: the mcap library reads every message back."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from support.ros import spin_until

    node, ex, big, wind = _peer(ros_context)
    out = tmp_path / 'rec'
    proc = _recorder(subprocess_env, out)
    lines = Lines(proc.stdout)
    try:
        assert spin_until(ex, lambda: big.get_subscription_count() > 0
                          and wind.get_subscription_count() > 0, timeout=30)
        sizes = [MAX_MESSAGE_BYTES + 1, 80_000_000, MAX_MESSAGE_BYTES, 1000]
        for k, n in enumerate(sizes):
            wind.publish(serialize_message(Float64(data=float(k))))
            big.publish(cdr_bytes(n))
            # one at a time: the publisher's own queue of 10 never overwrites one unsent
            assert spin_until(ex, lambda k=k: lines.has(f'{WIND} {k + 1}'), timeout=60)
        assert spin_until(ex, lambda: lines.has(f'{BIG} 2'), timeout=60)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err
    warned = [ln for ln in err.splitlines() if 'warning' in ln and BIG in ln]
    assert warned and f'more than the {MAX_MESSAGE_BYTES} a recording holds' in warned[0]
    assert 'not recorded' in err and f'{BIG} 2' in err.splitlines()[-1]
    chunks, msgs = mcap_chunks_and_messages(out)
    assert max(chunks) <= MAX_CHUNK_BYTES
    assert [n for t, n in msgs if t == BIG] == [MAX_MESSAGE_BYTES, 1000]
    assert len([t for t, _ in msgs if t == WIND]) == 4
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:  # the finalised bag opens in rosbags too
        assert sum(1 for _ in r.messages()) == 6
    info = subprocess.run(['bridge-sim', 'info', str(out)], capture_output=True, text=True,
                          env=subprocess_env, timeout=60)
    assert info.returncode == 0, info.stderr
    assert (f'Not recorded: 2 messages longer than a recording holds ({MAX_MESSAGE_BYTES} '
            'bytes)') in info.stdout


def rss(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (the peak) of a live process [bytes], from /proc."""
    out = {}
    with open(f'/proc/{pid}/status') as fh:
        for line in fh:
            key, _, value = line.partition(':')
            if key in ('VmRSS', 'VmHWM'):
                out[key] = int(value.split()[0]) * 1024
    return out


#: a burst a hostile peer sends at once: FLOOD x FLOOD_BYTES, within the write queue
#: (QUEUE_BYTES), so every message is recorded whatever the timing
FLOOD, FLOOD_BYTES = 12, 20_000_000
#: what the recorder may keep after such a burst, once written [bytes]: its Python and
#: C heaps' leftovers (measured: 2.5 MB after this burst, 22 MB after 100 x 20 MB; the
#: peak was 300 MB above the start, the bound below 776 MB). Under rmw's own memory policy
#: (PREALLOCATED_WITH_REALLOC) the reader's payload pool kept every payload at 20 MB for
#: the topic's lifetime: at least FLOOD x FLOOD_BYTES = 240 MB more
KEPT_AFTER = 100_000_000


@pytest.mark.ros
def test_memory_comes_back_after_a_burst_of_long_messages(ros_context, tmp_path,
                                                          subprocess_env):
    """A peer with a 1000-deep reliable history sends 12 x 20 MB at once. The recorder's
    peak is within the bound docs/hardening.md states (what DDS holds, at most the burst,
    plus the write queue and the writer's chunk), every message is recorded, and its
    memory comes back to within KEPT_AFTER of what it had before: the shipped profile's
    DYNAMIC readers free a taken sample, and the writer thread trims the C heap. Memory
    from /proc of the real `bridge-sim record`; the bag read back by the mcap library."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt8MultiArray

    from bridge_sim.ros.recorder import QUEUE_BYTES
    from support.ros import spin_until

    node = rclpy.create_node('hostile', namespace=NS, context=ros_context)
    big = node.create_publisher(UInt8MultiArray, BIG, QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    out = tmp_path / 'rec'
    proc = _recorder(subprocess_env, out)
    lines = Lines(proc.stdout)
    try:
        assert spin_until(ex, lambda: big.get_subscription_count() > 0, timeout=30)
        assert spin_until(ex, lambda: lines.has('0 messages'), timeout=30)  # spinning
        before = rss(proc.pid)['VmRSS']
        for k in range(FLOOD):
            big.publish(cdr_bytes(FLOOD_BYTES, bytes([k]) * (FLOOD_BYTES - 16)))
        assert spin_until(ex, lambda: lines.has(f'{BIG} {FLOOD}'), timeout=300)
        peak = rss(proc.pid)['VmHWM']
        # DDS's part (the burst, FLOOD <= depth), the queue, the open chunk and its
        # compressed copy (3 x 64 MiB), and 64 MiB for the rest
        assert peak - before <= FLOOD * FLOOD_BYTES + QUEUE_BYTES + 4 * MAX_CHUNK_BYTES
        # memory comes back (a deadline, not a speed: the trim follows the last write)
        assert spin_until(ex, lambda: rss(proc.pid)['VmRSS'] - before <= KEPT_AFTER,
                          timeout=60), (before, rss(proc.pid))
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err and 'not recorded' not in err
    _, msgs = mcap_chunks_and_messages(out)
    assert msgs == [(BIG, FLOOD_BYTES)] * FLOOD
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:
        fills = [raw[16] for _, _, raw in r.messages()]
    assert fills == list(range(FLOOD))  # each once, in order


SLOW_PEER = """
import sys
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt8MultiArray
topic, n = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node('slow_peer')
pub = node.create_publisher(UInt8MultiArray, topic, QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() == 0:
    rclpy.spin_once(node, timeout_sec=0.05)
pub.publish(b'\\x00\\x01\\x00\\x00' + bytes(8) + (n - 16).to_bytes(4, 'little') + bytes(n - 16))
print('published', flush=True)
while rclpy.ok():
    rclpy.spin_once(node, timeout_sec=0.5)
"""


def _slow_profile(path):
    """The shipped loopback profile whose writers send through a flow controller of
    64 kB a second: a peer whose long message arrives one fragment at a time."""
    from bridge_sim.ros.dds import PROFILE_FILE

    text = PROFILE_FILE.read_text()
    text = text.replace('<useBuiltinTransports>false</useBuiltinTransports>', """
        <useBuiltinTransports>false</useBuiltinTransports>
        <flow_controller_descriptor_list><flow_controller_descriptor>
          <name>slow</name><max_bytes_per_period>65536</max_bytes_per_period>
          <period_ms>1000</period_ms>
        </flow_controller_descriptor></flow_controller_descriptor_list>""")
    text = text.replace('<publishMode><kind>SYNCHRONOUS</kind></publishMode>',
                        '<publishMode><kind>ASYNCHRONOUS</kind>'
                        '<flow_controller_name>slow</flow_controller_name></publishMode>')
    assert 'flow_controller_name' in text and '<name>slow</name>' in text
    path.write_text(text.replace('"bridge_sim_loopback"', '"slow_peer"'))
    return path


def vm(pid: int) -> dict[str, int]:
    """VmSize (address space) and VmRSS of a live process [bytes], from /proc."""
    out = {}
    with open(f'/proc/{pid}/status') as fh:
        for line in fh:
            key, _, value = line.partition(':')
            if key in ('VmSize', 'VmRSS'):
                out[key] = int(value.split()[0]) * 1024
    return out


@pytest.mark.ros
def test_a_long_message_costs_what_has_arrived_not_what_it_declares(tmp_path,
                                                                    subprocess_env):
    """A peer sends one 400 MB message at 64 kB/s (a flow controller): Fast DDS allocates
    the size the first fragment declares. Under rmw's own reader memory policy
    (PREALLOCATED_WITH_REALLOC: realloc, then memset) the recorder's RSS took the 400 MB
    at once (+402 MB, measured); under the shipped profile's DYNAMIC readers (calloc:
    fresh pages) it grows only with what arrived (+28 MB). The oracle: the address space
    grows by the declared size (the allocation was made), the RSS by less than 100 MB
    (a minute at 64 kB/s is 4 MB, the rest DDS's and the shared-memory mapping)."""
    from support.ros import spin_until

    declared = 400_000_000
    env = dict(subprocess_env, FASTRTPS_DEFAULT_PROFILES_FILE=str(
        _slow_profile(tmp_path / 'slow.xml')), RMW_FASTRTPS_USE_QOS_FROM_XML='1',
        ROS_AUTOMATIC_DISCOVERY_RANGE='SYSTEM_DEFAULT')  # the profile: loopback only
    env['FASTDDS_DEFAULT_PROFILES_FILE'] = env['FASTRTPS_DEFAULT_PROFILES_FILE']
    proc = _recorder(subprocess_env, tmp_path / 'rec')
    lines = Lines(proc.stdout)
    peer = None
    try:
        assert spin_until(_Idle(), lambda: lines.has('0 messages'), timeout=60)
        before = vm(proc.pid)
        peer = subprocess.Popen([sys.executable, '-c', SLOW_PEER, BIG, str(declared)],
                                env=env, stdout=subprocess.PIPE, text=True)
        assert peer.stdout.readline().strip() == 'published'
        assert spin_until(_Idle(), lambda: vm(proc.pid)['VmSize'] - before['VmSize']
                          >= declared, timeout=120, step=0.2), (before, vm(proc.pid))
        grown = vm(proc.pid)['VmRSS'] - before['VmRSS']
        assert grown < 100_000_000, grown
    finally:
        if peer is not None:
            peer.terminate()
            peer.wait(30)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and 'Traceback' not in err, err


class _Idle:
    """An executor-like pause for spin_until where this process spins nothing."""

    @staticmethod
    def spin_once(timeout_sec: float) -> None:
        time.sleep(timeout_sec)


@pytest.mark.ros
def test_a_killed_recorder_after_skipping_leaves_a_recoverable_file(
        ros_context, tmp_path, subprocess_env):
    """SIGKILL after an oversize message was skipped: the live file reads up to its last
    chunk and `bridge-sim recover` finalises a copy that the mcap library reads."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from support.ros import spin_until

    node, ex, big, wind = _peer(ros_context)
    out = tmp_path / 'rec'
    proc = _recorder(subprocess_env, out)
    Lines(proc.stdout)
    try:
        assert spin_until(ex, lambda: big.get_subscription_count() > 0
                          and wind.get_subscription_count() > 0, timeout=30)
        big.publish(cdr_bytes(MAX_MESSAGE_BYTES + 1))
        big.publish(cdr_bytes(5000))
        k = 0

        def on_disk() -> bool:
            nonlocal k
            wind.publish(serialize_message(Float64(data=float(k))))
            k += 1
            topics = [m.topic for m in read_messages(out)]
            return BIG in topics and topics.count(WIND) >= 20

        assert spin_until(ex, on_disk, timeout=60, step=0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    assert f'{BIG}: dropped what a peer sent' in err and 'Traceback' not in err
    fixed = tmp_path / 'fixed'
    res = subprocess.run(['bridge-sim', 'recover', str(out), '-o', str(fixed)],
                         capture_output=True, text=True, env=subprocess_env, timeout=120)
    assert res.returncode == 0, res.stderr
    chunks, msgs = mcap_chunks_and_messages(fixed)
    assert [n for t, n in msgs if t == BIG] == [5000]
    assert len([t for t, _ in msgs if t == WIND]) >= 20


@pytest.mark.ros
def test_a_full_write_queue_drops_counts_and_notes_never_grows(ros_context, tmp_path,
                                                              monkeypatch):
    """The disk stalls (the writer's lock held) while a peer publishes: the recorder holds
    at most QUEUE_BYTES of messages; the rest are counted, warned about and noted in the
    bag; once the disk goes on, everything queued is written in order."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    import bridge_sim.ros.recorder as rec_mod
    from msgs_adapter.mcap import summarize
    from support.ros import spin_until

    monkeypatch.setattr(rec_mod, 'QUEUE_BYTES', 1_000_000)
    node, ex, big, _ = _peer(ros_context)
    rec_node = rclpy.create_node('recorder', context=ros_context)
    rex = SingleThreadedExecutor(context=ros_context)
    rex.add_node(rec_node)
    writer = BagWriter(tmp_path / 'bag')
    rec = rec_mod.Recorder(rec_node, writer, topics=[BIG], discovery_period_s=0.05)
    try:
        assert spin_until(rex, lambda: big.get_subscription_count() > 0, timeout=30)
        with writer._lock:  # the disk stalls: the writer thread waits on its first message
            for k in range(10):
                big.publish(cdr_bytes(300_000, bytes([k]) * (300_000 - 16)))
                ex.spin_once(timeout_sec=0)
            assert spin_until(rex, lambda: sum(rec.queue_full.values()) == 7, timeout=60)
            assert rec._queued_bytes <= rec_mod.QUEUE_BYTES
        rec.drain()
    finally:
        rec.destroy()
        writer.close()
    got = [m.data[16] for m in read_messages(tmp_path / 'bag')]
    assert got == [0, 1, 2]  # the queued ones, in order; 7 found the queue full
    assert summarize(tmp_path / 'bag').queue_full == 7
    assert rec.guard.counts == {BIG: 7}


@pytest.mark.ros
def test_messages_before_the_first_clock_are_bounded_in_bytes(ros_context, tmp_path,
                                                              monkeypatch):
    """--use-sim-time keeps what arrives before /clock to stamp it later: at most
    PRE_CLOCK_BYTES of it (it was 10 000 messages of any length: 630 GB at the bound)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    import bridge_sim.ros.recorder as rec_mod
    from support.ros import spin_until

    monkeypatch.setattr(rec_mod, 'PRE_CLOCK_BYTES', 1_000_000)
    node, ex, big, _ = _peer(ros_context)
    clock = node.create_publisher(Clock, '/clock', 10)
    rec_node = rclpy.create_node('recorder', context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    rex = SingleThreadedExecutor(context=ros_context)
    rex.add_node(rec_node)
    writer = BagWriter(tmp_path / 'bag', log_time='sim')
    rec = rec_mod.Recorder(rec_node, writer, topics=[BIG], discovery_period_s=0.05,
                           use_sim_time=True)
    try:
        assert spin_until(rex, lambda: big.get_subscription_count() > 0, timeout=30)
        for _ in range(5):
            big.publish(cdr_bytes(300_000))
            ex.spin_once(timeout_sec=0)
        assert spin_until(rex, lambda: len(rec._pending) + rec.pre_clock_dropped == 5,
                          timeout=60)
        assert len(rec._pending) == 3 and rec.pre_clock_dropped == 2
        assert rec._pending_bytes <= rec_mod.PRE_CLOCK_BYTES
        while not writer.message_count:
            clock.publish(Clock(clock=rclpy.time.Time(seconds=5).to_msg()))
            ex.spin_once(timeout_sec=0)
            big.publish(cdr_bytes(100))
            rex.spin_once(timeout_sec=0.05)
        rec.drain()
    finally:
        rec.destroy()
        writer.close()
    lengths = [len(m.data) for m in read_messages(tmp_path / 'bag')]
    assert lengths[:3] == [300_000] * 3


def _uint8_cdr_schema(w):
    return w.register_schema('std_msgs/msg/UInt8MultiArray', 'ros2msg',
                             b'std_msgs/MultiArrayLayout layout\nuint8[] data\n')


def test_recover_keeps_the_copy_readable_when_the_source_held_a_big_message(tmp_path):
    """Another writer (the mcap library, chunks of 900 kB) closed a chunk of small
    messages, then wrote a message of 64 MiB - 4 kB in a chunk of its own: a file every
    reader takes. recover used to append that message to its open chunk of small ones: a
    68 MB chunk, and a copy that info, replay and view refused whole. Now the copy's
    chunks are within the bound, every message copied, read back by the mcap library."""
    from mcap.writer import CompressionType, Writer

    from support.cli import run_cli

    src = tmp_path / 'src.mcap'
    big = MAX_CHUNK_BYTES - 4096
    with open(src, 'wb') as f:
        w = Writer(f, chunk_size=900_000, compression=CompressionType.NONE)
        w.start(profile='ros2', library='another writer')
        sid = _uint8_cdr_schema(w)
        small = w.register_channel('/small', 'cdr', sid, {'offered_qos_profiles': ''})
        large = w.register_channel('/big', 'cdr', sid, {'offered_qos_profiles': ''})
        for k in range(9):
            w.add_message(small, k, cdr_bytes(100_000), k)
        w.add_message(large, 20, cdr_bytes(big), 20)
        w.add_message(small, 30, cdr_bytes(1000), 30)
        w.finish()
    assert len(list(read_messages(src))) == 11  # the source reads
    out = tmp_path / 'copy'
    res = run_cli('recover', src, '-o', out)
    assert res.returncode == 0, res.stderr
    chunks, msgs = mcap_chunks_and_messages(out)
    assert max(chunks) <= MAX_CHUNK_BYTES
    assert [n for t, n in msgs if t == '/big'] == [big]
    assert [n for t, n in msgs if t == '/small'] == [100_000] * 9 + [1000]
    info = run_cli('info', '--check', out)
    assert info.returncode == 0, info.stderr
    assert 'Messages:    11' in info.stdout


def test_info_reads_a_summary_of_many_channels_and_chunks_in_one_pass(tmp_path):
    """A finalised file of 40 000 channels, each with one message in a chunk of its own
    (11 MB): info matched every channel against every chunk index (1.6e9 look-ups: it was
    stopped after 300 s, 73 s of CPU). Now one pass (1.4 s of CPU); the oracle is the
    hostile tiers' "no hang", with room for a loaded machine."""
    from mcap.writer import CompressionType, Writer

    from support.cli import run_cli

    n = 40_000
    path = tmp_path / 'many.mcap'
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=16, compression=CompressionType.NONE)
        w.start(profile='ros2', library='another writer')
        sid = _uint8_cdr_schema(w)
        channels = [w.register_channel(f'/t{k}', 'cdr', sid) for k in range(n)]
        for k, cid in enumerate(channels):
            w.add_message(cid, k, cdr_bytes(16), k)
        w.finish()
    res = run_cli('info', path, timeout=30)
    assert res.returncode == 0, res.stderr
    assert f'Topics:      {n}' in res.stdout and f'Messages:    {n}' in res.stdout


@pytest.mark.parametrize('messages', [400, 1600], ids=['fails-in-close', 'fails-in-write'])
def test_recover_onto_a_full_disk_leaves_nothing_and_exits_1(tmp_path, messages):
    """A 256 kB disk: the copy fails when its chunk is written at the close (400 messages
    of 2 kB: one chunk) or in the copying (1600: chunks of 1 MiB). recover said
    'recovered 400 messages ... lost: nothing readable was lost' and exited 0, leaving an
    unfinalised 256 kB copy; now one error line naming the output, exit status 1 (the
    file rules' full disk), no copy left, the source unchanged."""
    from support.cli import run_cli
    from support.disk import small_disk

    src = tmp_path / 'src'
    with BagWriter(src) as w:
        for k in range(messages):
            w.write('/d', BYTES, cdr_bytes(2000, os.urandom(1984)), k)
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    with small_disk(tmp_path / 'disk', '256k') as kind:
        if kind != 'tmpfs':
            pytest.skip('mounting a tmpfs is not permitted here')
        out = tmp_path / 'disk' / 'copy'
        res = run_cli('recover', src, '-o', out)
        assert res.returncode == 1, (res.stdout, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and 'No space left on device' in lines[0]
        assert str(out) in lines[0] and 'recovered' not in res.stdout
        assert not out.exists() and not list((tmp_path / 'disk').iterdir())
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before


def test_a_bag_of_many_topics_keeps_its_metadata_within_what_the_readers_take(tmp_path):
    """Each topic adds about 700 bytes to metadata.yaml; 4000 topics (`record --all` on a
    crowded graph, or a peer's sensors/*/imu) made 2.7 MB, and info, replay and view
    refused the bag ('metadata.yaml is 2723401 bytes, more than the 1048576 ...'). Now a
    topic that would take it past the bound is refused (TooManyTopicsError: the bag goes
    on), and recover of a bare file of that many channels says which it left out."""
    from mcap.writer import CompressionType, Writer

    from msgs_adapter.mcap.errors import TooManyTopicsError
    from msgs_adapter.mcap.metadata import MAX_METADATA_BYTES
    from support.cli import run_cli

    n = 1600
    src = tmp_path / 'many.mcap'
    with open(src, 'wb') as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile='ros2', library='another writer')
        sid = _uint8_cdr_schema(w)
        for k in range(n):
            cid = w.register_channel(f'/sensors/s{k}/imu', 'cdr', sid,
                                     {'offered_qos_profiles': ''})
            w.add_message(cid, k, cdr_bytes(16), k)
        w.finish()
    out = tmp_path / 'copy'
    res = run_cli('recover', src, '-o', out)
    assert res.returncode == 0, res.stderr
    assert (out / 'metadata.yaml').stat().st_size <= MAX_METADATA_BYTES
    info = run_cli('info', out)
    assert info.returncode == 0, info.stderr
    kept = int(info.stdout.split('Topics:')[1].split()[0])
    assert 1000 < kept < n  # the bound's worth (about 1400 at these names)
    assert f'lost: {n - kept} topics ({n - kept} messages) were not copied' in res.stderr
    assert f'Not recorded: {n - kept} topics' in info.stdout
    with BagWriter(tmp_path / 'direct') as bag:
        refused = 0
        for k in range(n):
            try:
                bag.write(f'/t{k}', BYTES, cdr_bytes(16), k)
            except TooManyTopicsError:
                refused += 1
        with pytest.raises(TooManyTopicsError, match='metadata.yaml would pass'):
            bag.write(f'/t{n - 1}', BYTES, cdr_bytes(16), n)  # refused again, at once
    assert refused > 0
    assert (tmp_path / 'direct' / 'metadata.yaml').stat().st_size <= MAX_METADATA_BYTES
    assert len(list(read_messages(tmp_path / 'direct'))) == n - refused


def test_a_chunk_skipped_unread_counts_the_messages_it_held(tmp_path):
    """Another writer's 70 MB chunk (longer than a record may be) is skipped unread, as
    before; the message indexes after it now count its message as lost, where replay said
    '0 messages were skipped in 1 damaged part' and info showed no loss."""
    from mcap.writer import CompressionType, Writer

    from support.cli import run_cli

    path = tmp_path / 'big.mcap'
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=1024, compression=CompressionType.NONE)
        w.start(profile='ros2', library='another writer')
        sid = _uint8_cdr_schema(w)
        small = w.register_channel('/small', 'cdr', sid, {'offered_qos_profiles': ''})
        big = w.register_channel('/big', 'cdr', sid, {'offered_qos_profiles': ''})
        w.add_message(small, 1, cdr_bytes(2000), 1)
        w.add_message(big, 2, cdr_bytes(70_000_000), 2)
        w.add_message(small, 3, cdr_bytes(2000), 3)
        w.finish()
    reader = read_messages(path)
    assert [m.topic for m in reader] == ['/small', '/small']
    assert reader.skipped_messages == 1 and reader.truncated
    for check in (['--check'], []):  # the summary's word is not taken for that chunk
        info = run_cli('info', *check, path)
        assert info.returncode == 0, info.stderr
        assert 'DAMAGED (1 messages known lost)' in info.stdout


def test_recover_stopped_midway_leaves_no_copy_that_looks_whole(tmp_path):
    """SIGINT while recover copies: exit 130 and no copy. It left a finalised copy of
    144 895 of 300 000 messages that info showed as a sound recording."""
    src = tmp_path / 'src'
    with BagWriter(src, compression='none') as w:
        for k in range(200_000):
            w.write('/d', BYTES, cdr_bytes(200), k)
    out = tmp_path / 'copy'
    proc = subprocess.Popen(['bridge-sim', 'recover', str(src), '-o', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # '  10000 messages copied': the copy is under way
    assert 'messages copied' in first, first + proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err
    assert not out.exists()


def test_a_file_listed_twice_in_metadata_is_read_once(tmp_path):
    """metadata.yaml listing the bag's one file three times (twice by name, once through
    a link): info counted 1200 of 400 messages and replay would send each three times.
    Now each file is read once, whatever names it is listed under."""
    from support.cli import run_cli

    bag = tmp_path / 'bag'
    with BagWriter(bag) as w:
        for k in range(400):
            w.write('/d', BYTES, cdr_bytes(100), k)
    (bag / 'alias.mcap').symlink_to(bag / 'bag_0.mcap')
    meta = bag / 'metadata.yaml'
    text = meta.read_text()
    listed = '  relative_file_paths:\n  - bag_0.mcap\n'
    assert listed in text
    meta.write_text(text.replace(listed, listed + '  - bag_0.mcap\n  - alias.mcap\n'))
    assert len(list(read_messages(bag))) == 400
    for check in ([], ['--check']):
        info = run_cli('info', *check, bag)
        assert info.returncode == 0, info.stderr
        assert 'Messages:    400' in info.stdout
    res = run_cli('recover', bag, '-o', tmp_path / 'copy')
    assert res.returncode == 0, res.stderr
    assert len(list(read_messages(tmp_path / 'copy'))) == 400
