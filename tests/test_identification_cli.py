"""'bridge-sim identify' on a CSV with a known truth and on a real MCAP bag of the
buffeted FD model's sensors."""
import json

import numpy as np
import pytest

from bridge_sim.cli.main import main as cli_main
from bridge_sim.identification.synthetic import beam_shapes, modal_record
from support.sensors import F_A1, F_S1
from support.sensors import buffeted_run as _buffeted_run
from support.sensors import write_sensor_bag as _write_bag

pytestmark = pytest.mark.slow

UC = 34.0
WINDS = (10.0, 17.0, 24.0, 28.9)  # up to 0.85 Uc


def _csv(path, fs=8.0, T=1800.0):
    """One window of T s per wind; mode 1 damping 1.5 % (1 - U/Uc), mode 2 fixed 1 %."""
    phi = beam_shapes([0.25, 0.45, 0.7], 2)
    lines = ['time_s,wind_m_per_s,a,b,c']
    t0 = 0.0
    for k, U in enumerate(WINDS):
        y = modal_record([0.35, 0.62], [0.015 * (1 - U / UC), 0.01], phi, fs, T, seed=k)
        y[:, 0] += 9.81  # gravity in one axis
        for i, row in enumerate(y):
            lines.append(f'{t0 + i / fs!r},{U!r},' + ','.join(repr(float(v)) for v in row))
        t0 += T
    path.write_text('\n'.join(lines) + '\n')


def test_identify_a_csv_forecasts_the_known_critical_wind(tmp_path, capsys):
    """Four 30-min windows at 10-28.9 m/s of a mode whose damping is 1.5 % (1 - U/34):
    the forecast within 10 % of 34 m/s (4 points of ~10-25 % damping scatter each; the
    issue's 5 % is for the benchmark's 1-hour windows) and its band holds 34; the JSON has
    the issue's keys; the PNG is written."""
    src = tmp_path / 'rec.csv'
    _csv(src)
    out, png = tmp_path / 'out.json', tmp_path / 'd.png'
    assert cli_main(['identify', str(src), '--window', '1800', '--json', str(out),
                     '--png', str(png), '--fmin', '0.2']) == 0
    doc = json.loads(out.read_text())
    np.testing.assert_allclose([w['wind_m_per_s'] for w in doc['windows']], WINDS, rtol=1e-12)
    for w in doc['windows']:
        assert set(w) >= {'start_s', 'end_s', 'wind_m_per_s', 'modes'}
        for m in w['modes']:
            assert set(m) >= {'frequency_hz', 'damping_ratio', 'damping_ratio_std',
                              'frequency_std_hz'}
    fc = doc['forecast']
    assert fc is not None, doc['forecast_reason']
    assert fc['mode_frequency_hz'] == pytest.approx(0.35, rel=0.01)
    assert fc['critical_wind_m_per_s'] == pytest.approx(UC, rel=0.10)
    assert fc['low_m_per_s'] < UC < fc['high_m_per_s']
    assert fc['windows_used'] == 4
    # the warning's governing track and every track (issue 27 item 2)
    g = doc['governing']
    assert g['mode_frequency_hz'] == pytest.approx(0.35, rel=0.01)
    assert g['earliest_m_per_s'] <= fc['low_m_per_s'] and g['why']
    crit = doc['tracks'][g['track']]
    assert crit['status'] == 'forecast' and crit['windows'] == 4
    # the track's warning end is the line's band end, or the U^2 law's when lower
    assert crit['low_m_per_s'] <= fc['low_m_per_s']
    assert (crit['low_m_per_s'] == fc['low_m_per_s']) == (crit['low_from'] == 'line')
    assert crit['mac_min'] is None or crit['mac_min'] >= 0.7
    assert png.stat().st_size > 10_000
    assert 'gallops first' in capsys.readouterr().out
    # outputs are not overwritten
    assert cli_main(['identify', str(src), '--json', str(out)]) == 2
    assert 'exists' in capsys.readouterr().err


def test_identify_without_window_splits_at_the_wind_steps_and_forecasts(tmp_path,
                                                                      capsys):
    """A newcomer's first run: no --window. The record steps through four winds of 30 min
    each: a window a step (the first 300 s after each step left out, a sixth of it),
    and a forecast whose band holds the truth; stderr says how the windows were made."""
    src = tmp_path / 'rec.csv'
    _csv(src)
    out = tmp_path / 'out.json'
    assert cli_main(['identify', str(src), '--json', str(out), '--fmin', '0.2']) == 0
    err = capsys.readouterr().err
    assert 'windows at the 3 change(s) of the mean wind' in err
    doc = json.loads(out.read_text())
    np.testing.assert_allclose([w['wind_m_per_s'] for w in doc['windows']], WINDS,
                               rtol=1e-12)
    np.testing.assert_allclose([w['end_s'] - w['start_s'] for w in doc['windows']],
                               [1800, 1500, 1500, 1500], atol=0.5)
    fc = doc['forecast']
    assert fc is not None, doc['forecast_reason']
    assert fc['low_m_per_s'] < UC < fc['high_m_per_s']
    assert doc['governing']['earliest_m_per_s'] <= UC


def test_identify_help_opens_with_a_first_command(capsys):
    with pytest.raises(SystemExit):
        cli_main(['identify', '--help'])
    text = capsys.readouterr().out
    body = text.split('\n\n', 1)[1].lstrip()  # after the usage lines
    assert body.startswith('first:') and 'bridge-sim identify' in body.splitlines()[1]


def test_identify_a_bridge_sim_bag_finds_a1_and_s1(tmp_path, capsys):
    """A real MCAP bag (BagWriter, read back by the mcap reader) of the buffeted FD model
    at U = 20 m/s, N = 32, 1200 s at 12.5 Hz, quarter and mid-span sensors: A1 and S1
    within 1 % (the issue's figure; the FD grid's own error at N = 32 is 0.24 % and
    0.5 %), one window with the recorded wind; no forecast from one wind, and it says so;
    a sensor channel of NaN is dropped with one line naming it."""
    _, batch = _buffeted_run(T=1200.0, seed=2, rate=12.5, stations=(195 / 4, 195 / 2))
    acc = np.column_stack([batch.accel, np.full(len(batch.times_s), np.nan)])
    from bridge_sim.sim.monitoring import SensorBatch

    batch = SensorBatch(batch.times_s, acc, batch.names + ('dead',), batch.variance)
    bag = tmp_path / 'mon'
    _write_bag(bag, batch, 20.0)
    out = tmp_path / 'o.json'
    assert cli_main(['identify', str(bag), '--json', str(out), '--fmax', '2']) == 0
    err = capsys.readouterr().err
    assert sum('channel dead' in line for line in err.splitlines()) == 1
    doc = json.loads(out.read_text())
    (w,) = doc['windows']
    assert w['wind_m_per_s'] == pytest.approx(20.0)
    freqs = [m['frequency_hz'] for m in w['modes']]
    for f0 in (F_A1, F_S1):
        assert min(abs(f / f0 - 1) for f in freqs) < 0.01, (f0, freqs)
    assert doc['forecast'] is None and '3 or more' in doc['forecast_reason']


def test_identify_bad_input_is_one_line(tmp_path, capsys):
    from msgs_adapter.mcap import BagWriter

    empty = tmp_path / 'nosensors'
    with BagWriter(empty):
        pass
    assert cli_main(['identify', str(empty)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no accelerometer' in err[0]
    assert cli_main(['identify', str(tmp_path / 'missing.csv')]) == 2
    bad = tmp_path / 'text.csv'
    bad.write_text('time_s,a\n0,x\n1,y\n')
    assert cli_main(['identify', str(bad)]) == 2
    assert 'no acceleration column' in capsys.readouterr().err


def test_identify_takes_the_bridge_from_the_recording(tmp_path, capsys):
    """Item 21.E: the model (JSON 'model', the PNG's model lines) is the recording's own
    bridge/description (here the stiff deck's, though the samples are the case study's:
    the model is what the recording says it is); a bag of the first kind, with custom_data
    'bridge_sim.bridge', still works; a bag with neither has no model; --config wins."""
    from bridge_sim.cli.identify import _model_lines
    from bridge_sim.cli.identify_input import BRIDGE_KEY, bridge_description
    from bridge_sim.io.bridge import load_params
    from support.sensors import P, description_text

    stiff = load_params('bridge_sim/config/stiff_deck.yaml')
    _, batch = _buffeted_run(T=600.0, seed=4, rate=5.0, stations=(195 / 4, 195 / 2))

    def model_of(bag, *extra):
        out = tmp_path / f'{bag.name}.json'
        assert cli_main(['identify', str(bag), '--json', str(out), '--fmin', '0.2',
                         *extra]) == 0
        return json.loads(out.read_text())['model']

    def expect(params):
        return [{'mode': lab, 'frequency_hz': f, 'damping_ratio_calm': z,
                 'critical_wind_m_per_s': uc} for lab, f, z, uc in _model_lines(params)]

    described = tmp_path / 'described'
    _write_bag(described, batch, 20.0, description=description_text(stiff))
    assert model_of(described) == expect(stiff)
    legacy = tmp_path / 'legacy'
    _write_bag(legacy, batch, 20.0, custom_data={BRIDGE_KEY: bridge_description(P)})
    assert model_of(legacy) == expect(P)
    bare = tmp_path / 'bare'
    _write_bag(bare, batch, 20.0)
    assert model_of(bare) is None
    assert model_of(described, '--config', 'bridge_sim/config/case_study.yaml',
                    '--force') == expect(P)
    broken = tmp_path / 'broken'
    _write_bag(broken, batch, 20.0, description='{"schema": "other/9"}')
    capsys.readouterr()
    assert model_of(broken) is None
    err = capsys.readouterr().err
    assert sum('bridge/description' in line and 'warning' in line
               for line in err.splitlines()) == 1


def test_identify_outputs_go_through_bridge_sim_io(tmp_path, capsys):
    """Every output is checked before the work (a PNG must be named .png, a link is
    refused) and written atomically; an existing one only with --force."""
    src = tmp_path / 'in.csv'
    _csv(src, T=900.0)
    assert cli_main(['identify', str(src), '--png', str(tmp_path / 'd.jpg')]) == 2
    assert '.png' in capsys.readouterr().err
    target = tmp_path / 'real.json'
    link = tmp_path / 'link.json'
    link.symlink_to(target)
    assert cli_main(['identify', str(src), '--json', str(link)]) == 2
    assert 'link' in capsys.readouterr().err and not target.exists()
    out = tmp_path / 'o.csv'
    assert cli_main(['identify', str(src), '--csv', str(out), '--fmin', '0.2']) == 0
    assert out.read_text().startswith('start_s,end_s,wind_m_per_s,frequency_hz')
    assert not [p for p in tmp_path.iterdir() if '.part' in p.name]  # no temporary left


def test_identify_reads_a_loggers_file_by_its_column_names(tmp_path, capsys):
    """A ';' export named .txt, the time as 'Timestamp' (ISO) and the wind as 'U10':
    --time-column / --wind-column read it, the forecast is the same as from the
    documented CSV (the same numbers: to 1e-9 relative), and without the options the one
    error line says which option names the time column."""
    import datetime as dt

    src = tmp_path / 'rec.csv'
    _csv(src)
    rows = [r.split(',') for r in src.read_text().splitlines()]
    t0 = dt.datetime(2025, 1, 1)
    lines = ['# exported by a logger', 'Timestamp;U10;a;b;c']
    for r in rows[1:]:
        stamp = (t0 + dt.timedelta(seconds=float(r[0]))).isoformat(sep=' ')
        lines.append(';'.join([stamp] + r[1:]))
    txt = tmp_path / 'logger.txt'
    txt.write_text('\n'.join(lines) + '\n')
    a, b = tmp_path / 'a.json', tmp_path / 'b.json'
    assert cli_main(['identify', str(src), '--window', '1800', '--fmin', '0.2',
                     '--json', str(a)]) == 0
    assert cli_main(['identify', str(txt), '--window', '1800', '--fmin', '0.2',
                     '--time-column', 'Timestamp', '--wind-column', 'U10',
                     '--json', str(b)]) == 0
    fa, fb = (json.loads(p.read_text())['forecast'] for p in (a, b))
    assert fa is not None and fb is not None
    assert fb['critical_wind_m_per_s'] == pytest.approx(fa['critical_wind_m_per_s'],
                                                        rel=1e-9)
    capsys.readouterr()
    assert cli_main(['identify', str(txt)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--time-column NAME' in err[0]
