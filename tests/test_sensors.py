"""Virtual accelerometers (FD state -> acceleration), their noise, the monitor's sampling
and alarms, and the Imu sink on real DDS."""
import math

import numpy as np
import pytest

from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.modes import get_mode
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.physics.observation.sensors import (
    SensorError,
    SensorNoise,
    StationAccelerometer,
    make_stations,
)
from bridge_sim.sim.alarms import AlarmError, AlarmMonitor, AlarmParams
from bridge_sim.sim.frame import FrameExtra
from bridge_sim.sim.monitoring import Monitor, MonitoringConfig, MonitoringError
from bridge_sim.sim.severity import Severity

P = BridgeParams.case_study()
L = P.span
A1 = critical_mode(P).mode


def _sim(N=64, dt=0.01, u=0.0, mode=A1, amp=1e-3):
    s = FDSimulation(P, N, dt)
    s.set_wind(u)
    s.set_mode(mode, amp)
    return s


def test_acceleration_at_rest_in_a_mode_is_minus_omega_squared_x():
    """At rest in A1 with amplitude a0, x'' = -K x ~ -omega^2 x: the quarter-span sensor
    reads -omega^2 a0 l Omega^2 (within 0.5 %: the FD frequency error at N = 128 is
    < 2e-3, so omega^2 < 4e-3), the mid-span one sits on the node of A1 (|a| < 1e-9 of
    that) and three-quarter span mirrors the quarter."""
    N, a0 = 128, 1e-3
    s = _sim(N, amp=a0)
    acc = StationAccelerometer(s, make_stations(L), L, P.Omega)
    a = acc.accel(s)
    ref = A1.omega**2 * a0 * L * P.Omega**2
    q = A1.on_grid(N)[N // 4]  # the mode's value at the quarter-span node
    assert a[0] == pytest.approx(-ref * q, rel=5e-3)
    assert abs(a[1]) < 1e-9 * ref
    assert a[2] == pytest.approx(-a[0], rel=1e-9)


def test_acceleration_matches_the_velocity_history():
    """In a damped, wind-driven run (u = 0.5, S1 start) the sampled acceleration equals the
    central difference of the FD velocity, (v_{n+1} - v_{n-1}) / (2 dt), to O(dt^2):
    within 1e-4 of the amplitude at dt = 1e-3 ((omega dt)^2 / 6 = 4e-5 for S1)."""
    S1 = get_mode(P.rho2, P.Lambda2, 'symmetric', 1)
    N, dt = 64, 1e-3
    s = _sim(N, dt, u=0.5, mode=S1, amp=2e-3)
    st = make_stations(L, [0.3 * L, 0.5 * L])
    acc = StationAccelerometer(s, st, L, P.Omega)
    s.advance(500)
    pos = np.array([0.3 * N, 0.5 * N])
    lo = np.floor(pos).astype(int)
    w = pos - lo

    def vel():
        v = s.displacement() * 0
        v[1:-1] = s.v
        return (1 - w) * v[lo] + w * v[lo + 1]

    errs, amps = [], []
    for _ in range(50):
        v0 = vel()
        s.advance(1)
        a = acc.accel(s) / (L * P.Omega**2)
        s.advance(1)
        fd = (vel() - v0) / (2 * dt)
        errs.append(np.abs(a - fd))
        amps.append(np.abs(a))
    assert np.max(errs) < 1e-4 * np.max(amps)


def test_external_load_enters_the_acceleration():
    # at rest, no wind: x'' = q exactly at a node (station on node 16 of 64)
    s = _sim(64, amp=0.0)
    acc = StationAccelerometer(s, make_stations(L, [0.25 * L]), L, P.Omega)
    q = np.linspace(0.0, 1.0, s.sys.n)
    assert acc.accel(s, load=q)[0] == pytest.approx(q[15] * L * P.Omega**2, rel=1e-12)


def test_noise_density_bias_and_seed():
    """Readings of a zero signal: std = density sqrt(rate/2) within 2 % (20000 samples:
    the std of a std estimate is 0.5 %), each sensor's mean = its bias within 4 sigma /
    sqrt(n); the same seed repeats the readings, another seed does not."""
    n = SensorNoise(3, 100.0, 2.5e-4, 0.01, seed=3)
    r = n.measure(np.zeros((20000, 3)))
    sigma = 2.5e-4 * math.sqrt(50.0)
    assert (r - n.bias).std(axis=0) == pytest.approx([sigma] * 3, rel=0.02)
    assert np.all(np.abs(r.mean(axis=0) - n.bias) < 4 * sigma / math.sqrt(20000))
    assert n.variance == pytest.approx(sigma**2 + 0.01**2)
    again = SensorNoise(3, 100.0, 2.5e-4, 0.01, seed=3).measure(np.zeros((5, 3)))
    assert np.array_equal(again, r[:5])
    other = SensorNoise(3, 100.0, 2.5e-4, 0.01, seed=4).measure(np.zeros((5, 3)))
    assert not np.allclose(other, r[:5])


@pytest.mark.parametrize('kwargs,match', [
    ({'sensor_stations': (-1.0,)}, 'outside the span'),
    ({'sensor_stations': (L,)}, 'outside the span'),
    ({'sensor_stations': (300.0,)}, 'outside the span'),
    ({'sensor_rate': 200.0}, 'above the integrator step rate'),
    ({'sensor_rate': 30.0}, 'must divide the step rate'),
    ({'sensor_rate': -1.0}, 'sensor_rate'),
    ({'sensor_noise_density': -1.0}, 'noise_density'),
    ({'turbulence_intensity': -0.1}, 'turbulence_intensity'),
    ({'turbulence_length_scale': -1.0}, 'turbulence_length_scale'),
])
def test_bad_monitoring_parameters_are_refused(kwargs, match):
    with pytest.raises((MonitoringError, SensorError, ValueError), match=match):
        Monitor(P, 64, 0.01, MonitoringConfig(**kwargs))


@pytest.mark.parametrize('kwargs,match', [
    ({'accel_warn': 3.0}, 'must be above'),
    ({'accel_warn': -1.0}, 'accel_warn'),
    ({'release': 1.5}, 'release'),
])
def test_bad_alarm_parameters_are_refused(kwargs, match):
    with pytest.raises(AlarmError, match=match):
        AlarmParams(**kwargs)


def test_monitor_samples_at_its_rate_in_any_chunking():
    """25 Hz sensors on a 100 Hz integrator: one sample every 4 steps, stamped t0 + whole
    steps, the same values however the steps are split into calls (to 1e-10 m/s^2: the
    air's travelled distance is summed in different pieces, a round-off difference)."""
    cfg = MonitoringConfig(sensor_rate=25.0, turbulence_intensity=0.1, sensor_seed=1)
    runs = []
    for chunks in ((400,), (3, 97, 1, 299), (1,) * 400):
        s = _sim(32, dt=0.01 * P.Omega, u=P.u_from_U(20.0))
        m = Monitor(P, 32, 0.01, cfg)
        t, a = [], []
        done = 0
        for c in chunks:
            out = m.advance(s, c, t0_s=done * 0.01)
            done += c
            t.extend(out.samples.times_s)
            a.extend(out.samples.accel)
        runs.append((np.array(t), np.array(a)))
    t0, a0 = runs[0]
    assert len(t0) == 100
    assert np.allclose(t0, 0.04 * np.arange(1, 101), rtol=0, atol=1e-12)
    for t, a in runs[1:]:
        assert np.allclose(t, t0, rtol=0, atol=1e-12)
        assert np.allclose(a, a0, rtol=0, atol=1e-10)


def _feed(mon, t, amp):
    changes = []
    for ti, ai in zip(t, amp):
        ch = mon.update(ti, ai)
        if ch:
            changes.append(ch)
    return changes


def test_alarm_levels_and_hysteresis():
    """A 0.35 Hz acceleration whose amplitude ramps 0 -> 3 -> 0 m/s^2 over 1200 s, then
    rests: OK -> WARN -> ERROR on the way up, ERROR -> WARN -> OK on the way down (one
    level at a time), each level exactly once (no chatter), and down-steps only after the
    amplitude is below release x threshold for the hold time."""
    p = AlarmParams()
    mon = AlarmMonitor(p)
    t = np.arange(0, 1800, 0.04)
    env = np.clip(3.0 * (1 - np.abs(t - 600) / 600), 0.0, None)
    sig = env * np.sin(2 * np.pi * 0.35 * t)
    ch = _feed(mon, t, sig)
    assert [c.new for c in ch] == [Severity.WARN, Severity.ERROR, Severity.WARN, Severity.OK]
    up_warn, up_err, down_warn, down_ok = (c.time_s for c in ch)
    assert env[t.searchsorted(up_warn)] >= p.accel_warn * 0.99
    assert env[t.searchsorted(up_err)] >= p.accel_error * 0.99
    # going down: the windowed peak must have been below release x limit for `hold`, so
    # the envelope was below it `hold` before the step (and above it `window` earlier)
    assert env[t.searchsorted(down_warn - p.hold)] < p.release * p.accel_error
    assert env[t.searchsorted(down_ok - p.hold)] < p.release * p.accel_warn
    # one level at a time: WARN -> OK's hold starts at ERROR -> WARN at the earliest
    assert down_ok >= down_warn + p.hold - 0.05


def test_alarm_goes_down_one_level_at_a_time():
    """From ERROR straight to rest: ERROR -> WARN after one hold, WARN -> OK after a
    second (the levels' order is kept; it used to jump ERROR -> OK)."""
    p = AlarmParams()
    mon = AlarmMonitor(p)
    t = np.arange(0, 3 * p.hold, 0.25)
    sig = np.where(t < 20, 3.0, 0.01) * np.cos(2 * np.pi * 0.35 * t)
    ch = _feed(mon, t, sig)
    assert [c.new for c in ch] == [Severity.ERROR, Severity.WARN, Severity.OK]
    # each down-step a hold after the peak fell below its release (20 s + the window)
    assert ch[1].time_s == pytest.approx(20 + p.window + p.hold, abs=1.0)
    assert ch[2].time_s == pytest.approx(ch[1].time_s + p.hold, abs=1.0)


def test_alarm_does_not_chatter_on_buffeting_around_a_threshold():
    """A narrow-band random response (A1, 0.35 Hz, damping 0.3 %: its envelope wanders
    over 1/(zeta omega) = 150 s) whose peaks cross 0.7 m/s^2 now and then (1 % of the
    samples), for 2 h: every stay at WARN lasts the hold (300 s) at least, where the old
    5 s window and 10 s hold left WARN within 25 s of entering it, and fewer changes.
    (On the FD model's buffeting at 29 m/s, 1 h: 1 change against 24; the module doc.)"""
    from scipy.signal import lfilter

    fs, f0, z = 4.0, 0.35, 0.003
    w, r = 2 * np.pi * f0 / fs, np.exp(-z * 2 * np.pi * f0 / fs)
    x = lfilter([1.0], [1.0, -2 * r * np.cos(w), r * r],
                np.random.default_rng(4).standard_normal(int(7200 * fs)))
    x *= 0.7 / np.quantile(np.abs(x), 0.99)
    t = np.arange(x.size) / fs

    def stays(changes):  # durations at WARN
        return [b.time_s - a.time_s for a, b in zip(changes, changes[1:])
                if a.new == Severity.WARN]
    ch = _feed(AlarmMonitor(), t, x)
    old = _feed(AlarmMonitor(AlarmParams(window=5.0, hold=10.0)), t, x)
    assert ch[0].new == Severity.WARN and min(stays(ch)) >= AlarmParams().hold, ch
    assert min(stays(old)) < 25.0 and len(old) > len(ch), (stays(old), len(ch))


def test_alarm_does_not_chatter_around_a_threshold():
    mon = AlarmMonitor()
    t = np.arange(0, 300, 0.04)
    amp = 0.7 + 0.05 * np.sin(2 * np.pi * t / 20)  # peak wanders 0.65 .. 0.75 m/s^2
    ch = _feed(mon, t, amp * np.sin(2 * np.pi * 0.35 * t))
    assert [c.new for c in ch] == [Severity.WARN]


def test_alarm_warns_while_galloping():
    mon = AlarmMonitor()
    assert mon.update(0.0, 0.01, galloping=True).new == Severity.WARN
    assert mon.update(100.0, 0.01, galloping=True) is None
    assert mon.update(105.0, 0.01) is None  # hold time not over yet
    assert mon.update(105.0 + mon.p.hold - 1.0, 0.01) is None
    assert mon.update(105.0 + mon.p.hold + 1.0, 0.01).new == Severity.OK


def test_monitor_alarm_on_a_galloping_deck():
    """Past Uc (U = 40 m/s) from the galloping cycle: the deck accelerates at ~ omega^2 a+
    (~10 m/s^2), so the alarm goes to ERROR; at 15 m/s, from rest, it stays OK."""
    crit = critical_mode(P)
    N, dt_s = 32, 0.04
    for U, start, expect in ((40.0, 0.01, Severity.ERROR), (15.0, 0.0, Severity.OK)):
        s = _sim(N, dt_s * P.Omega, u=P.u_from_U(U), amp=start)
        m = Monitor(P, N, dt_s, MonitoringConfig(sensor_rate=25.0, turbulence_intensity=0.1))
        m.advance(s, 2000)
        assert m.level == expect, (U, m.alarm.reason)
        assert crit.Uc > 15.0


@pytest.mark.slow
def test_psd_on_demand():
    N, dt_s = 32, 0.04
    s = _sim(N, dt_s * P.Omega, u=P.u_from_U(15.0), amp=0.0)
    m = Monitor(P, N, dt_s, MonitoringConfig(sensor_rate=25.0, turbulence_intensity=0.1,
                                             psd_window=400.0))
    m.advance(s, 15000)  # 600 s: the buffer keeps the last 400 s
    assert m.history().shape == (10000, 3)
    f, S = m.psd('quarter', segment_s=100.0)
    assert f[1] == pytest.approx(0.01) and S.shape == f.shape
    with pytest.raises(MonitoringError, match='no sensor named'):
        m.psd('nowhere')


def test_imu_sink_publishes_on_real_dds(ros_context):
    """The sink's Imu messages arrive on sensors/<name>/imu with the values, stamps,
    frame_id and REP 145 covariances of the batch."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.sensors import ImuSink, imu_topic
    from msgs_adapter.ros_msgs import STANDARD_GRAVITY
    from support.ros import spin_until

    node = Node('sensors_pub', namespace='/b1', context=ros_context)
    lis = Node('sensors_sub', namespace='/b1', context=ros_context)
    got = {'mid': [], 'quarter': []}
    for name in got:
        lis.create_subscription(Imu, imu_topic(name), got[name].append, 100)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(lis)
    try:
        s = _sim(32, 0.04 * P.Omega, u=P.u_from_U(20.0))
        m = Monitor(P, 32, 0.04, MonitoringConfig(sensor_rate=25.0, turbulence_intensity=0.1,
                                                  sensor_stations=(L / 4, L / 2),
                                                  sensor_names=('quarter', 'mid'),
                                                  sensor_bias=0.01))
        sink = ImuSink(node, m.names)
        assert spin_until(ex, lambda: node.count_subscribers('/b1/sensors/mid/imu') == 1, 5)
        batch = m.advance(s, 20).samples
        assert sink.publish(batch, epoch_ns=10**18) == 40
        assert spin_until(ex, lambda: len(got['mid']) == 20 and len(got['quarter']) == 20, 5)
        k = m.names.index('mid')
        for i, msg in enumerate(got['mid']):
            assert msg.header.frame_id == 'b1/bridge/sensor_mid'  # namespace/frame/sensor
            # REP 145: +g on an upward z axis (the sum in float64, as the sink forms it)
            assert msg.linear_acceleration.z == batch.accel[i, k] + STANDARD_GRAVITY
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == \
                10**18 + round(batch.times_s[i] * 1e9)
            assert msg.orientation_covariance[0] == -1.0
            assert msg.angular_velocity_covariance[0] == -1.0
            assert msg.linear_acceleration_covariance[8] == pytest.approx(batch.variance)
            assert batch.variance > 0.01**2
    finally:
        ex.shutdown()
        node.destroy_node()
        lis.destroy_node()


def test_frame_extra_for_the_rerun_view():
    s = _sim(32, 0.04 * P.Omega, u=P.u_from_U(15.0), amp=0.0)
    m = Monitor(P, 32, 0.04, MonitoringConfig(sensor_rate=25.0, turbulence_intensity=0.1))
    ex = m.frame_extra()
    assert ex == FrameExtra(accel_warn_mps2=0.7, accel_error_mps2=2.5, alarm_level=Severity.OK)
    batch = m.advance(s, 200).samples
    ex = m.frame_extra(with_psd=True)
    assert ex.accel_mid_mps2 == batch.accel[-1, batch.names.index('mid')]
    assert ex.psd.f_hz.shape == ex.psd.psd.shape


def test_history_keeps_the_latest_window_in_order():
    # psd_window 20 s at 25 Hz keeps 500 samples; chunks of 7..1300 samples wrap the
    # ring buffer in every way (partial, exact, longer than the buffer)
    s = _sim(16, 0.04 * P.Omega, u=P.u_from_U(20.0))
    m = Monitor(P, 16, 0.04, MonitoringConfig(sensor_rate=25.0, psd_window=20.0))
    seen = []
    for n in (7, 493, 1, 1300, 250, 250, 3):
        seen.append(m.advance(s, n).samples.accel)
        allv = np.concatenate(seen)
        assert np.array_equal(m.history(), allv[-500:])
