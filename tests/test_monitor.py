"""The early-warning monitor (issue 21): sliding windows without ROS, then the monitor node
against a real bridge node with sensors on real DDS."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from bridge_sim.identification import IdentificationError, identify_window
from bridge_sim.identification.live import SlidingWindows
from bridge_sim.identification.synthetic import beam_shapes, modal_record
from support.ros import bridge_node, spin_until


def _feed(live, y, fs, t0, wind, chunk=37):
    """Feed y (n, k) channel by channel in chunks, as messages arrive; one wind reading
    at the start."""
    t = t0 + np.arange(len(y)) / fs
    live.add_wind(t0, wind)
    for a in range(0, len(y), chunk):
        for j in range(y.shape[1]):
            live.add(f's{j}', t[a:a + chunk], y[a:a + chunk, j])


def test_sliding_windows_schedule_grid_and_identify():
    f, z = [0.35, 0.62], [0.012, 0.01]
    fs = 5.0
    y = modal_record(f, z, beam_shapes(np.linspace(0.1, 0.9, 4), 2), fs, 1500, seed=3)
    live = SlidingWindows(window_s=600, hop_s=300)
    _feed(live, y[:2999], fs, 1000.0, 20.0)  # 599.8 s: not yet a whole window
    assert live.next_window() is None
    _feed(live, y[2999:], fs, 1000.0 + 2999 / fs, 20.0)
    wins = []
    while (w := live.next_window()) is not None:
        wins.append(w)
    # 1500 s of data: windows ending at 600, 900, 1200 s after the first stamp (1500 is
    # due when a sample at or past it arrives)
    assert [round(w.end_s - 1000.0, 6) for w in wins] == [600.0, 900.0, 1200.0]
    w = wins[0]
    assert w.acc.shape == (3000, 4) and w.fs == pytest.approx(fs, rel=1e-9)
    assert np.isfinite(w.acc).all() and w.off_grid == 0 and w.wind_m_per_s == 20.0
    # the grid holds the samples exactly (same values as the record's first 600 s)
    np.testing.assert_array_equal(w.acc, y[:3000])
    res = w.identify(fmin_hz=0.2)
    got = sorted(m.frequency_hz for m in res.modes)
    # 600 s of a 2-mode record: frequency scatter ~ zeta f / sqrt(f T) ~ 0.1 %; 1 % bound
    assert len(got) == 2 and np.allclose(got, f, rtol=0.01), got
    assert live.accept(res).forecast is None  # one window: no trend yet


def test_sliding_windows_gaps_jumps_and_bad_input():
    live = SlidingWindows(window_s=100, hop_s=50)
    t = np.arange(0, 120, 0.2)
    x = np.sin(t)
    live.add('a', t, x)
    live.add('b', np.delete(t, [10, 11]), np.delete(x, [10, 11]))  # two samples lost
    live.add('b', [3.31], [0.0])  # off the grid (0.31 s past a 0.2 s grid point)
    w = live.next_window()
    assert w.channels == ('a', 'b') and np.isnan(w.acc[10:12, 1]).all()
    assert w.off_grid == 1 and w.wind_m_per_s is None
    # a silent channel does not stall the schedule once another is a hop past the end
    live.add('a', np.arange(120, 200.1, 0.2), np.zeros(401))
    assert live.next_window() is not None
    # a gap in the stream: the schedule restarts after it
    live.add('a', np.arange(1e4, 1e4 + 60, 0.2), np.zeros(300))
    live.add('b', np.arange(1e4, 1e4 + 60, 0.2), np.zeros(300))
    while live.next_window() is not None:
        pass
    assert live.next_end == pytest.approx(1e4 + 100)
    late = SlidingWindows(window_s=60, hop_s=50, start_delay_s=30)
    late.add('a', t, x)
    assert late.next_window().start_s == pytest.approx(30.0)  # the transient skipped
    # the wind is a step signal: its time average over the window
    wind = SlidingWindows(window_s=100, hop_s=100)
    wind.add_wind(-50.0, 10.0)
    wind.add_wind(25.0, 20.0)
    wind.add_wind(75.0, 40.0)
    assert wind.mean_wind(0.0, 100.0)[0] == pytest.approx((25 * 10 + 50 * 20 + 25 * 40) / 100)
    assert wind.mean_wind(80.0, 90.0) == (40.0, 0.0)
    assert wind.mean_wind(-90.0, -60.0) == (None, None)  # before any reading
    with pytest.raises(IdentificationError, match='older'):
        wind.add_wind(0.0, 5.0)
    with pytest.raises(IdentificationError, match='window_s'):
        SlidingWindows(window_s=0, hop_s=1)
    with pytest.raises(IdentificationError, match='3 stamps but 2 values'):
        live.add('a', [1, 2, 3], [1, 2])


@pytest.mark.ros
def test_monitor_node_identifies_the_bridge_from_its_imu_topics(ros_context):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Float64, String

    from bridge_sim.physics.fd.linear import rest_eigenvalues
    from bridge_sim.ros.monitor import MonitorNode
    from msgs_adapter.ros_msgs import diagnostics_values

    U = 20.0
    node, ex = bridge_node(ros_context, sensors=True, sensor_rate=5.0, n_intervals=32,
                           time_step=0.04, turbulence_intensity=0.1, initial_amplitude=0.0,
                           initial_wind_speed=U, real_time_factor=50.0)
    mon = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter('window_s', value=400.0), Parameter('hop_s', value=200.0),
        Parameter('fmin_hz', value=0.2), Parameter('fmax_hz', value=2.0)])
    # the monitor and the listener spin in their own executor and thread, as the monitor
    # would in its own process: one executor's spin_once runs one callback, too few for
    # the bridge's bursts of Imu messages (its readers' history would overflow)
    ex2 = SingleThreadedExecutor(context=ros_context)
    ex2.add_node(mon)
    lis = Node('monitor_listener', context=ros_context)
    ex2.add_node(lis)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex2.spin_once(timeout_sec=0.01)
                                               for _ in iter(stop.is_set, True)])
    modes, forecasts, diags = [], [], []
    lis.create_subscription(String, 'monitor/modes', lambda m: modes.append(m.data), 10)
    lis.create_subscription(String, 'monitor/forecast', lambda m: forecasts.append(m.data),
                            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    lis.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    wind = lis.create_publisher(Float64, 'wind/speed', 10)
    spinner.start()
    try:
        assert spin_until(ex, lambda: len(mon.subscribed) == 3, timeout=120), mon.subscribed
        assert sorted(mon.subscribed.values()) == ['mid', 'quarter', 'three_quarter']

        def tick():  # the wind is a reading the monitor needs: publish it as a sensor would
            wind.publish(Float64(data=U))
            return len(modes) >= 1
        # a deadline against a hang: 400 bridge seconds at 50x are 8 s idle; with 8 CPU
        # burners the node fell behind real time and had 399 s after the 60 s this had
        assert spin_until(ex, tick, timeout=600), (mon.live.notes, mon.live.newest_s())
    finally:
        stop.set()
        spinner.join()
        mon.close()
        node.close()
    doc = json.loads(modes[0])
    assert doc['schema'] == 'bridge-sim-modes/1' and doc['wind_m_per_s'] == pytest.approx(U)
    assert doc['fs_hz'] == pytest.approx(5.0, rel=1e-6)
    assert doc['off_grid_samples'] == 0
    assert doc['end_s'] - doc['start_s'] == pytest.approx(400.0, abs=0.2)
    # truth: the FD model's own A1 at N = 32 and this wind, linearised about rest
    p = node.rt.params
    lam = rest_eigenvalues(p, 32, p.u_from_U(U))
    f_a1 = np.sort(np.abs(lam[lam.imag > 0]) * p.Omega / (2 * np.pi))[0]
    got = [m['frequency_hz'] for m in doc['modes']]
    # 400 s of buffeting: A1 within 1 % (the benchmark's figure for 1 h is 0.2 %; the
    # trapezoidal step warps A1 by -0.06 % at 0.04 s)
    assert any(abs(g / f_a1 - 1) < 0.01 for g in got), (got, f_a1)
    fc = json.loads(forecasts[-1])
    assert fc['schema'] == 'bridge-sim-forecast/1' and fc['forecast'] is None
    assert 'window' in fc['reason']  # one wind only: no trend, and it says why
    st = [diagnostics_values(d) for d in diags]
    mine = [v for d in st for k, v in d.items() if k.startswith('bridge_sim_monitor')]
    assert mine and mine[-1]['level'] == 0 and mine[-1]['sensor_topics'] == '3'
    assert 'no forecast' in mine[-1]['message']


@pytest.mark.ros
def test_monitor_warns_when_the_band_nears_the_highest_wind(ros_context):
    """/diagnostics: OK with a forecast far off, WARN once the warning wind is less than
    margin_warn_m_per_s above the highest wind seen (windows of a known trend). From 10-20
    m/s the line's band starts at 32.2 m/s, but the U^2 law's (the shape hedge of
    issue 27: a damping that steepens toward Uc) at 24.7 m/s: 4.7 m/s of margin, OK
    against 3 m/s; a window at 30 m/s brings both within it."""
    from rclpy.parameter import Parameter

    from bridge_sim.identification import Mode, WindowResult
    from bridge_sim.ros.monitor import MonitorNode

    def window(U, zeta):  # one after the other on the stream's clock, as live ones are
        m = Mode(0.35, zeta, 1e-4, 2e-4, (1.0,), ('a',), 20, 20)
        return WindowResult(U, U + 1.0, U, (m,))

    mon = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter('margin_warn_m_per_s', value=3.0)])
    try:
        mon.subscribed['/sensors/a/imu'] = 'a'  # as if discovered
        for U in (10.0, 15.0, 20.0):  # zeta = 0.015 (1 - U/34): Uc 34 m/s
            mon.outlook = mon.live.accept(window(U, 0.015 * (1 - U / 34.0)))
        level, message, vals = mon.status()
        assert level == 'ok' and 'forecast 34.0 m/s' in message, message
        assert vals['band_margin_m_per_s'] > 5.0
        assert 3.0 < mon.outlook.earliest_m_per_s - 20.0 < 5.0  # the U^2 law's band end
        mon.outlook = mon.live.accept(window(30.0, 0.015 * (1 - 30.0 / 34.0)))
        level, message, vals = mon.status()
        assert level == 'warn' and 'below 3' in message, message
        assert vals['band_margin_m_per_s'] < 5.0 and vals['max_wind_m_per_s'] == 30.0
    finally:
        mon.close()
        mon.destroy_node()


def test_monitor_warns_on_a_cautioned_mode_heading_to_zero_first(ros_context):
    """A mode whose damping falls toward zero at about 38 m/s on a trend too uneven to be
    significant, beside a clean one forecast at 51 m/s (band from about 44): with a 10 m/s
    margin and 29 m/s seen, the band alone says OK (15 m/s of margin); the caution's
    crossing (9.4 m/s of margin) makes it WARN, and the message names the mode."""
    from rclpy.parameter import Parameter

    from bridge_sim.identification import Mode, WindowResult
    from bridge_sim.ros.monitor import MonitorNode, forecast_doc

    U = [13.7, 18.8, 23.9, 29.0]
    a1 = [0.009, 0.003, 0.0065, 0.0025]
    s2 = [0.0052, 0.00456, 0.00393, 0.00306]
    mon = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter('margin_warn_m_per_s', value=10.0)])
    try:
        mon.subscribed['/sensors/a/imu'] = 'a'
        for k, (u, z, y) in enumerate(zip(U, a1, s2)):
            modes = (Mode(0.35, z, 1e-3, 3e-4, (1.0,), ('a',), 20, 20),
                     Mode(1.27, y, 1e-3, 3e-4, (1.0,), ('a',), 20, 20))
            mon.outlook = mon.live.accept(WindowResult(3600.0 * k, 3600.0 * (k + 1), u,
                                                       modes))
        assert mon.outlook.forecast.mode_frequency_hz == 1.27
        level, message, vals = mon.status()
        assert vals['band_margin_m_per_s'] > 10.0  # the band alone: OK
        assert level == 'warn' and 'caution: mode 0.35 Hz' in message, message
        assert vals['cautions'] == 1 and vals['earliest_margin_m_per_s'] < 10.0
        # the governing track and every track, in /diagnostics and on the topic
        assert vals['governing_status'] == 'caution'
        assert vals['governing_mode_frequency_hz'] == 0.35
        assert vals['earliest_m_per_s'] == mon.outlook.earliest_m_per_s
        tracks = json.loads(vals['tracks'])
        assert [t['status'] for t in tracks] == ['caution', 'forecast']
        doc = forecast_doc(mon.outlook, 4)
        assert doc['governing']['status'] == 'caution' and len(doc['tracks']) == 2
        assert json.loads(json.dumps(doc)) == doc
        # the caution alone: no forecast at all, and still WARN (it said OK before)
        alone = MonitorNode(context=ros_context, parameter_overrides=[
            Parameter('margin_warn_m_per_s', value=10.0)])
        try:
            alone.subscribed['/sensors/a/imu'] = 'a'
            for k, (u, z) in enumerate(zip(U, a1)):
                alone.outlook = alone.live.accept(WindowResult(
                    3600.0 * k, 3600.0 * (k + 1), u,
                    (Mode(0.35, z, 1e-3, 3e-4, (1.0,), ('a',), 20, 20),)))
            level, message, vals = alone.status()
            assert alone.outlook.forecast is None
            assert level == 'warn' and 'warning on mode 0.35 Hz' in message, message
            assert message.count('no forecast') == 1
        finally:
            alone.close()
            alone.destroy_node()
    finally:
        mon.close()
        mon.destroy_node()


def _lossy(fs=100.0, duration=200.0, loss=0.6, seed=4):
    """Three channels of a 2-mode record (0.5 and 1.3 Hz, damping 1 %) at ``fs``, a
    fraction ``loss`` of each channel's samples lost at random (NaN), as best-effort
    messages are at high real-time factors."""
    y = modal_record([0.5, 1.3], [0.01, 0.01], beam_shapes(np.array([0.25, 0.5, 0.75]), 2),
                     fs, duration, seed=seed)
    y[np.random.default_rng(seed + 1).random(y.shape) < loss] = np.nan
    return y


def test_lost_samples_are_gaps_on_an_epoch_grid_and_identified_through():
    """Issue 27.8: 60 % of a 100 Hz stream lost on epoch stamps (1.8e9 s, as a live
    bridge's are) stays on its grid (the rate is not taken for half of it from a median
    step of two intervals, and 1800 s at 100 Hz do not drift off it: before, the float
    stamps' 0.24 us carried into the rate), and the window is identified through the
    gaps, the decimation included (before: 'no usable channel')."""
    fs, epoch = 100.0, 1.798e9
    live = SlidingWindows(window_s=1800, hop_s=1800)
    n = int(1900 * fs)
    keep = np.flatnonzero(np.random.default_rng(1).random(n) >= 0.6)
    ns = int(epoch * 1e9) + keep * 10_000_000  # integer ns stamps, as the Imu's
    live.add('mid', ns * 1e-9, np.ones(keep.size))
    w = live.next_window()
    assert w.fs == pytest.approx(fs, rel=1e-9) and w.off_grid == 0
    # every sample kept is on the grid: the present fraction is the 40 % kept (+- 1 %)
    assert np.isfinite(w.acc).mean() == pytest.approx(0.4, abs=0.01)
    res = identify_window(_lossy(), fs, fmin_hz=0.3, fmax_hz=2.0, start_s=epoch)
    got = sorted(m.frequency_hz for m in res.modes)
    # 200 s with 60 % lost: frequency scatter ~ zeta f / sqrt(0.4 f T), about 0.2 %
    # (0.5 % seen over 6 seeds, the same as without loss); 1 % bound
    for f in (0.5, 1.3):
        assert min(abs(g / f - 1) for g in got) < 0.01, got
    assert any('samples missing (ch0 60 %, ch1 60 %, ch2 60 %)' in n for n in res.notes), res.notes
    when = time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(epoch))  # 1.798e9 s, a time
    assert any(f'window {when}.0-' in n and ' UTC' in n for n in res.notes), res.notes
    assert all('e+09' not in n for n in res.notes), res.notes


@pytest.mark.ros
def test_monitor_identifies_through_lost_messages_and_warns_when_blind(ros_context):
    """Issue 27.8 on real DDS: a 100 Hz accelerometer whose messages arrive with 60 %
    lost (epoch stamps) is identified, not skipped; then a sensor that reads a constant
    gives a window with no usable channel, and /diagnostics turns WARN ('identifies
    nothing'), where it used to stay OK; each reason is said once, with times as times."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.monitor import MonitorNode
    from msgs_adapter.ros_msgs import diagnostics_values

    fs, epoch_ns = 100.0, 1_798_000_000 * 10**9
    updates = []
    mon = MonitorNode(context=ros_context, on_update=lambda *a: updates.append(a),
                      parameter_overrides=[
                          Parameter('window_s', value=200.0), Parameter('hop_s', value=200.0),
                          Parameter('fmin_hz', value=0.3), Parameter('fmax_hz', value=2.0)])
    src = Node('lossy_sensor', context=ros_context)
    diags = []
    src.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(mon)
    ex.add_node(src)
    y = _lossy(duration=400.0)
    # then 440 s of a constant (12 % of it sent): windows 400-600 and 600-800 s have
    # nothing to identify
    flat = np.where(np.random.default_rng(9).random((int(440 * fs), 3)) < 0.12, 0.0, np.nan)
    acc = np.concatenate([y, flat])
    names = ('quarter', 'mid', 'three_quarter')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [src.create_publisher(Imu, f'sensors/{n}/imu', qos) for n in names]
    order = [(i, j) for i in range(len(acc)) for j in range(3) if np.isfinite(acc[i, j])]

    def send(a, b):
        for i, j in order[a:b]:
            m = Imu()
            t = epoch_ns + i * 10_000_000
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 10**9)
            m.linear_acceleration.z = float(acc[i, j])
            pubs[j].publish(m)
    # the test's own subscriber, as the monitor's (best effort, depth 1000): a burst is
    # sent once the last one has arrived, so the loss is the record's 60 %, not what a
    # loaded machine's late DDS threads add (the fresh-clone run lost the 0.5 Hz mode so)
    heard = [0]
    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    for n in names:
        src.create_subscription(Imu, f'sensors/{n}/imu',
                                lambda m: heard.__setitem__(0, heard[0] + 1), best_effort)
    try:
        assert spin_until(ex, lambda: len(mon.subscribed) == 3 and all(
            p.get_subscription_count() >= 2 for p in pubs), timeout=120), mon.subscribed
        sent = 0
        while sent < len(order):  # in bursts the monitor takes as they come
            send(sent, sent + 200)
            sent = min(sent + 200, len(order))
            spin_until(ex, lambda n=sent: heard[0] >= n, timeout=30)  # a guard only
        assert spin_until(ex, lambda: len(updates) >= 3, timeout=120), mon.live.notes
        # the diagnostics after the first blind window (any of them: the second blind
        # window may have come while the messages were sent, and more since)
        assert spin_until(ex, lambda: diags and any(
            v.get('windows_blind') == '1' for d in diags
            for k, v in diagnostics_values(d).items() if k.startswith('bridge_sim_monitor')),
            timeout=120)
    finally:
        mon.close()
        mon.destroy_node()
        src.destroy_node()
    (r1, _, why1), (r2, _, _), (r3, _, why3) = updates[:3]
    assert why1 is None and r1 is not None and why3 is not None and r3 is None
    for res in (r1, r2):  # both lossy windows identified, both modes within 2 %: 200 s
        # windows scatter 0.4 % (zeta / sqrt(zeta omega T)), the loss (DDS may add to
        # it) somewhat more: 1.6 % seen once in 150 s windows
        got = [m.frequency_hz for m in res.modes]
        assert all(min(abs(g / f - 1) for g in got) < 0.02 for f in (0.5, 1.3)), got
    assert 'no usable channel' in why3 and 'UTC' in why3 and 'e+09' not in why3, why3
    assert why3.count('window ') == 1, why3  # said once, not 'window ... skipped: window'
    mine = [v for d in diags for k, v in diagnostics_values(d).items()
            if k.startswith('bridge_sim_monitor')]
    last = mine[-1]
    assert last['level'] == 1 and 'identifies nothing' in last['message'], last
    assert last['message'].count('no forecast') <= 1, last['message']
