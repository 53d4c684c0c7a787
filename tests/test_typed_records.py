"""Typed records (issue 20): what the view of a recording needs is written by the live run
as numbers at full precision (bridge/description, bridge/regime, monitoring/alarm,
monitoring/psd), and the view decodes them: it re-derives nothing and computes no physics.

No mocks: a real BridgeNode (rclpy, DDS, its own in-process recorder) with sensors; the
bag is read back independently with the mcap package's reader and rclpy's deserializer.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]


def _run(path: Path, until_s: float, **params):
    import rclpy
    from rclpy.context import Context

    from support.ros import bridge_node, next_domain_id, spin_until

    ctx = Context()
    rclpy.init(context=ctx, domain_id=next_domain_id())
    try:
        node, ex = bridge_node(ctx, record_path=str(path), **params)
        described = node.rt.params
        assert spin_until(ex, lambda: node.rt.sim_time_s > until_s, timeout=90)
        node.close()
    finally:
        rclpy.try_shutdown(context=ctx)
    return described


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """S1 from 0.2 m in still air, sensors at 25 Hz: the alarm goes ERROR -> WARN -> OK."""
    path = tmp_path_factory.mktemp('typed') / 'bag'
    # the alarm's window and hold of before issue 27 (5 s, 10 s): the default 300 s hold
    # would keep WARN past the end of the 400 s decay, and OK would never be recorded
    params = _run(path, 400.0, sensors=True, sensor_rate=25.0, initial_mode='symmetric 1',
                  initial_amplitude=0.2, real_time_factor=100.0, alarm_window=5.0,
                  alarm_hold=10.0)
    return path, params


def _independent(path: Path) -> dict:
    """{topic: [decoded message, ...]} with the mcap reader and rclpy's deserializer."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray, String, UInt8

    classes = {'/bridge/description': String, '/bridge/regime': UInt8,
               '/monitoring/alarm': Float64MultiArray, '/monitoring/psd': Float64MultiArray}
    out: dict = {t: [] for t in classes}
    out['/deck/points'] = []
    (f,) = path.glob('*.mcap')
    with open(f, 'rb') as fh:
        for _, ch, msg in make_reader(fh).iter_messages():
            if ch.topic in classes:
                out[ch.topic].append(deserialize_message(msg.data, classes[ch.topic]))
            elif ch.topic == '/deck/points':
                out['/deck/points'].append(msg.log_time)
    return out


def _frames(path: Path, params, drop_sensors=False, msm=None):
    from bridge_sim.sim.frame import Frame
    from msgs_adapter.mcap import read_messages
    from msgs_adapter.rerun import frames_from_messages

    msgs = (m for m in read_messages(path)
            if not (drop_sensors and m.topic.endswith('/imu')))
    items = list(frames_from_messages(msgs, params, msm=msm))
    return [f for f in items if isinstance(f, Frame)], [e for e in items if not isinstance(
        e, Frame)]


def test_the_run_writes_its_typed_records(run):
    from bridge_sim.sim.description import params_from_description

    path, params = run
    got = _independent(path)
    doc = json.loads(got['/bridge/description'][0].data)
    assert doc['schema'] == 'bridge-sim-description/1'
    assert params_from_description(doc) == params  # the bridge, exactly (repr floats)
    assert [s['name'] for s in doc['sensors']] == ['quarter', 'mid', 'three_quarter']
    assert doc['sensors'][1]['position_m'] == params.span / 2
    n = len(got['/deck/points'])
    assert n > 120 and len(got['/bridge/regime']) == n and len(got['/monitoring/alarm']) == n
    levels = {int(m.data[0]) for m in got['/monitoring/alarm']}
    assert levels == {0, 1, 2}  # ERROR -> WARN -> OK, each recorded as its code
    # PSD every PSD_EVERY-th frame once enough samples are kept, never more often
    assert 2 <= len(got['/monitoring/psd']) <= n // 50 + 1


def test_the_run_states_its_recording_format(run, capsys):
    """The node's recorder (the one the demo records with) states the format it writes,
    in the MCAP bridge_sim record (the mcap library's reader) and in metadata.yaml
    (PyYAML), and bridge-sim info shows it."""
    import yaml
    from mcap.reader import make_reader

    from bridge_sim.cli import main as cli
    from bridge_sim.sim.recording_format import RECORDING_FORMAT
    from msgs_adapter.mcap.metadata import FORMAT_KEY

    path, _ = run
    (f,) = path.glob('*.mcap')
    with open(f, 'rb') as fh:
        records = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert records['bridge_sim'][FORMAT_KEY] == str(RECORDING_FORMAT)
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data'][FORMAT_KEY] == \
        str(RECORDING_FORMAT)
    assert cli.main(['info', str(path)]) == 0
    assert f'Format:      {RECORDING_FORMAT} (stated in the bag)' in capsys.readouterr().out


def test_the_view_decodes_the_records_and_rebuilds_nothing(run):
    """With no MSM passed in and the accelerometer topics removed, the frames still carry
    the alarm, its thresholds, the PSD and the regime: they are the recorded values
    (float for float), not rebuilt from the sensors."""
    from bridge_sim.sim.description import ALARM_LEVELS, REGIMES

    path, params = run
    got = _independent(path)
    frames, events = _frames(path, params, drop_sensors=True)
    assert len(frames) == len(got['/deck/points'])
    assert [f.extra.alarm_level.label for f in frames] == [
        ALARM_LEVELS[int(m.data[0])] for m in got['/monitoring/alarm']]
    assert [f.extra.accel_error_mps2 for f in frames] == [
        float(m.data[2]) for m in got['/monitoring/alarm']]
    assert [f.regime for f in frames] == [REGIMES[m.data] for m in got['/bridge/regime']]
    psds = [f.extra.psd for f in frames if f.extra.psd is not None]
    assert len(psds) == len(got['/monitoring/psd'])
    for p, m in zip(psds, got['/monitoring/psd']):
        data = np.asarray(m.data)
        np.testing.assert_array_equal(np.concatenate([p.f_hz, p.psd]), data)
    assert not [e for e in events if 'rebuilt' in e.text]


def test_view_takes_the_bridge_from_the_recording(tmp_path):
    """A run of another bridge, viewed without --config: the view uses the recording's
    description (no 'another bridge' warning), and the .rrd passes rerun's verifier."""
    pytest.importorskip('rerun')
    from bridge_sim.cli import main as cli
    from support.rerun import verify

    path = tmp_path / 'stiff'
    _run(path, 60.0, config_file=str(REPO / 'bridge_sim/config/stiff_deck.yaml'),
         real_time_factor=100.0, initial_wind_speed=20.0)
    out = tmp_path / 'v.rrd'
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert cli.main(['view', str(path), '--save', str(out)]) == 0
    assert 'another bridge' not in err.getvalue(), err.getvalue()
    verify(out)
