"""The physics commands as a user runs them: ``bridge-sim analyze`` and ``validate``.

Cross-process: the console script installed in the venv, its stdout/stderr and exit
code. The numbers are checked against the library (to round-off) and against the
paper's printed values at stated tolerances; where the paper is not consistent with its
own inputs the test says so and asserts our value.
"""
import csv
import json
import math
from pathlib import Path

import pytest

from bridge_sim.physics.model import msm
from bridge_sim.physics.model.params import BridgeParams
from support.cli import run_cli

pytestmark = pytest.mark.slow

P = BridgeParams()


def _run(*args, timeout=120):
    return run_cli(*args, timeout=timeout)  # in this process: tests/support/cli.py


def _bridge_file(**changes) -> str:
    """A complete bridge file: the case study with ``changes``."""
    values = {**P.inputs(), **changes}
    return 'bridge:\n' + ''.join(f'  {k}: {v!r}\n' for k, v in values.items())


def _strict_json(text):
    def no_constant(name):
        raise ValueError(f'non-standard JSON constant {name}')

    return json.loads(text, parse_constant=no_constant)


@pytest.fixture(scope='module')
def report():
    res = _run('analyze', '--json')
    assert res.returncode == 0, res.stderr
    return _strict_json(res.stdout)


def test_analyze_text_has_table1_and_the_critical_mode():
    res = _run('analyze')
    assert res.returncode == 0, res.stderr
    out = res.stdout
    for needle in ('Modes (Table 1)', 'antisymmetric 1', 'symmetric 1', 'Critical mode: '
                   'antisymmetric 1', '34.19', '51.50', 'Quasi-steady check', 'paper',
                   'Damping calibration'):
        assert needle in out, needle
    helptext = _run('analyze', '--help').stdout
    assert 'Examples:' in helptext and 'critical.Uc_m_per_s' in helptext


def test_analyze_json_matches_the_library(report):
    assert report['schema'] == 'bridge-sim-analyze/1'
    assert report['is_case_study'] is True
    assert report['dimensionless'] == pytest.approx(P.dimensionless(), rel=1e-12)
    crit = msm.critical_mode(P)
    c = report['critical']
    assert c['label'] == crit.mode.label == 'antisymmetric 1'
    assert c['Uc_m_per_s'] == pytest.approx(crit.Uc, rel=1e-12)
    assert c['U_star_m_per_s'] == pytest.approx(crit.U_star, rel=1e-12)
    assert c['a_plus_past_uc'] == pytest.approx(crit.a_plus(1.001 * crit.uc), rel=1e-12)
    assert c['a_plus_past_uc_m'] == pytest.approx(c['a_plus_past_uc'] * P.span, rel=1e-12)
    lim = report['single_mode_limit']
    assert lim['next_critical_speed_m_per_s'] == pytest.approx(msm.next_critical_speed(P),
                                                              rel=1e-12)
    assert lim['next_label'] == 'symmetric 1'
    modes = {m['label']: m for m in report['modes']}
    assert set(modes) == {'antisymmetric 1', 'symmetric 1', 'antisymmetric 2', 'symmetric 2'}
    for a in msm.analyse_modes(P, 2):
        m = modes[a.mode.label]
        assert m['omega'] == pytest.approx(a.omega, rel=1e-12)
        assert m['omega_rad_per_s'] == pytest.approx(a.omega * P.Omega, rel=1e-12)
        assert m['uc'] == pytest.approx(a.uc, rel=1e-12)
        assert m['damping_ratio'] == pytest.approx(a.damping_ratio, rel=1e-12)
    q = report['quasi_steady']
    assert q['valid'] == (q['ratio'] >= q['min_ratio'])
    assert q['shedding_frequency_hz'] == pytest.approx(P.strouhal * crit.Uc / P.width)


def test_analyze_json_against_the_paper(report):
    modes = {m['label']: m for m in report['modes']}
    a, s = modes['antisymmetric 1'], modes['symmetric 1']
    # Table 1, printed to 2 decimals (uc) and 1 decimal (damping, %)
    assert round(a['uc'], 2) == 0.70 and round(s['uc'], 2) == 1.05
    assert round(100 * a['damping_ratio'], 1) == 1.5
    assert round(100 * s['damping_ratio'], 1) == 1.3
    assert a['omega'] == pytest.approx(8.77, rel=2e-3)
    assert s['omega'] == pytest.approx(15.61, rel=2e-3)
    # Uc: paper 34.13 / 51.3 m/s; its rounded rho2 and ce move ours by 0.2 % / 0.4 %
    assert a['Uc_m_per_s'] == pytest.approx(34.13, rel=2.5e-3)
    assert s['Uc_m_per_s'] == pytest.approx(51.3, rel=5e-3)
    # omega [rad/s]: the paper's 2.12 is not 8.77 * Omega = 2.20 (its own inputs); we
    # print omega * Omega and the 3.8 % difference, and trust that
    assert a['omega_rad_per_s'] == pytest.approx(2.20, abs=0.005)
    assert s['omega_rad_per_s'] == pytest.approx(3.91, abs=0.015)
    g = report['dimensionless']
    for key, paper, rel in (('rho2', 0.023997, 5e-3), ('Lambda2', 1161.79, 2e-3),
                            ('b1', -0.386264, 1e-3), ('b3', -54.5443, 1e-4),
                            ('b5', 4978.17, 1e-4), ('eta_b', 0.0011, 5e-3),
                            # printed to 2 significant digits
                            ('eta_c', 0.000056, 2e-2),
                            # 0.223 is the sum of the rounded 0.20 + 0.023; inputs: 0.2263
                            ('ce', 0.223, 2e-2)):
        assert g[key] == pytest.approx(paper, rel=rel), key
    # a+ just past uc: "about 1 % of the span (of the order of 2 m)"
    assert report['critical']['a_plus_past_uc'] == pytest.approx(0.01, rel=0.02)
    assert report['critical']['a_plus_past_uc_m'] == pytest.approx(1.95, rel=0.02)
    # Sec. 6.1: ns = 1.02 Hz at Uc
    assert report['quasi_steady']['shedding_frequency_hz'] == pytest.approx(1.02, abs=0.01)
    # the side-by-side rows are what they claim to be
    rows = {r['key']: r for r in report['paper']}
    for key in ('rho2', 'Lambda2', 'b1', 'b3', 'b5', 'eta_b', 'eta_c', 'ce',
                'antisymmetric_1.uc', 'antisymmetric_1.Uc_m_per_s', 'symmetric_1.omega',
                'antisymmetric_1.omega_rad_per_s', 'quasi_steady.shedding_frequency_hz'):
        r = rows[key]
        assert r['rel_diff'] == pytest.approx((r['ours'] - r['paper']) / abs(r['paper']))
    assert rows['antisymmetric_1.Uc_m_per_s']['paper'] == 34.13
    assert rows['antisymmetric_1.omega_rad_per_s']['rel_diff'] == pytest.approx(0.038,
                                                                                abs=0.002)
    # Appendix A calibration (bridge_sim.calibration) reproduces the paper's coefficients
    cal = report['calibration']
    assert round(cal['eta_b'], 4) == 0.0011 and round(cal['ce_b'], 2) == 0.20
    assert round(cal['eta_c'], 6) == 0.000056 and round(cal['ce_c'], 3) == 0.023


@pytest.mark.parametrize('content, needle', [
    (None, 'cannot read bridge file'),
    ('bridge:\n  span: 195.0\n  spam: 3.0\n', 'spam'),
    ('bridge:\n  EbIb: -2.4e9\n', 'EbIb'),
])
def test_analyze_bad_config_exits_2_naming_the_problem(tmp_path, content, needle):
    path = tmp_path / 'bridge.yaml'
    if content is not None:
        path.write_text(content)
    res = _run('analyze', '--config', str(path))
    assert res.returncode == 2
    assert needle in res.stderr
    assert str(path) in res.stderr
    assert 'Traceback' not in res.stderr
    assert res.stdout == ''


def test_validate_quick_writes_tables_and_plots_that_agree(tmp_path):
    res = _run('validate', '--quick', '--out', str(tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'validate: PASS' in res.stdout
    assert '[ 1/' in res.stderr  # one progress line per run
    for name in ('fd_vs_msm.csv', 'regimes.csv', 'regime_histories.csv'):
        assert (tmp_path / name).stat().st_size > 0
    for name in ('bifurcation.png', 'regimes.png'):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000
    crit = msm.critical_mode(P)
    with (tmp_path / 'fd_vs_msm.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 3
    us = sorted(float(r['u']) for r in rows)
    assert us[0] == pytest.approx(0.55) and us[-1] == pytest.approx(0.90)  # Fig. 5d range
    for r in rows:
        u = float(r['u'])
        a_plus = crit.a_plus(u)
        assert float(r['msm_a_plus']) == pytest.approx(a_plus, rel=1e-8)
        assert float(r['fd_a']) == pytest.approx(a_plus, rel=5e-3)
        assert float(r['fd_a_m']) == pytest.approx(float(r['fd_a']) * P.span, rel=1e-5)
        assert r['outcome'] == 'cycle' and r['ok'] == '1'
    with (tmp_path / 'regimes.csv').open() as fh:
        regimes = {r['case']: r for r in csv.DictReader(fh)}
    assert set(regimes) == {'a', 'b-small', 'b-large', 'c'}
    assert [regimes[k]['msm_regime'] for k in ('a', 'b-small', 'c')] == [
        'stable', 'bistable', 'galloping']
    for r in regimes.values():
        assert r['outcome'] == r['expected'], r
        if r['expected'] == 'cycle':
            assert float(r['fd_final_a_m']) == pytest.approx(float(r['msm_steady_a_m']),
                                                             rel=5e-3)
        else:
            assert float(r['fd_final_a_m']) < 1e-2 * float(r['a0_m'])
    with (tmp_path / 'regime_histories.csv').open() as fh:
        hist = list(csv.DictReader(fh))
    assert {h['case'] for h in hist} == set(regimes)
    assert all(math.isfinite(float(h['q_m'])) for h in hist[:: max(1, len(hist) // 500)])


def test_analyze_another_bridge_has_no_paper_column(tmp_path):
    path = tmp_path / 'longer.yaml'
    path.write_text(_bridge_file(span=300.0, sag=30.0))
    res = _run('analyze', '--json', '--config', str(path), '--modes', '1')
    assert res.returncode == 0, res.stderr
    r = _strict_json(res.stdout)
    assert r['is_case_study'] is False and r['paper'] is None
    assert r['critical']['bifurcation'] == 'subcritical'
    assert [m['label'] for m in r['modes']] == ['antisymmetric 1', 'symmetric 1']
    p = BridgeParams(span=300.0, sag=30.0)
    assert r['critical']['Uc_m_per_s'] == pytest.approx(msm.critical_mode(p).Uc, rel=1e-12)


def test_validate_fails_with_exit_1_when_fd_misses_msm():
    # dt = 0.04: omega dt = 0.35, the amplitude error is about -1.1 % (bound (omega dt)^4
    # = 1.5 %), past the 0.5 % tolerance: a warning first, then FAIL and exit 1
    res = _run('validate', '--quick', '--dt', '0.04')
    assert res.returncode == 1, res.stdout + res.stderr
    assert 'validate: FAIL' in res.stdout and 'FAIL' in res.stdout.split('Regimes')[0]
    assert 'coarse for this bridge' in res.stderr


def test_validate_blames_the_step_when_the_fd_is_not_converged():
    # the full run's discretisation check: at dt = 0.04 the FD's own step error is about
    # -1 % against its dt -> 0 limit (exact FD orbits): FAIL, exit 1, naming the step
    res = _run('validate', '--dt', '0.04', timeout=300)
    assert res.returncode == 1, res.stdout[-3000:] + res.stderr[-2000:]
    fails = res.stdout.split('validate: FAIL')[1]
    assert 'discretisation: u = 0.5500' in fails and 'time step is too coarse' in fails
    assert 'Discretisation check' in res.stdout


def test_validate_passes_a_converged_light_deck_with_a_warning_on_the_msm():
    # issue 30.3: on a light deck (mass ratio 100, tests/data/light_deck.yaml) the FD is
    # converged (its step error <= 0.0004 % of its dt -> 0 limit) and the first-order MSM
    # sits 0.52 % below it at the highest winds, where eps = 0.22: a property of the
    # theory, so PASS (exit 0) with WARN lines that say so and give eps
    cfg = Path(__file__).parent / 'data' / 'light_deck.yaml'
    res = _run('validate', '--config', str(cfg), timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    warns = [ln for ln in res.stdout.splitlines() if ln.startswith('validate: WARN model')]
    assert warns and all('first-order MSM a+ is' in w and 'eps = 0.2' in w for w in warns)
    assert 'validate: PASS with' in res.stdout
    disc = res.stdout.split('Discretisation check')[1].split('Regimes')[0]
    assert disc.count('OK    u =') == 3


def test_validate_refuses_a_step_past_the_cliff():
    # issue 13.2: at dt = 0.1 validate used to accept a -17 % error
    res = _run('validate', '--quick', '--dt', '0.1')
    assert res.returncode == 2 and 'too large for this bridge' in res.stderr
    assert 'Traceback' not in res.stderr


@pytest.mark.parametrize('name', ['long_span', 'stiff_deck', 'symmetric_critical',
                                  'supercritical', 'paper_dimensionless'])
def test_validate_quick_passes_on_the_test_bridges(name):
    # issue 13 "done when": with its defaults (dt following the bridge) on each bridge
    cfg = Path(__file__).parent.parent / 'bridge_sim' / 'config' / f'{name}.yaml'
    res = _run('validate', '--quick', '--config', str(cfg), timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert 'validate: PASS' in res.stdout


def test_analyze_reports_every_kind_without_traceback(tmp_path):
    cases = {'supercritical': dict(A3=200.0, A5=2e4),
             'supercritical with fold': dict(A3=200.0, A5=-2e4),
             'unbounded': dict(A5=-44744.21), 'subcritical': {}}
    for kind, changes in cases.items():
        path = tmp_path / 'k.yaml'
        path.write_text(_bridge_file(**changes))
        res = _run('analyze', '--json', '--config', str(path))
        assert res.returncode == 0, res.stderr
        c = _strict_json(res.stdout)['critical']
        assert c['bifurcation'] == kind
        assert (c['u_star'] is None) == (kind != 'subcritical')
        assert (c['fold_u'] is not None) == (kind == 'supercritical with fold')
        text = _run('analyze', '--config', str(path)).stdout
        assert ('no turning point' in text) == kind.startswith('supercritical'), kind


def test_analyze_paper_dimensionless_file():
    cfg = Path(__file__).parent.parent / 'bridge_sim' / 'config' / 'paper_dimensionless.yaml'
    res = _run('analyze', '--json', '--config', str(cfg))
    assert res.returncode == 0, res.stderr
    r = _strict_json(res.stdout)
    assert r['is_dimensionless'] is True and r['paper'] is not None
    rows = {row['key']: row for row in r['paper']}
    # the groups are the paper's (exactly) and so are omega~ 8.77 / 15.61 (2 decimals)
    assert rows['rho2']['rel_diff'] == 0.0 and rows['b5']['rel_diff'] == 0.0
    assert round(rows['antisymmetric_1.omega']['ours'], 2) == 8.77
    assert round(rows['symmetric_1.omega']['ours'], 2) == 15.61
    ce = {v['ce']: v for v in r['ce_variants']}
    assert round(ce[0.2263]['antisymmetric_1.uc'], 2) == 0.70
    assert ce[0.2263]['antisymmetric_1.Uc_m_per_s'] == pytest.approx(34.13, abs=0.01)
    assert round(ce[0.223]['antisymmetric_1.uc'], 2) == 0.69
    text = _run('analyze', '--config', str(cfg)).stdout
    assert 'ce = 0.223' in text and 'ce = 0.2263' in text


@pytest.mark.parametrize('content', [
    b'bridge:\n  span: 300\n',  # issue 12.6: 17 fields were taken from the case study
    b'a: &a ["x","x","x"]\nb: &b [*a,*a,*a]\nc: [*b,*b,*b]\n',  # alias bomb, 12.7
    b'\x00\x01\x02binary', 'span: caf\xe9'.encode('latin-1'), b'[' * 3000,
])
def test_hostile_bridge_files_exit_2_in_one_line(tmp_path, content):
    path = tmp_path / 'h.yaml'
    path.write_bytes(content)
    for cmd in ('analyze', 'validate'):
        res = _run(cmd, '--config', str(path))
        assert res.returncode == 2, (cmd, res.stderr)
        assert 'Traceback' not in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_validate_out_must_be_a_directory():
    res = _run('validate', '--quick', '--out', '/dev/null')
    assert res.returncode == 2 and 'not a directory' in res.stderr
    assert 'Traceback' not in res.stderr


def test_validate_refuses_a_bridge_without_a_stable_cycle(tmp_path):
    path = tmp_path / 'explosive.yaml'
    path.write_text(_bridge_file(A5=-44744.21))  # d5 > 0: the quintic term never saturates
    res = _run('validate', '--quick', '--config', str(path))
    assert res.returncode == 2
    assert 'no stable limit cycle' in res.stderr and 'Traceback' not in res.stderr


HUGE = '9' * 5000  # int() of it works, but an error echoing it is a 5000-character line


@pytest.mark.parametrize('argv, option', [
    (['analyze', '--modes', HUGE], '--modes'),
    (['analyze', '--modes', '3.0'], '--modes'),
    (['validate', '--quick', '--n-intervals', HUGE], '--n-intervals'),
    (['validate', '--quick', '--dt', '5e-324'], '--dt'),  # subnormal: int(inf) steps
    (['validate', '--quick', '--dt', '1e-300'], '--dt'),  # int of 1e300 steps
    (['validate', '--quick', '--dt', '9e-6'], '--dt'),  # just under the 1e-5 bound
])
def test_hostile_numbers_are_refused_in_one_short_line(argv, option):
    res = _run(*argv)
    assert res.returncode == 2 and 'Traceback' not in res.stderr, res.stderr[-2000:]
    errors = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
    assert len(errors) == 1 and option in errors[0]
    assert len(errors[0]) <= 200, len(errors[0])  # the value's echo is cut (ECHO_LIMIT 60)
    assert res.stdout == ''


@pytest.mark.parametrize('kind', ['dangling', 'loop'])
def test_validate_out_symlink_to_nowhere_is_refused_first(tmp_path, kind):
    link = tmp_path / 'out'
    if kind == 'dangling':
        link.symlink_to(tmp_path / 'missing')
    else:
        link.symlink_to(link)  # a loop: out -> out
    res = _run('validate', '--quick', '--out', str(link))
    assert res.returncode == 2 and 'Traceback' not in res.stderr, res.stderr[-2000:]
    assert len(res.stderr.strip().splitlines()) == 1 and 'symbolic link' in res.stderr
    assert res.stdout == ''  # refused before the run (it prints the sweep table)
    assert not (tmp_path / 'missing').exists()


def test_validate_out_never_overwrites_an_earlier_run_without_force(tmp_path):
    """Issue 12.9: `validate --out` used to overwrite the files of an earlier run."""
    out = tmp_path / 'out'
    out.mkdir()
    old = out / 'fd_vs_msm.csv'
    old.write_text('an earlier run\n')
    res = _run('validate', '--quick', '--out', str(out))
    assert res.returncode == 2 and 'Traceback' not in res.stderr, res.stderr[-2000:]
    assert 'fd_vs_msm.csv' in res.stderr and '--force' in res.stderr
    assert res.stdout == '' and old.read_text() == 'an earlier run\n'  # refused first
    (out / 'regimes.png').symlink_to(tmp_path / 'elsewhere.png')
    res = _run('validate', '--quick', '--out', str(out), '--force')
    assert res.returncode == 2 and 'symbolic link' in res.stderr
    (out / 'regimes.png').unlink()
    res = _run('validate', '--quick', '--out', str(out), '--force')
    assert res.returncode == 0, res.stderr[-2000:]
    assert old.read_text().startswith('u,U_m_per_s')  # replaced with --force
