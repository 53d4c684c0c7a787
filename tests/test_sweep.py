"""bridge-sim sweep: input checks, outcomes against the MSM, bit-identical results across
chunkings and engines (threads and a real distributed.LocalCluster on 127.0.0.1),
resume from the chunk cache, and a worker killed in the middle of a chunk.
"""
from __future__ import annotations

import os
import signal
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.cli.main import main as cli_main
from bridge_sim.ensemble import execute, outputs
from bridge_sim.ensemble.grid import Plan, SweepError, variants_from_vary
from bridge_sim.ensemble.members import MISSING, OUTCOMES
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

pytestmark = pytest.mark.slow

P = BridgeParams()
CRIT = critical_mode(P)
# small and quick: N = 16, dt = 0.02 (the scheme is the same at any N and dt)
N_SMALL, DT_SMALL = 16, 0.02


def small_plan(winds=(30.0, 32.0, 40.0), amps=(0.2, 1.0, 2.5), max_time=1500.0) -> Plan:
    return Plan(tuple(winds), tuple(amps), tuple(variants_from_vary(P, [])), 'critical',
                N_SMALL, DT_SMALL, max_time)


def run(plan, tmp, chunk, client=None, **kw):
    cache = execute.Cache(tmp, plan, chunk)
    results, failed = execute.run_plan(plan, chunk, cache, client=client, progress=False,
                                       **kw)
    return execute.assemble(plan, chunk, results), failed


def same(a: dict, b: dict):
    for k in ('outcome', 'amplitude_m', 'settle_time_s', 'other_modes_fraction', 'steps',
              'seed'):
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == 'f'), k


# --- bad input: one line, exit 2, before any work -----------------------------------------
@pytest.mark.parametrize('argv, words', [
    (['--wind', '45:25:5'], ['--wind', 'inverted']),
    (['--wind', '25:45:1'], ['--wind', 'COUNT']),
    (['--wind', '25:45'], ['--wind', 'START:STOP:COUNT']),
    (['--wind', '0:45:5'], ['--wind', 'out of range']),
    (['--amplitude', '0.1:300:4'], ['--amplitude', 'out of range']),
    (['--vary', 'stiffness=1:2:3'], ['unknown bridge parameter', "'stiffness'"]),
    (['--vary', 'ce_b=-10:20:4'], ['ce_b', 'outside its range']),
    (['--vary', 'ce_b'], ['NAME=START:STOP:COUNT']),
    (['--mode', 'torsional 1'], ['--mode']),
    (['--scheduler', 'local:0'], ['--scheduler', 'local:N']),
    (['--scheduler', 'udp://x:1'], ['--scheduler']),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    out = tmp_path / 'out'
    assert cli_main(['sweep', '--out', str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith('bridge-sim sweep: error:'), err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()  # nothing was started


@pytest.mark.parametrize('argv', [
    # the product of three --vary of 10000 values each (1e12 bridges): refused by
    # arithmetic, before one bridge of it is built (it used to take 23 GB and be killed)
    ['--vary', 'ce_b=40:80:10000', '--vary', 'mb=900:950:10000', '--vary', 'sag=10:20:10000'],
    ['--wind', '25:45:10000', '--vary', 'ce_b=40:80:10000'],
    ['--wind', '25:45:100', '--amplitude', '0.1:1:100', '--vary', 'ce_b=40:80:1000'],
    ['--wind', '25:45:100', '--turbulence', '0.1', '--seeds', '1000', '--vary',
     'ce_b=40:80:100'],
])
def test_a_product_too_large_is_refused_before_it_is_built(tmp_path, capsys, argv,
                                                           monkeypatch):
    import bridge_sim.ensemble.grid as G

    built = []
    real = G.Variant.__init__

    def counting(self, *a, **k):
        built.append(1)
        real(self, *a, **k)

    monkeypatch.setattr(G.Variant, '__init__', counting)
    out = tmp_path / 'out'
    assert cli_main(['sweep', '--out', str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith('bridge-sim sweep: error:'), err
    assert 'members' in err and f'more than {G.MAX_MEMBERS}' in err and '--vary' in err, err
    assert not built and not out.exists()


def test_unreachable_scheduler_fails_fast(tmp_path, capsys):
    with socket.socket() as s:  # a port on loopback that nothing listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    out = tmp_path / 'out'
    t0 = time.monotonic()
    assert cli_main(['sweep', '--out', str(out), '--scheduler',
                     f'tcp://127.0.0.1:{port}']) == 2
    assert time.monotonic() - t0 < 60  # bounded by the connect timeout, not the sweep
    err = capsys.readouterr().err
    assert 'cannot reach the Dask scheduler' in err and str(port) in err
    assert not (out / 'chunks').exists()


def test_a_different_plan_in_the_same_directory_is_refused(tmp_path):
    execute.Cache(tmp_path, small_plan(), 4).open()
    with pytest.raises(SweepError, match='different sweep'):
        execute.Cache(tmp_path, small_plan(amps=(0.2, 1.0)), 4)


# --- physics of the outcomes ---------------------------------------------------------------
def test_outcomes_follow_the_msm_basins(tmp_path):
    # bistable winds (u* < u < uc): starts well below a- rest, well above it gallop to a+;
    # past uc every start gallops. Margins of at least 40 % of a- from the separatrix
    # cover the FD-vs-MSM difference of a- at N = 16 (a few percent).
    winds = (30.0, 32.0, 40.0)
    plan = small_plan(winds=winds, amps=(0.2, 1.0, 2.5))
    cols, failed = run(plan, tmp_path, 4)
    assert not failed
    oc = cols['outcome'].reshape(3, 3)
    for w, U in enumerate(winds):
        ap, am = (float(b[0]) * P.span for b in CRIT.branches(P.u_from_U(U)))
        for k, a0 in enumerate(plan.amplitudes):
            if np.isfinite(am) and a0 < 0.6 * am:
                assert OUTCOMES[oc[w, k]] == 'rest', (U, a0)
            elif not np.isfinite(am) or a0 > 1.4 * am:
                assert OUTCOMES[oc[w, k]] == 'cycle', (U, a0)
                amp = cols['amplitude_m'].reshape(3, 3)[w, k]
                # FD (N = 16) against the first-order MSM a+: the grid's O(N^-2) error
                # in the mode and frequency (about 1 % at N = 16); 3 % bounds it
                assert abs(amp - ap) <= 0.03 * ap, (U, a0, amp, ap)
    rows = outputs.separatrix(plan, cols)
    # the grid brackets the MSM a- at both bistable winds (0.2 < a- < 1.0 m there)
    for r in rows[:2]:
        assert r['a_minus_lo_m'] < r['msm_a_minus_m'] < r['a_minus_hi_m'], r


# --- identical whatever the chunking and the engine ---------------------------------------
def test_threads_and_local_cluster_give_identical_results(tmp_path):
    distributed = pytest.importorskip('distributed')
    plan = small_plan()
    ref, failed = run(plan, tmp_path / 'a', 9, jobs=1)
    assert not failed
    threads, _ = run(plan, tmp_path / 'b', 2, jobs=2)
    same(ref, threads)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        dask_cols, failed = run(plan, tmp_path / 'c', 4, client=client)
    assert not failed
    same(ref, dask_cols)
    assert set(OUTCOMES[o] for o in ref['outcome']) >= {'rest', 'cycle'}


def test_rerun_does_only_the_missing_chunks(tmp_path):
    plan = small_plan(winds=(30.0, 40.0), amps=(0.2, 2.5))
    first, _ = run(plan, tmp_path, 1)
    (tmp_path / 'chunks' / '00002.npz').unlink()
    ran = []
    again, _ = run(plan, tmp_path, 1, on_chunk=ran.append)
    assert ran == [2]
    same(first, again)


def test_cli_writes_the_table_map_and_separatrix(tmp_path, capsys):
    out = tmp_path / 'o'
    argv = ['sweep', '--out', str(out), '--wind', '30:40:2', '--amplitude', '0.2:2.5:2',
            '--n-intervals', str(N_SMALL), '--dt', str(DT_SMALL), '--max-time', '1500',
            '--chunk-size', '3', '--vary', 'ce_b=50:60:2', '--no-progress']
    assert cli_main(argv) == 0
    table = outputs.read_members(out / 'members.parquet')
    assert len(table['outcome']) == 8
    for col in ('wind_m_per_s', 'initial_amplitude_m', 'outcome', 'amplitude_m',
                'settle_time_s', 'ce_b'):
        assert col in table
    assert set(table['outcome']) <= set(OUTCOMES) - {'missing'}
    assert sorted(set(table['ce_b'])) == [50.0, 60.0]
    png = (out / 'basin_map.png').read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n'
    sep = (out / 'separatrix.csv').read_text().splitlines()
    assert sep[0].startswith('variant,wind_m_per_s,a_minus_lo_m') and len(sep) == 1 + 4


# --- a worker that dies ---------------------------------------------------------------------
def _kill_a_busy_worker(client, stop: threading.Event, killed: list):
    pids = client.run(os.getpid)  # worker address -> pid
    while not stop.is_set() and not killed:
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy and busy[0] in pids:
            time.sleep(0.3)  # inside the chunk
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])
        time.sleep(0.05)


@pytest.mark.parametrize('allowed_failures, expect_missing', [(3, False), (0, True)])
def test_killed_worker_loses_only_its_chunk(tmp_path, allowed_failures, expect_missing):
    distributed = pytest.importorskip('distributed')
    import dask

    plan = small_plan(winds=(30.0, 40.0), amps=(0.2, 1.0, 2.5), max_time=3000.0)
    ref, _ = run(plan, tmp_path / 'ref', 3)
    with dask.config.set({'distributed.scheduler.allowed-failures': allowed_failures}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     host='127.0.0.1', dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        stop, killed = threading.Event(), []
        th = threading.Thread(target=_kill_a_busy_worker, args=(client, stop, killed))
        th.start()
        try:
            cols, failed = run(plan, tmp_path / 'dask', 3, client=client,
                               retries=0 if expect_missing else 2)
        finally:
            stop.set()
            th.join()
    assert killed, 'no worker was busy long enough to be killed'
    if not expect_missing:
        assert not failed
        same(ref, cols)
        return
    # the killed chunk is missing, the other one complete and identical to the reference
    assert len(failed) == 1
    miss = cols['outcome'] == MISSING
    assert miss.sum() == 3
    keep = ~miss
    for k in ('outcome', 'amplitude_m', 'settle_time_s', 'steps'):
        assert np.array_equal(cols[k][keep], ref[k][keep], equal_nan=cols[k].dtype.kind == 'f')
    # the rerun (threads here) computes only the missing chunk and completes the table
    again, failed = run(plan, tmp_path / 'dask', 3)
    assert not failed
    same(ref, again)



# --- a bridge given by its dimensionless groups ---------------------------------------------
DIMLESS = Path(__file__).resolve().parents[1] / 'bridge_sim/config/paper_dimensionless.yaml'


def test_a_bridge_given_by_its_groups_sweeps_and_varies_them(tmp_path, capsys):
    from bridge_sim.io.bridge import load_params

    base = load_params(DIMLESS)
    crit = critical_mode(base)
    out = tmp_path / 'o'
    argv = ['sweep', '--config', str(DIMLESS), '--out', str(out), '--wind', '30:40:2',
            '--amplitude', '0.2:2.5:2', '--n-intervals', str(N_SMALL), '--dt',
            str(DT_SMALL), '--max-time', '1500', '--vary', f'b1={base.b1}:{0.9 * base.b1}:2',
            '--no-progress']
    assert cli_main(argv) == 0
    table = outputs.read_members(out / 'members.parquet')
    assert sorted(set(table['b1'])) == sorted([base.b1, 0.9 * base.b1])
    # the same outcome rule as the case study: past the groups' own Uc every start gallops
    # and settles on a+ (the MSM's, to the N = 16 grid's 3 %, see above)
    checked = 0
    for U, a0, b1, oc, amp in zip(table['wind_m_per_s'], table['initial_amplitude_m'],
                                  table['b1'], table['outcome'], table['amplitude_m']):
        p = base.replace(b1=float(b1))
        c = critical_mode(p)
        if U > 1.05 * c.Uc:
            ap = float(c.branches(p.u_from_U(U))[0][0]) * p.span
            assert oc == 'cycle' and abs(amp - ap) <= 0.03 * ap, (U, a0, b1, oc, amp, ap)
            checked += 1
    assert crit.Uc < 40.0 and checked >= 2  # both starts at 40 m/s of the base bridge
    # a parameter the groups do not have is refused, naming the groups
    assert cli_main(['sweep', '--config', str(DIMLESS), '--out', str(tmp_path / 'x'),
                     '--vary', 'ce_b=40:70:2']) == 2
    err = capsys.readouterr().err
    assert "unknown bridge parameter 'ce_b'" in err and 'Lambda2' in err
