"""Turbulent sweeps (``sweep --turbulence I --seeds K --duration T``): the members'
turbulence input, their outcomes, the fragility table and PNG, bit-identical results
across chunkings and engines (threads and a real distributed.LocalCluster on
127.0.0.1), and bad input refused in one line before any work.

References: the plain ``TurbulentWind`` (the node's) for the shared field; the galloping
level from the MSM's closed-form cycles; the Wilson interval as the roots of its
defining quadratic (numpy.roots), not the closed form the code uses.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_sim.cli.main import main as cli_main
from bridge_sim.ensemble import execute
from bridge_sim.ensemble.fragility import Z95, fragility, wilson
from bridge_sim.ensemble.grid import Plan, variants_from_vary
from bridge_sim.ensemble.members import BUFFETING, GALLOPING, OUTCOMES
from bridge_sim.ensemble.outputs import read_members
from bridge_sim.ensemble.turbulent import gallop_level, shared_wind
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.physics.wind.buffeting import buffeting_input
from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulentWind

P = BridgeParams()
CRIT = critical_mode(P)
N, DT = 16, 0.02  # small and quick; the scheme is the same at any N and dt
COLS = ('outcome', 'amplitude_m', 'steps', 'seed', 'time_to_gallop_s', 'max_amplitude_m')


def plan_of(winds=(22.0, 31.0, 40.0), seeds=3, duration=600.0, amps=(0.0,)):
    return Plan(tuple(winds), tuple(amps), tuple(variants_from_vary(P, [])), 'critical', N,
                DT, None, seed=5, turbulence=0.15, seeds=seeds, duration_s=duration)


def run(plan, tmp, chunk, client=None, **kw):
    cache = execute.Cache(tmp, plan, chunk)
    results, failed = execute.run_plan(plan, chunk, cache, client=client, progress=False,
                                       **kw)
    assert not failed
    return execute.assemble(plan, chunk, results)


def same(a, b):
    for k in COLS:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == 'f'), k


def test_shared_field_is_the_nodes_field_bit_for_bit():
    """Members of one seed share a field that keeps its blocks; read at any distances,
    in any order, it gives the node's TurbulentWind values exactly."""
    tp = TurbulenceParams(intensity=0.15, seed=9)
    plain = TurbulentWind(tp, N, P.span)
    kept = shared_wind(tp, N, P.span)
    dt_s = DT / P.Omega
    u = P.u_from_U(31.0)
    for x0 in (0.0, 9000.0, 310.0, 20000.0, 7100.5):  # out of order, across blocks
        a = buffeting_input(plain, u, x0, 300, dt_s, P.velocity_scale, P.b1)
        b = buffeting_input(kept, u, x0, 300, dt_s, P.velocity_scale, P.b1)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_members_gallop_where_the_msm_allows_it(tmp_path):
    plan = plan_of()
    cols = run(plan, tmp_path, 64)
    iv, iw, ia = plan.members()
    out = cols['outcome']
    assert set(out) <= {GALLOPING, BUFFETING}
    below = iw == 0  # 22 m/s < U* = 26.0 m/s: no stable cycle, never galloping
    assert np.all(out[below] == BUFFETING) and np.all(np.isnan(cols['time_to_gallop_s'][below]))
    above = iw == 2  # 40 m/s > Uc: rest is unstable; within 600 s every seed gallops
    assert np.all(out[above] == GALLOPING)
    level = gallop_level(CRIT, P.u_from_U(40.0)) * P.span
    ap = float(CRIT.branches(P.u_from_U(40.0))[0][0]) * P.span
    assert math.isclose(level, 0.5 * ap, rel_tol=1e-12)  # no a- above Uc
    t = cols['time_to_gallop_s'][above]
    assert np.all((t > 0) & (t <= 600.0))
    assert np.all(cols['max_amplitude_m'][above] >= level)
    # galloped members end near a+ (N = 16, 600 s: within 5 %)
    assert np.all(np.abs(cols['amplitude_m'][above] / ap - 1) <= 0.05)
    # seeds: base 5, members of seed s share it at every wind
    assert sorted(set(cols['seed'])) == [5, 6, 7]
    for s in (5, 6, 7):
        assert np.sum(cols['seed'] == s) == len(plan.winds)
    # buffeting below U* is small, far from a-
    assert np.all(cols['max_amplitude_m'][below] < 0.5)


@pytest.mark.slow
def test_identical_whatever_the_chunking_and_the_engine(tmp_path):
    distributed = pytest.importorskip('distributed')
    plan = plan_of(winds=(30.0, 34.0, 38.0), seeds=3, duration=400.0)
    ref = run(plan, tmp_path / 'a', 64, jobs=1)
    same(ref, run(plan, tmp_path / 'b', 2, jobs=2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        same(ref, run(plan, tmp_path / 'c', 3, client=client))


def _wilson_roots(k, n, z=Z95):
    """(p_hat - p)^2 = z^2 p (1 - p) / n, solved for p."""
    ph = k / n
    c = z * z / n
    r = np.roots([1 + c, -(2 * ph + c), ph * ph])
    return float(min(r.real)), float(max(r.real))


@pytest.mark.parametrize('k, n', [(0, 32), (1, 32), (16, 32), (31, 32), (32, 32), (3, 7)])
def test_wilson_interval(k, n):
    lo, hi = wilson(k, n)
    rlo, rhi = _wilson_roots(k, n)
    assert math.isclose(lo, max(0.0, rlo), abs_tol=1e-12)
    assert math.isclose(hi, min(1.0, rhi), abs_tol=1e-12)
    assert lo <= k / n <= hi


def test_wilson_is_exact_at_the_ends_for_every_seed_count():
    """n = 1..100 and every k: exactly 0 below at k = 0 and 1 above at k = n (the closed
    form left 1.4e-17 at P = 0 for 24 seeds, and 1 - 1e-16 at P = 1 for 10: the interval
    then excluded its estimate and the plot's error bars were negative), inside [0, 1],
    containing k/n, and otherwise the quadratic's roots to 1e-12 (rounding of a closed
    form of O(1) terms)."""
    for n in range(1, 101):
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            p = k / n
            assert 0.0 <= lo <= p <= hi <= 1.0, (k, n, lo, hi)
            rlo, rhi = _wilson_roots(k, n)
            assert (lo == 0.0) if k == 0 else math.isclose(lo, rlo, abs_tol=1e-12), (k, n)
            assert (hi == 1.0) if k == n else math.isclose(hi, rhi, abs_tol=1e-12), (k, n)
    assert all(map(math.isnan, wilson(0, 0)))  # no members, no interval
    with pytest.raises(ValueError):
        wilson(5, 4)


@pytest.mark.parametrize('seeds', [3, 10, 13, 24, 27, 48])
def test_fragility_plot_draws_p_0_and_1(tmp_path, seeds):
    """The seed counts the issue saw crash the plot (at P = 0: 3, 24, 48; at P = 1: 10,
    13, 27): a column with nobody galloping at the first wind and everybody at the
    second gives rows with exact ends, and fragility.png is drawn."""
    from bridge_sim.ensemble.fragility import plot_fragility

    plan = plan_of(winds=(22.0, 40.0), seeds=seeds, duration=60.0)
    iv, iw, ia = plan.members()
    out = np.where(iw == 0, BUFFETING, GALLOPING)
    rows = fragility(plan, {'outcome': out})
    assert rows[0]['probability'] == 0.0 and rows[0]['ci95_low'] == 0.0
    assert rows[1]['probability'] == 1.0 and rows[1]['ci95_high'] == 1.0
    assert rows[0]['ci95_high'] > 0.0 and rows[1]['ci95_low'] < 1.0
    png = plot_fragility(tmp_path, plan, rows)
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_fragility_rows_count_the_members(tmp_path):
    plan = plan_of(winds=(22.0, 40.0), seeds=4, duration=400.0)
    cols = run(plan, tmp_path, 64)
    rows = fragility(plan, cols)
    assert [r['wind_m_per_s'] for r in rows] == [22.0, 40.0]
    iv, iw, ia = plan.members()
    for w, r in enumerate(rows):
        k = int(np.sum(cols['outcome'][iw == w] == GALLOPING))
        assert r['members'] == 4 and r['galloped'] == k and r['probability'] == k / 4
        assert r['ci95_low'] <= r['probability'] <= r['ci95_high']
    assert rows[0]['probability'] == 0.0 and rows[1]['probability'] == 1.0
    assert math.isclose(rows[0]['msm_Uc_m_per_s'], CRIT.Uc, rel_tol=1e-12)


def test_cli_writes_members_fragility_and_png(tmp_path, capsys):
    out = tmp_path / 'frag'
    rc = cli_main(['sweep', '--out', str(out), '--wind', '22:40:2', '--turbulence', '0.15',
                   '--seeds', '2', '--duration', '300', '--n-intervals', str(N), '--dt',
                   str(DT), '--no-progress'])
    assert rc == 0, capsys.readouterr().err
    t = read_members(out / 'members.parquet')
    assert {'turbulence_intensity', 'seed', 'time_to_gallop_s', 'max_amplitude_m'} <= set(t)
    assert len(t['seed']) == 4 and set(t['turbulence_intensity']) == {0.15}
    for o, tg in zip(t['outcome'], t['time_to_gallop_s']):
        assert (tg is None) == (o == 'buffeting')  # null when it never galloped
    lines = (out / 'fragility.csv').read_text().splitlines()
    assert lines[0].split(',')[:3] == ['variant', 'initial_amplitude_m', 'wind_m_per_s']
    assert len(lines) == 3 and 'ci95_low' in lines[0] and 'ci95_high' in lines[0]
    assert (out / 'fragility.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert set(t['outcome']) <= {OUTCOMES[GALLOPING], OUTCOMES[BUFFETING]}


@pytest.mark.slow
def test_a_plot_that_fails_keeps_the_data_and_says_so_in_one_line(tmp_path, capsys):
    """The figure is written last: when it cannot be (here a real full disk: a tmpfs that
    holds the data, about 10 kB, but not the 50 kB PNG; a directory in its place is now
    refused before any work, issue 31.7), members.parquet, fragility.csv and sweep.json
    with its summary are there, the error is one line naming the figure and what to do,
    exit 1; the rerun (from the cached chunks, copied where there is room) draws it."""
    import json
    import shutil

    from support import disk

    out = tmp_path / 'frag'
    argv = ['sweep', '--wind', '22:40:2', '--turbulence', '0.15', '--seeds', '2',
            '--duration', '100', '--n-intervals', str(N), '--dt', str(DT), '--no-progress']
    with disk.small_disk(out, '40k') as how:
        if how != 'tmpfs':
            pytest.skip('mounting a small tmpfs needs root (the CI machine has it)')
        rc = cli_main(argv + ['--out', str(out)])
        cap = capsys.readouterr()
        assert rc == 1
        err = [ln for ln in cap.err.splitlines() if ln.strip()]
        assert len(err) == 1 and err[0].startswith('bridge-sim sweep: error: fragility.png'), err
        assert 'rerun' in err[0] and 'fragility.csv' in err[0]
        assert not (out / 'fragility.png').exists()
        assert len((out / 'fragility.csv').read_text().splitlines()) == 3
        assert len(read_members(out / 'members.parquet')['seed']) == 4
        doc = json.loads((out / 'sweep.json').read_text())
        assert doc['summary']['members'] == 4
        assert 'fragility.png' in doc['summary']['plot_error']
        room = tmp_path / 'room'
        shutil.copytree(out, room)
    assert cli_main(argv + ['--out', str(room)]) == 0
    # turbulent chunks (outcome codes galloping 6, buffeting 7) are resumed, not redone
    assert 'damaged' not in capsys.readouterr().err
    assert (room / 'fragility.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'plot_error' not in json.loads((room / 'sweep.json').read_text())['summary']


@pytest.mark.parametrize('argv, words', [
    (['--turbulence', '0'], ['--turbulence', '(0, 1]']),
    (['--turbulence', '1.5'], ['--turbulence']),
    (['--turbulence', 'nan'], ['--turbulence']),
    (['--turbulence', '0.1', '--seeds', '0'], ['--seeds']),
    (['--turbulence', '0.1', '--seeds', '-3'], ['--seeds']),
    (['--turbulence', '0.1', '--duration', '0'], ['--duration']),
    (['--seeds', '4'], ['--seeds needs --turbulence']),
    (['--duration', '60'], ['--duration needs --turbulence']),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    out = tmp_path / 'out'
    try:
        rc = cli_main(['sweep', '--out', str(out), *argv])
    except SystemExit as exc:  # argparse's own type checks (after the usage line)
        rc = exc.code
    assert rc == 2
    err = [ln for ln in capsys.readouterr().err.splitlines()
           if ln.startswith('bridge-sim sweep: error:')]
    assert len(err) == 1, err
    for w in words:
        assert w in err[0], (w, err)
    assert not out.exists()
