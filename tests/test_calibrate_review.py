"""The calibrated twin on cases its author did not calibrate it on (issue 32, the
independent check; docs/calibration.md 'Checked on unseen cases'): a poor fit widens
its bands and warns, a prior-data conflict is named, a far extrapolation and windows
past Uc are said, a band no free parameter moves is said, and a logger that mixes
acceleration units still matches the model's shapes."""
from __future__ import annotations

import numpy as np
import pytest

from bridge_sim.calibration import Observation, calibrate, observations_from_windows
from bridge_sim.calibration.observations import unit_scales
from bridge_sim.identification.units import acceleration_scale
from bridge_sim.physics.model.msm import critical_mode
from support.twin import DESIGN, STATIONS, TRUTH, synthetic, write_csv


def test_a_poor_fit_widens_the_bands_and_warns():
    """Only A3 freed against a truth whose damping and A1 differ from the design: nothing
    free can fit the dampings. The covariance is widened by chi2 / (2n) (> 1), the
    forecast warns that the fit is poor and that no free parameter moves Uc (its band has
    no width), instead of printing a zero-width Uc as if it were sure."""
    obs = synthetic(noise=1.0, seed=2)
    cal = calibrate(DESIGN, obs, free=('A3',))
    assert cal.inflation > 1 and cal.misfits
    assert any('does not fit the records' in w for w in cal.warnings)
    fc = cal.forecast(samples=40)
    notes = ' '.join(fc.notes)
    assert 'does not fit the records' in notes and 'no free parameter (A3) moves Uc' in notes
    assert fc.to_dict()['notes'] == list(fc.notes)
    assert 'warning: ' in fc.describe()


def test_a_good_fit_is_not_widened():
    """The same records with the default --free: chi2 within its tail, no inflation, no
    warning (so the scored battery's bands are not touched by the rule)."""
    cal = calibrate(DESIGN, synthetic(noise=1.0, seed=2))
    assert cal.inflation == 1.0 and cal.warnings == ()
    assert cal.forecast(samples=40).notes == ()


def test_a_prior_data_conflict_is_named():
    """A1 of the truth 35 % below the design's and only air_density free with its prior
    of 5 %: the records pull air_density about 6 prior stds (the A1 change is rho A1 /
    m to the model), beyond PRIOR_CONFLICT = 3, and the warning names it."""
    truth = DESIGN.replace(A1=DESIGN.A1 * 0.65)
    cal = calibrate(DESIGN, synthetic(truth, noise=1e-3, seed=0), free=('air_density',))
    conflict = [w for w in cal.warnings if 'prior stds away' in w]
    assert conflict and 'air_density' in conflict[0]


def test_records_far_below_uc_say_the_forecast_extrapolates():
    """Winds at 0.3-0.5 of the truth's Uc: the bands hold the truth (its posterior is
    wide) and a note says the forecast extrapolates past the records."""
    truth = DESIGN.replace(A1=DESIGN.A1 * 1.1, eta_b=DESIGN.eta_b * 1.3)
    cal = calibrate(DESIGN, synthetic(truth, seed=4, fractions=(0.3, 0.4, 0.5)))
    fc = cal.forecast(samples=100)
    assert any('extrapolates' in n for n in fc.notes)
    want = critical_mode(truth, 2).Uc
    assert fc.critical_wind.low <= want <= fc.critical_wind.high


def test_a_window_past_uc_is_left_out_not_fitted():
    """A record whose last window is past the truth's Uc (1.3 Uc), its critical mode
    identified as a sustained cycle (damping 0.01 %, not the linear law's negative
    value). Fitted, it put the Uc band's low end 13 % past the truth (late). Now the
    window is left out (it is past the low end of the calibrated band), said, and the
    forecast is the one of the windows below, to round-off (the same observations)."""
    obs = synthetic(noise=1.0, seed=0)
    uc = critical_mode(TRUTH, 2).Uc
    last = [o for o in obs if o.start_s == obs[-1].start_s]
    past = [Observation(1.3 * uc, o.frequency_hz, o.frequency_std_hz,
                        1e-4 if k == 0 else o.damping_ratio, o.damping_ratio_std, o.shape,
                        o.channels, o.stations_m, o.duration_s,
                        start_s=o.start_s + o.duration_s) for k, o in enumerate(last)]
    fc = calibrate(DESIGN, obs + past).forecast(samples=40)
    clean = calibrate(DESIGN, obs).forecast(samples=40)
    assert any('left out of the fit' in n and f'{1.3 * uc:.1f}' in n for n in fc.notes)
    assert fc.critical_wind.low <= uc <= fc.critical_wind.high
    assert fc.critical_wind.value == pytest.approx(clean.critical_wind.value, rel=1e-9)


def test_a_window_past_uc_that_cannot_be_left_out_is_named():
    """Two winds, the higher past the calibrated Uc: leaving it out would leave one wind,
    so it stays, and the forecast's notes name it."""
    obs = [o for o in synthetic(noise=0.0, seed=0) if o.start_s < 2 * 3600.0]
    uc = critical_mode(TRUTH, 2).Uc
    first = [o for o in obs if o.start_s == 0.0]
    past = [Observation(1.3 * uc, o.frequency_hz, o.frequency_std_hz, 1e-4,
                        o.damping_ratio_std, o.shape, o.channels, o.stations_m,
                        o.duration_s, start_s=9 * 3600.0) for o in first]
    fc = calibrate(DESIGN, first + past).forecast(samples=40)
    assert any('at or past the forecast Uc' in n for n in fc.notes)


@pytest.mark.parametrize('name, scale', [('s0_mg', 9.80665e-3), ('mid [mg]', 9.80665e-3),
                                         ('acc_g', 9.80665), ('deck in gal', 1e-2),
                                         ('deck_mm_s2', 1e-3), ('s1', 1.0),
                                         ('mid [m/s^2]', 1.0)])
def test_acceleration_units_in_a_name_give_their_scale(name, scale):
    assert acceleration_scale(name) == pytest.approx(scale, rel=1e-12)


def test_a_logger_mixing_mg_and_m_per_s2_matches_the_model_shapes():
    """One channel in mg beside three in m/s^2 (a real logger export): before, its shape
    was 100x too large at that sensor, the MAC fell below 0.6 and every mode but one was
    called a mode the model lacks. The identification's shapes are scaled by the unit
    in each name, so all four modes match again (MAC >= 0.99: the exact shapes)."""
    from bridge_sim.calibration.model import model_modes
    from bridge_sim.identification.ssi import Mode
    from bridge_sim.identification.window import WindowResult

    truth = DESIGN
    chans = ('s0_mg', 's1', 's2', 's3')
    windows = []
    uc = critical_mode(truth, 2).Uc
    for k, frac in enumerate((0.45, 0.6, 0.72, 0.85)):
        modes = []
        for m in model_modes(truth, 2).values():
            shape = np.asarray(m.shape_at(STATIONS, truth.span), float)
            shape[0] /= 9.80665e-3  # the logger's mg column
            shape /= np.abs(shape).max()
            z = float(m.damping_ratio(frac * uc))
            modes.append(Mode(m.frequency_hz, z, 1e-4, 1e-4, tuple(shape), chans, 20, 10))
        windows.append(WindowResult(k * 3600.0, (k + 1) * 3600.0, frac * uc, tuple(modes)))
    assert unit_scales(chans) == {'s0_mg': pytest.approx(9.80665e-3)}
    obs = observations_from_windows(windows, dict(zip(chans, STATIONS)))
    cal = calibrate(DESIGN, obs)
    assert not cal.misfits and len(cal.matches) == 16
    assert min(m.mac for m in cal.matches) >= 0.99


def test_a_window_too_short_for_fmin_is_refused_before_any_work(tmp_path):
    """--window 0.5 s used to cut a 4 h record into 28800 windows, each skipped with its
    own note, before failing: now one line before the recording is read."""
    from support.cli import run_cli

    junk = tmp_path / 'never_read.csv'
    junk.write_text('time_s,wind_m_per_s,a\n')
    r = run_cli('calibrate', junk, '--config', 'bridge_sim/config/case_study.yaml',
                '--window', '0.5')
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if 'error' in ln]
    assert len(lines) == 1 and '--window 0.5 s holds 0.05 periods' in lines[0], r.stderr
    assert 'give --window 100 s at least' in lines[0]


def test_notes_repeated_window_after_window_are_counted():
    from bridge_sim.cli.identify_input import REPEATS_SHOWN, collapse_notes

    notes = [f'window {50 * k}-{50 * k + 50} s skipped: window of 250 samples is too short'
             for k in range(10)] + ['window 0-50 s: mode 0.35 Hz is under-resolved',
                                    'a note of its own']
    out = collapse_notes(notes)
    assert out[:REPEATS_SHOWN] == notes[:REPEATS_SHOWN]
    assert notes[10] in out and 'a note of its own' in out
    assert out[-1] == f'... and {10 - REPEATS_SHOWN} more window(s) skipped for the same reason'
    assert len(out) == REPEATS_SHOWN + 3


@pytest.mark.slow
def test_calibrate_names_stations_of_no_channel_and_mixed_units(tmp_path):
    """A logger CSV at two winds whose first column is in mg, and --stations naming a
    channel the file does not have: the shapes are compared in m/s^2 (said), the stray
    station is said and ignored, and the four modes match the model (no misfit)."""
    from support.cli import run_cli

    src = write_csv(tmp_path / 'two.csv', fractions=(0.5, 0.8), hold_s=1200.0)
    rows = src.read_text().splitlines()
    head = rows[0].replace(',s0,', ',s0_mg,')
    body = []
    for line in rows[1:]:
        v = line.split(',')
        v[2] = f'{float(v[2]) / 9.80665e-3:.7g}'
        body.append(','.join(v))
    mixed = tmp_path / 'mixed.csv'
    mixed.write_text('\n'.join([head] + body) + '\n')
    st = ','.join(f'{n}={x!r}' for n, x in zip(('s0_mg', 's1', 's2', 's3'), STATIONS))
    r = run_cli('calibrate', mixed, '--config', 'bridge_sim/config/case_study.yaml',
                '--window', '1200', '--samples', '20', '--stations', st + ',s9=100.0')
    assert r.returncode == 0, r.stderr
    assert 'shapes compared in m/s^2: s0_mg x 0.009807' in r.stderr
    assert '--stations s9: no such channel here' in r.stderr
    assert 'model misfit' not in r.stdout, r.stdout


def test_a_mode_folded_back_by_the_sampling_is_named_as_such():
    """A mode at 0.90 Hz that the case study does not have: at 2 Hz sampling it is its A2
    (1.10 Hz, past the 1 Hz Nyquist frequency) folded back, and the note says so; at
    5 Hz nothing folds there and no such note is made."""
    from bridge_sim.calibration.model import model_modes
    from bridge_sim.cli.calibrate import alias_notes

    a2 = model_modes(TRUTH, 2)['antisymmetric 2'].frequency_hz
    cal = calibrate(DESIGN, synthetic(noise=1.0, seed=1, extra_hz=2.0 - a2))
    assert any(m.kind == 'unmodelled mode' for m in cal.misfits)
    [note] = alias_notes(cal, [2.0])
    assert "the model's A2" in note and 'folded back by the 2 Hz sampling' in note
    assert alias_notes(cal, [5.0]) == []


def test_two_winds_only_warn_that_nothing_checks_the_line():
    """Records at two winds (0.5 and 0.8 Uc, each plateau's windows a little apart, as
    gusts leave them): a line through two winds has no residual, and the third review
    found their Uc band late in 5 of 36 cases (docs/calibration.md), so the forecast
    warns; three winds (the same plateaus and a third) do not."""
    two = calibrate(DESIGN, synthetic(noise=1.0, seed=3, fractions=(0.5, 0.505, 0.8, 0.81)))
    warned = [w for w in two.warnings if w.startswith('two winds only')]
    assert len(warned) == 1 and 'record a third wind' in warned[0], two.warnings
    assert any(n.startswith('two winds only') for n in two.forecast(samples=40).notes)
    three = calibrate(DESIGN, synthetic(noise=1.0, seed=3, fractions=(0.5, 0.65, 0.8)))
    assert not any(w.startswith('two winds only') for w in three.warnings)
