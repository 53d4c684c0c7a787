"""spectrum and identify on foreign data (issue 27.10): the default band follows the
sampling rate, every peak gets its half-power damping, a narrow band keeps the modes in
it on one channel, and columns whose names carry other quantities' units are left out
by name."""
from __future__ import annotations

import numpy as np
import pytest

from bridge_sim.cli.main import main as cli_main
from bridge_sim.identification import IdentificationError, identify_window, read_csv
from bridge_sim.identification.synthetic import modal_record
from bridge_sim.identification.units import kind_of


def _write(path, fs, y, names, extra=None):
    """A CSV of y (n, k) named ``names``; ``extra``: {name: values} appended."""
    extra = extra or {}
    header = ['time_s', *names, *extra]
    rows = [','.join([repr(i / fs)] + [repr(float(v)) for v in y[i]]
                     + [repr(float(c[i])) for c in extra.values()]) for i in range(len(y))]
    path.write_text(','.join(header) + '\n' + '\n'.join(rows) + '\n')
    return path


def _peak_rows(out):
    return [ln.split() for ln in out.splitlines() if ln.startswith('  ?')]


def test_spectrum_band_follows_the_rate_and_every_peak_has_its_damping(tmp_path, capsys):
    """A 2 Hz record is read (it was refused: the fixed --fmax 2 was at its Nyquist), up
    to 0.4 x 2 = 0.8 Hz; a 100 Hz one shows its modes at 6 and 14 Hz (before: only
    noise below 2 Hz); every peak prints a half-power damping (no model here)."""
    slow = modal_record([0.31, 0.62], [0.01, 0.01], np.ones((1, 2)), 2.0, 3000, seed=1)
    p = _write(tmp_path / 'slow.csv', 2.0, slow, ['a'])
    assert cli_main(['spectrum', str(p), '--segment', '500', '--peaks', '2']) == 0
    rows = _peak_rows(capsys.readouterr().out)
    got = sorted(float(r[1]) for r in rows)
    # within the Welch resolution 1/segment (the spectrum's own accuracy)
    assert len(got) == 2 and all(abs(g - f) <= 1 / 500 for g, f in zip(got, (0.31, 0.62)))
    fast = modal_record([6.0, 14.0], [0.01, 0.01], np.ones((1, 2)), 100.0, 300, seed=2)
    p = _write(tmp_path / 'fast.csv', 100.0, fast, ['a'])
    assert cli_main(['spectrum', str(p), '--segment', '30', '--peaks', '2']) == 0
    out = capsys.readouterr().out
    rows = _peak_rows(out)
    got = sorted(float(r[1]) for r in rows)
    assert len(got) == 2 and all(abs(g - f) <= 1 / 30 for g, f in zip(got, (6.0, 14.0)))
    for r in rows:  # the half-power damping of each: 1 % within a factor 2 (30 s
        # segments resolve 2 zeta f = 0.12 Hz in 3.6 bins at 6 Hz: coarse, but there)
        zeta = float(r[2].rstrip('%')) / 100
        assert 0.005 < zeta < 0.02, out
    # an explicit --fmax above Nyquist is still refused, by name
    assert cli_main(['spectrum', str(tmp_path / 'slow.csv'), '--fmax', '2']) == 2
    assert 'Nyquist' in capsys.readouterr().err


def test_a_narrow_band_keeps_the_modes_inside_it_on_one_channel():
    """identify --fmin 4 --fmax 45 on one 100 Hz channel found nothing (13 block rows:
    orders up to 12 only) where the default band found them; now the modes inside the
    band are found in it (1 % in 600 s: the scatter is zeta f / sqrt(zeta omega T) ~
    0.1-0.2 %)."""
    f = [2.1, 6.3, 11.7, 19.4, 31.0]
    y = modal_record(f, [0.01] * 5, np.ones((1, 5)), 100.0, 600, seed=3)
    narrow = identify_window(y, 100.0, fmin_hz=4.0, fmax_hz=45.0)
    got = [m.frequency_hz for m in narrow.modes]
    assert all(4.0 <= g <= 45.0 for g in got)
    for fi in f[1:]:
        assert min(abs(g / fi - 1) for g in got) < 0.01, (fi, got)


@pytest.mark.parametrize('name, kind', [
    ('SG1 [ue]', 'strain'), ('SG1 [µε]', 'strain'), ('strain_ue', 'strain'),
    ('G2 (microstrain)', 'strain'), ('Strain1', 'strain'), ('F_kN', 'force'),
    ('cable_force_N', 'force'), ('Force (kN)', 'force'), ('hanger {N}', 'force'),
    ('Incl_X [deg]', 'angle'), ('tilt_rad', 'angle'), ('pier.mrad', 'angle'),
    ('disp_mm', 'displacement'), ('x in mm', 'displacement'), ('LVDT3', 'displacement'),
    ('T1 [°C]', 'temperature'), ('T_deck_degC', 'temperature'),
    ('W1 speed [m/s]', 'velocity'), ('Pressure_kPa', 'stress or pressure'),
    ('acc_mid [m/s^2]', None), ('acc_mid_m_per_s2', None), ('acc_g', None),
    ('mid', None), ('quarter', None), ('acc_N', None), ('deck_m', None),
    ('sensor 3 (mg)', None), ('ch1 [m/s²]', None), ('A1 [g]', None), ('mid_ms2', None),
    ('three_quarter', None), ('Acc. Z (m/s2)', None)])
def test_names_that_carry_other_units_are_known_by_their_convention(name, kind):
    got = kind_of(name)
    assert (got[0] if got else None) == kind, (name, got)


@pytest.mark.parametrize('engine', ['pyarrow', 'python'])
def test_csv_columns_of_other_quantities_are_left_out_by_name(tmp_path, engine):
    y = modal_record([0.4], [0.01], np.ones((2, 1)), 10.0, 300, seed=4)
    other = {'SG1 [ue]': 100 + y[:, 0], 'cable_force_kN': 3 + y[:, 1],
             'Tilt (deg)': y[:, 0], 'wind_m_per_s': np.full(len(y), 12.0)}
    p = _write(tmp_path / 'mixed.csv', 10.0, y, ['acc_a [m/s^2]', 'b'], other)
    r = read_csv(p, engine=engine)
    assert r.channels == ('acc_a [m/s^2]', 'b') and r.wind_m_per_s is not None
    note = [n for n in r.notes if 'left out' in n]
    assert len(note) == 1 and all(c in note[0] for c in ('SG1 [ue]', 'cable_force_kN',
                                                         'Tilt (deg)', 'strain', 'force'))
    only = _write(tmp_path / 'only.csv', 10.0, y[:, :1], ['SG1 [ue]'])
    with pytest.raises(IdentificationError, match=r'no acceleration column.*SG1 \[ue\]'):
        read_csv(only, engine=engine)


@pytest.mark.ros
def test_a_bags_sensor_named_with_another_unit_is_left_out(tmp_path, capsys):
    """The bag readers (spectrum's and identify's) apply the same rule to the sensor
    names of the Imu topics: 'strain_ue' is left out with a note, 'mid' is read."""
    from bridge_sim.cli.identify_input import read_bag
    from bridge_sim.sim.monitoring import SensorBatch
    from support.sensors import write_sensor_bag

    fs = 5.0
    y = modal_record([0.4], [0.01], np.ones((2, 1)), fs, 600, seed=5)
    t = np.arange(1, len(y) + 1) / fs
    bag = tmp_path / 'mixed'
    write_sensor_bag(bag, SensorBatch(t, y, ('mid', 'strain_ue'), 0.0), 20.0)
    rec = read_bag(bag)[0]
    assert rec.channels == ('mid',)
    assert any("'strain_ue': strain" in n for n in rec.notes), rec.notes
    assert cli_main(['spectrum', str(bag), '--segment', '100', '--peaks', '1']) == 0
    out, err = capsys.readouterr()
    assert 'strain_ue' in err and 'strain' in err
    assert 'sensor mid' in out and 'sensor strain_ue' not in out
