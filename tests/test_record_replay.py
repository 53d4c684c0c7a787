"""Recording and replay over real DDS: in-process Recorder/Replayer, and the CLI processes.

Each test has its own rclpy Context on its own domain (conftest); subprocesses get the same
domain through ``subprocess_env``. No wall-clock thresholds here: the replay's pacing
accuracy is measured by benchmarks/bench_recorder.py; these tests check what was delivered,
its order, and recorded stamps.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

from bridge_sim.ros.recorder import Recorder
from bridge_sim.ros.replayer import Replayer, ReplayError
from msgs_adapter import ros_msgs
from msgs_adapter.mcap import BagWriter, read_messages, summarize
from support.ros import Listener, spin_until, wait_until

pytestmark = pytest.mark.ros

# Topic names of this test process only: conftest's domain ids come from 5 blocks of 40
# chosen by pid, so a concurrent test run elsewhere on the machine can share a domain (seen:
# a foreign 39.0 m/s on /wind/speed). A pid namespace keeps other runs' messages out.
NS = f'/rr{os.getpid()}'
WIND = f'{NS}/wind/speed'
DISP = f'{NS}/deck/displacement'

T0 = 1_750_000_000_000_000_000
HZ = 50
N = 101  # 2 s at 50 Hz, first and last included


def make_bag(path, with_clock=False):
    """2 s at 50 Hz on WIND (data = k) and DISP (129 doubles), optionally /clock."""
    with BagWriter(path) as bag:
        for k in range(N):
            t = T0 + k * 1_000_000_000 // HZ
            bag.write(WIND, 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), t)
            bag.write(DISP, 'std_msgs/msg/Float64MultiArray',
                      serialize_message(ros_msgs.displacement_msg(np.full(129, k * 1e-3))),
                      t + 1000)
            if with_clock:
                bag.write('/clock', 'rosgraph_msgs/msg/Clock',
                          serialize_message(ros_msgs.clock_msg(t)), t + 2000)
    return path




def executor_with(ctx, *nodes):
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    return ex


def test_a_shutdown_between_two_waits_ends_the_replay_cleanly(ros_context, tmp_path):
    """rclpy's signal handler shuts the context down from another thread; a wait that
    starts after that raises RCLError 'the given context is not valid', not
    ExternalShutdownException (ros2/ros2cli#854; the fresh-clone CI saw `replay
    --foxglove` exit 1 on SIGTERM from it). The replay must return, not raise."""
    import threading

    from bridge_sim.ros.lifecycle import spin_once

    path = make_bag(tmp_path / 'bag')
    node = rclpy.create_node('replay', context=ros_context)
    ex = executor_with(ros_context, node)
    rep = Replayer(node, path, loop=True, executor=ex)
    passes = []

    def shut_down_while_replaying():
        # once it replays (a wait, not a fixed delay: a loaded machine starts later)
        wait_until(lambda: rep.stats.message_count > 0, 60)
        passes.append(rep.stats.message_count)
        rclpy.shutdown(context=ros_context)
    threading.Thread(target=shut_down_while_replaying, daemon=True).start()
    stats = rep.run()  # raised RCLError before the fix, whenever the race was lost
    assert passes and passes[0] > 0  # it was replaying when the context went
    assert stats.message_count >= passes[0]
    with pytest.raises(Exception, match='context is not valid'):
        ex.spin_once(timeout_sec=0.01)  # what rclpy does on its own
    assert spin_once(ex, 0.01) is False  # what our wrapper makes of it
    rep.destroy()


@pytest.mark.parametrize('rate', [1.0, 10.0])
def test_replay_delivers_all_in_order(ros_context, tmp_path, rate):
    path = make_bag(tmp_path / 'bag')
    sub_node = rclpy.create_node('listener', context=ros_context)
    rep_node = rclpy.create_node('replay', context=ros_context)
    lis = Listener(sub_node, {WIND: Float64, DISP: Float64MultiArray})
    ex = executor_with(ros_context, sub_node, rep_node)
    rep = Replayer(rep_node, path, rate=rate, executor=ex)
    assert rep.wait_for_subscribers(5.0)
    stats = rep.run()
    assert spin_until(ex, lambda: len(lis.got[WIND]) == N
                      and len(lis.got[DISP]) == N, timeout=5)
    assert [m.data for _, m in lis.got[WIND]] == [float(k) for k in range(N)]  # in order
    assert [m.data[0] for _, m in lis.got[DISP]] == pytest.approx(
        [k * 1e-3 for k in range(N)], abs=0)  # exact doubles through CDR
    assert stats.message_count == 2 * N and stats.loops == 1
    assert rep.damage == [] and rep.log_time == 'wall'
    # the recorded span, replayed at this rate, is a lower bound of the wall time taken
    # (pacing never runs ahead of the recording; no upper bound: that is the benchmark's)
    assert stats.wall_s >= (N - 1) / HZ / rate


def test_replay_offset_topics_and_clock(ros_context, tmp_path):
    path = make_bag(tmp_path / 'bag', with_clock=True)
    sub_node = rclpy.create_node('listener', context=ros_context)
    rep_node = rclpy.create_node('replay', context=ros_context)
    lis = Listener(sub_node, {WIND: Float64, '/clock': Clock, DISP: Float64MultiArray})
    ex = executor_with(ros_context, sub_node, rep_node)
    rate = 4.0
    rep = Replayer(rep_node, path, rate=rate, start_offset_s=1.0, topics=[WIND[1:], '/clock'],
                   clock=True, clock_hz=50.0, executor=ex)
    assert rep.skipped_clock  # the recorded /clock gives way to the generated one
    assert set(rep.publishers) == {WIND}
    assert rep.wait_for_subscribers(5.0)
    rep.run()
    spin_until(ex, lambda: len(lis.got[WIND]) == 51, timeout=2)
    assert [m.data for _, m in lis.got[WIND]] == [float(k) for k in range(50, N)]
    assert lis.got[DISP] == []
    # /clock is global: keep the stamps of this recording (2025), not another run's
    clock = [c for c in (ros_msgs.ns_from_time(m.clock) for _, m in lis.got['/clock'])
             if T0 <= c <= T0 + 3_000_000_000]
    assert clock == sorted(clock) and len(set(clock)) == len(clock)
    # generated from recorded time, starting at the offset, never ahead of the last
    # message + 1 tick
    assert len(clock) >= 2
    assert clock[0] == T0 + 1_000_000_000
    assert clock[-1] <= T0 + 2_000_000_000 + int(rate * 1e9 / 50)
    with pytest.raises(ReplayError, match='no such topic'):
        Replayer(rep_node, path, topics=['/nope'])
    with pytest.raises(ReplayError, match='past the end'):
        Replayer(rep_node, path, start_offset_s=5.0)
    for bad in (0, 1e-300, float('inf'), float('nan'), 1e6):
        with pytest.raises(ReplayError, match='rate must be between'):
            Replayer(rep_node, path, rate=bad)


def test_recorder_in_process_discovers_late_topics(ros_context, tmp_path):
    pub_node = rclpy.create_node('bridge', namespace=NS, context=ros_context)
    rec_node = rclpy.create_node('recorder', context=ros_context)
    ex = executor_with(ros_context, pub_node, rec_node)
    writer = BagWriter(tmp_path / 'bag')
    new = []
    rec = Recorder(rec_node, writer, namespaces=[NS, f'{NS}/b1'], discovery_period_s=0.05,
                   on_new_topic=lambda t, typ: new.append(t))
    wind = pub_node.create_publisher(Float64, WIND, 10)
    other = pub_node.create_publisher(Float64, f'{NS}/not_a_bridge_topic', 10)
    assert spin_until(ex, lambda: wind.get_subscription_count() > 0, timeout=5)
    late = pub_node.create_publisher(Float64MultiArray, f'{NS}/b1/deck/displacement', 10)
    assert spin_until(ex, lambda: late.get_subscription_count() > 0, timeout=5)
    for k in range(20):
        wind.publish(Float64(data=float(k)))
        late.publish(ros_msgs.displacement_msg(np.full(129, float(k))))
        other.publish(Float64(data=-1.0))
        ex.spin_once(timeout_sec=0.005)
    assert spin_until(ex, lambda: writer.message_count == 40, timeout=5)
    rec.destroy()
    writer.close()
    assert new == [WIND, f'{NS}/b1/deck/displacement']
    msgs = list(read_messages(tmp_path / 'bag'))
    assert [m.decode().data for m in msgs if m.topic == WIND] == [
        float(k) for k in range(20)]
    disp = [m.decode() for m in msgs if m.topic == f'{NS}/b1/deck/displacement']
    assert [d.data[0] for d in disp] == [float(k) for k in range(20)]
    for m in msgs:  # publish time = DDS source stamp, before the receive (log) time
        assert 0 <= m.log_time_ns - m.publish_time_ns < 1_000_000_000


class LineReader:
    """Collects a subprocess's output lines on a thread (so the test never blocks on it)."""

    def __init__(self, stream) -> None:
        import threading

        self.lines: list[str] = []
        self._t = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self._t.start()

    def _run(self, stream) -> None:
        for line in stream:
            self.lines.append(line)

    def has(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def text(self) -> str:
        self._t.join(20)
        return ''.join(self.lines)


def _publish_until(ex, pubs, seconds, hz=100.0, start=0):
    """Publish k = start, start+1, ... on every publisher at about ``hz`` for ``seconds``."""
    k = start
    deadline = time.monotonic() + seconds
    next_t = time.monotonic()
    sent_at = []
    while time.monotonic() < deadline:
        for p in pubs:
            p.publish(Float64(data=float(k)))
        sent_at.append(time.time_ns())
        k += 1
        next_t += 1.0 / hz
        while time.monotonic() < next_t:
            ex.spin_once(timeout_sec=max(0.0, next_t - time.monotonic()))
    return k, sent_at


def _record_cli(ctx, tmp_path, env, topics, progress, **popen):
    """A node publishing Float64 on ``topics`` in NS, its executor, and `bridge-sim record`
    started on NS into tmp_path/rec: (node, executor, publishers, out, process)."""
    node = rclpy.create_node('bridge', namespace=NS, context=ctx)
    pubs = tuple(node.create_publisher(Float64, t, 10) for t in topics)
    ex = executor_with(ctx, node)
    out = tmp_path / 'rec'
    proc = subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--progress', progress,
                             '--namespace', NS], env=env, **popen)
    return node, ex, pubs, out, proc


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_record_cli_records_publisher_and_finalises(ros_context, tmp_path, subprocess_env,
                                                    sig):
    from rosbags.highlevel import AnyReader

    node, ex, (wind, modal), out, proc = _record_cli(
        ros_context, tmp_path, subprocess_env, ('wind/speed', 'deck/modal_amplitude'), '0.5',
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = LineReader(proc.stdout)
    try:
        assert spin_until(ex, lambda: wind.get_subscription_count() > 0
                          and modal.get_subscription_count() > 0, timeout=20)
        sent, _ = _publish_until(ex, [wind, modal], 0.6, hz=100.0)
        # the recorder's progress line says when every message has arrived
        assert spin_until(ex, lambda: lines.has(f': {2 * sent} messages'), timeout=20)
    finally:
        proc.send_signal(sig)
        stderr = proc.stderr.read()
        proc.wait(20)
    stdout = lines.text()
    assert proc.returncode == 130, stderr  # the signal rule (docs/hardening.md)
    assert f'wrote {out}' in stdout and 'Traceback' not in stderr
    assert WIND in stdout  # progress lines name the topics
    reader = read_messages(out)
    msgs = list(reader)
    assert reader.finalized
    for topic in (WIND, f'{NS}/deck/modal_amplitude'):
        assert [m.decode().data for m in msgs if m.topic == topic] == [
            float(k) for k in range(sent)]
    with AnyReader([out]) as r:  # QoS copies agree, or rosbags would yield nothing
        assert sum(1 for _ in r.messages()) == 2 * sent


def test_record_cli_sigkill_leaves_readable_bag(ros_context, tmp_path, subprocess_env):
    node, ex, (wind,), out, proc = _record_cli(
        ros_context, tmp_path, subprocess_env, ('wind/speed',), '0',
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen = []
    try:
        assert spin_until(ex, lambda: wind.get_subscription_count() > 0, timeout=20)
        k = 0

        def on_disk() -> bool:  # publish on, until the live file holds >= 50 messages
            nonlocal k
            wind.publish(Float64(data=float(k)))
            k += 1
            seen[:] = [len(list(read_messages(out)))]
            return seen[0] >= 50

        assert spin_until(ex, on_disk, timeout=20, step=0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    reader = read_messages(out)
    got = [m.decode().data for m in reader]
    assert not reader.finalized and not reader.truncated
    assert got == [float(k) for k in range(len(got))]
    assert len(got) >= seen[0]  # what was on disk before the kill stays readable
    res = subprocess.run(['bridge-sim', 'info', str(out)], capture_output=True, text=True,
                         env=subprocess_env, timeout=30)
    assert res.returncode == 0, res.stderr
    assert 'NOT FINALISED' in res.stdout and f'{len(got)} msgs' in res.stdout
    assert f'bridge-sim recover {out}' in res.stdout
    assert summarize(out).message_count == len(got)


def test_replay_cli_reaches_plain_subscriber(ros_context, tmp_path, subprocess_env):
    path = make_bag(tmp_path / 'bag')
    node = rclpy.create_node('listener', context=ros_context)
    lis = Listener(node, {WIND: Float64, DISP: Float64MultiArray})
    ex = executor_with(ros_context, node)
    proc = subprocess.Popen(
        ['bridge-sim', 'replay', str(path), '--rate', '4', '--wait', '10', '--progress', '0.2'],
        env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ok = spin_until(ex, lambda: len(lis.got[WIND]) == N
                        and len(lis.got[DISP]) == N, timeout=20)
        if not ok:
            proc.kill()
            out, err = proc.communicate(timeout=10)
            first = {t: (v[0][1].data if t == WIND else None) for t, v in lis.got.items()
                     if v}
            raise AssertionError(f'got {[len(v) for v in lis.got.values()]} of {N}; first '
                                 f'{first}; replay said: {out[-800:]} {err[-800:]}')
        stdout, stderr = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert 'published 202 messages' in stdout
    assert [m.data for _, m in lis.got[WIND]] == [float(k) for k in range(N)]
    disp = [m for _, m in lis.got[DISP]]
    np.testing.assert_array_equal(np.frombuffer(disp[7].data, np.float64), np.full(129, 7e-3))


def _bag_with_description(path, docs):
    """bridge/description as the node records it (transient local, depth 1, reliable):
    ``docs`` at 0.5 s apart from T0, then WIND for 2 s, so the description's last message
    is replayed well before the end."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from msgs_adapter.mcap import qos_yaml

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with BagWriter(path) as bag:
        bag.add_topic(DESC, 'std_msgs/msg/String', qos_yaml([latched]))
        for k, doc in enumerate(docs):
            bag.write(DESC, 'std_msgs/msg/String', serialize_message(String(data=doc)),
                      T0 + k * 500_000_000)
        for k in range(N):
            bag.write(WIND, 'std_msgs/msg/Float64', serialize_message(Float64(data=float(k))),
                      T0 + 1_000_000_000 + k * 1_000_000_000 // HZ)
    return path


DESC = f'{NS}/bridge/description'


def test_replay_latches_the_description_for_a_late_ros_subscriber(ros_context, tmp_path):
    """bridge/description is state: recorded transient local, it is replayed transient
    local, so a ROS subscriber that joins after it was replayed (here: after the whole
    replay) still gets it from the replay's publisher, and only the latest: the replay
    keeps the recorded depth (1), not its 100 of volatile topics; a volatile late
    subscriber of the same topic gets nothing (the latching is the recorded QoS's, not an
    accident of timing), nor does a late subscriber of the volatile wind topic."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    docs = ['{"run": "first"}', '{"run": "second, after a parameter change"}']
    path = _bag_with_description(tmp_path / 'bag', docs)
    rep_node = rclpy.create_node('replay', context=ros_context)
    ex = executor_with(ros_context, rep_node)
    rep = Replayer(rep_node, path, rate=4.0, executor=ex)
    assert rep.publishers[DESC].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert rep.publishers[WIND].qos_profile.durability == DurabilityPolicy.VOLATILE
    assert rep.publishers[DESC].qos_profile.depth == 1
    stats = rep.run()  # nobody subscribes while it runs
    assert stats.published[DESC] == 2 and stats.published[WIND] == N

    late = rclpy.create_node('late', context=ros_context)
    ex.add_node(late)
    latched, volatile, wind = [], [], []
    late.create_subscription(String, DESC, latched.append, QoSProfile(  # room for both
        depth=10, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    late.create_subscription(String, DESC, volatile.append, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE))
    late.create_subscription(Float64, WIND, wind.append, 10)
    assert spin_until(ex, lambda: latched and latched[-1].data == docs[-1], timeout=15), \
        [m.data for m in latched]
    spin_until(ex, lambda: False, timeout=0.5)  # anything else already sent would be here
    assert [m.data for m in latched] == docs[-1:]
    assert volatile == [] and wind == []
