"""The calibrated twin's scored battery (benchmarks/bench_twin.py, issue 32 item 3): its
true-bridge generator, its simulated monitoring of a true bridge against that bridge's
own model, and its scoring on cases whose answer is derived here. The battery's figures
are the benchmark's, not asserted here."""
import dataclasses
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from bridge_sim.physics.fd.linear import rest_eigenvalues
from bridge_sim.physics.model.msm import analyse_modes
from bridge_sim.physics.model.params import BridgeParams

_BENCH = Path(__file__).parents[1] / 'benchmarks'
sys.path.insert(0, str(_BENCH))  # as when it runs: its folder first (benchmarks/common.py)
_spec = importlib.util.spec_from_file_location('bench_twin', _BENCH / 'bench_twin.py')
bench = importlib.util.module_from_spec(_spec)
sys.modules['bench_twin'] = bench  # dataclasses look their module up
_spec.loader.exec_module(bench)


def test_perturbation_is_seeded_stays_in_its_ranges_and_fills_them():
    """The same (bridge, seed) gives the same factors; another seed or bridge another
    draw (extra parameters, --perturb, drawn after the default ones, leave those as
    they were); every factor lies in 1 +- its range, and over 300 draws each parameter comes
    within a tenth of its range of both ends (for a uniform draw the chance of missing
    one end is 0.95^300 = 2e-7); the true bridge is the design with exactly those
    factors applied and every other field untouched."""
    a = bench.perturbation('case_study', 3)
    assert a == bench.perturbation('case_study', 3)
    assert a != bench.perturbation('case_study', 4)
    assert a != bench.perturbation('symmetric_critical', 3)
    assert set(a) == set(bench.RANGES)
    more = bench.perturbation('case_study', 3, dict(bench.RANGES, A3=0.2, A5=0.2))
    assert {k: more[k] for k in a} == a  # --perturb adds draws, keeps the default ones
    assert all(abs(more[k] - 1) <= 0.2 for k in ('A3', 'A5'))
    draws = {k: [] for k in bench.RANGES}
    for seed in range(300):
        for k, f in bench.perturbation('light_footbridge', seed).items():
            draws[k].append(f)
    for k, r in bench.RANGES.items():
        d = np.array(draws[k])
        assert np.all((d >= 1 - r) & (d <= 1 + r)), k
        assert d.min() < 1 - 0.9 * r and d.max() > 1 + 0.9 * r, k
    design = BridgeParams.case_study()
    true = bench.true_bridge(design, a)
    for f in dataclasses.fields(BridgeParams):
        if f.name == 'source':
            continue
        want = getattr(design, f.name) * a.get(f.name, 1.0)
        assert getattr(true, f.name) == pytest.approx(want, rel=1e-15), f.name


def test_true_bridge_file_round_trips(tmp_path):
    """The true bridge written as a bridge file reads back as the same bridge (so
    ``analyze`` and ``continue`` on that file see the truth scored)."""
    from bridge_sim.io.bridge import load_params

    true = bench.true_bridge(BridgeParams.case_study(), bench.perturbation('case_study', 1))
    p = tmp_path / 'true.yaml'
    p.write_text(bench.bridge_yaml(true))
    back = load_params(p)
    assert bench.params_key(back) == bench.params_key(true)
    assert back == true


def _fd_modes(params, n_intervals, u, dt_s):
    """(f [Hz], zeta) of the FD model linearised about rest at wind u, through its
    trapezoidal step (the Cayley map, as benchmarks/bench_identification.py)."""
    lam = rest_eigenvalues(params, n_intervals, u)
    lam = lam[lam.imag > 0]
    h = dt_s * params.Omega
    s = np.log((1 + lam * h / 2) / (1 - lam * h / 2)) / dt_s
    return np.abs(s) / (2 * np.pi), -s.real / np.abs(s)


@pytest.mark.slow
def test_simulated_monitoring_of_a_true_bridge_identifies_its_own_modes():
    """One hour of turbulent monitoring of a true bridge (case study, seed 2: every
    factor drawn) at 0.65 of its Uc, identified as ``identify`` does. Each of the true
    bridge's four lowest MSM modes is found, its frequency within 4 of its stated stds
    plus the FD model's own offset from the MSM frequency at N = 32 (computed here from
    the FD linearisation: the discretisation and the trapezoidal warp); the critical
    mode's damping within 3 of its stated stds of the MSM damping at that wind,
    -(d0 + d1 u) / omega, plus the FD model's offset from it."""
    name, design = bench.load_design('case_study')
    true = bench.true_bridge(design, bench.perturbation(name, 2))
    plan = bench.Plan(fractions=(0.65,))
    msm = bench.msm_truth(true)
    U = 0.65 * msm['Uc']
    rec = bench.simulate(true, [U], plan, seed=11)
    assert rec.acc.shape == (1, int(round(plan.hold_s * rec.fs)), 8)
    assert np.allclose(rec.stations_m, true.span * np.arange(1, 9) / 9)
    (win,) = bench.identify(rec)
    u = true.u_from_U(U)
    f_fd, z_fd = _fd_modes(true, plan.n_intervals, u, rec.dt_s)
    crit = msm['mode']
    for a in sorted(analyse_modes(true, 3), key=lambda a: a.frequency_hz)[:4]:
        m = min(win.modes, key=lambda m: abs(m.frequency_hz - a.frequency_hz))
        j = int(np.argmin(np.abs(f_fd - a.frequency_hz)))
        gap = abs(f_fd[j] - a.frequency_hz)
        assert abs(m.frequency_hz - a.frequency_hz) <= 4 * m.frequency_std_hz + gap, \
            (a.mode.label, m.frequency_hz, a.frequency_hz, m.frequency_std_hz, gap)
        if a.mode.label == crit:
            zeta = -(a.d0 + a.d1 * u) / a.omega
            zgap = abs(z_fd[j] - zeta)
            assert abs(m.damping_ratio - zeta) <= 3 * m.damping_ratio_std + zgap, \
                (m.damping_ratio, m.damping_ratio_std, zeta, zgap)


def _score(truth_uc, band, earliest=None):
    """A score_truth result for a truth Uc and a data-only and calibrated band."""
    truth = {'msm': {'Uc': truth_uc, 'U_star': 0.8 * truth_uc, 'kind': 'subcritical',
                     'mode': 'antisymmetric 1'},
             'fd': {'hopf_U': truth_uc, 'fold_U': 0.79 * truth_uc,
                    'branch': [[0.79 * truth_uc, 1.0, False], [0.79 * truth_uc, 1.0, True],
                               [1.3 * truth_uc, 2.0, True]]}}
    b = {'value': band[1], 'low': band[0], 'high': band[2]}
    plain = {'Uc': b, 'earliest': band[0] if earliest is None else earliest}
    twin = {'critical_wind_m_per_s': b, 'fold_wind_m_per_s': None, 'amplitude_m': [],
            'bifurcation': 'subcritical'}
    return bench.score_truth(truth, plain, twin, BridgeParams.case_study())


def test_coverage_and_errors_are_derived_from_the_bands():
    """Twenty truths Uc = 30 + i with bands centred at Uc (1 + e_i), e_i = (i - 9.5) / 100,
    half-width 6 % of the centre. Counted here straight from the band ends (it holds
    some and misses others), the scorer's coverage must be that count over twenty, its
    errors 100 e_i (mean, RMS and worst from them), its false safety the bands whose low
    end lies above Uc, and its exact binomial range scipy's Clopper-Pearson interval."""
    scores, held, low_above, errs = [], 0, 0, []
    for i in range(20):
        uc = 30.0 + i
        e = (i - 9.5) / 100
        c = uc * (1 + e)
        lo, hi = c * 0.94, c * 1.06
        held += lo <= uc <= hi
        low_above += lo > uc
        errs.append(100 * e)
        scores.append(_score(uc, (lo, c, hi)))
    s = bench.summarise(scores)
    for key in ('Uc_plain', 'Uc_twin'):
        x = s[key]
        assert x['n'] == 20 and x['bands'] == 20
        assert x['held'] == held and x['coverage'] == held / 20
        assert 0 < held < 20  # the case tests both verdicts
        assert x['mean_pct'] == pytest.approx(np.mean(errs), abs=1e-9)
        assert x['rms_pct'] == pytest.approx(math.sqrt(np.mean(np.square(errs))), abs=1e-9)
        assert abs(x['worst_pct']) == pytest.approx(max(map(abs, errs)), abs=1e-9)
        assert x['within_goal'] == sum(abs(e) <= bench.GOALS['Uc'] + 1e-9 for e in errs)
        ci = binomtest(held, 20).proportion_ci(confidence_level=0.95, method='exact')
        assert x['coverage_range'] == pytest.approx((ci.low, ci.high), abs=1e-9)
        assert x['nominal_consistent'] == (ci.low <= 0.9 <= ci.high)
    assert s['false_safety_plain'] == low_above == s['false_safety_twin']
    assert s['warned_plain'] == 20


def test_scores_without_a_forecast_are_counted_missing_not_right():
    """A truth with no data-only forecast and a failed calibration: no error, no band,
    no false safety from a missing warning; the calibrated side says why."""
    truth = {'msm': {'Uc': 30.0, 'U_star': 24.0, 'kind': 'subcritical', 'mode': 'A1'},
             'fd': {'hopf_U': 30.0, 'fold_U': 24.0, 'branch': []}}
    s = bench.score_truth(truth, {'Uc': None, 'earliest': None, 'reason': 'no slope'},
                          {'error': 'ValueError: nothing to fit'}, BridgeParams.case_study())
    sm = bench.summarise([s])
    assert sm['Uc_plain']['n'] == 0 and sm['Uc_plain']['missing'] == 1
    assert sm['Uc_plain']['coverage'] is None
    assert sm['twin_forecasts'] == 0 and s['twin']['why'] == 'ValueError: nothing to fit'
    assert sm['false_safety_plain'] == 0


def test_stable_amplitude_interpolates_the_stable_branch_only():
    """On a branch whose stable points lie on a = 0.1 U - 1 (unstable ones off it), the
    amplitude at a wind between stable points is that line's, and None below the fold or
    past the branch's end."""
    branch = [[30.0, 0.2, False], [26.0, 0.9, False], [25.0, 1.5, True], [27.0, 1.7, True],
              [35.0, 2.5, True]]
    for U in (25.0, 26.3, 31.7, 35.0):
        assert bench.stable_amplitude(branch, U) == pytest.approx(0.1 * U - 1.0, rel=1e-12)
    assert bench.stable_amplitude(branch, 24.9) is None
    assert bench.stable_amplitude(branch, 35.1) is None


def test_calibrated_amplitudes_are_scored_against_the_fd_and_msm_truth():
    """A forecast a+ row at a wind on the FD stable branch (1.1 of the twin's Uc) is
    scored against that branch's amplitude there and the MSM's a+ of the true bridge; the
    row at the twin's U*, below the FD fold, has no FD truth (counted apart, not as an
    error); the jump is scored against the FD stable cycle at the FD Hopf wind."""
    P = BridgeParams.case_study()
    truth = {'msm': bench.msm_truth(P),
             'fd': {'hopf_U': 34.0, 'fold_U': 26.0,
                    'branch': [[26.0, 1.0, True], [40.0, 2.4, True]]}}
    rows = [{'wind_m_per_s': 33.0, 'value': 1.8, 'low': 1.6, 'high': 2.0},
            {'wind_m_per_s': 20.0, 'value': 0.5, 'low': 0.4, 'high': 0.6}]
    twin = {'critical_wind_m_per_s': {'value': 30.0, 'low': 29.0, 'high': 35.0},
            'fold_wind_m_per_s': {'value': 20.0, 'low': 19.0, 'high': 28.0},
            'amplitude_m': rows, 'bifurcation': 'subcritical',
            'jump_m': {'value': 2.0, 'low': 1.0, 'high': 3.0, 'wind_m_per_s': 30.0}}
    s = bench.score_truth(truth, {'Uc': None, 'earliest': None}, twin, P)
    a, b = s['twin']['amplitudes']
    assert (a['at'], b['at']) == (f'{33.0 / 30.0:.2f} Uc', 'U* + 0.00 (Uc - U*)')
    fd_a = 1.0 + 1.4 * (33.0 - 26.0) / 14.0
    assert a['fd_true'] == pytest.approx(fd_a) and a['holds'] == (1.6 <= fd_a <= 2.0)
    assert a['error_pct'] == pytest.approx(100 * (1.8 / fd_a - 1))
    msm_a = bench.msm_amplitude(P, 33.0)
    assert msm_a is not None and a['msm_error_pct'] == pytest.approx(100 * (1.8 / msm_a - 1))
    assert b['fd_true'] is None and b['error_pct'] is None
    jump_fd = 1.0 + 1.4 * (34.0 - 26.0) / 14.0  # the FD branch at its Hopf wind
    assert s['twin']['jump']['fd_true'] == pytest.approx(jump_fd)
    assert s['twin']['jump']['error_pct'] == pytest.approx(100 * (2.0 / jump_fd - 1))
    sm = bench.summarise([s])
    assert sm['a_plus_no_truth'] == 1
    assert sm['a_plus_twin']['n'] == 1 and sm['a_plus_below_twin']['missing'] == 1
    assert sm['a_plus_by_wind']['U* + 0.00 (Uc - U*)']['n'] == 0
    assert s['twin']['kind_right'] and s['twin']['U_star_holds'] == (
        19.0 <= truth['msm']['U_star'] <= 28.0)


def test_report_rescores_a_stored_truth_from_its_json(tmp_path, capsys):
    """A truth as --json stores it (its true bridge file, truth, forecasts), read back by
    --report, is scored again from those parts: the same scores as scoring it directly,
    and the printed table has its row."""
    import json

    P = bench.true_bridge(BridgeParams.case_study(), bench.perturbation('case_study', 5))
    truth = {'msm': bench.msm_truth(P),
             'fd': {'hopf_U': 33.0, 'fold_U': 25.0, 'branch': [[25.0, 1.0, True],
                                                              [45.0, 3.0, True]]}}
    plain = {'Uc': {'value': 35.0, 'low': 30.0, 'high': 41.0}, 'earliest': 30.0}
    twin = {'critical_wind_m_per_s': {'value': 33.5, 'low': 32.0, 'high': 35.0},
            'fold_wind_m_per_s': {'value': 25.5, 'low': 24.0, 'high': 27.0},
            'amplitude_m': [{'wind_m_per_s': 35.0, 'value': 2.1, 'low': 1.9, 'high': 2.3}],
            'bifurcation': 'subcritical', 'parameters': {'A1': {'value': P.A1, 'std': 0.1}}}
    direct = bench.score_truth(truth, plain, twin, P, BridgeParams.case_study())
    r = {'bridge': 'case_study', 'seed': 5, 'true_bridge': bench.bridge_yaml(P),
         'truth': truth, 'data_only': plain, 'twin': twin, 'scores': {}, 'windows': []}
    path = tmp_path / 'run.json'
    path.write_text(json.dumps({'commit': 'x', 'results': [r]}))
    assert bench.rescore(json.loads(path.read_text())['results'][0])['scores'] == json.loads(
        json.dumps(direct))
    assert direct['twin']['parameters']['A1']['z'] == 0.0
    assert bench.main(['--report', str(path)]) == 0
    assert '| case_study | Uc | calibrated | 1 |' in capsys.readouterr().out


def test_bad_perturb_option_is_one_clear_error(capsys):
    """--perturb with a name that is no bridge parameter, or a range outside (0, 1), stops
    before any work with a message naming the option."""
    for bad in ('B7=0.2', 'A3=1.5', 'A3=x'):
        with pytest.raises(SystemExit) as exc:
            bench.main(['--perturb', bad])
        assert exc.value.code == 2
        assert f'--perturb {bad!r}' in capsys.readouterr().err
