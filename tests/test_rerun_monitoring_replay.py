"""`bridge-sim view` of a recording with sensors rebuilds the live monitoring row (issue 16):
mid-span acceleration with its alarm bands, the alarm timeline (sim.alarms, the live
hysteresis) and the Welch PSD, from the recorded sensors/<name>/imu topics.

No mocks: the recording is made by a real BridgeNode (rclpy, its own in-process recorder)
with its virtual accelerometers on; the view is written by the CLI, checked by
`rerun rrd verify` and read back with Rerun's reader; the expected values come from the
MCAP read independently (the mcap package's reader, rclpy's deserializer) and from
sim.alarms / physics.observation.spectra run over those samples here.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.cli import main as cli
from bridge_sim.sim.alarms import AlarmParams
from bridge_sim.sim.severity import Severity

pytest.importorskip('rerun')
from support.bags import write_bag
from support.rerun import T0, frames_of, node_messages, read_rrd, simulate, verify

pytestmark = pytest.mark.slow

SLACK_NS = 1000  # a frame's samples: stamp <= frame stamp + 1 us (monitoring_replay)
SIM_S = 200.0  # bridge seconds recorded: S1 from 0.2 m decays ERROR -> WARN -> OK in it
MONITORING = ('/sensors/acceleration', '/sensors/alarm', '/spectrum/line')


def _record(path: Path, params: dict, until_s: float, change=None):
    """Run a real BridgeNode (its own recorder on ``path``) for ``until_s`` bridge seconds;
    ``change`` = (at_s, {parameter: value}): set atomically on the first tick past at_s,
    as `ros2 param set` would. Returns (the recording's path, the bridge time [s] of the
    change or None)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.ros.node import BridgeNode
    from support.ros import next_domain_id, spin_until

    ctx = Context()
    rclpy.init(context=ctx, domain_id=next_domain_id())
    changed_s = None
    try:
        node = BridgeNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in dict(params, record_path=str(path)).items()])
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        if change is not None:
            at_s, values = change
            assert spin_until(ex, lambda: node.rt.sim_time_s > at_s, timeout=60)
            res = node.set_parameters_atomically(
                [Parameter(k, value=v) for k, v in values.items()])
            assert res.successful, res.reason
            changed_s = node.rt.sim_time_s
        assert spin_until(ex, lambda: node.rt.sim_time_s > until_s, timeout=60)
        node.close()
    finally:
        rclpy.try_shutdown(context=ctx)
    return path, changed_s


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A real node run with sensors (25 Hz; quarter, mid, three-quarter span), recorded by
    the node's own recorder: S1 started at 0.2 m in still air (mid-span sees S1 at
    omega^2 a = 3 m/s^2, above the ERROR limit, and it decays through WARN to OK)."""
    # factor 50: 200 frames when every tick is on time (a frame a tick), so even a
    # loaded machine that runs half its ticks late (47 frames were seen at factor 100)
    # keeps well past frame 51, the one that draws the PSD
    # the alarm's window and hold of before issue 27 (5 s, 10 s): the decay crosses
    # both levels within the run (300 s of hold would outlast it)
    params = dict(sensors=True, sensor_rate=25.0, initial_mode='symmetric 1',
                  initial_amplitude=0.2, real_time_factor=50.0, alarm_window=5.0,
                  alarm_hold=10.0)
    return _record(tmp_path_factory.mktemp('rec') / 'mon', params, SIM_S)[0]


def read_independently(path: Path):
    """({topic: (stamps ns, a)}, [(stamp ns, regime, alarm_level, {key: value})]) with the
    mcap package's reader and rclpy's deserializer (not msgs_adapter's reader or the view's
    decoding)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    imu: dict = {}
    status = []
    (mcap_file,) = path.glob('*.mcap')
    with open(mcap_file, 'rb') as fh:
        for _, channel, message in make_reader(fh).iter_messages():
            if channel.topic.endswith('/imu'):
                m = deserialize_message(message.data, Imu)
                st = m.header.stamp
                imu.setdefault(channel.topic, []).append(
                    (st.sec * 1_000_000_000 + st.nanosec, m.linear_acceleration.z))
            elif channel.topic == '/diagnostics':
                m = deserialize_message(message.data, DiagnosticArray)
                st = m.header.stamp
                for s in m.status:
                    v = {kv.key: kv.value for kv in s.values}
                    status.append((st.sec * 1_000_000_000 + st.nanosec, v.get('regime'),
                                   v.get('alarm_level'), v))
    # the readings carry what the recording's /diagnostics says (REP 145: +g): the
    # dynamics are the reading less that (one value in these runs)
    gravity = {float(v['sensor_gravity [m/s^2]']) for *_, v in status
               if 'sensor_gravity [m/s^2]' in v}
    assert len(gravity) <= 1
    g = gravity.pop() if gravity else 0.0
    out = {}
    for topic, rows in imu.items():
        a = np.array(sorted(rows), dtype=object)
        out[topic] = (np.array(a[:, 0], dtype=np.int64), np.array(a[:, 1], dtype=float) - g)
    return out, status


def expected_alarm(imu: dict, frame_stamps, schedule=None):
    """The alarm level at each frame from sim.alarms over the recorded samples: per sample
    time the peak |a| over every sensor (as the node's Monitor feeds it), no galloping (the
    caller checks the regime). Thresholds: the node's defaults, or ``schedule`` [(stamp ns,
    warn, error)]: from the first sample after each stamp on, a new monitor (as the node
    builds one when the thresholds change)."""
    from bridge_sim.sim.alarms import AlarmMonitor, AlarmParams
    from bridge_sim.sim.config import PARAMETERS

    peak: dict = {}
    for stamps, a in imu.values():
        for s, v in zip(stamps.tolist(), np.abs(a).tolist()):
            peak[s] = max(peak.get(s, 0.0), v)
    todo = list(schedule or [(0, PARAMETERS['alarm_accel_warn'][0],
                              PARAMETERS['alarm_accel_error'][0])])
    mon = None
    times = sorted(peak)
    levels, i = [], 0
    for f in frame_stamps:
        while i < len(times) and times[i] <= f + SLACK_NS:
            while todo and (mon is None or todo[0][0] + SLACK_NS < times[i]):
                _, warn, err = todo.pop(0)
                mon = AlarmMonitor(AlarmParams(accel_warn=warn, accel_error=err, window=5.0,
                                       hold=10.0))
            mon.update((times[i] - times[0]) * 1e-9, peak[times[i]])
            i += 1
        levels.append('ok' if mon is None else mon.level.name.lower())
    return levels


def test_view_rebuilds_the_monitoring_row_of_a_recording(recording, tmp_path):
    from bridge_sim.cli.spectrum import model_modes
    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.physics.observation.spectra import welch_psd
    from bridge_sim.sim.config import PARAMETERS
    from msgs_adapter.rerun.monitoring import PSD_H, PSD_W

    out = tmp_path / 'mon.rrd'
    assert cli.main(['view', str(recording), '--save', str(out)]) == 0
    verify(out)
    data = read_rrd(out)
    imu, status = read_independently(recording)
    assert set(imu) == {'/sensors/quarter/imu', '/sensors/mid/imu',
                        '/sensors/three_quarter/imu'}
    # --- acceleration: at every frame the mid sensor's latest reading, exactly (float64)
    acc = data['/sensors/acceleration']
    frames = data['/bridge/deck']['sim_time']
    # the first frame may precede the samples; how many frames 200 bridge seconds give
    # depends on the machine's load (a late tick asks for more time: 100 idle, 47 seen on
    # a loaded CI machine), 20 is a floor that still tests many frames
    assert acc['rows'] >= len(frames) - 1 >= 20
    stamps, a_mid = imu['/sensors/mid/imu']
    idx = np.searchsorted(stamps, np.array(acc['sim_time']) + SLACK_NS, side='right') - 1
    vals = np.array(acc['cols']['Scalars:scalars'])
    np.testing.assert_array_equal(vals[:, 0], a_mid[idx])
    warn, err = PARAMETERS['alarm_accel_warn'][0], PARAMETERS['alarm_accel_error'][0]
    np.testing.assert_array_equal(vals[:, 1:], np.tile([warn, -warn, err, -err],
                                                       (len(vals), 1)))
    # --- the alarm timeline: sim.alarms over the same samples, one state per change
    assert status and not [r for _, r, _, _ in status if r == 'galloping']  # still air
    levels = expected_alarm(imu, acc['sim_time'])
    changes = [(t, lv) for k, (t, lv) in enumerate(zip(acc['sim_time'], levels))
               if k == 0 or levels[k - 1] != lv]
    alarm = data['/sensors/alarm']
    got = list(zip(alarm['sim_time'], [s[0] for s in alarm['cols']['StateChange:state']]))
    # the same levels in the same order; each change at the frame the samples say, or at
    # the next frame (a tick late under load publishes the change with the next frame:
    # seen once on a loaded machine, 2 s of bridge time late)
    assert [lv for _, lv in got] == [lv for _, lv in changes]
    frame_t = list(acc['sim_time'])
    for (t_got, _), (t_exp, _) in zip(got, changes):
        k = frame_t.index(t_exp)
        assert t_got in frame_t[k:k + 2], (t_got, t_exp)
    assert [lv for _, lv in got] == ['error', 'warn', 'ok']  # S1's decay crosses both
    # ... and the node's own (live) alarm went through the same levels
    live = [lv for _, _, lv, _ in status if lv is not None]
    assert [lv for k, lv in enumerate(live) if k == 0 or live[k - 1] != lv][-3:] == \
        ['error', 'warn', 'ok']
    texts = [t[0] for t in data['/log/events']['cols']['TextLog:text']]
    assert not [t for t in texts if 'differs from the recorded alarm_level' in t]
    # --- the PSD: welch_psd of the mid sensor's samples up to the frame that drew it
    line = data['/spectrum/line']
    # every 50th frame from frame 51 (frame 1 had fewer than 64 samples); the last drawn
    assert line['rows'] == (len(frames) - 1) // 50 >= 1
    S_ns = line['sim_time'][-1]
    keep = stamps <= S_ns + SLACK_NS
    fs = 1e9 / float(np.median(np.diff(stamps)))
    f, P = welch_psd(a_mid[keep][-int(600 * fs):], fs)
    ok = (f > 0) & (P > 0)
    f, P = f[ok], P[ok]
    xy = np.array(line['cols']['LineStrips2D:strips'][-1][0], dtype=float)
    assert len(xy) == len(f)
    # x = f scaled to the canvas, whose width is the highest top frequency of the PSDs
    # drawn so far (the sink widens it when a later top exceeds it by 1e-4: a loaded
    # machine's early windows may hold other sample counts, so other frequency grids);
    # Rerun stores 2D points as float32: 2^-24 relative of 100 units, about 1e-5
    width = None
    for t_ns in line['sim_time']:
        upto = stamps <= t_ns + SLACK_NS
        fk, Pk = welch_psd(a_mid[upto][-int(600 * fs):], fs)
        top = float(fk[(fk > 0) & (Pk > 0)][-1])
        if width is None or top > width * 1.0001:
            width = top if width is None else max(width, top)
    np.testing.assert_allclose(xy[:, 0], f * PSD_W / width, atol=1e-4)
    # y = -(log10 P - bottom) * scale where not clipped: affine in log10 P (float32 again)
    inside = (xy[:, 1] < -1e-3) & (xy[:, 1] > -PSD_H + 1e-3)
    assert inside.sum() > 10
    A = np.column_stack([np.log10(P[inside]), np.ones(inside.sum())])
    coef, *_ = np.linalg.lstsq(A, xy[inside, 1], rcond=None)
    np.testing.assert_allclose(A @ coef, xy[inside, 1], atol=1e-4)
    assert coef[0] < 0
    # the peak sits on S1 (within a Welch bin), marked among the natural frequencies
    s1 = {label: fm for label, fm, _, _ in model_modes(BridgeParams.case_study(), math.nan)}
    i_peak = int(np.argmin(xy[:, 1]))
    assert abs(f[i_peak] - s1['S1']) <= f[1] - f[0]
    labels = data['/spectrum/modes']['cols']['static:Points2D:labels'][0]
    assert any(lab.startswith('S1 ') for lab in labels)


#: thresholds of the run below [m/s^2]: S1's 3 m/s^2 is a WARN under the first pair (an
#: ERROR under the defaults 0.7 / 2.5), OK from about 32 s (below 0.8 x 2 for the 10 s
#: hold); the second pair, set at 40-42 s (the first tick past 40 s) where the peak is
#: 0.4-0.65, makes it an ERROR, then WARN, then OK again by 120 s. Factor 10, not 100: a
#: tick delayed by a loaded machine asks for delay x factor of bridge time, and at 100 a
#: 0.1 s stall moved the change past 46 s, where the peak no longer reaches 0.3
THRESHOLDS = ((2.0, 4.0), (0.1, 0.3))
CHANGE_S = 40.0


@pytest.fixture(scope='module')
def recording_thresholds(tmp_path_factory):
    """A real node run like ``recording`` with non-default alarm thresholds, changed once
    while it runs (ros2 param set); 120 bridge seconds."""
    (w0, e0), (w1, e1) = THRESHOLDS
    params = dict(sensors=True, sensor_rate=25.0, initial_mode='symmetric 1',
                  initial_amplitude=0.2, real_time_factor=10.0, alarm_accel_warn=w0,
                  alarm_accel_error=e0, alarm_window=5.0, alarm_hold=10.0)
    path, changed_s = _record(tmp_path_factory.mktemp('thr') / 'thr', params, 120.0,
                              change=(CHANGE_S, {'alarm_accel_warn': w1,
                                                 'alarm_accel_error': e1}))
    assert changed_s <= CHANGE_S + 4.0, f'the change landed at {changed_s:.1f} s (a stall)'
    return path, changed_s


def test_a_run_with_other_thresholds_is_viewed_with_them(recording_thresholds, tmp_path):
    """The node writes its thresholds to /diagnostics (Diag.ALARM_WARN / ALARM_ERROR), at
    the start and when they change: the view draws the run's bands, not the defaults, and
    its rebuilt alarm agrees with the node's recorded alarm_level (no disagreement
    warning); the timeline is sim.alarms over the samples with the recorded thresholds."""
    from bridge_sim.sim.frame import Diag

    recording, changed_s = recording_thresholds
    out = tmp_path / 'thr.rrd'
    assert cli.main(['view', str(recording), '--save', str(out)]) == 0
    verify(out)
    data = read_rrd(out)
    imu, status = read_independently(recording)
    # the recorded thresholds: the start's pair, then the new pair once, at the change
    pairs = [(t, float(v[Diag.ALARM_WARN]), float(v[Diag.ALARM_ERROR]))
             for t, _, _, v in status]
    schedule = [row for k, row in enumerate(pairs) if k == 0 or row[1:] != pairs[k - 1][1:]]
    assert [row[1:] for row in schedule] == list(THRESHOLDS)
    t0 = min(int(s[0]) for s, _ in imu.values())  # the first sample
    t_change = schedule[1][0]
    # published at the change (the node's stamp: the start's + the bridge time, to the ns)
    assert t_change == status[0][0] + round(changed_s * 1e9)
    # --- the bands: the first pair before the change, the second from one sample after it
    acc = data['/sensors/acceleration']
    vals = np.array(acc['cols']['Scalars:scalars'])
    period = int(np.median(np.diff(imu['/sensors/mid/imu'][0])))
    # one sample grid across the change (the new Monitor keeps the run's phase; stamps
    # are rounded to the ns from float bridge times, so gaps may differ by 1-2 ns)
    assert np.abs(np.diff(imu['/sensors/mid/imu'][0]) - period).max() <= 2
    for t, row in zip(acc['sim_time'], vals[:, 1:]):
        if t <= t_change:
            (w, e) = THRESHOLDS[0]
        elif t > t_change + period + SLACK_NS:
            (w, e) = THRESHOLDS[1]
        else:
            continue
        np.testing.assert_array_equal(row, [w, -w, e, -e])
    # --- the alarm: as sim.alarms says, as the node said (every change it published)
    levels = expected_alarm(imu, acc['sim_time'], schedule)
    want = [lv for k, lv in enumerate(levels) if k == 0 or levels[k - 1] != lv]
    alarm = data['/sensors/alarm']
    got = [s[0] for s in alarm['cols']['StateChange:state']]
    assert got == want == ['warn', 'ok', 'error', 'warn', 'ok']
    live = [lv for t, _, lv, _ in status if lv is not None and t >= t0]
    assert [lv for k, lv in enumerate(live) if k == 0 or live[k - 1] != lv] == got
    texts = [t[0] for t in data['/log/events']['cols']['TextLog:text']]
    assert not [t for t in texts if 'differs from the recorded alarm_level' in t]


def test_a_recording_without_sensors_has_no_monitoring_row(tmp_path, bridge):  # noqa: F811
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    path = write_bag(tmp_path / 'plain', node_messages(frames_of(simulate(params, msm, 40))))
    got = list(frames_from_messages(read_messages(path), params, msm=msm))
    assert not [f for f in frames_of(got) if f.extra.monitoring
                or f.extra.accel_warn_mps2 is not None or f.extra.accel_error_mps2 is not None]
    out = tmp_path / 'plain.rrd'
    assert cli.main(['view', str(path), '--save', str(out)]) == 0
    verify(out)
    data = read_rrd(out)
    assert data['/bridge/deck']['rows'] == 40
    assert not [e for e in data if e.startswith(('/sensors', '/spectrum'))]


def _imu(topic, stamp_ns, a, log_ns, gravity=False):
    """A recorded Imu reading; gravity=False: as recorded before issue 23 (no +g)."""
    from rclpy.serialization import serialize_message

    from bridge_sim.ros.sensors import IMU_TYPE, imu_msg
    from msgs_adapter.mcap import RecordedMessage

    return RecordedMessage(topic, IMU_TYPE, log_ns, log_ns, serialize_message(
        imu_msg(stamp_ns, 'sensor_x', a, 1e-6, include_gravity=gravity)))


@pytest.mark.parametrize('gravity', [False, True])
def test_view_reads_readings_with_and_without_gravity(tmp_path, bridge, gravity):  # noqa: F811
    """Issue 23.4: REP 145 readings (+g) and gravity-free ones (recordings from before,
    or sensor_remove_gravity) give the same dynamics in the view, with no /diagnostics to
    say which: the first reading decides. Tolerance 4e-15 m/s^2: adding and taking off
    9.80665 rounds each reading once each way (2 ulp of 9.8)."""
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 30))
    msgs = [m for m in node_messages(frames) if m.topic != '/diagnostics']
    deck_log = [m.log_time_ns for m in msgs if m.topic == '/deck/points']
    truth = {}
    for k, f in enumerate(frames):
        a = 0.3 * math.sin(0.7 * k) + (5.0 if k == 12 else 0.0)  # one large reading
        msgs.append(_imu('/sensors/mid/imu', f.stamp_ns, a, deck_log[k] - 10, gravity))
        truth[f.stamp_ns] = a
    msgs.sort(key=lambda m: m.log_time_ns)
    path = write_bag(tmp_path / 'g', msgs)
    drawn = frames_of(list(frames_from_messages(read_messages(path), params, msm=msm)))
    assert len(drawn) == 30
    for f in drawn:
        assert abs(f.extra.accel_mid_mps2 - truth[f.stamp_ns]) <= 4e-15


def test_hostile_sensor_messages_are_counted_and_skipped(tmp_path, bridge):  # noqa: F811
    """A truncated Imu, a NaN reading, a stamp that goes back, another type on a sensor
    topic, an Imu topic that is not sensors/<name>/imu: each skipped with one warning,
    counted in a summary; the good samples are drawn; another namespace is ignored."""
    from rclpy.serialization import serialize_message

    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import RecordedMessage, read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 40))
    msgs = node_messages(frames)
    deck_log = [m.log_time_ns for m in msgs if m.topic == '/deck/points']
    good = {}
    for k, f in enumerate(frames):
        log = deck_log[k] - 10  # the samples of a tick come before its deck message
        for name, a in (('mid', 0.01 * k), ('quarter', -0.02 * k)):
            msgs.append(_imu(f'/sensors/{name}/imu', f.stamp_ns, a, log))
        good[f.stamp_ns] = 0.01 * k
    log = deck_log[20] - 5
    t20 = frames[20].stamp_ns
    bad = [_imu('/sensors/mid/imu', t20 + 1, math.nan, log),  # NaN
           _imu('/sensors/mid/imu', t20 - 1, 9.0, log + 1),  # goes back
           _imu('/sensors/a/b/imu', t20, 9.0, log + 2),  # not sensors/<name>/imu
           _imu('/other/sensors/mid/imu', t20, 9.0, log + 2),  # another bridge: ignored
           RecordedMessage('/sensors/gauge/imu', 'std_msgs/msg/Float64', log + 3,
                           log + 3, serialize_message(rm.float64(9.0))),
           RecordedMessage('/sensors/mid/imu', 'sensor_msgs/msg/Imu', log + 4, log + 4,
                           _imu('x', t20 + 2, 9.0, 0).data[:40])]  # truncated CDR
    msgs = sorted(msgs + bad, key=lambda m: m.log_time_ns)
    path = write_bag(tmp_path / 'hostile', msgs)
    got = list(frames_from_messages(read_messages(path), params, msm=msm))
    texts = [e.text for e in got if not hasattr(e, 'z_m')]
    for topic, what in [('/sensors/mid/imu', 'non-finite acceleration'),
                        ('/sensors/mid/imu', 'stamp that does not increase'),
                        ('/sensors/a/b/imu', 'is not a sensors/<name>/imu topic'),
                        ('/sensors/gauge/imu', 'has type std_msgs/msg/Float64'),
                        ('/sensors/mid/imu', 'does not decode as sensor_msgs/msg/Imu')]:
        assert sum(f'topic {topic} ' in t and what in t for t in texts) == 1, (what, texts)
    assert not [t for t in texts if '/other/' in t]
    summary = [t for t in texts if t.startswith('sensors: ')]
    assert summary == ['sensors: 5 messages skipped (1 decode, 1 nan, 1 order, 1 topic, '
                       '1 type)']
    drawn = frames_of(got)
    assert len(drawn) == 40
    for f in drawn:
        assert f.extra.accel_mid_mps2 == good[f.stamp_ns]  # the good samples, exactly
    out = tmp_path / 'hostile.rrd'
    assert cli.main(['view', str(path), '--save', str(out)]) == 0
    verify(out)


def test_fast_imu_decoding_matches_rclpy_on_the_recording(recording):
    """The view reads Imu stamps and readings from the CDR bytes directly (50x faster):
    on every recorded sensor message they equal rclpy's, exactly; bytes of another
    encapsulation are left to rclpy."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    from msgs_adapter.ros_msgs import imu_stamp_ns_z

    (mcap_file,) = recording.glob('*.mcap')
    n = 0
    with open(mcap_file, 'rb') as fh:
        for _, channel, message in make_reader(fh).iter_messages():
            if not channel.topic.endswith('/imu'):
                continue
            m = deserialize_message(message.data, Imu)
            want = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                    m.linear_acceleration.z)
            assert imu_stamp_ns_z(message.data) == want
            n += 1
    assert n > 1000
    data = bytearray(message.data)
    data[1] = 0  # big-endian CDR: not the layout read directly
    assert imu_stamp_ns_z(bytes(data)) is None
    assert imu_stamp_ns_z(message.data[:100]) is None


def _diag(stamp_ns, log_ns, vals):
    from rclpy.serialization import serialize_message

    from bridge_sim.sim import topics
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import RecordedMessage

    msg = rm.diagnostics_msg(stamp_ns, 'bridge_sim: /bridge_sim', '/bridge_sim', 'ok', '',
                             vals)
    return RecordedMessage(topics.DIAGNOSTICS, topics.TYPES[topics.DIAGNOSTICS], log_ns,
                           log_ns, serialize_message(msg))


def test_thresholds_recorded_in_diagnostics_drive_the_alarm(tmp_path, bridge):  # noqa: F811
    """Thresholds the node wrote to /diagnostics (alarm_accel_warn/error [m/s^2]) are the
    bands and the alarm's; an invalid pair is refused once (the last valid pair stays);
    a recorded alarm_level that the rebuilt timeline contradicts is reported."""
    from bridge_sim.sim.alarms import AlarmMonitor, AlarmParams
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 40))
    msgs = node_messages(frames)
    deck_log = [m.log_time_ns for m in msgs if m.topic == '/deck/points']
    warn, err = 0.05, 0.3  # crossed by the samples below (peak |a| = 0.02 k)
    msgs.append(_diag(frames[0].stamp_ns, deck_log[0] - 20, {
        'alarm_accel_warn [m/s^2]': warn, 'alarm_accel_error [m/s^2]': err,
        'alarm_level': 'ok'}))
    for k, f in enumerate(frames):
        for name, a in (('mid', 0.01 * k), ('quarter', -0.02 * k)):
            msgs.append(_imu(f'/sensors/{name}/imu', f.stamp_ns, a, deck_log[k] - 10))
    for k in (10, 20, 30, 39):  # the node said OK all along: contradicted from k = 3 on
        msgs.append(_diag(frames[k].stamp_ns, deck_log[k] + 50, {
            'alarm_accel_warn [m/s^2]': warn, 'alarm_accel_error [m/s^2]':
            0.01 if k == 30 else err, 'alarm_level': 'ok'}))
    msgs.sort(key=lambda m: m.log_time_ns)
    got = list(frames_from_messages(read_messages(write_bag(tmp_path / 'thr', msgs)), params,
                                    msm=msm))
    # a bag that does not say its window and hold: those of before issue 27
    mon = AlarmMonitor(AlarmParams(accel_warn=warn, accel_error=err, window=5.0, hold=10.0))
    for k, f in enumerate(frames_of(got)):
        mon.update((f.stamp_ns - frames[0].stamp_ns) * 1e-9, 0.02 * k)
        assert (f.extra.accel_warn_mps2, f.extra.accel_error_mps2) == (warn, err)
        assert f.extra.alarm_level == mon.level, k
    assert mon.level.name == 'ERROR'
    texts = [e.text for e in got if not hasattr(e, 'z_m')]
    refused = [t for t in texts if 'must be above' in t]
    assert len(refused) == 1 and f'keeps {warn:g} / {err:g} m/s^2' in refused[0]
    differs = [t for t in texts if 'differs from the recorded alarm_level' in t]
    assert len(differs) == 1 and 'at 4 of 5 statuses' in differs[0]


def test_sensors_of_the_viewed_namespace_only(tmp_path, bridge):  # noqa: F811
    """Two bridges' sensors in one recording: the frames of /b1 get /b1's readings."""
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 20))
    msgs = node_messages(frames, ns='/b1')
    deck_log = [m.log_time_ns for m in msgs if m.topic == '/b1/deck/points']
    for k, f in enumerate(frames):
        msgs.append(_imu('/b2/sensors/mid/imu', f.stamp_ns, 5.0, deck_log[k] - 11))
        msgs.append(_imu('/b1/sensors/mid/imu', f.stamp_ns, 0.01 * k, deck_log[k] - 10))
    msgs.sort(key=lambda m: m.log_time_ns)
    got = frames_of(frames_from_messages(read_messages(write_bag(tmp_path / 'ns', msgs)),
                                         params, namespace='/b1', msm=msm))
    assert [f.extra.accel_mid_mps2 for f in got] == [0.01 * k for k in range(20)]
    # b2's 5 m/s^2 would be an ERROR (the ramp's galloping may give a WARN)
    assert Severity.ERROR not in {f.extra.alarm_level for f in got}


def test_station_names_read_back_as_their_places():
    """The view places a sensor by its name with the inverse of the node's naming (both in
    sim.monitoring): every name the node gives is a valid topic segment and reads back as
    its fraction of the span, to the 4 significant digits it keeps (relative 5e-4: half a
    unit in the 4th digit); make_stations' default 's<metres>' (6 digits: 5e-6) too; a
    name that says no place, or one outside the span, gives None."""
    import re

    from bridge_sim.physics.observation.sensors import make_stations
    from bridge_sim.sim.monitoring import NAMED_STATIONS, station_fraction, station_name

    span = 195.0
    for f in (*NAMED_STATIONS, 1 / 3, 0.1, 0.123456, 0.05, 0.999, 0.00123, 2e-7, 1.23456e-9,
              0.9999999):
        name = station_name(f)
        assert re.fullmatch(r'[A-Za-z0-9_]+', name), name
        assert station_fraction(name, span) == pytest.approx(f, rel=5e-4), name
    for f, name in NAMED_STATIONS.items():
        assert station_fraction(name, span) == f  # exactly
    for s in (0.5, 48.75, 97.5, 100.0, 194.123456):
        (st,) = make_stations(span, [s])
        assert station_fraction(st.name, span) == pytest.approx(s / span, rel=5e-6), st.name
    for name in ('sensor_x', 'at_150_pct', 'at_0_pct', 's300', 's', 'at__pct', 'mid2'):
        assert station_fraction(name, span) is None, name


def test_the_view_draws_what_the_live_run_drew(tmp_path, bridge):  # noqa: F811
    """The live run's monitoring keys (BridgeRuntime.frame: Monitor.frame_extra) and the
    view's, rebuilt from the same run's samples recorded as Imu messages, agree frame by
    frame, exactly (the same float64 samples through the same code): the mid sensor
    found from the names alone (stations at 30, 45, 80 % named by sim.monitoring's
    station_name: 45 % is the one nearest mid-span), its reading, the alarm level, and the
    PSD on the same frames (sim.monitoring.PSD_EVERY) with the same values."""
    from bridge_sim.sim.config import RuntimeConfig
    from bridge_sim.sim.monitoring import PSD_EVERY, MonitoringConfig, station_name
    from bridge_sim.sim.regime import Regime
    from bridge_sim.sim.runtime import BridgeRuntime
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    params, msm = bridge
    fractions = (0.3, 0.45, 0.8)
    mon = MonitoringConfig(sensor_rate=25.0,
                           sensor_stations=tuple(f * params.span for f in fractions),
                           sensor_names=tuple(station_name(f) for f in fractions),
                           alarm=AlarmParams(window=5.0, hold=10.0))  # S1's decay: fast
    rt = BridgeRuntime(params, RuntimeConfig(n_intervals=64, time_step=0.04,
                                             initial_mode='symmetric 1',
                                             initial_amplitude=0.2), mon)
    live, samples = [], []
    for _ in range(2 * PSD_EVERY + 10):  # PSDs on frames 1 (too few samples), 51, 101
        for b in rt.advance(1.0).samples:
            for i, t in enumerate(b.times_s):
                stamp = T0 + int(round(float(t) * 1e9))
                samples += [(len(live), stamp, name, b.accel[i, k])
                            for k, name in enumerate(b.names)]
        live.append(rt.frame(T0 + int(round(rt.sim_time_s * 1e9))))
    assert not [f for f in live if f.regime == Regime.GALLOPING]  # still air
    msgs = node_messages(live)
    deck_log = [m.log_time_ns for m in msgs if m.topic == '/deck/points']
    msgs += [_imu(f'/sensors/{name}/imu', stamp, a, deck_log[k] - 10)
             for k, stamp, name, a in samples]
    msgs.sort(key=lambda m: m.log_time_ns)
    got = frames_of(frames_from_messages(read_messages(write_bag(tmp_path / 'live', msgs)),
                                         params, msm=msm))
    assert len(got) == len(live)
    assert {lv.extra.alarm_level for lv in live} == set(Severity)
    with_psd = [k for k, f in enumerate(live) if f.extra.psd is not None]
    assert with_psd == [PSD_EVERY, 2 * PSD_EVERY]  # frames 51 and 101 (counted from 1)
    for k, (lv, g) in enumerate(zip(live, got)):
        for key in ('accel_mid_mps2', 'accel_warn_mps2', 'accel_error_mps2', 'alarm_level'):
            assert getattr(g.extra, key) == getattr(lv.extra, key), (k, key)
        assert (g.extra.psd is None) == (lv.extra.psd is None), k
        if lv.extra.psd is not None:
            np.testing.assert_array_equal(g.extra.psd.f_hz, lv.extra.psd.f_hz)
            np.testing.assert_array_equal(g.extra.psd.psd, lv.extra.psd.psd)
