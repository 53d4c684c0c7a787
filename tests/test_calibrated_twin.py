"""The calibrated twin (bridge_sim.calibration, issue 32): parameters recovered from
observations the model itself generates, informed and uninformed parameters, misfits,
the forecast's bands and the refusals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_sim.calibration import (
    CalibrationError,
    Observation,
    calibrate,
    observations_from_windows,
)
from bridge_sim.calibration.model import DEFAULT_PRIOR, model_modes
from bridge_sim.physics.model.msm import critical_mode
from support.twin import DESIGN, STATIONS, TRUTH, synthetic, write_csv

T = 3600.0


def test_noise_free_observations_give_back_the_truth():
    """With the noise drawn 1e-4 times the stated stds and priors of relative std 5 (the
    widest allowed) the MAP is the truth: every free parameter within 1e-3 relative of
    it (the prior's pull, (posterior / prior std)^2 of the design's offset, is below
    1e-4 then; the noise's share is 1e-4 of the posterior stds, below 1e-5)."""
    from bridge_sim.calibration import DEFAULT_FREE

    cal = calibrate(DESIGN, synthetic(noise=1e-4), priors=dict.fromkeys(DEFAULT_FREE, 5.0))
    for name, (value, _) in cal.parameters.items():
        assert value == pytest.approx(getattr(TRUTH, name), rel=1e-3), name
    assert not cal.misfits
    assert cal.chi2 < 1e-3


def test_noisy_observations_recover_the_truth_within_their_posterior():
    """With the stated noise, each informed parameter lies within 3.5 posterior stds
    of the truth (seed fixed: a 3.5 sigma miss is a 5e-4 event per parameter), and the
    parameters the records inform are the damping, the stiffnesses and A1."""
    cal = calibrate(DESIGN, synthetic(seed=3))
    for name, (value, std) in cal.parameters.items():
        assert abs(value - getattr(TRUTH, name)) < 3.5 * std, (name, value, std)
    inf = cal.informed
    assert inf['eta_b'] and inf['EbIb'] and inf['EcAc'] and inf['A1'], inf
    cov = cal.covariance
    assert cov.shape == (len(cal.free),) * 2
    assert np.allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov / np.outer(np.sqrt(np.diag(cov)),
                                                   np.sqrt(np.diag(cov)))) > -1e-9)


def test_the_cubic_coefficient_is_not_informed_by_pre_critical_records():
    """A3 freed: the linear damping carries no trace of it, so its posterior is its
    prior (ratio 1 to 1e-6) and it keeps its design value; the report says so."""
    cal = calibrate(DESIGN, synthetic(seed=1), free=('eta_b', 'ce_b', 'A1', 'EbIb', 'A3'))
    assert cal.informed['A3'] is False
    assert cal.information_ratio['A3'] == pytest.approx(1.0, abs=1e-6)
    value, std = cal.parameters['A3']
    assert value == pytest.approx(DESIGN.A3, rel=1e-9)
    assert std == pytest.approx(DEFAULT_PRIOR['A3'] * abs(DESIGN.A3), rel=1e-6)
    assert dict(cal.sampled) == {'A5': DEFAULT_PRIOR['A5']}  # A5, not freed: sampled
    assert cal.informed['A1'] is True
    assert cal.to_dict()['parameters']['A3']['informed'] is False


def test_a_mode_the_model_does_not_have_is_a_misfit_not_fitted():
    """A torsional mode at 0.80 Hz (alternating signs at the stations, between S1 and
    A2) in every window: reported once as an unmodelled mode over 4 windows, never
    matched, and the fit of the others unchanged."""
    with_extra = calibrate(DESIGN, synthetic(seed=2, extra_hz=0.80))
    without = calibrate(DESIGN, synthetic(seed=2))
    [mis] = [m for m in with_extra.misfits if m.kind == 'unmodelled mode']
    assert mis.windows == 4 and mis.frequency_hz == pytest.approx(0.80, rel=0.01)
    assert 'not in the model' in mis.message
    assert all(abs(m.observation.frequency_hz - 0.80) > 0.01 for m in with_extra.matches)
    assert len(with_extra.matches) == len(without.matches) == 16


def test_a_systematic_damping_error_says_the_model_does_not_fit_there():
    """S1's damping made 60 % higher in every window than the truth's law while the
    other modes follow it: a residual misfit on S1's damping."""
    obs = synthetic(seed=4)
    s1 = model_modes(TRUTH, 2)['symmetric 1'].frequency_hz
    bent = [Observation(o.wind_m_per_s, o.frequency_hz, o.frequency_std_hz,
                        o.damping_ratio * (1.6 if abs(o.frequency_hz / s1 - 1) < 0.02
                                           else 1.0),
                        o.damping_ratio_std, o.shape, o.channels, o.stations_m,
                        o.duration_s, o.start_s) for o in obs]
    cal = calibrate(DESIGN, bent)
    kinds = {(m.kind, m.mode, m.quantity) for m in cal.misfits}
    assert ('residual', 'symmetric 1', 'damping') in kinds, cal.misfits
    assert 'does not fit' in next(m.message for m in cal.misfits if m.mode == 'symmetric 1')


def test_the_forecast_bands_hold_the_truth_and_keep_the_issue_keys():
    """The forecast of a calibration of seed 3: Uc, U* and the jump's bands hold the
    truth's (the truth is inside its posterior, previous test), every key of the issue
    is there, and the same seed gives the same numbers."""
    cal = calibrate(DESIGN, synthetic(seed=3))
    fc = cal.forecast(samples=200, seed=1)
    d = fc.to_dict()
    assert set(d) == {'parameters', 'critical_wind_m_per_s', 'fold_wind_m_per_s',
                      'amplitude_m', 'mode', 'bifurcation', 'jump_m', 'method', 'notes'}
    assert d['notes'] == []  # a good fit at 0.45-0.85 Uc: nothing the bands do not hold
    truth = critical_mode(TRUTH, 2)
    cw = d['critical_wind_m_per_s']
    assert cw['low'] <= truth.Uc <= cw['high']
    fw = d['fold_wind_m_per_s']
    assert fw['low'] <= truth.U_star <= fw['high']
    assert d['mode'] == truth.mode.label and d['bifurcation'] == truth.kind
    assert d['amplitude_m'] and all({'wind_m_per_s', 'value', 'low', 'high'} <= set(a)
                                    for a in d['amplitude_m'])
    assert d['jump_m']['value'] > 0
    for a in d['amplitude_m']:  # subcritical: the unstable a- only between U* and Uc
        if a['wind_m_per_s'] < d['critical_wind_m_per_s']['value']:
            assert 0 < a['unstable']['value'] < a['value']
        else:
            assert a['unstable']['value'] is None
    assert cal.forecast(samples=200, seed=1).to_dict() == d


def test_observations_from_windows_keeps_winds_and_stations():
    """From identification WindowResults: the window without wind is left out, the
    stations follow the channel names, the duration is the window's."""
    from bridge_sim.identification.ssi import Mode
    from bridge_sim.identification.window import WindowResult

    m = Mode(0.35, 0.01, 0.001, 0.002, (1.0, 0.5), ('a', 'b'), 20, 10)
    ws = [WindowResult(0.0, 3600.0, 20.0, (m,)), WindowResult(3600.0, 7200.0, None, (m,))]
    [o] = observations_from_windows(ws, {'a': 50.0, 'b': 100.0})
    assert o.stations_m == (50.0, 100.0) and o.duration_s == 3600.0
    assert o.wind_m_per_s == 20.0
    [o] = observations_from_windows(ws, {'a': 50.0})  # b unknown: positions unknown
    assert o.stations_m is None


@pytest.mark.parametrize('change, message', [
    (dict(free=('eta_b', 'stiffness')), 'not a parameter calibrate can free'),
    (dict(free=('eta_b', 'eta_b')), 'more than once'),
    (dict(priors={'A1': -1.0}), 'relative std'),
])
def test_bad_free_names_and_priors_are_refused(change, message):
    with pytest.raises(CalibrationError, match=message):
        calibrate(DESIGN, synthetic(), **change)


def test_too_few_winds_no_match_and_nan_are_refused():
    obs = synthetic()
    one_wind = [o for o in obs if o.wind_m_per_s == obs[0].wind_m_per_s]
    with pytest.raises(CalibrationError, match='too few winds'):
        calibrate(DESIGN, one_wind)
    far = [Observation(o.wind_m_per_s, 3.0 * o.frequency_hz, o.frequency_std_hz,
                       o.damping_ratio, o.damping_ratio_std, o.shape, o.channels,
                       o.stations_m, o.duration_s, o.start_s) for o in obs]
    with pytest.raises(CalibrationError, match='matches a model mode'):
        calibrate(DESIGN, far)
    with pytest.raises(CalibrationError, match='not a finite number'):
        Observation(math.nan, 0.35, 0.001, 0.01, 0.001, (1.0,), ('a',), None, 3600.0)
    with pytest.raises(CalibrationError, match='no identified mode'):
        calibrate(DESIGN, [])


# --- bridge-sim calibrate ------------------------------------------------------------------

CASE_STUDY = 'bridge_sim/config/case_study.yaml'


def _stations_arg(stations=STATIONS) -> str:
    return ','.join(f's{j}={x!r}' for j, x in enumerate(stations))


@pytest.fixture(scope='module')
def stepped_csv(tmp_path_factory):
    return write_csv(tmp_path_factory.mktemp('calibrate') / 'logger.csv')


def test_default_free_of_the_command_is_the_librarys():
    from bridge_sim.calibration import DEFAULT_FREE
    from bridge_sim.cli import calibrate as cmd

    assert tuple(cmd.DEFAULT_FREE.split(',')) == DEFAULT_FREE


@pytest.mark.slow
def test_calibrate_a_logger_csv_writes_a_bridge_file_analyze_reads(stepped_csv, tmp_path):
    """The command on a CSV of a known truth: the JSON holds the issue's keys, the band
    of Uc holds the truth's (4 windows of 25-30 min: a band of about +-10 %), every
    identified mode is matched with a MAC above 0.95 at the given stations, and the
    calibrated file is the one analyze reads: its Uc is the forecast's to 1e-9."""
    import json

    from bridge_sim.io.bridge import load_params
    from support.cli import run_cli

    out, rep = tmp_path / 'calibrated.yaml', tmp_path / 'report.json'
    png = tmp_path / 'twin.png'
    r = run_cli('calibrate', stepped_csv, '--config', CASE_STUDY, '--stations',
                _stations_arg(), '--out', out, '--json', rep, '--samples', '200',
                '--png', png)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000
    doc = json.loads(rep.read_text())
    for key in ('parameters', 'critical_wind_m_per_s', 'fold_wind_m_per_s', 'amplitude_m',
                'mode', 'bifurcation', 'jump_m', 'method', 'calibration'):
        assert key in doc, key
    truth = critical_mode(TRUTH, 2)
    cw = doc['critical_wind_m_per_s']
    assert cw['low'] <= truth.Uc <= cw['high'], (cw, truth.Uc)
    matches = doc['calibration']['matches']
    assert len(matches) == 16 and min(m['mac'] for m in matches) > 0.95
    assert doc['calibration']['covariance'] and doc['calibration']['misfits'] == []
    text = out.read_text()
    assert text.startswith('# Calibrated by bridge-sim calibrate on ')
    assert 'logger.csv' in text
    cal = load_params(out)
    for name, est in doc['parameters'].items():
        assert getattr(cal, name) == est['value'], name
    a = run_cli('analyze', '--config', out, '--json')
    assert a.returncode == 0, a.stderr
    assert json.loads(a.stdout)['critical']['Uc_m_per_s'] == pytest.approx(cw['value'],
                                                                             rel=1e-9)


@pytest.mark.parametrize('extra, message', [
    (['--free', 'eta_b,stiffness'], "--free 'stiffness': not a parameter calibrate can free"),
    (['--free', 'eta_b', '--prior', 'A1=0.1'], '--prior A1: not in --free'),
    (['--prior', 'A1=nan'], "--prior 'A1=nan': expected NAME=NUMBER"),
    (['--prior', 'A1=-1'], 'the relative std must be a number in [1e-06, 5]'),
    (['--winds', 'nan'], '--winds nan: give winds in [0.01, 200] m/s'),
    (['--stations', 's0=-3'], '--stations: sensor s0 at -3 m is not inside the span'),
    (['--config', 'bridge_sim/config/paper_dimensionless.yaml'], 'must be an SI bridge file'),
])
def test_calibrate_refuses_bad_options_before_any_work(extra, message, tmp_path):
    """Refused in one line before the recording is read (the recording here is not even
    a recording: reading it would fail otherwise)."""
    from support.cli import run_cli

    junk = tmp_path / 'never_read.csv'
    junk.write_text('time_s,wind_m_per_s,a\n')
    r = run_cli('calibrate', junk, '--config', CASE_STUDY, *extra)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if 'error' in ln]
    assert len(lines) == 1 and message in lines[0], r.stderr


def test_calibrate_check_only_stops_after_the_checks(stepped_csv, tmp_path, monkeypatch):
    from bridge_sim.io.work import CHECK_ONLY_ENV
    from support.cli import run_cli

    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    out = tmp_path / 'c.yaml'
    r = run_cli('calibrate', stepped_csv, '--config', CASE_STUDY, '--out', out)
    assert r.returncode == 0 and 'inputs checked, nothing done' in r.stderr
    assert not out.exists()


@pytest.mark.slow
def test_calibrate_refuses_records_it_cannot_use(tmp_path):
    """A record with no wind, a record at one wind, and a design whose modes are far
    from the identified ones: one line each, naming what is wrong."""
    from support.cli import run_cli

    no_wind = write_csv(tmp_path / 'no_wind.csv', fractions=(0.5, 0.8), hold_s=1200.0,
                        wind=False)
    r = run_cli('calibrate', no_wind, '--config', CASE_STUDY, '--window', '1200')
    assert r.returncode == 2 and 'no wind record' in r.stderr, r.stderr
    one = write_csv(tmp_path / 'one.csv', fractions=(0.6,), hold_s=2400.0)
    r = run_cli('calibrate', one, '--config', CASE_STUDY, '--window', '1200')
    assert r.returncode == 2 and 'too few winds' in r.stderr, r.stderr
    far = tmp_path / 'far.yaml'
    far.write_text(open(CASE_STUDY).read().replace('sag: 19.5 ', 'sag: 5.0 '))
    two = write_csv(tmp_path / 'two.csv', fractions=(0.5, 0.8), hold_s=1200.0)
    r = run_cli('calibrate', two, '--config', far, '--window', '1200',
                '--stations', _stations_arg())
    assert r.returncode == 2 and 'matches a model mode' in r.stderr, r.stderr
    assert len([ln for ln in r.stderr.splitlines() if 'error:' in ln]) == 1


@pytest.mark.slow
def test_calibrate_two_bags_of_a_buffeted_fd_bridge_reads_the_stations(tmp_path):
    """Two MCAP bags of the FD model (N = 32) buffeted by turbulence at 16 and 26 m/s, two
    accelerometers whose positions only the bags' bridge/description gives: the modes
    below 1.5 Hz (A1, S1, S2) are matched with a MAC at those stations, nothing is a
    misfit (the FD grid's error on these three is within the model error), and the
    calibrated model's Uc band holds the case study's (34.19 m/s: the bags' bridge is the
    design itself)."""
    import json

    from support.cli import run_cli
    from support.sensors import buffeted_run, description_text, write_sensor_bag

    bags = []
    for U in (16.0, 26.0):
        m, batch = buffeted_run(T=900.0, U=U, seed=3, rate=5.0, stations=(195 / 4, 195 / 2))
        doc = json.loads(description_text(DESIGN))
        doc['sensors'] = [{'name': s.name, 'position_m': s.s_m, 'fraction': s.s_m / 195}
                          for s in m.stations]
        bags.append(tmp_path / f'u{int(U)}')
        write_sensor_bag(bags[-1], batch, U, description=json.dumps(doc))
    rep = tmp_path / 'r.json'
    r = run_cli('calibrate', *bags, '--config', CASE_STUDY, '--fmax', '1.5', '--json', rep,
                '--samples', '100')
    assert r.returncode == 0, r.stderr
    assert 'positions unknown' not in r.stderr
    doc = json.loads(rep.read_text())
    cal = doc['calibration']
    assert {m['mode'] for m in cal['matches']} >= {'antisymmetric 1', 'symmetric 1'}
    assert all(m['mac'] is not None and m['mac'] > 0.9 for m in cal['matches'])
    assert cal['misfits'] == []
    cw = doc['critical_wind_m_per_s']
    assert cw['low'] <= critical_mode(DESIGN, 2).Uc <= cw['high']
    assert doc['recordings'] == [str(b) for b in bags]


@pytest.mark.parametrize('name', ['supercritical', 'symmetric_critical', 'stiff_deck',
                                  'long_span'])
def test_other_bridges_are_recovered_and_forecast_by_their_kind(name):
    """The shipped bridges (a soft Hopf; a symmetric critical mode; a stiff deck; a long
    span whose A1 and S1 lie 7 % apart): a truth perturbed from each design, its own
    noise-free observations (1e-4 of the stated noise, priors of std 5) give every
    informed parameter back within 1e-3, the forecast has the truth's critical mode and
    kind, and a soft onset has no fold wind and no jump. The long span is cable-dominated
    (rho2 ~ 1e-4: the deck's bending adds nothing to its frequencies or damping), so its
    EbIb and eta_b are reported uninformed and stay at their design values."""
    from bridge_sim.calibration import DEFAULT_FREE
    from bridge_sim.io.bridge import load_params

    design = load_params(f'bridge_sim/config/{name}.yaml')
    truth = design.replace(eta_b=design.eta_b * 0.8, ce_b=design.ce_b * 1.2,
                           A1=design.A1 * 0.9, EbIb=design.EbIb * 1.04)
    stations = tuple(f * design.span for f in (0.2, 0.35, 0.5, 0.7))
    cal = calibrate(design, synthetic(truth, noise=1e-4, stations=stations),
                    priors=dict.fromkeys(DEFAULT_FREE, 5.0))
    for n, (value, _) in cal.parameters.items():
        if cal.informed[n]:
            assert value == pytest.approx(getattr(truth, n), rel=1e-3), n
    if name == 'long_span':
        assert design.rho2 < 1e-3
        for n in ('EbIb', 'eta_b'):
            assert not cal.informed[n] and cal.information_ratio[n] > 0.95, n
            assert cal.parameters[n][0] == pytest.approx(getattr(design, n), rel=0.01), n
    assert not cal.misfits
    fc = cal.forecast(samples=50).to_dict()
    want = critical_mode(truth, 2)
    assert fc['mode'] == want.mode.label and fc['bifurcation'] == want.kind
    assert fc['critical_wind_m_per_s']['value'] == pytest.approx(want.Uc, rel=1e-3)
    if want.kind == 'supercritical':
        assert fc['fold_wind_m_per_s']['value'] is None and fc['jump_m']['value'] == 0.0
    else:
        assert fc['fold_wind_m_per_s']['value'] == pytest.approx(want.U_star, rel=2e-3)


def test_without_station_positions_modes_are_matched_by_frequency_alone():
    """Positions unknown: every mode still matched (the four are far apart in
    frequency), no MAC, and a note says what that risks."""
    obs = [Observation(o.wind_m_per_s, o.frequency_hz, o.frequency_std_hz, o.damping_ratio,
                       o.damping_ratio_std, o.shape, o.channels, None, o.duration_s,
                       o.start_s) for o in synthetic(seed=5)]
    cal = calibrate(DESIGN, obs)
    assert len(cal.matches) == 16 and all(m.mac is None for m in cal.matches)
    assert any('matched by frequency alone' in n for n in cal.notes)


def test_two_recordings_with_the_same_windows_are_both_fitted():
    """Two records whose windows share starts and winds (two bags, each from 0 s, at the
    same winds): each window matched on its own, every mode of both fitted."""
    cal = calibrate(DESIGN, synthetic(seed=6) + synthetic(seed=7))
    assert len(cal.matches) == 32 and not cal.misfits


def test_overlapping_windows_count_the_data_they_hold_once():
    """Sliding windows of 1800 s every 600 s (the live monitor's): the middle window
    shares 3 windows' worth of data (itself, 2/3 and 1/3 of a window each side), the
    first 2 (1 + 2/3 + 1/3), the second 8/3; the fit's stds grow as sqrt(overlap)
    (the model's frequency error too). Three copies of each observation with
    overlap 3 inform the parameters as one copy does: the same posterior to 1e-9."""
    import dataclasses

    from bridge_sim.identification.ssi import Mode
    from bridge_sim.identification.window import WindowResult

    m = Mode(0.35, 0.01, 0.001, 0.002, (1.0,), ('a',), 20, 10)
    ws = [WindowResult(600.0 * k, 600.0 * k + 1800.0, 20.0, (m,)) for k in range(5)]
    overlaps = [o.overlap for o in observations_from_windows(ws)]
    assert overlaps == pytest.approx([2.0, 8 / 3, 3.0, 8 / 3, 2.0])
    obs = synthetic(seed=8)
    once = calibrate(DESIGN, obs)
    thrice = calibrate(DESIGN, [dataclasses.replace(o, overlap=3.0)
                                for _ in range(3) for o in obs])
    assert np.allclose(thrice.log_covariance, once.log_covariance, rtol=1e-6, atol=1e-12)
    assert np.allclose(thrice.theta, once.theta, atol=1e-6)


def test_a_model_that_never_gallops_says_so_in_every_line():
    """A design and truth with A1 > 0 (aerodynamic damping that grows with the wind: no
    mode gallops): the fit keeps A1's sign, so the central Uc is none. The forecast's
    report, the monitor's /diagnostics text and its console line say there is no
    critical wind instead of printing a bifurcation kind (hostile round: 'critical
    antisymmetric 1 at none, subcritical'), and none of them fails on the None."""
    from bridge_sim.ros.monitor_twin import twin_summary
    design = DESIGN.replace(A1=abs(DESIGN.A1))
    truth = TRUTH.replace(A1=abs(TRUTH.A1))
    obs = synthetic(truth, seed=3, uc=critical_mode(DESIGN, 2).Uc)  # the design's winds
    fc = calibrate(design, obs).forecast(samples=40, seed=0)
    assert fc.critical_wind.value is None
    text = fc.describe()
    assert 'no critical wind at the central estimate' in text.splitlines()[0], text
    assert fc.bifurcation not in text.splitlines()[0], text
    for digits in (1, 2):
        line = twin_summary(fc.to_dict(), digits)
        assert line.startswith('twin none') and 'no critical wind' in line, line
