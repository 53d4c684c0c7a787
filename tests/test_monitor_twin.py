"""The calibrated twin live (issue 32.4): the monitor with a design file recalibrates
after each identified window in its worker and publishes monitor/twin and the twin's
/diagnostics keys (real rclpy, DDS, a real bridge node publishing bridge/description);
the twin never makes WARN later than the data-only rule; a bad --config is one line
before any work; the Rerun view draws the predicted a(U) into a real .rrd that rerun's
verifier accepts."""
from __future__ import annotations

import json
import threading

import pytest

from bridge_sim.io.bridge import bridge_text
from bridge_sim.physics.model.params import BridgeParams
from support.ros import bridge_node, spin_until
from support.twin_windows import model_windows

DESIGN = BridgeParams.case_study()
#: the bridge the windows come from: its design file is off by these factors
TRUTH = DESIGN.replace(eta_b=DESIGN.eta_b * 1.3, ce_b=DESIGN.ce_b * 0.8,
                       A1=DESIGN.A1 * 1.1, EbIb=DESIGN.EbIb * 1.04)
FRACTIONS = (0.45, 0.6, 0.72, 0.85)
#: [s] deadlines against a hang, not measurements; each wait returns as soon as it holds.
#: A recalibration is CPU work in the monitor's worker (a few seconds idle): with 8 CPU
#: burners one took more than the 60 s and 90 s these waits had
HANG_S = 120  # DDS matching, a latched message, a /diagnostics publication
CALIBRATION_HANG_S = 900  # one recalibration
#: the end-to-end run: 600 bridge seconds at 50x real time, two recalibrations
RUN_HANG_S = 1800
KEYS = ('twin_critical_wind_m_per_s', 'twin_band_low_m_per_s', 'twin_band_high_m_per_s',
        'twin_fold_wind_m_per_s', 'twin_mode', 'twin_bifurcation')


class _Listener:
    """The monitor spun on its own executor in a thread, with a listener node beside it
    that keeps monitor/twin (latched) and /diagnostics: ``twins`` (JSON text), ``diags``."""

    def __init__(self, ctx, mon, name: str):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import String

        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(mon)
        self.node = Node(name, context=ctx)
        self.ex.add_node(self.node)
        self.twins: list = []
        self.diags: list = []
        self.node.create_subscription(
            String, 'monitor/twin', lambda m: self.twins.append(m.data),
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 50)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: [
            self.ex.spin_once(timeout_sec=0.01) for _ in iter(self._stop.is_set, True)])
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


@pytest.fixture
def design_file(tmp_path):
    p = tmp_path / 'design.yaml'
    p.write_text(bridge_text(DESIGN, ['the case study: the monitor twin test design']))
    return p


@pytest.mark.ros
def test_monitor_publishes_the_twin_beside_the_data_and_warns_on_the_earlier(
        ros_context, design_file):
    from rclpy.parameter import Parameter

    from bridge_sim.ros.monitor import MonitorNode
    from msgs_adapter.ros_msgs import diagnostics_values

    # a real bridge node with sensors: its bridge/description names their positions
    node, ex = bridge_node(ros_context, sensors=True, sensor_rate=5.0, n_intervals=32,
                           initial_amplitude=0.0, initial_wind_speed=0.0)
    docs = []
    mon = MonitorNode(context=ros_context, on_twin=docs.append, parameter_overrides=[
        Parameter('config_file', value=str(design_file))])
    lis = _Listener(ros_context, mon, 'twin_listener')
    twins, diags = lis.twins, lis.diags
    try:
        assert spin_until(ex, lambda: mon.twin.stations is not None and len(twins) >= 1,
                          timeout=HANG_S), (mon.twin.stations_why, twins)
        first = json.loads(twins[-1])  # latched before any window: why there is none
        assert first['schema'] == 'bridge-sim-twin/1' and first['forecast'] is None
        assert 'no window' in first['reason']
        stations = dict(mon.twin.stations)
        assert sorted(stations) == ['mid', 'quarter', 'three_quarter']
        windows, uc = model_windows(TRUTH, stations, FRACTIONS, seed=3)
        for k, w in enumerate(windows):  # as _poll hands each identified window on
            mon.outlook = mon.live.accept(w)
            mon.twin.window_done(None, w, mon.live.windows, w.wind_m_per_s)
            assert spin_until(ex, lambda n=k + 1: len(docs) == n,
                              timeout=CALIBRATION_HANG_S), mon.twin.doc
        assert spin_until(ex, lambda: len(twins) >= 5 and any(
            'twin_critical_wind_m_per_s' in v for d in diags
            for v in diagnostics_values(d).values()), timeout=HANG_S)
    finally:
        lis.stop()
        mon.close()
        node.close()
    # one window: one wind, refused with the reason; then calibrated from all so far
    assert docs[0]['forecast'] is None and 'too few winds' in docs[0]['reason']
    doc = json.loads(twins[-1])
    assert doc == docs[-1] and doc['calibrated_windows'] == 4 and doc['reason'] is None
    assert doc['stations'] == stations and doc['stations_why'] is None
    fc = doc['forecast']
    for key in ('parameters', 'critical_wind_m_per_s', 'fold_wind_m_per_s', 'amplitude_m',
                'mode', 'bifurcation', 'jump_m'):
        assert key in fc, key
    assert set(doc['calibration']['parameters']) == set(fc['parameters'])
    assert doc['calibration']['misfits'] == []  # the model's own modes: nothing unfitted
    c = fc['critical_wind_m_per_s']
    # the truth's Uc inside the 90 % band (model-generated windows at the stated stds:
    # the bands hold the truth at their nominal rate, test_calibrated_twin; seed fixed)
    assert c['low'] < uc < c['high'], (c, uc)
    assert fc['mode'] == 'antisymmetric 1' and fc['bifurcation'] == 'subcritical'
    assert len(fc['amplitude_m']) >= 20  # the diagram's winds
    assert doc['operating_point']['wind_m_per_s'] == windows[-1].wind_m_per_s
    mine = [v for d in diags for k, v in diagnostics_values(d).items()
            if k.startswith('bridge_sim_monitor') and 'twin_mode' in v]
    assert all(k in mine[-1] for k in KEYS), mine[-1]
    assert float(mine[-1]['twin_critical_wind_m_per_s']) == pytest.approx(c['value'])
    assert mine[-1]['twin_bifurcation'] == 'subcritical'

    # the WARN rule: the earlier of the data's and the twin's warning winds governs, so
    # at every margin the twin WARNs at least whenever the data alone does
    level, _, vals = mon.status()
    g_data = vals.get('earliest_margin_m_per_s', vals.get('band_margin_m_per_s'))
    g_twin = vals['twin_band_margin_m_per_s']
    assert g_data is not None and g_twin == pytest.approx(c['low'] - windows[-1].wind_m_per_s)
    for margin in sorted({0.0, g_data, g_twin, 0.5 * (g_data + g_twin),
                          max(g_data, g_twin) + 1.0}):
        mon.p['margin_warn_m_per_s'] = margin
        level, message, vals = mon.status()
        assert level == ('warn' if min(g_data, g_twin) < margin else 'ok'), (margin, message)
        if g_data < margin:
            assert level == 'warn'
        if level == 'warn':
            assert vals['warning_from'] == ('twin' if g_twin < g_data else 'data')
    # without the twin's forecast (a calibration never made) the data-only rule is as it was
    saved = mon.twin.doc
    mon.twin.doc = dict(saved, forecast=None, reason='calibration failed (test)')
    mon.p['margin_warn_m_per_s'] = 0.5 * (g_data + g_twin)
    level, message, vals = mon.status()
    assert level == ('warn' if g_data < 0.5 * (g_data + g_twin) else 'ok'), message
    assert vals['twin_reason'] == 'calibration failed (test)' and 'twin: none' in message
    mon.destroy_node()


@pytest.mark.ros
def test_without_station_positions_the_twin_goes_on_and_says_so(ros_context, design_file):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from bridge_sim.ros.monitor import MonitorNode

    docs = []
    mon = MonitorNode(context=ros_context, on_twin=docs.append, parameter_overrides=[
        Parameter('config_file', value=str(design_file))])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(mon)
    try:
        stations = {f's{j}': f * DESIGN.span for j, f in enumerate((0.2, 0.35, 0.5, 0.7))}
        windows, uc = model_windows(TRUTH, stations, FRACTIONS[:3], seed=5)
        for w in windows:
            mon.outlook = mon.live.accept(w)
            mon.twin.window_done(None, w, mon.live.windows, w.wind_m_per_s)
        # three windows: three recalibrations in turn
        assert spin_until(ex, lambda: docs and docs[-1]['calibrated_windows'] == 3,
                          timeout=3 * CALIBRATION_HANG_S), docs[-1:] or mon.twin.doc
    finally:
        mon.close()
        mon.destroy_node()
    doc = docs[-1]
    assert doc['stations'] is None and 'frequency alone' in doc['stations_why']
    assert doc['forecast'] is not None
    assert any('frequency alone' in n for n in doc['calibration']['notes'])


@pytest.mark.parametrize('content, want', [
    (None, 'does not exist'),
    ('bridge:\n  span: [1\n', 'not valid YAML'),
    ('paper', 'dimensionless'),
])
def test_a_bad_config_is_one_line_before_any_work(domain_id, tmp_path, monkeypatch, content,
                                                  want):
    from bridge_sim.io.work import CHECK_ONLY_ENV
    from support.cli import run_cli

    p = tmp_path / 'design.yaml'
    if content == 'paper':
        from importlib import resources

        p.write_text((resources.files('bridge_sim') / 'config' /
                      'paper_dimensionless.yaml').read_text())
    elif content is not None:
        p.write_text(content)
    out = tmp_path / 'f.json'
    # the option, and the node's parameter (`ros2 run bridge_sim monitor --ros-args`)
    for flag, given in (('--config', ['--config', str(p)]),
                        ('config_file', ['--ros-args', '-p', f'config_file:={p}'])):
        lines = []
        for dry in ('1', ''):  # BRIDGE_SIM_CHECK_ONLY parity: the same line, dry and real
            monkeypatch.setenv(CHECK_ONLY_ENV, dry)
            res = run_cli('monitor', '--json', str(out), '--duration', '30', *given,
                          timeout=HANG_S)
            err = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
            assert res.returncode == 2 and len(err) == 1, res.stderr[-2000:]
            assert f'{flag}: ' in err[0] and want in err[0], err
            assert 'Traceback' not in res.stderr
            lines.append(err[0])
        assert lines[0] == lines[1] and not out.exists()


def test_the_view_draws_the_predicted_diagram_into_a_verified_rrd(tmp_path):
    import rerun as rr

    from bridge_sim.calibration.live import LiveTwin
    from msgs_adapter.rerun.early_warning import ROOT, EarlyWarningView, blueprint
    from support.rerun import read_rrd, verify

    stations = {f's{j}': f * DESIGN.span for j, f in enumerate((0.2, 0.35, 0.5, 0.7))}
    windows, uc = model_windows(TRUTH, stations, FRACTIONS, seed=3)
    twin = LiveTwin(DESIGN, samples=100)
    rec = rr.RecordingStream('bridge_sim_twin_test')
    path = tmp_path / 'twin.rrd'
    rec.save(path, default_blueprint=blueprint(twin=True))
    view = EarlyWarningView(rec, 5.0)
    docs = []
    for k in range(1, len(windows) + 1):  # each recalibration redraws
        docs.append(twin.update(windows[:k], stations, rms_mps2={'s2': 0.02},
                                wind_m_per_s=windows[k - 1].wind_m_per_s))
        view.update_twin(docs[-1])
    rec.flush()
    rec.disconnect()
    verify(path)
    got = read_rrd(path)
    for part in ('rest', 'a_plus', 'a_minus', 'band', 'bands', 'markers', 'now'):
        assert f'/{ROOT}/twin/{part}' in got, sorted(got)
    fc = docs[-1]['forecast']
    assert fc['bifurcation'] == 'subcritical'  # so a- exists: the unstable branch drawn
    assert docs[0]['forecast'] is None  # one wind: logged as why, nothing drawn for it
    # the operating point from the sensors: sqrt(2) rms / (2 pi f)^2 of the critical mode
    op = docs[-1]['operating_point']
    f = docs[-1]['critical_mode_frequency_hz']
    assert op['source'] == 'sensors'
    assert op['amplitude_m'] == pytest.approx(2 ** 0.5 * 0.02 / (2 * 3.141592653589793 * f)
                                              ** 2, rel=1e-12)


@pytest.mark.slow
@pytest.mark.ros
def test_monitor_with_config_beside_a_simulated_bridge_publishes_its_twin(ros_context,
                                                                          design_file):
    """End to end: a buffeted FD bridge (N = 32, sensors at 5 Hz) at two winds, the
    monitor identifying its 300 s windows from the Imu topics and recalibrating the
    design after each: monitor/twin carries a forecast from both winds, the stations
    from bridge/description, and /diagnostics the twin keys."""
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    from bridge_sim.ros.monitor import MonitorNode
    from msgs_adapter.ros_msgs import diagnostics_values

    winds = (16.0, 24.0)
    node, ex = bridge_node(ros_context, sensors=True, sensor_rate=5.0, n_intervals=32,
                           time_step=0.04, turbulence_intensity=0.1, initial_amplitude=0.0,
                           initial_wind_speed=winds[0], real_time_factor=50.0)
    mon = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter('window_s', value=300.0), Parameter('hop_s', value=300.0),
        Parameter('fmin_hz', value=0.2), Parameter('fmax_hz', value=2.0),
        Parameter('config_file', value=str(design_file))])
    lis = _Listener(ros_context, mon, 'twin_e2e_listener')
    twins, diags = lis.twins, lis.diags
    wind = lis.node.create_publisher(Float64, 'wind/speed', 10)
    try:
        def tick():  # the second wind once a window is identified at the first
            wind.publish(Float64(data=winds[min(len(mon.live.windows), 1)]))
            return mon.twin.recalibrations >= 2 and json.loads(twins[-1])['windows'] >= 2
        assert spin_until(ex, tick, timeout=RUN_HANG_S), (mon.live.notes, mon.twin.doc)
        assert spin_until(ex, lambda: any('twin_windows' in v for d in diags[-3:]
                                          for v in diagnostics_values(d).values()),
                          timeout=HANG_S)
    finally:
        lis.stop()
        mon.close()
        node.close()
    doc = json.loads(twins[-1])
    assert doc['schema'] == 'bridge-sim-twin/1'
    assert sorted(doc['stations']) == ['mid', 'quarter', 'three_quarter']
    got = [w.wind_m_per_s for w in mon.live.windows]
    assert any(abs(u - winds[1]) < 0.5 for u in got), got
    # two winds spread by a third, A1 and S1 matched at MAC >= 0.6: a forecast (seen:
    # 40.6 [30.3, 58.5] m/s from two 300 s windows; the FD bridge's Uc is 34.2)
    assert doc['reason'] is None and doc['calibrated_windows'] >= 2, doc['reason']
    c = doc['forecast']['critical_wind_m_per_s']
    assert c['low'] < c['value'] < c['high'] and c['value'] > max(got), c
    last = [v for d in diags for k, v in diagnostics_values(d).items()
            if k.startswith('bridge_sim_monitor') and 'twin_windows' in v][-1]
    assert all(k in last for k in KEYS) and 'twin_reason' not in last, last
