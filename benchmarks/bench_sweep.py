"""Benchmark of the batched FD kernel and of bridge-sim sweep (issue 15).

    ./run.sh python benchmarks/bench_sweep.py            full run (a few minutes)
    ./run.sh python benchmarks/bench_sweep.py --quick    smaller grid and spans

Prints, for the paper's case study (every ratio from timings taken in this one run):

1. kernel, one thread: ns per node per step of the single-run kernel (scheme.advance
   through FDSimulation.advance) and ns per node per step per member of the batched
   kernel (fd_batch) at M = 1, 8, 32, 64, 256 members, for N = 128, 512, 2048, with the
   speed-up in member-steps per second; target at N = 128, M = 64: >= 5x (aim 10x);
2. the case study's basin map, 41 winds (25 ... 45 m/s) x 32 initial amplitudes
   (0.05 ... 3 m) at N = 128, dt = 0.01: wall time on the local thread pool (2 threads)
   and on a distributed.LocalCluster of 2 worker processes on 127.0.0.1, the Dask
   overhead (difference, and per chunk); target <= 30 s on this machine's 2 cores;
   both engines' tables compared bit for bit;
3. the separatrix from the grid against the MSM a-: at each wind where a- lies inside
   the grid, whether the grid's bracket holds it, and the largest distance in grid
   steps (target: within the grid's resolution, i.e. inside the bracket); with
   --branch JSON (bridge-sim continue --json) the same for the FD branch's a-, and the
   grid's a+ against the branch's.

4. (``--fragility``, only this section) the turbulent fragility study of issue 24: 8
   mean winds (25 ... 45 m/s) x 32 seeds x 1 bridge hour, I = 0.1, N = 128, from rest,
   on the local thread pool (2 threads): wall and CPU time (target < 2 min on 2 cores),
   the probability per wind; baseline in the same run: one chunk's 8 members for the
   same hour on the kernel without turbulence (ratio: what the turbulence input and
   its generation add).

5. (``--against DIR``, only this section) the batched kernel's CPU time per node, step
   and member in this tree and in the checkout DIR (a copy of another commit: numba
   writes its cache beside the sources), rounds alternated in one run, with the ratio.

Kernel timings are the best of several repeats (the machine is shared; the load average
is printed). Exit code 0 even when a target is missed (the verdicts are printed).
"""
from __future__ import annotations

import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS',
             'NUMBA_NUM_THREADS'):
    os.environ[_var] = '1'  # before numpy/numba are imported
if os.environ.get('BENCH_BRIDGE_SIM_TREE'):  # --against: this process measures that tree
    import sys as _sys

    _sys.path.insert(0, os.environ['BENCH_BRIDGE_SIM_TREE'])

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from common import cpu_model, rounds_against  # noqa: E402

from bridge_sim.ensemble import execute, outputs  # noqa: E402
from bridge_sim.ensemble.grid import Plan, variants_from_vary  # noqa: E402
from bridge_sim.physics.fd import simulation as fd  # noqa: E402
from bridge_sim.physics.fd.batch import FDBatch  # noqa: E402
from bridge_sim.physics.model.msm import critical_mode  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402

U_BENCH = 39.0  # [m/s], galloping
TARGET, AIM = 5.0, 10.0
MAP_TARGET_S = 30.0


def load():
    try:
        return ' / '.join(f'{x:.1f}' for x in os.getloadavg())
    except OSError:
        return 'n/a'


def best_of(fn, repeats):
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def kernel_table(ns, ms, member_steps, repeats):
    p = BridgeParams()
    crit = critical_mode(p)
    u = p.u_from_U(U_BENCH)
    print('\n1. kernel, one thread: ns per node per step (per member for the batch)')
    print(f'   {"N":>5} {"single":>8} ' + ' '.join(f'{"M=" + str(m):>8}' for m in ms)
          + '   speed-up (member-steps/s) at each M')
    ratios = {}
    for n_int in ns:
        n = n_int - 1
        steps1 = max(50, member_steps // n_int)
        sim = fd.FDSimulation(p, n_int, 0.01)
        sim.set_mode(crit.mode, 0.01)
        sim.set_wind(u)
        sim.advance(5)
        t1 = best_of(lambda: sim.advance(steps1), repeats) / (steps1 * n) * 1e9  # noqa: B023
        row, rat = [], []
        for m in ms:
            b = FDBatch(p, np.full(m, u), n_int, 0.01)
            b.set_mode(crit.mode.on_grid(n_int), np.linspace(0.008, 0.012, m))
            b.advance(5)
            steps = max(20, member_steps // (n_int * m))
            tb = best_of(lambda: b.advance(steps), repeats) / (steps * n * m) * 1e9  # noqa: B023
            row.append(tb)
            rat.append(t1 / tb)
            ratios[(n_int, m)] = t1 / tb
        print(f'   {n_int:>5} {t1:8.2f} ' + ' '.join(f'{x:8.2f}' for x in row) + '   '
              + ' '.join(f'{r:5.1f}x' for r in rat))
    return ratios


AGAINST_CASES = ((128, 8), (128, 64), (512, 64))


def batch_cpu(repeats: int = 15, member_steps: int = 400_000) -> dict:
    """CPU ns per node, step and member of the batched kernel at AGAINST_CASES (N, M),
    best of ``repeats`` short calls (after a warm-up): {'N,M': ns}."""
    p = BridgeParams()
    crit = critical_mode(p)
    u = p.u_from_U(U_BENCH)
    out = {}
    for n_int, m in AGAINST_CASES:
        b = FDBatch(p, np.full(m, u), n_int, 0.01)
        b.set_mode(crit.mode.on_grid(n_int), np.linspace(0.008, 0.012, m))
        b.advance(5)
        steps = max(20, member_steps // (n_int * m))
        best = math.inf
        for _ in range(repeats):
            t0 = time.thread_time()
            b.advance(steps)
            best = min(best, time.thread_time() - t0)
        out[f'{n_int},{m}'] = best / (steps * (n_int - 1) * m) * 1e9
    return out


def against(tree: str, rounds: int = 4) -> int:
    """Section 5: this tree's batched kernel against ``tree``'s, rounds alternated."""
    import bridge_sim

    print(f'5. batched kernel, CPU ns per node per step per member: this tree '
          f'({os.path.dirname(bridge_sim.__file__)}) against {tree}; {cpu_line()}')
    theirs, mine = rounds_against(__file__, '--batch-cpu', tree, batch_cpu, rounds,
                                  lambda text: print(text, flush=True))
    print(f'   {"N":>5} {"M":>4} {"against":>9} {"this tree":>10} {"this / against":>15}')
    for n_int, m in AGAINST_CASES:
        k = f'{n_int},{m}'
        a = min(t[k] for t in theirs)
        b = min(t[k] for t in mine)
        print(f'   {n_int:5d} {m:4d} {a:9.2f} {b:10.2f} {b / a:15.3f}')
    return 0


def cpu_line() -> str:
    """The CPU model and its widest SIMD extension (Linux /proc/cpuinfo; else unknown)."""
    try:
        info = Path('/proc/cpuinfo').read_text()
    except OSError:
        info = ''
    flags = next((ln.split(':', 1)[1].split() for ln in info.splitlines()
                  if ln.startswith('flags')), [])
    simd = next((f for f in ('avx512f', 'avx2', 'avx', 'sse4_2') if f in flags), 'unknown')
    return f'CPU {cpu_model()}, widest SIMD: {simd}'


def _solve_kernels():
    """Numba loops of repeated pre-factored solves: one system (fd's _ldl_solve) and one
    group of the batched layout (batch_kernel's fields _Z, _INV, _L1, _L2)."""
    import numba

    from bridge_sim.physics.fd import batch_kernel as fb
    from bridge_sim.physics.fd.scheme import _ldl_solve

    @numba.njit
    def single(inv, l1, l2, z, reps):
        for _ in range(reps):
            _ldl_solve(inv, l1, l2, z, z)

    rec, rec2, oz, oinv, ol1, ol2 = fb.UREC, fb.U2REC, fb.OZ, fb.OINV, fb.OL1, fb.OL2

    @numba.njit
    def group(S, n, reps):
        for _ in range(reps):
            for i in range(n):
                o = fb._rec(i)
                for m in range(fb.UL):
                    S[o + oz + m] = (S[o + oz + m] - S[o + ol1 + m] * S[o - rec + oz + m]
                                     - S[o + ol2 + m] * S[o - rec2 + oz + m])
            for i in range(n - 1, -1, -1):
                o = fb._rec(i)
                for m in range(fb.UL):
                    S[o + oz + m] = (S[o + oz + m] * S[o + oinv + m]
                                     - S[o + rec + ol1 + m] * S[o + rec + oz + m]
                                     - S[o + rec2 + ol2 + m] * S[o + rec2 + oz + m])

    return single, group


def solve_table(repeats):
    """The yardstick the issue quotes: a pre-factored pentadiagonal LDL^T solve alone
    (forward and back substitution), per unknown and member, for one system and for the
    batched layout's groups (real factors of P at the benchmark's wind)."""
    from bridge_sim.physics.fd import batch_kernel as fb

    single, group = _solve_kernels()
    p = BridgeParams()
    n_int = 128
    n = n_int - 1
    out = []
    for m in (1, 8, 64):
        b = FDBatch(p, np.full(m, p.u_from_U(U_BENCH)), n_int, 0.01)
        b.set_mode(np.ones(n), np.full(m, 0.01))
        b.advance(1)  # real factors of P in every group
        S = b._S
        reps = max(50, 4_000_000 // (n * m))
        if m == 1:
            inv, l1, l2 = (np.ascontiguousarray(b._field(k)[0, :, 0])
                           for k in (fb._INV, fb._L1, fb._L2))
            z = np.ones(n)
            single(inv, l1, l2, z, 1)
            t = best_of(lambda: single(inv, l1, l2, z, reps), repeats)  # noqa: B023
        else:
            group(S[0], n, 1)
            t = best_of(lambda: [group(S[g], n, reps) for g in range(S.shape[0])],  # noqa: B023
                        repeats)
        out.append(t / (reps * n * m) * 1e9)
    print(f'   pre-factored pentadiagonal solve alone, N = 128: {out[0]:.2f} ns per unknown '
          f'(one system), {out[1]:.2f} / {out[2]:.2f} ns per unknown per member at M = 8 / 64'
          ' (the issue quotes 4.4 / 1.1 / 0.44 ns, a C loop on an AVX-512 machine)')


def warm_up():
    """Compile (or load from numba's cache) the batched kernel in this process."""
    b = FDBatch(BridgeParams(), [0.8, 0.7], 16)
    b.set_mode(np.ones(15), [0.001, 0.001])
    b.advance(4, 2, np.ones(15))


def basin(plan, chunk, client=None, jobs=2):
    with tempfile.TemporaryDirectory() as tmp:
        cache = execute.Cache(Path(tmp), plan, chunk)
        t = time.perf_counter()
        res, failed = execute.run_plan(plan, chunk, cache, client=client, jobs=jobs,
                                       progress=False)
        wall = time.perf_counter() - t
    return execute.assemble(plan, chunk, res), failed, wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='smaller grid and spans')
    ap.add_argument('--skip-dask', action='store_true', help='no LocalCluster run')
    ap.add_argument('--branch', metavar='JSON', default=None,
                    help='bridge-sim continue --json output: compare its a- with the grid')
    ap.add_argument('--fragility', action='store_true',
                    help='only section 4: the turbulent fragility study')
    ap.add_argument('--against', metavar='DIR', default=None,
                    help="only section 5: the batched kernel's CPU time against the "
                    "checkout DIR's, rounds alternated")
    ap.add_argument('--batch-cpu', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.batch_cpu:  # the child of --against: one JSON line
        import json

        import bridge_sim

        print(os.path.dirname(bridge_sim.__file__))
        print(json.dumps(batch_cpu()))
        return 0
    if args.against:
        return against(os.path.abspath(args.against))
    if args.fragility:
        return fragility_study()
    print(f'bench_sweep: python {sys.version.split()[0]}, {os.cpu_count()} cores, '
          f'load average {load()}')
    ns = (128, 512) if args.quick else (128, 512, 2048)
    ms = (1, 8, 32, 64, 256)
    ratios = kernel_table(ns, ms, 2_000_000 if args.quick else 12_000_000,
                          3 if args.quick else 5)
    print(f'   {cpu_line()}')
    solve_table(3 if args.quick else 5)
    r = ratios[(128, 64)]
    verdict = 'aim met' if r >= AIM else ('target met' if r >= TARGET else 'MISSED')
    print(f'   N = 128, M = 64: {r:.1f}x the single-run member-steps/s (target >= '
          f'{TARGET:g}x, aim {AIM:g}x): {verdict}')

    p = BridgeParams()
    winds = np.linspace(25, 45, 11 if args.quick else 41)
    amps = np.linspace(0.05, 3.0, 8 if args.quick else 32)
    plan = Plan(tuple(winds), tuple(amps), tuple(variants_from_vary(p, [])), 'critical',
                128, 0.01, 3000.0)
    chunk = 64
    print(f'\n2. basin map: {len(winds)} winds x {len(amps)} amplitudes = {plan.size} '
          f'members, N = 128, dt = 0.01, chunks of {chunk}; load average {load()}')
    warm_up()
    local, failed, t_local = basin(plan, chunk)
    steps = int(local['steps'].sum())
    print(f'   local threads (2): {t_local:6.1f} s, {steps / 1e6:.1f} M member-steps, '
          f'{t_local * 2 / (steps * 127) * 1e9:.2f} ns per node-step per core'
          f' {"(failed chunks!)" if failed else ""}')
    if not args.skip_dask:
        import distributed

        t0 = time.perf_counter()
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host='127.0.0.1', dashboard_address=None) as cluster, \
                distributed.Client(cluster) as client:
            t_start = time.perf_counter() - t0
            client.run(warm_up)  # every worker compiles or loads the kernels first
            dask_cols, failed_d, t_dask = basin(plan, chunk, client)
        n_chunks = len(execute.chunk_specs(plan, chunk))
        ident = all(np.array_equal(local[k], dask_cols[k], equal_nan=local[k].dtype.kind == 'f')
                    for k in ('outcome', 'amplitude_m', 'settle_time_s', 'steps'))
        print(f'   LocalCluster(2 workers): {t_dask:6.1f} s (+ {t_start:.1f} s to start '
              f'the cluster); Dask overhead {t_dask - t_local:+.1f} s '
              f'({(t_dask - t_local) / n_chunks * 1e3:+.0f} ms per chunk of {n_chunks}); '
              f'tables bit-identical: {ident}')
    verdict = 'met' if t_local <= MAP_TARGET_S else 'MISSED'
    if not args.quick:
        print(f'   target <= {MAP_TARGET_S:g} s on 2 cores: {verdict} ({t_local:.1f} s)')
    counts = {o: int(np.sum(local['outcome'] == k)) for k, o in
              enumerate(('rest', 'cycle', 'two-mode', 'diverged', 'unsettled'))}
    print(f'   outcomes: {counts}')

    print('\n3. separatrix from the grid vs the MSM a-')
    branch = None
    if args.branch:
        from bridge_sim.io.branch import load_branch

        branch = load_branch(args.branch)
    rows = outputs.separatrix(plan, local, branch)
    da = amps[1] - amps[0]
    inside = checked = open_ = 0
    worst = 0.0
    for row in rows:
        am = row['msm_a_minus_m']
        if not (math.isfinite(am) and amps[0] < am < amps[-1]):
            continue
        checked += 1
        lo, hi = row['a_minus_lo_m'], row['a_minus_hi_m']
        if not math.isfinite(lo):
            open_ += 1  # no rest/cycle pair along the column (e.g. unsettled members)
        elif lo <= am <= hi:
            inside += 1
        else:
            worst = max(worst, min(abs(am - lo), abs(am - hi)) / da)
    print(f'   {inside} of {checked} winds with a- inside the grid: the grid bracket holds '
          f'the MSM a-; {checked - inside - open_} outside it (by at most {worst:.2f} grid '
          f'steps of {da:.3f} m); {open_} without a bracket (unsettled members there)')
    if branch is not None:
        hold = [r for r in rows if math.isfinite(r['continue_a_minus_m'])
                and math.isfinite(r['a_minus_lo_m'])]
        ok = sum(r['a_minus_lo_m'] <= r['continue_a_minus_m'] <= r['a_minus_hi_m'] for r in hold)
        dev = max((abs(r['a_plus_m'] / r['continue_a_plus_m'] - 1) for r in rows
                   if math.isfinite(r['a_plus_m']) and math.isfinite(r['continue_a_plus_m'])),
                  default=math.nan)
        print(f'   bridge-sim continue: its a- inside the grid bracket at {ok} of {len(hold)} '
              f'winds; grid a+ vs its a+: at most {100 * dev:.3f} % apart')
    for row in rows[:: max(1, len(rows) // 8)]:
        print(f'   U = {row["wind_m_per_s"]:5.1f} m/s: grid a- in [{row["a_minus_lo_m"]:.3f},'
              f' {row["a_minus_hi_m"]:.3f}] m, MSM a- = {row["msm_a_minus_m"]:.3f} m; '
              f'grid a+ = {row["a_plus_m"]:.4f} m, MSM a+ = {row["msm_a_plus_m"]:.4f} m')
    return 0


TARGET_FRAGILITY = 120.0  # [s] wall, 2 cores


def fragility_study() -> int:
    from bridge_sim.analysis import settling as S
    from bridge_sim.ensemble.fragility import fragility

    print(f'bench_sweep --fragility: python {sys.version.split()[0]}, {os.cpu_count()} '
          f'cores, load average {load()}; {cpu_line()}')
    warm_up()
    P = BridgeParams()
    winds = tuple(float(u) for u in np.linspace(25.0, 45.0, 8))
    variants = tuple(variants_from_vary(P, []))
    plan = Plan(winds, (0.0,), variants, 'critical', 128, 0.01, None, seed=0,
                turbulence=0.1, seeds=32, duration_s=3600.0)
    # baseline: one chunk's 8 members for the same hour without turbulence
    crit = critical_mode(P)
    wp = S.Windows.plan(crit.omega, 0.01, 3600.0 * P.Omega)
    steps = math.ceil(3600.0 * P.Omega / (wp.steps * 0.01)) * wp.steps
    b = FDBatch(P, P.u_from_U(np.asarray(winds)), 128, 0.01)
    b.set_mode(crit.mode.on_grid(128)[1:-1], np.full(len(winds), 1e-5))
    c0 = time.process_time()
    b.advance(steps, wp.stride, crit.mode.on_grid(128)[1:-1])
    base_cpu = time.process_time() - c0
    c0 = time.process_time()
    cols, failed, wall = basin(plan, 64, jobs=2)
    cpu = time.process_time() - c0
    print(f'   {plan.size} members x 3600 s (N = 128, dt = 0.01, {steps} steps each): '
          f'{wall:.1f} s wall, {cpu:.1f} s CPU on 2 threads; target < '
          f'{TARGET_FRAGILITY:.0f} s: {"met" if wall < TARGET_FRAGILITY else "MISSED"}'
          f'{"; failed chunks: " + str(failed) if failed else ""}')
    print(f'   baseline, same run: 8 members x 3600 s without turbulence on the kernel: '
          f'{base_cpu:.2f} s CPU; x32 seeds = {32 * base_cpu:.1f} s: turbulence multiplies '
          f'the CPU by {cpu / (32 * base_cpu):.1f}')
    for r in fragility(plan, cols):
        print(f'   U = {r["wind_m_per_s"]:5.2f} m/s (U/Uc = {r["wind_over_uc"]:.3f}): '
              f'P = {r["probability"]:.3f} [{r["ci95_low"]:.3f}, {r["ci95_high"]:.3f}] '
              f'({r["galloped"]}/{r["members"]})')
    print(f'   load average after: {load()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
