"""Benchmark of ``bridge-sim continue`` (physics/continuation/arclength.py), single-threaded.

    ./run.sh python benchmarks/bench_continuation.py           full run (~8 min on one core)
    ./run.sh python benchmarks/bench_continuation.py --quick   no N = 512, fewer winds
    ./run.sh python benchmarks/bench_continuation.py --scaling only section 4 (~2 min)

Prints, for the paper's case study (antisymmetric mode 1):

1. the whole diagram at N = 128 (Hopf -> a- -> fold -> a+ up to the next mode's uc):
   wall and CPU time (target <= 60 s on one core), orbits, exact Jacobians (tangent
   passes), chord iterations, steps per period, the worst trivial-multiplier error
   (target 1e-6); the baseline measured in the same run is one settled FD run of
   validate (``settle`` from 1.2 a+ at u = 0.8, same N and dt): the ratio says how many
   such runs the whole diagram costs;
2. the FD Hopf point and fold of cycles against the MSM uc and u* (target 0.3 %);
3. a+ at several winds against validate's settled FD runs at the same N and the
   orbit's own dt (target 0.05 %), and at validate's default dt (0.01); a- against the
   MSM and against the separatrix from bisection of plain FD runs; the two amplitude
   definitions (node's envelope mean and first harmonic) side by side;
4. scaling: the whole diagram at N = 64, 128, 256, 512 (CPU and wall time, per orbit)
   with the default method (auto: the dense monodromy up to N = 128, matrix-free
   Newton-Krylov and Arnoldi above), the matrix-free one at N = 128 and the dense one at
   N = 256 beside it (today's method, the baseline in the same run; --dense-512 adds it
   at N = 512, minutes); target: N = 512 in <= 60 s;
5. the two-parameter continuation (``continue --vary ce_b=40:80:10 --target-wind 30``)
   at N = 128: CPU and wall time (target < 120 s), against the whole one-parameter
   diagram at N = 128 measured in the same run; the Hopf and fold curves against the
   MSM (target 0.3 %), the target value against the MSM's (target 1 %).
   ``--two-parameter`` runs only this section (and its baseline).

One process, one thread (OPENBLAS_NUM_THREADS=1 before numpy). The machine may be
shared: CPU time (time.process_time) is printed beside wall time, with the load
average. Exit code 0 even when a target is missed (the verdicts are in the output).
"""
from __future__ import annotations

import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS',
             'NUMBA_NUM_THREADS'):
    os.environ[_var] = '1'  # before numpy/scipy/numba are imported

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from common import cpu_model  # noqa: E402

from bridge_sim.analysis.validation import settle  # noqa: E402
from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits  # noqa: E402
from bridge_sim.physics.fd.accuracy import recommended_time_step  # noqa: E402
from bridge_sim.physics.fd.simulation import FDSimulation  # noqa: E402
from bridge_sim.physics.model.envelope import LockInEnvelope  # noqa: E402
from bridge_sim.physics.model.msm import critical_mode, next_critical_speed  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402

P = BridgeParams()
CRIT = critical_mode(P)
DT = recommended_time_step(P)  # validate's default step (0.01 for the case study)
TARGET_TIME = 60.0
TARGET_MSM = 3e-3
TARGET_VALIDATE = 5e-4
TARGET_TRIVIAL = 1e-6
TARGET_SEPARATRIX = 1e-2


def _verdict(ok):
    return 'OK' if ok else 'MISSED'


def diagram(n_intervals, method='auto'):
    """(branch, continuation, wall s, cpu s) of the whole diagram at N."""
    u_max = 1.01 * P.u_from_U(next_critical_speed(P))
    w0, c0 = time.perf_counter(), time.process_time()
    oc = OrbitContinuation(P, n_intervals, CRIT.mode, CRIT, dt_target=DT, method=method)
    br = continue_orbits(oc, 0.0, u_max)
    return br, oc, time.perf_counter() - w0, time.process_time() - c0


def nearest(br, u, stable):
    pts = [p for p in br.points if p.stable == stable]
    return min(pts, key=lambda p: abs(p.u - u))


def grows(n_intervals, u, a0, a_lo, a_hi, steps):
    sim = FDSimulation(P, n_intervals, DT)
    sim.set_wind(u)
    sim.set_mode(CRIT.mode, a0)
    for _ in range(20000):
        sim.advance(steps)
        a = sim.modal_amplitude(CRIT.mode)
        if a > a_hi:
            return True
        if a < a_lo:
            return False
    return None


def separatrix(n_intervals, u, am, ap, steps, rtol=2e-4):
    lo, hi = 0.8 * am, 1.2 * am
    lo_a, hi_a = 0.4 * am, 0.5 * (am + ap)
    while hi - lo > rtol * am:
        mid = 0.5 * (lo + hi)
        g = grows(n_intervals, u, mid, lo_a, hi_a, steps)
        if g is None:
            return math.nan
        lo, hi = (lo, mid) if g else (mid, hi)
    return 0.5 * (lo + hi)


def lockin_on_orbit(oc, p):
    """The node's lock-in estimate run on the periodic orbit's samples (3 periods),
    averaged over the last one: the published value for this exact cycle."""
    m = 4 * oc.n
    oc.sm.advance(p.X[:m], p.dt, p.u)
    q = np.tile(oc.sm.q, 3)
    lock = LockInEnvelope(CRIT.mode.omega, p.dt)
    vals = [lock.update(v) for v in q]
    return float(np.mean(vals[-p.steps:]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='no N = 512, fewer winds')
    ap.add_argument('--scaling', action='store_true',
                    help='only section 4 (the whole diagram at N = 64 ... 512)')
    ap.add_argument('--dense-512', action='store_true',
                    help='section 4 also runs the dense method at N = 512 (minutes)')
    ap.add_argument('--two-parameter', action='store_true',
                    help='only section 5 (two-parameter continuation) and its baseline')
    args = ap.parse_args()
    print(f'load average {os.getloadavg()[0]:.2f} (2 cores shared); one thread; CPU: '
          f'{cpu_model()}')
    OrbitContinuation(P, 16, CRIT.mode, CRIT)  # compile / load the numba kernels
    if args.two_parameter:
        two_parameter(diagram(128))
        return
    if args.scaling:
        scaling(args)
        return

    # --- 1. the whole diagram at N = 128 -------------------------------------------------
    N = 128
    br, oc, wall, cpu = diagram(N)
    sim = FDSimulation(P, N, DT)
    sim.set_mode(CRIT.mode, 1e-3)
    sim.advance(2)
    w0, c0 = time.perf_counter(), time.process_time()
    base = settle(sim, CRIT, 0.8, 1.2 * CRIT.a_plus(0.8))
    base_wall, base_cpu = time.perf_counter() - w0, time.process_time() - c0
    m = br.meta
    worst = max(p.trivial_error for p in br.points)
    print('\n1. Whole diagram, case study, N = 128 (Hopf -> a- -> fold -> a+ to next uc)')
    print(f'   time {wall:.1f} s wall, {cpu:.1f} s CPU (target <= {TARGET_TIME:g} s): '
          f'{_verdict(cpu <= TARGET_TIME)}')
    print(f'   {len(br.points)} orbits, {m["newton_iterations"]} exact Jacobians (tangent '
          f'passes), {m["chord_iterations"]} chord iterations, {m["steps_per_period"]} '
          f'steps per period; status {br.status} ({br.message})')
    print(f'   trivial multiplier: worst |mu - 1| = {worst:.1e} (target {TARGET_TRIVIAL:g}): '
          f'{_verdict(worst <= TARGET_TRIVIAL)}')
    print(f'   baseline: one settled validate run (u = 0.8, from 1.2 a+, t = '
          f'{base.t_end:.0f}) {base_wall:.2f} s wall, {base_cpu:.2f} s CPU; the diagram '
          f'costs {cpu / base_cpu:.1f} of them (CPU)')

    # --- 2. Hopf and fold against the MSM ----------------------------------------------
    print('\n2. FD against the MSM (N = 128)')
    rh = oc.hopf.u / CRIT.uc - 1
    print(f'   Hopf: FD u = {oc.hopf.u:.6f} ({P.U_from_u(oc.hopf.u):.3f} m/s), MSM uc = '
          f'{CRIT.uc:.6f}: {100 * rh:+.4f} % {_verdict(abs(rh) <= TARGET_MSM)}')
    f = br.fold
    if f is None:
        print('   fold: NOT FOUND')
    else:
        rf = f.u / CRIT.u_star - 1
        print(f'   fold: FD u = {f.u:.6f} ({P.U_from_u(f.u):.3f} m/s, a = {f.amplitude:.6f}'
              f' = {f.amplitude * P.span:.3f} m), MSM u* = {CRIT.u_star:.6f}: '
              f'{100 * rf:+.4f} % {_verdict(abs(rf) <= TARGET_MSM)}')

    # --- 3. a+ against validate, a- against the separatrix -------------------------------
    winds_p = (0.6, 0.8) if args.quick else (0.55, 0.6, 0.7, 0.8, 0.9, 1.0)
    print("\n3. a+ against validate's settled FD runs (N = 128, from 1.2 a+; amplitude = first "
          "harmonic, the node's)")
    print(f'   {"u":>5} {"a+ orbit":>10} {"dt orbit":>10} {"settled@dt":>11} {"rel":>9} '
          f'{"settled@" + format(DT, "g"):>12} {"rel":>9} {"lock-in":>10} {"rel":>9} '
          f'{"env mean":>10} {"rel":>9} {"a+ MSM":>9}')
    worst_v = 0.0
    for u in winds_p:
        p = oc.orbit_at(u, nearest(br, u, True))
        s1 = settle(FDSimulation(P, N, p.dt), CRIT, u, 1.2 * p.amplitude)
        s2 = settle(FDSimulation(P, N, DT), CRIT, u, 1.2 * p.amplitude)
        r1, r2 = s1.amplitude / p.amplitude - 1, s2.amplitude / p.amplitude - 1
        li = lockin_on_orbit(oc, p)
        worst_v = max(worst_v, abs(r1))
        print(f'   {u:5.2f} {p.amplitude:10.7f} {p.dt:10.7f} {s1.amplitude:11.7f} '
              f'{100 * r1:+8.4f}% {s2.amplitude:12.7f} {100 * r2:+8.4f}% {li:10.7f} '
              f'{100 * (li / p.amplitude - 1):+8.5f}% {p.amplitude_envelope:10.7f} '
              f'{100 * (p.amplitude_envelope / p.amplitude - 1):+8.4f}% {CRIT.a_plus(u):9.6f}')
    print(f'   worst |a+ - settled| at the same N and dt: {100 * worst_v:.4f} % (target '
          f'{100 * TARGET_VALIDATE:g} %): {_verdict(worst_v <= TARGET_VALIDATE)}')
    winds_m = (0.6,) if args.quick else (0.56, 0.6, 0.65)
    print('   a- against the MSM and the separatrix (bisection of plain FD runs started at '
          f'rest in the mode shape, dt = {DT:g})')
    print(f'   {"u":>5} {"a- orbit":>10} {"q at dq=0":>10} {"separatrix":>10} {"rel":>9} '
          f'{"a- MSM":>9} {"rel":>9} {"mu unstable":>11}')
    for u in winds_m:
        p = oc.orbit_at(u, nearest(br, u, False))
        apl, aml = (float(b[0]) for b in CRIT.branches(u))
        sep = separatrix(N, u, aml, apl, oc.sm.steps)
        r = p.q0 / sep - 1
        print(f'   {u:5.2f} {p.amplitude:10.7f} {p.q0:10.7f} {sep:10.7f} {100 * r:+8.4f}% '
              f'{aml:9.6f} {100 * (p.amplitude / aml - 1):+8.4f}% '
              f'{abs(p.max_multiplier):11.6f} {_verdict(abs(r) <= TARGET_SEPARATRIX)}')

    scaling(args, {(128, 'auto'): (br, oc, wall, cpu)})
    two_parameter((br, oc, wall, cpu))


TARGET_512 = 60.0  # s, the whole diagram at N = 512 (issue 30 item 5)


def scaling(args, rows=None):
    """4. The whole diagram at N = 64 ... 512 with the default method ('auto': the dense
    monodromy up to N = 128, matrix-free above), and the other method beside it where
    it is affordable (dense at 256 is the baseline: today's method, same run)."""
    rows = {} if rows is None else rows
    print('\n4. Scaling of the whole diagram (auto: dense up to N = 128, krylov above)')
    print(f'   {"N":>5} {"method":>7} {"states":>7} {"orbits":>6} {"Newton":>6} '
          f'{"products":>8} {"wall s":>8} {"CPU s":>8} {"CPU/orbit":>9} {"fold u":>12} '
          f'{"load":>5}')
    plan = [(64, 'auto'), (128, 'auto'), (128, 'krylov'), (256, 'auto'), (256, 'dense')]
    if not args.quick:
        plan += [(512, 'auto')] + ([(512, 'dense')] if args.dense_512 else [])
    folds = {}
    for n_int, method in plan:
        b, o, w, c = rows[(n_int, method)] if (n_int, method) in rows else diagram(n_int,
                                                                                   method)
        fu = b.fold.u if b.fold else math.nan
        folds.setdefault(n_int, []).append(fu)
        print(f'   {n_int:5d} {o.method:>7} {4 * (n_int - 1):7d} {len(b.points):6d} '
              f'{b.meta["newton_iterations"]:6d} {b.meta["tangent_products"]:8d} {w:8.1f} '
              f'{c:8.1f} {c / len(b.points):9.3f} {fu:12.9f} {os.getloadavg()[0]:5.1f}',
              flush=True)
        if n_int == 512 and o.method == 'krylov':
            print(f'   N = 512, whole diagram: {c:.1f} s CPU (target <= {TARGET_512:g} s '
                  f'on 2 cores): {_verdict(c <= TARGET_512)}')
    for n_int, fu in folds.items():
        if len(fu) > 1:
            print(f'   N = {n_int}: fold u, dense against krylov: {abs(fu[1] - fu[0]):.1e}')




TARGET_TWO_PARAMETER = 120.0


def two_parameter(base):
    from bridge_sim.physics.continuation.two_parameter import TwoParameter

    br, oc, base_wall, base_cpu = base
    print('\n5. Two-parameter continuation, N = 128: ce_b = 40 ... 80 N s/m^2, 10 values, '
          'target U* = 30 m/s')
    tp = TwoParameter(P, 'ce_b', 128, DT)
    w0, c0 = time.perf_counter(), time.process_time()
    cv = tp.run(np.linspace(40.0, 80.0, 10), target_wind=30.0)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(f'   {len(cv.points)} values + target: {wall:.1f} s wall, {cpu:.1f} s CPU '
          f'(target < {TARGET_TWO_PARAMETER:.0f} s: {_verdict(cpu < TARGET_TWO_PARAMETER)}); '
          f'{cv.meta["orbit_corrections"]} fold corrections')
    print(f'   baseline, same run: the whole one-parameter diagram at N = 128 took '
          f'{base_cpu:.1f} s CPU ({len(br.points)} orbits): ratio {cpu / base_cpu:.2f}')
    eh = max(abs(p.hopf_u / p.msm_uc - 1) for p in cv.points)
    ef = max(abs(p.fold_u / p.msm_u_star - 1) for p in cv.points)
    print(f'   worst FD vs MSM: Hopf curve {100 * eh:.4f} %, fold curve {100 * ef:.4f} % '
          f'(target {100 * TARGET_MSM:.1f} %: {_verdict(max(eh, ef) <= TARGET_MSM)})')
    t = cv.target
    if t is None:
        print(f'   target: not found ({cv.message})')
    else:
        e = t['value'] / t['msm_value'] - 1
        print(f'   target: ce_b = {t["value"]:.4f} N s/m^2 (MSM {t["msm_value"]:.4f}, '
              f'{100 * e:+.3f} %; target 1 %: {_verdict(abs(e) <= 0.01)}), U* = '
              f'{t["U_star_m_per_s"]:.6f} m/s')


if __name__ == '__main__':
    main()
