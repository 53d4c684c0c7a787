"""Modal identification: Welch peaks and half-power damping on a known oscillator, on the
buffeted FD model's sensors, and 'bridge-sim spectrum' on a real MCAP recording."""
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from bridge_sim.cli.main import main as cli_main
from bridge_sim.physics.observation.spectra import SpectrumError, identify_peaks, welch_psd
from bridge_sim.sim.monitoring import MonitoringConfig
from support.sensors import F_A1, F_S1, P, buffeted_run, write_sensor_bag

pytestmark = pytest.mark.slow


def _sdof(f0, zeta, fs, T, seed=0):
    """White noise through an exact (impulse-invariant) discretisation of an SDOF."""
    w0 = 2 * np.pi * f0
    wd = w0 * math.sqrt(1 - zeta**2)
    r = math.exp(-zeta * w0 / fs)
    a = [1.0, -2 * r * math.cos(wd / fs), r * r]
    x = np.random.default_rng(seed).standard_normal(int(T * fs))
    return lfilter([0.0, r * math.sin(wd / fs)], a, x)


def test_half_power_on_a_known_oscillator():
    """f0 = 0.35 Hz, zeta = 2 %, 4 h at 10 Hz, segments 400 s (half-power band 0.014 Hz
    = 5.6 bins): frequency within 1 % (1.4 bins of 0.0025 Hz: the noisy flat top of the
    averaged PSD moves the parabola's vertex by up to about a bin), damping within 15 %
    (the Hann window widens the peak by ~1.5 bins of 5.6, and 71 averaged segments leave
    ~5 % scatter)."""
    x = _sdof(0.35, 0.02, 10.0, 4 * 3600)
    f, S = welch_psd(x, 10.0, 400.0)
    (pk,) = identify_peaks(f, S, 0.1, 2.0, count=1)
    assert pk.frequency == pytest.approx(0.35, rel=1e-2)
    assert pk.damping == pytest.approx(0.02, rel=0.15)
    assert pk.resolved


def test_fast_imu_decoding_matches_rclpy():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu

    from bridge_sim.ros.sensors import imu_msg
    from msgs_adapter.ros_msgs import imu_stamp_ns_z, ns_from_time

    for frame in ('', 'a', 'sensor_mid', 'sensor_three_quarter', 'x' * 13):
        msg = imu_msg(1_700_000_000_123_456_789, frame, -0.123456789, 1e-6,
                      include_gravity=False)
        cdr = serialize_message(msg)
        back = deserialize_message(cdr, Imu)
        t, z = imu_stamp_ns_z(cdr)
        assert z == back.linear_acceleration.z == -0.123456789
        assert t == ns_from_time(back.header.stamp) == 1_700_000_000_123_456_789  # exact
    assert imu_stamp_ns_z(b'\x00\x00\x00\x00' + bytes(300)) is None  # big-endian: not ours


def test_spectrum_errors_are_clear():
    with pytest.raises(SpectrumError, match='at least 16'):
        welch_psd(np.zeros(5), 10.0)
    with pytest.raises(SpectrumError, match='longer than the record'):
        welch_psd(np.zeros(100), 10.0, segment_s=20.0)




def test_sensor_peaks_sit_on_the_model_frequencies():
    """Buffeting at U = 20 m/s (I_u = 0.1, N = 32, 25 Hz sensors, 1500 s after 200 s of
    spin-up, Welch segments 250 s): the quarter-span sensor's A1 peak and the mid-span
    sensor's S1 peak within 2 % of the model's frequencies (the issue's figure; the FD
    grid's own error at N = 32 is 0.24 % and 0.5 %)."""
    m, batch = buffeted_run()
    names = list(batch.names)
    for name, f_model in (('quarter', F_A1), ('mid', F_S1)):
        f, S = welch_psd(batch.accel[:, names.index(name)], 25.0, 250.0)
        peaks = identify_peaks(f, S, 0.2, 1.0, count=3)
        best = min(peaks, key=lambda p: abs(p.frequency - f_model))
        assert best.frequency == pytest.approx(f_model, rel=0.02), (name, peaks)
    # the mid-span sensor sits on A1's node: its A1 peak is far below the quarter's
    f, S = m.psd('mid', 250.0)
    _, Sq = m.psd('quarter', 250.0)
    i = np.argmin(np.abs(f - F_A1))
    assert S[i] < 0.05 * Sq[i]




@pytest.mark.parametrize('gravity, said', [(False, None), (True, None), (True, 9.80665),
                                           (False, 0.0)])
def test_recordings_with_and_without_gravity_read_the_same(tmp_path, gravity, said):
    """Issue 23.4: readings with +g (REP 145, the node's default) or without (recordings
    made before, or sensor_remove_gravity) read back as the same dynamics, whether the
    recording's /diagnostics says which or not. Tolerance 4e-15 m/s^2: +g and -g round
    each reading once each way (2 ulp of 9.8)."""
    from bridge_sim.cli.identify_input import read_sensors

    _, batch = buffeted_run(T=100.0, rate=12.5, stations=(195 / 4, 195 / 2))
    write_sensor_bag(tmp_path / 'b', batch, 20.0, gravity=gravity, said=said)
    got, wind = read_sensors(tmp_path / 'b')
    assert wind == 20.0 and sorted(got) == ['mid', 'quarter']
    for k, name in enumerate(batch.names):
        np.testing.assert_allclose(got[name][1], batch.accel[:, k], rtol=0, atol=4e-15)


def test_a_monitoring_change_mid_run_keeps_the_sample_grid(tmp_path, capsys):
    """New monitoring parameters mid-run (the runtime builds a new Monitor, as the node does
    on `ros2 param set alarm_accel_warn`) after an odd number of steps at 2 steps per
    sample: the samples stay on the run's grid, every 0.08 s from t = 0 (to 1e-9 s: the
    stamps are float sums of 5000 steps, ~1e-10 s off), so 'bridge-sim spectrum' reads
    the record (it refuses one whose spacing is off by more than 1 %)."""
    import dataclasses

    from bridge_sim.sim.alarms import AlarmParams
    from bridge_sim.sim.config import RuntimeConfig
    from bridge_sim.sim.monitoring import SensorBatch
    from bridge_sim.sim.runtime import BridgeRuntime

    cfg = MonitoringConfig(sensor_rate=12.5, sensor_stations=(195 / 2,), sensor_names=('mid',))
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.04, initial_mode='S1',
                                        initial_amplitude=0.2), cfg)
    assert rt.monitor.decimation == 2
    b = rt.advance_steps(101).samples  # odd: the change falls between two samples
    rt.set_monitoring(dataclasses.replace(cfg, alarm=AlarmParams(accel_warn=0.5)))
    b += rt.advance_steps(4899).samples
    times = np.concatenate([x.times_s for x in b])
    np.testing.assert_allclose(times, 0.08 * np.arange(1, len(times) + 1), rtol=0, atol=1e-9)
    assert len(times) == 2500
    bag = tmp_path / 'changed'
    write_sensor_bag(bag, SensorBatch(times, np.concatenate([x.accel for x in b]), b[0].names,
                                b[0].variance), 0.0)
    assert cli_main(['spectrum', str(bag)]) == 0, capsys.readouterr().err
    assert 'sensor mid: 200 s at 12.5 Hz' in capsys.readouterr().out


def test_spectrum_command_on_a_recording(tmp_path, capsys):
    """A real MCAP bag of the sensors (written by BagWriter, read back by the mcap
    reader) through 'bridge-sim spectrum': A1 and S1 rows with their identified peaks
    within 2 % of the model; a file without sensors and a bad option exit 2."""
    _, batch = buffeted_run(T=1200.0, seed=2, rate=12.5, stations=(195 / 4, 195 / 2))
    bag = tmp_path / 'mon'
    write_sensor_bag(bag, batch, 20.0)
    assert cli_main(['spectrum', str(bag), '--segment', '200', '--config',
                     'bridge_sim/config/case_study.yaml']) == 0
    out = capsys.readouterr().out
    assert 'mean wind 20.00 m/s' in out
    for name in ('quarter', 'mid'):
        assert f'sensor {name}: 1200 s at 12.5 Hz' in out
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0] in ('A1', 'S1') and len(parts) > 2 and parts[2] != '-':
            rows.setdefault(parts[0], []).append((float(parts[1]), float(parts[2])))
    a1 = rows['A1'][-1]  # quarter-span sensor (printed in name order: mid, quarter)
    s1 = rows['S1'][0]  # mid-span
    assert a1[1] == pytest.approx(a1[0], rel=0.02) and a1[0] == pytest.approx(F_A1, rel=1e-3)
    assert s1[1] == pytest.approx(s1[0], rel=0.02) and s1[0] == pytest.approx(F_S1, rel=1e-3)

    empty = tmp_path / 'nosensors'
    from msgs_adapter.mcap import BagWriter

    with BagWriter(empty):
        pass
    assert cli_main(['spectrum', str(empty)]) == 2
    assert 'no sensor_msgs/msg/Imu sensor topics' in capsys.readouterr().err
    assert cli_main(['spectrum', str(bag), '--segment', '5000']) == 2
    assert 'longer than the record' in capsys.readouterr().err
    assert cli_main(['spectrum', str(tmp_path / 'missing')]) == 2


def test_spectrum_drops_bad_channels_and_compares_only_with_a_known_bridge(tmp_path, capsys):
    """Issue 21: a channel of NaN and a constant one are left out, each with one line
    naming it, and the good one is analysed; a recording without a bridge description
    gets no model columns (it may be any bridge); one with the description
    (custom_data 'bridge_sim.bridge', as 'bridge-sim identify' reads it) gets them."""
    from bridge_sim.cli.identify_input import BRIDGE_KEY, bridge_description
    from bridge_sim.sim.monitoring import SensorBatch
    from support.sensors import description_text

    _, b = buffeted_run(T=600.0, seed=3, rate=12.5, stations=(195 / 4,))
    n = len(b.times_s)
    acc = np.column_stack([b.accel, np.full(n, np.nan), np.full(n, 9.81)])
    batch = SensorBatch(b.times_s, acc, ('quarter', 'nan_one', 'flat_one'), b.variance)
    bag = tmp_path / 'foreign'
    write_sensor_bag(bag, batch, 20.0)
    assert cli_main(['spectrum', str(bag), '--segment', '150']) == 0
    cap = capsys.readouterr()
    err = cap.err.splitlines()
    assert sum('nan_one' in e for e in err) == 1 and sum('flat_one' in e for e in err) == 1
    assert 'no model columns' in cap.err
    assert 'sensor quarter: 600 s' in cap.out
    assert not any(line.split()[:1] == ['A1'] for line in cap.out.splitlines())
    own = tmp_path / 'ours'
    write_sensor_bag(own, batch, 20.0, custom_data={BRIDGE_KEY: bridge_description(P)})
    assert cli_main(['spectrum', str(own), '--segment', '150']) == 0
    out = capsys.readouterr().out
    assert any(line.split()[:1] == ['A1'] for line in out.splitlines())
    # a recording of today: the bridge from its bridge/description topic
    described = tmp_path / 'described'
    write_sensor_bag(described, batch, 20.0, description=description_text(P))
    assert cli_main(['spectrum', str(described), '--segment', '150']) == 0
    assert out == capsys.readouterr().out.replace(str(described), str(own))


def test_spectrum_reads_a_csv_by_identifys_rules(tmp_path, capsys):
    """A real bridge's CSV (no bridge of ours): ';' delimited, a channel of NaN, one with a
    1 g offset, a gap: the dead channel is named and dropped, the peaks of
    the others sit on the known modes (within the Welch resolution 1/segment, the
    spectrum's own accuracy), and there are no model columns."""
    from bridge_sim.identification.synthetic import beam_shapes, modal_record

    fs, f0 = 20.0, [0.35, 0.62, 1.1]
    y = modal_record(f0, [0.01, 0.012, 0.008], beam_shapes([0.2, 0.5, 0.7], 3), fs, 1200,
                     seed=2)
    y[:, 1] += 9.81
    lines = ['# a logger', 'time_s;north;mid;south;dead']
    for i, row in enumerate(y):
        cells = [repr(i / fs)] + [repr(float(v)) for v in row] + ['nan']
        if 4000 <= i < 4100:
            cells[1:4] = ['', '', '']
        lines.append(';'.join(cells))
    path = tmp_path / 'real.csv'
    path.write_text('\n'.join(lines) + '\n')
    assert cli_main(['spectrum', str(path), '--segment', '200', '--peaks', '3']) == 0
    out, err = capsys.readouterr()
    assert 'column dead' in err and 'no model columns' in err
    assert 'sensor dead' not in out and 'sensor mid' in out
    peaks = [float(ln.split()[1]) for ln in out.splitlines() if ln.startswith('  ?')]
    for f in f0:
        assert min(abs(p - f) for p in peaks) <= 1 / 200
