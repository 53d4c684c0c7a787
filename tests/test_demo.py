"""The main job: `bridge-sim demo` in its short form, as a user runs it."""
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

#: [s] the deadline on a whole demo process: against a hang, not a measurement. The demo
#: paces itself against the wall clock and a loaded machine runs it slower (the turbulent
#: --quick demo asks 250x real time, about 45 s, and reached 67x with 8 CPU burners: it
#: was killed at 300 s); a run that makes no progress ends itself after
#: demo_report.STALL_S with a one-line error, which the assertions then show.
DEMO_HANG_S = 1800


def test_demo_quick_hysteresis_loop(tmp_path, subprocess_env):
    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    report = tmp_path / 'report.json'
    report.write_text('an older report')  # replaced only because of --force (issue 12.9)
    out = subprocess.run([str(exe), 'demo', '--quick', '--out', str(tmp_path / 'rec'),
                          '--report', str(report), '--force'], env=subprocess_env,
                         capture_output=True, text=True, timeout=DEMO_HANG_S)
    assert out.returncode == 0, out.stdout + out.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith('.')] == []  # no temp
    assert 'jump up' in out.stdout and 'jump down' in out.stdout
    r = json.loads(report.read_text())
    up, mup = r['fd_jump_up_m_per_s'], r['msm_jump_up_m_per_s']
    down = r['fd_jump_down_m_per_s']
    # Issue 7: the jump up at or above Uc and within 3 % of the amplitude equation's jump
    # under the same wind (measured: 0.0-0.1 %); the jump down within 3 % of U* (measured
    # -2.5 %: the slow passage through the fold delays it, in proportion to rate^(2/3)).
    assert up >= r['Uc_m_per_s']
    assert up == pytest.approx(mup, rel=0.03)
    assert down == pytest.approx(r['U_star_m_per_s'], rel=0.03)
    # the amplitude reached is the galloping branch (a+ ~ 1 % of the span and more)
    assert r['peak_amplitude_m'] == pytest.approx(r['a_plus_at_peak_m'], rel=0.03)

    # The files named exist and open: the bag with the independent rosbags reader...
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = Path(r['bag'])
    assert bag.is_dir() and (bag / 'metadata.yaml').is_file()
    counts = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/deck/displacement':
                assert len(msg.data) == 129
    assert counts['/deck/displacement'] == r['frames']
    assert counts['/deck/modal_amplitude'] == r['frames']
    assert counts['/clock'] == r['frames'] and counts['/diagnostics'] >= 3
    assert counts['/wind/speed'] > 10  # the wind input is part of the recording
    # ... and the .rrd with rerun's own verifier
    rrd = Path(r['rrd'])
    v = subprocess.run([str(Path(sys.prefix) / 'bin' / 'rerun'), 'rrd', 'verify', str(rrd)],
                       capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr


def test_curated_sample_recording_opens():
    """recordings/samples/demo-hysteresis: the demo's run, kept in git for users."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from msgs_adapter.mcap import summarize

    bag = Path(__file__).resolve().parent.parent / 'recordings' / 'samples' / 'demo-hysteresis'
    info = summarize(bag)
    assert info.finalized and info.message_count > 10000
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        amps = [reader.deserialize(raw, c.msgtype).data
                for c, _, raw in reader.messages()
                if c.topic == '/deck/modal_amplitude']
    # it shows the loop: from rest-ish to galloping (~3 m) and back
    assert max(amps) > 2.5 and amps[-1] < 0.5 and min(amps) < 1e-3


EXE = str(Path(sys.prefix) / 'bin' / 'bridge-sim')


def _bag_is_finalised(bag: Path) -> int:
    """Messages in ``bag``, read by two independent readers; fails if not finalised."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as f:
        summary = make_reader(f).get_summary()  # None when there is no summary/footer
    assert summary is not None and summary.statistics is not None, f'{bag} NOT FINALISED'
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        n = sum(1 for _ in reader.messages())
    assert n == summary.statistics.message_count
    return n


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_demo_stops_alike_on_sigint_and_sigterm(sig, tmp_path, subprocess_env):
    """Issue 12.8: SIGTERM left the bag NOT FINALISED, SIGINT finalised it. Now both
    finalise the bag and the .rrd, exit 130 and leave no process behind."""
    import psutil

    rec = tmp_path / 'rec'
    p = subprocess.Popen([EXE, 'demo', '--real-time-factor', '300', '--out', str(rec)],
                         env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        for line in p.stdout:  # the first progress line: the node is simulating
            if line.startswith('  t = '):
                break
        children = psutil.Process(p.pid).children(recursive=True)
        p.send_signal(sig)
        out, err = p.communicate(timeout=120)  # a deadline against a hang
    finally:
        p.kill()
    assert p.returncode == 130, out + err
    assert f'stopped by {sig.name}' in err and 'Traceback' not in err, err
    gone, alive = psutil.wait_procs(children, timeout=60)  # returns once they are gone
    assert not alive, f'left behind: {alive}'
    (bag,) = [d for d in rec.iterdir() if d.is_dir()]
    assert str(bag) in err  # the message names the files
    assert _bag_is_finalised(bag) > 0  # signalled at the first frame: a few messages
    (rrd,) = rec.glob('*.rrd')
    v = subprocess.run([str(Path(sys.prefix) / 'bin' / 'rerun'), 'rrd', 'verify', str(rrd)],
                       capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr


def test_sensor_plan_never_samples_below_five_times_the_mode():
    from bridge_sim.cli.demo_sensors import MAX_IMU_PER_S, sensor_plan

    assert sensor_plan(200.0, 0.624) == (5.0, 200.0, None)  # 5 Hz affordable: kept
    rate, rtf, note = sensor_plan(2000.0, 0.624)  # --quick: 0.5 Hz before
    assert rate == 4.0 and rtf == MAX_IMU_PER_S / 4.0 and '250x instead of 2000x' in note
    rate, rtf, note = sensor_plan(400.0, 0.3)  # a slower bridge: 2 Hz >= 1.5 Hz suffices
    assert (rate, rtf, note) == (2.0, 400.0, None)


def test_demo_checks_everything_before_any_work(tmp_path, capsys):
    """Issue 12.5/12.6/12.9: each bad option fails at once with exit 2 and one line, and
    nothing is created: no --out directory, no bag, and an existing report kept."""
    from bridge_sim.cli.main import main

    report = tmp_path / 'report.json'
    report.write_text('keep me')
    out = tmp_path / 'rec'
    cases = {
        ('--real-time-factor', '1e9'): 'argument --real-time-factor: must be in',
        ('--n-intervals', '3'): 'argument --n-intervals: must be an integer in [8, 8192]',
        ('--initial-amplitude', '50'): 'argument --initial-amplitude: must be in [0, 20] m',
        ('--high', '100'): "argument --high: must be in [0, 80] m/s, got '100' (the demo's",
        ('--low', '40', '--high', '30'): 'must be below --high',
        ('--report', str(report)): 'already exists: refusing to overwrite it; pass --force',
        ('--report', str(tmp_path / 'missing' / 'r.json')): 'does not exist: create it first',
        ('--rise', 'nan'): 'argument --rise: must be in',
        ('--ros-args', '-p', 'n_intervals:=3'): 'demo takes no --ros-args',
    }
    for extra, match in cases.items():
        try:
            rc = main(['demo', '--out', str(out), *extra])
        except SystemExit as e:
            rc = e.code
        err = capsys.readouterr().err
        assert rc == 2 and match in err and 'Traceback' not in err, (extra, err)
        assert len([ln for ln in err.splitlines() if 'error:' in ln]) == 1
        assert not out.exists()
    try:
        rc = main(['demo', '--out', '/dev/null'])
    except SystemExit as e:
        rc = e.code
    assert rc == 2 and "--out '/dev/null' is a device, not a directory" in capsys.readouterr().err
    assert report.read_text() == 'keep me'


def _ew_report(data_only: bool, twin: bool) -> dict:
    """An early-warning report's forecast fields as run_early_warning writes them: the
    monitor's last outlook and the last monitor/twin document (bridge-sim-twin/1)."""
    fc = {'critical_wind_m_per_s': 33.1, 'low_m_per_s': 30.2, 'high_m_per_s': 36.8}
    doc = {'schema': 'bridge-sim-twin/1', 'calibrated_windows': 5,
           'forecast': {'critical_wind_m_per_s': {'value': 34.0, 'low': 32.9, 'high': 35.2}}
           if twin else None, 'reason': None if twin else 'the fit is not informed yet'}
    return {'forecast': fc if data_only else None,
            'forecast_reason': 'forecast' if data_only else
            'no forecast: no track has a significant trend yet', 'twin': {'last': doc}}


@pytest.mark.parametrize('data_only', [True, False])
@pytest.mark.parametrize('twin', [True, False])
def test_early_warning_succeeds_on_a_forecast_from_either_source(data_only, twin):
    """Issue 32's leftover: the demo shows an early warning, the wind at which the bridge
    gallops; it exits 0 when the run ended with one from the data-only trends or from the
    twin (it exited 1 when the data-only one was missing even with the twin's), says
    which, and exits 1 with both reasons when neither gave one."""
    from bridge_sim.cli.demo_early_warning import outcome, warning_sources

    rep = _ew_report(data_only, twin)
    code, line = outcome(rep)
    assert warning_sources(rep) == [n for n, on in (('data-only', data_only),
                                                    ('twin', twin)) if on]
    assert code == (0 if data_only or twin else 1)
    if not data_only:  # the missing source's reason, once, without its prefix twice
        assert 'no track has a significant trend yet' in line
        assert 'no forecast: no forecast' not in line
    if not twin:
        assert 'the fit is not informed yet' in line
    if code == 0:
        assert line.startswith('early warning: ')
        assert ('twin only' in line) == (twin and not data_only)
        assert ('data-only trends only' in line) == (data_only and not twin)
    else:
        assert line.startswith('no forecast: data-only: ')


def test_the_demos_watchdog_is_on_progress_not_on_the_wall_clock():
    """A demo on a loaded machine is slower, not stuck: the watchdog (both demos) ends a
    run only when its progress has not changed for STALL_S wall seconds, however long
    the whole run takes, and then names where it stood. The clock is injected."""
    from bridge_sim.cli.demo_report import STALL_S, Watchdog
    from bridge_sim.errors import CliError

    now = [0.0]
    watch = Watchdog(clock=lambda: now[0])
    for k in range(100):  # 100 x STALL_S / 2 of wall time, advancing: no error
        now[0] += STALL_S / 2
        watch.check(k, lambda: 'unused')
    now[0] += STALL_S  # no change for exactly STALL_S: still not stuck
    watch.check(99, lambda: 'unused')
    now[0] += 1.0
    with pytest.raises(CliError, match=rf'no progress in {STALL_S:.0f} s \(bridge time 7'):
        watch.check(99, lambda: 'bridge time 7 of 10 s')


def test_early_warning_without_a_twin_document_names_its_absence():
    """A run stopped before the first recalibration has no twin document: the data-only
    forecast alone decides, and the line says the twin gave none."""
    from bridge_sim.cli.demo_early_warning import outcome

    rep = _ew_report(True, False)
    rep['twin'] = {'last': None}
    code, line = outcome(rep)
    assert code == 0 and 'data-only trends only' in line and 'no recalibration' in line
    rep['forecast'] = None
    code, line = outcome(rep)
    assert code == 1 and line.endswith('; twin: no recalibration')


def test_turbulent_demo_jumps_up_near_uc(tmp_path, subprocess_env):
    """Issue 16.5: `demo --turbulence 0.1` runs the same triangle; the buffeted deck jumps
    up soon after Uc = 34.19 m/s, while the steady-wind amplitude equation keeps its
    delayed jump (45-46 m/s), and it falls near U* either way. Measured over seeds 0-9
    (docs/monitoring.md, issue 30.6): Uc + 0.0 ... 3.0 m/s, seed 0 (this run) Uc + 3.0
    with --quick (+2.8 at full speed: the frames' sampling); down -3.2 ... +0.1 % of U*.
    Bounds: the jump up between Uc and Uc + 3.5 m/s (the seeds' largest + 0.5 m/s, twice
    the sampling's share) and well below the steady jump; the jump down within 5 % of U*."""
    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    report = tmp_path / 'report.json'
    out = subprocess.run([str(exe), 'demo', '--quick', '--turbulence', '0.1', '--no-rerun',
                          '--out', str(tmp_path / 'rec'), '--report', str(report)],
                         env=subprocess_env, capture_output=True, text=True,
                         timeout=DEMO_HANG_S)
    assert out.returncode == 0, out.stdout + out.stderr
    r = json.loads(report.read_text())
    up, mup, uc = r['fd_jump_up_m_per_s'], r['msm_jump_up_m_per_s'], r['Uc_m_per_s']
    assert r['turbulence_intensity'] == 0.1
    assert uc <= up <= uc + 3.5 and up < mup - 5.0, (up, mup, uc)
    assert r['fd_jump_down_m_per_s'] == pytest.approx(r['U_star_m_per_s'], rel=0.05)
    assert 'buffeted' in out.stdout
    from msgs_adapter.mcap import summarize

    topics = {t.topic: t for t in summarize(Path(r['bag'])).topics}
    assert {'/sensors/mid/imu', '/sensors/quarter/imu'} <= set(topics)
    # item 21.5: the sensors sample at least 5 x S1 (0.624 Hz, the highest mode they are
    # meant to show), so --quick runs slower rather than sampling at 0.5 Hz as it did;
    # every sample of the 10800 bridge seconds is in the bag (1 % for the ends)
    rate = r['sensor_rate_hz']
    assert rate >= 5 * 0.6239 and 'sensors at' in out.stdout
    assert topics['/sensors/quarter/imu'].message_count >= 0.99 * rate * 10800


def _identifies_every_step(r: dict, out) -> None:
    """Item 21.6 on shortened steps (600 s, of which 180 s are left out: 420 s windows):
    the monitor node, seeing only the sensors and wind/speed, identifies the critical mode
    A1 in each of the five windows within 1 % of its frequency (measured 0.1-0.6 % under
    load 15; the benchmark's 1 h figure is 0.1-0.2 %: short windows scatter more), each at
    its step's wind, and the report sets whatever the forecast is (or its reason) against
    Uc and the FD Hopf point. The full demo's figures (1 h steps) are in
    docs/identification.md."""
    # issue 32: the demo shows an early warning, from either source; 1 when neither
    assert out.returncode == (0 if r['warning_from'] else 1), (r['warning_from'], out.stderr)
    if out.returncode == 1:
        assert 'no forecast: data-only: ' in out.stderr and '; twin: ' in out.stderr
    else:
        assert 'early warning: ' in out.stdout
    assert r['mode'] == 'early-warning'
    assert r['Uc_fd_m_per_s'] == pytest.approx(r['Uc_m_per_s'], rel=0.005)  # N = 32
    assert len(r['windows']) == 5 and r['sensor_rate_hz'] >= 5 * 0.6239
    f_a1 = r['critical_frequency_hz']
    for row, U in zip(r['windows'], r['winds_m_per_s']):
        w = row['window']
        assert w is not None and w['wind_m_per_s'] == pytest.approx(U, rel=1e-6)
        assert min(abs(m['frequency_hz'] / f_a1 - 1) for m in w['modes']) < 0.01
    assert r['diagnostics_level'] in ('ok', 'warn')
    assert 'FD Hopf point' in out.stdout and 'after step 5' in out.stdout
    _twin(r, out)


def _twin(r: dict, out) -> None:
    """Issue 32.4: the bridge simulated is the design perturbed (seeded factors on the
    damping and A1, its file beside the bag); the monitor, given the design file,
    recalibrated after each of the five windows (the first, one wind, says why there is
    none) and its last forecast is the published monitor/twin document."""
    from bridge_sim.cli.demo_twin import perturbed
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.params import BridgeParams

    tw = r['twin']
    design = BridgeParams.case_study()
    truth, factors = perturbed(design, r['turbulence_seed'])
    assert tw['factors'] == factors and tw['Uc_truth_m_per_s'] == r['Uc_m_per_s']
    assert load_params(tw['design_file']) == design and load_params(tw['truth_file']) == truth
    assert abs(tw['Uc_truth_m_per_s'] / tw['Uc_design_m_per_s'] - 1) > 0.01
    rec = tw['recalibrations']
    assert len(rec) == 5 and rec[0] is None and rec[-1] is not None, rec
    assert rec[-1]['windows'] == 5
    last = tw['last']
    assert last['schema'] == 'bridge-sim-twin/1' and last['calibrated_windows'] == 5
    assert sorted(last['stations']) == ['mid', 'quarter', 'three_quarter']
    assert last['forecast']['critical_wind_m_per_s'] == rec[-1]['critical_wind_m_per_s']
    assert 'twin (5 window(s))' in out.stdout and "against the truth's" in out.stdout


def _figures(report: dict) -> list:
    """The numbers of an early-warning report that a run's physics sets: per window its
    length, mean wind and every mode's frequency, damping and their stds; the forecast."""
    out = []
    for row in report['windows']:
        w = row['window']
        out.append(None if w is None else (
            round(w['end_s'] - w['start_s'], 6), w['wind_m_per_s'],
            [(m['frequency_hz'], m['damping_ratio'], m['frequency_std_hz'],
              m['damping_ratio_std']) for m in w['modes']]))
        fc = row['forecast']
        out.append(None if fc is None else (fc['critical_wind_m_per_s'], fc['low_m_per_s'],
                                            fc['high_m_per_s']))
    return out


def _close(a, b, rel=1e-9):
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(
            _close(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=rel, abs=1e-15)
    return a == b


@pytest.mark.slow
def test_early_warning_demo_identifies_every_step_the_same_whatever_the_machines_speed(
        tmp_path, subprocess_env):
    """Two runs of the early-warning demo, one at 200x and one at 60x real time: the
    first is held to what the demo must identify and report (_identifies_every_step; it
    was a run of its own, with 1200 s steps), and the two to each other (issue 27.9):
    the wind steps on bridge time (in the runtime) and the monitor hears every sample
    (in process), so the same seed gives the same figures to 1e-9 at 200x and at 60x
    (as a machine three times slower would run it: other tick lengths, other
    wind-message timing), under load or not. Before, the second step landed at
    3711 s in one run and 3620 s in another, and the records after it were
    uncorrelated. The alarm, with its hysteresis, changes level a few times a run at most
    (it flipped OK <-> WARN 62 times). The two run at once, each on a DDS domain of its
    own: the 60x run paces itself on the wall clock (50 s of 3000 bridge seconds) and
    the 200x run fits in its pauses; each sharing the cores with the other is the load
    the figures must not depend on."""
    from support.ros import next_domain_id

    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    runs = []
    for k, rtf in enumerate((200, 60)):
        env = dict(subprocess_env)
        if k:
            env['ROS_DOMAIN_ID'] = str(next_domain_id())
        runs.append(_started([str(exe), 'demo', '--early-warning', '--step-hold', '600',
                              '--real-time-factor', str(rtf), '--no-rerun', '--out',
                              str(tmp_path / f'rec{k}'), '--report',
                              str(tmp_path / f'r{k}.json')], env, tmp_path / f'out{k}'))
    try:
        outs = [_finished(*run) for run in runs]
    finally:  # the other one too, if one failed
        for proc, _ in runs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    reports = []
    for k, out in enumerate(outs):
        report = tmp_path / f'r{k}.json'
        assert out.returncode in (0, 1) and report.exists(), out.stdout + out.stderr
        if k == 0:
            _identifies_every_step(json.loads(report.read_text()), out)
        assert out.stderr.count('no forecast: no forecast') == 0
        alarms = [ln for ln in out.stderr.splitlines() if 'alarm ' in ln and ' -> ' in ln]
        assert len(alarms) <= 3, alarms
        reports.append(json.loads(report.read_text()))
    a, b = (_figures(r) for r in reports)
    assert len(a) == 10 and all(x is not None for x in a[::2])
    # the physics: the two recordings (the node's own in-process recorder, every sample)
    # hold the same accelerations at the same bridge times, bit for bit, read by mcap
    rec = [_imu_streams(tmp_path / f'rec{k}') for k in (0, 1)]
    assert rec[0].keys() == rec[1].keys() and len(rec[0]) == 3
    for topic, (t0, v0) in rec[0].items():
        t1, v1 = rec[1][topic]
        n = min(len(t0), len(t1))
        assert n > 0.9 * max(len(t0), len(t1))
        np.testing.assert_array_equal(t0[:n], t1[:n])
        np.testing.assert_array_equal(v0[:n], v1[:n])
    # the live monitor's windows and forecasts: the same spans, winds and modes
    # (frequency, damping, their stds), the same forecasts, to 1e-9 relative. The
    # monitor is fed in process by the node (every sample, whatever the load); over
    # best-effort DDS a loaded CI run's first window once differed by 0.6 % in damping
    # while the recordings were identical. 1e-9 relative: the figure
    for r in reports:  # every sample reached the monitor: no window says any was missing
        notes = [n for row in r['windows'] for n in row['window']['notes']]
        assert not [n for n in notes if 'samples missing' in n], notes
    for k, (fa, fb) in enumerate(zip(a, b)):
        assert _close(fa, fb), (k, fa, fb)
    for row, U in zip(reports[0]['windows'], reports[0]['winds_m_per_s']):
        assert row['window']['wind_m_per_s'] == pytest.approx(U, rel=1e-12)


def _started(argv: list, env: dict, out: Path) -> tuple:
    """``argv`` started with its stdout and stderr in files ``out``.stdout/.stderr (not
    pipes: a process whose pipe nobody reads while the test waits on another blocks)."""
    files = [open(out.with_suffix(f'.{n}'), 'w+') for n in ('stdout', 'stderr')]  # noqa: SIM115
    return subprocess.Popen(argv, env=env, stdout=files[0], stderr=files[1], text=True), files


def _finished(p: subprocess.Popen, files: list) -> subprocess.CompletedProcess:
    """``p``'s exit status and output once it ends (killed past DEMO_HANG_S: a deadline
    against a hang, not a measurement)."""
    hung = False
    try:
        p.wait(timeout=DEMO_HANG_S)
    except subprocess.TimeoutExpired:
        hung = True
        p.kill()
        p.wait()
    texts = []
    for f in files:
        f.seek(0)
        texts.append(f.read())
        f.close()
    if hung:
        pytest.fail(f'{p.args}: no end within {DEMO_HANG_S} s:\n{texts[0][-2000:]}'
                    f'{texts[1][-2000:]}')
    return subprocess.CompletedProcess(p.args, p.returncode, *texts)


def _imu_streams(bag: Path) -> dict:
    """{topic: (stamps relative to the first [ns], z acceleration)} of a recording's Imu
    topics, with the mcap package's reader and rclpy's deserializer."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    rows: dict = {}
    for f in bag.rglob('*.mcap'):
        with open(f, 'rb') as fh:
            for _, ch, m in make_reader(fh).iter_messages():
                if ch.topic.endswith('/imu'):
                    x = deserialize_message(m.data, Imu)
                    rows.setdefault(ch.topic, []).append(
                        (x.header.stamp.sec * 10**9 + x.header.stamp.nanosec,
                         x.linear_acceleration.z))
    out = {}
    for topic, r in rows.items():
        r.sort()
        t = np.array([s for s, _ in r], dtype=np.int64)
        out[topic] = (t - t[0], np.array([v for _, v in r]))
    return out
