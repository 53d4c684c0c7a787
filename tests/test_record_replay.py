"""Recording and replay over real DDS: in-process Recorder/Replayer, and the CLI processes.

Each test has its own rclpy Context on its own domain (conftest); subprocesses get the same
domain through ``subprocess_env``. Receive times are taken with time.monotonic() in plain
rclpy subscriber callbacks, independent of the replayer's own bookkeeping.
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

from bridge_sim.cli.record import Recorder
from bridge_sim.cli.replay import Replayer, ReplayError
from conftest import spin_until
from msgs_adapter import ros_msgs
from msgs_adapter.mcap.io import BagWriter, read_messages, summarize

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


class Listener:
    """Plain subscriptions that note (monotonic receive time, message)."""

    def __init__(self, node, topics):
        self.got = {t: [] for t in topics}
        self.subs = [node.create_subscription(typ, t, self._cb(t), 100)
                     for t, typ in topics.items()]

    def _cb(self, topic):
        return lambda m: self.got[topic].append((time.monotonic(), m))


def executor_with(ctx, *nodes):
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    return ex


@pytest.mark.parametrize('rate', [1.0, 10.0])
def test_replay_timing_faithful(ros_context, tmp_path, rate):
    path = make_bag(tmp_path / 'bag')
    sub_node = rclpy.create_node('listener', context=ros_context)
    rep_node = rclpy.create_node('replay', context=ros_context)
    lis = Listener(sub_node, {WIND: Float64, DISP: Float64MultiArray})
    ex = executor_with(ros_context, sub_node, rep_node)
    rep = Replayer(rep_node, path, rate=rate, executor=ex)
    assert rep.wait_for_subscribers(5.0)
    stats = rep.run()
    spin_until(ex, lambda: len(lis.got[WIND]) == N
               and len(lis.got[DISP]) == N, timeout=2)

    wind = lis.got[WIND]
    assert [m.data for _, m in wind] == [float(k) for k in range(N)]  # all, in order
    assert len(lis.got[DISP]) == N
    assert stats.message_count == 2 * N
    recv = np.array([t for t, _ in wind])
    due = np.arange(N) / HZ / rate  # recorded spacing / rate [s] after the first message
    span = due[-1]  # 2.0 s / rate
    # The spec's 2 %, measured robustly against scheduler jitter: a single message can be
    # delivered ~5 ms late when other processes load the 2-core machine, which alone is
    # 2.5 % of the 0.2 s span at rate 10. So (1) the fitted slope of receive time against
    # recorded time is 1/rate within 2 % (one 5 ms outlier moves it ~0.15 %), and (2) the
    # drift from the first 10 to the last 10 messages (means) is under 2 % of the span,
    # which fails if pacing accumulates per-message error instead of being absolute.
    slope = np.polyfit(np.arange(N) / HZ, recv - recv[0], 1)[0]
    assert slope == pytest.approx(1.0 / rate, rel=0.02)
    dev = (recv - recv[0]) - due
    assert abs(dev[-10:].mean() - dev[:10].mean()) < 0.02 * span
    # single messages: scheduler jitter on a shared 2-core machine, loosely bounded
    assert stats.lateness_max_s < 0.05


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
    # 1 s of recording at rate 4 = 0.25 s of wall time at 50 Hz: about 12 ticks; generated
    # from recorded time, starting at the offset, never ahead of the last message + 1 tick
    assert 8 <= len(clock) <= 16
    assert clock[0] == T0 + 1_000_000_000
    assert clock[-1] <= T0 + 2_000_000_000 + int(rate * 1e9 / 50)
    with pytest.raises(ReplayError, match='no such topic'):
        Replayer(rep_node, path, topics=['/nope'])
    with pytest.raises(ReplayError, match='past the end'):
        Replayer(rep_node, path, start_offset_s=5.0)
    with pytest.raises(ReplayError, match='rate must be > 0'):
        Replayer(rep_node, path, rate=0)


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


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_record_cli_records_publisher_and_finalises(ros_context, tmp_path, subprocess_env,
                                                    sig):
    from rosbags.highlevel import AnyReader

    node = rclpy.create_node('bridge', namespace=NS, context=ros_context)
    wind = node.create_publisher(Float64, 'wind/speed', 10)
    modal = node.create_publisher(Float64, 'deck/modal_amplitude', 10)
    ex = executor_with(ros_context, node)
    out = tmp_path / 'rec'
    proc = subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--progress', '0.5',
                             '--namespace', NS],
                            env=subprocess_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert spin_until(ex, lambda: wind.get_subscription_count() > 0
                          and modal.get_subscription_count() > 0, timeout=20)
        sent, _ = _publish_until(ex, [wind, modal], 0.6, hz=100.0)
        spin_until(ex, lambda: False, timeout=0.3)  # let the last ones arrive
    finally:
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr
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
    node = rclpy.create_node('bridge', namespace=NS, context=ros_context)
    wind = node.create_publisher(Float64, 'wind/speed', 10)
    ex = executor_with(ros_context, node)
    out = tmp_path / 'rec'
    proc = subprocess.Popen(['bridge-sim', 'record', '-o', str(out), '--progress', '0',
                             '--namespace', NS],
                            env=subprocess_env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        assert spin_until(ex, lambda: wind.get_subscription_count() > 0, timeout=20)
        sent, sent_at = _publish_until(ex, [wind], 2.0, hz=50.0)
    finally:
        kill_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    reader = read_messages(out)
    got = [m.decode().data for m in reader]
    assert not reader.finalized
    assert got == [float(k) for k in range(len(got))]
    # all sent more than chunk_flush_s (1 s) + 0.3 s margin before the kill are on disk
    assert len(got) >= sum(1 for t in sent_at if t < kill_ns - 1.3e9)
    res = subprocess.run(['bridge-sim', 'info', str(out)], capture_output=True, text=True,
                         env=subprocess_env, timeout=30)
    assert res.returncode == 0, res.stderr
    assert 'NOT FINALISED' in res.stdout and f'{len(got)} msgs' in res.stdout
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
