"""Benchmark of the FD time integrator (bridge_sim.fd), single-threaded.

    ./run.sh python benchmarks/bench_integrator.py            full run, about a minute
    ./run.sh python benchmarks/bench_integrator.py --quick    smaller spans (smoke test)
    ./run.sh python benchmarks/bench_integrator.py --against DIR
        the kernel's CPU time against another checkout's (DIR: a tree with bridge_sim/,
        e.g. `git worktree add /tmp/old REV`), alternated in one run: before/after a change

Prints, for the paper's case study at U = 39 m/s (u = 0.80, galloping in antisymmetric
mode 1):

1. the real-time factor (simulated bridge seconds per wall second) of the numba kernel
   at N = 128, 512, 2048 over one bridge hour (dt = 0.01, 90 276 steps; N = 2048 over a
   quarter hour, scaled), after warming up the JIT, and the cost per step per node, which
   should not grow with N (linear cost);
2. the FD accuracy against dt: settled limit-cycle amplitude and frequency at dt = 0.04,
   0.02, 0.01, 0.005 against dt = 0.0025, the observed order of convergence (from
   successive differences, independent of the reference) and what that means for the
   default dt = 0.01;
3. the same semi-discrete system x'' + (Cs + c I) x' + K x + f(x') = 0 (N = 128)
   integrated with scipy.integrate.solve_ivp (BDF and Radau, analytic dense Jacobian
   built from fd.FDSystem.dense('K'/'Cs') and fd.aero_coefficients) over 200 bridge
   seconds from 1.2 a+, at the loosest tolerance whose settled amplitude is within 0.1 %
   of the reference (the numba run at dt = 0.00125, converged to ~1e-7,
   cross-checked against a tight Radau run), with the ratio of wall times for equal spans;
4. a summary against the targets: real-time factor >= 10000 at N = 128 (floor 2000),
   linear cost in N, >= 250x faster than solve_ivp at matched accuracy (floor 50x).

One process, one thread: OPENBLAS_NUM_THREADS (and the OMP/MKL/numba thread counts) are
set to 1 before numpy is imported. The machine may be shared, so short numba timings are
the best of several repeats; the load average is printed. Exit code 0 even when a target
is missed (the verdicts are in the output).
"""
from __future__ import annotations

import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS',
             'NUMBA_NUM_THREADS'):
    os.environ[_var] = '1'  # before numpy/scipy/numba are imported
if os.environ.get('BENCH_BRIDGE_SIM_TREE'):  # --against: this process measures that tree
    import sys as _sys

    _sys.path.insert(0, os.environ['BENCH_BRIDGE_SIM_TREE'])

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from common import cpu_model, rounds_against  # noqa: E402
from scipy.integrate import BDF, Radau, solve_ivp  # noqa: E402
from scipy.sparse import csc_matrix  # noqa: E402

from bridge_sim.physics.fd import simulation as fd  # noqa: E402
from bridge_sim.physics.model import msm  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402

U_BENCH = 39.0  # [m/s]
HOUR = 3600.0  # [s]
DT = 0.01  # the default time step (dimensionless)
MATCH = 1e-3  # "same settled amplitude": within 0.1 %
SCIPY_SPAN = 200.0  # bridge seconds for the solve_ivp comparison
RTOLS = (1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5)
ATOL_PER_RTOL = 1e-3  # atol = 1e-3 rtol: x ~ 1e-2 span, x' ~ 1e-1
METHODS = {'BDF': BDF, 'Radau': Radau}
TARGETS = {'rtf': (10000.0, 2000.0), 'speedup': (250.0, 50.0)}

T_START = time.perf_counter()


def say(text: str = '') -> None:
    print(text, flush=True)


def progress(text: str) -> None:
    say(f'  [{time.perf_counter() - T_START:6.1f} s] {text}')


# --- measurements ----------------------------------------------------------------------------
def envelope_stats(ts, qs, qds, omega):
    """Mean lock-in amplitude of q (envelope.LockInEnvelope: the first harmonic over the
    last period, the one definition of amplitude shared with validate and the node) and
    the frequency of q.

    ts, qs, qds : ndarray, shape (n,), uniformly spaced samples over several periods
    (qds is kept for the callers; the lock-in estimate needs q only).
    Returns (amplitude [span], circular frequency [dimensionless]).
    """
    from bridge_sim.physics.model.envelope import LockInEnvelope

    lock = LockInEnvelope(omega, float(ts[1] - ts[0]))
    vals = [lock.update(q) for q in qs]
    amp = float(np.mean(vals[lock.window:]))
    up = np.nonzero((qs[:-1] < 0) & (qs[1:] >= 0))[0]
    # linear interpolation of the crossing: q'' = -omega^2 q vanishes there, so the
    # interpolation error is third order in the sample spacing
    tc = ts[up] - qs[up] * (ts[up + 1] - ts[up]) / (qs[up + 1] - qs[up])
    freq = 2 * math.pi * (len(tc) - 1) / (tc[-1] - tc[0]) if len(tc) > 2 else math.nan
    return amp, freq


class Case:
    """The benchmark case: bridge, critical mode, wind and the projection on the mode."""

    def __init__(self):
        self.params = BridgeParams.case_study()
        self.crit = msm.critical_mode(self.params)
        self.mode = self.crit.mode
        self.u = self.params.u_from_U(U_BENCH)
        self.a_plus = self.crit.a_plus(self.u)
        self.period = 2 * math.pi / self.mode.omega

    def to_dimless(self, seconds: float) -> float:
        return seconds * self.params.Omega

    def numba_run(self, n_intervals: int, dt: float, t_end: float, a0: float,
                  window_periods: float = 10.0):
        """FD run to t_end (dimensionless) from a0 phi at rest; settled stats of the end.

        Returns (wall time of the unobserved part [s], amplitude, frequency).
        """
        sim = fd.FDSimulation(self.params, n_intervals=n_intervals, dt=dt, backend='numba')
        sim.set_mode(self.mode, a0)
        sim.set_wind(self.u)
        n_total = int(round(t_end / dt))
        n_win = int(round(window_periods * self.period / dt))
        t0 = time.perf_counter()
        sim.advance(n_total - n_win)
        wall = time.perf_counter() - t0
        phi = self.mode.on_grid(n_intervals)[1:-1]
        norm = phi @ phi
        ts, qs, qds = np.empty(n_win + 1), np.empty(n_win + 1), np.empty(n_win + 1)
        for k in range(n_win + 1):
            if k:
                sim.advance(1)
            ts[k], qs[k], qds[k] = sim.t, sim.x @ phi / norm, sim.v @ phi / norm
        return (wall, *envelope_stats(ts, qs, qds, self.mode.omega))

    def numba_wall(self, n_intervals: int, dt: float, t_end: float, a0: float,
                   repeats: int) -> float:
        """Best-of-``repeats`` wall time of one advance over t_end (dimensionless)."""
        best = math.inf
        n = int(round(t_end / dt))
        for _ in range(repeats):
            sim = fd.FDSimulation(self.params, n_intervals=n_intervals, dt=dt,
                                  backend='numba')
            sim.set_mode(self.mode, a0)
            sim.set_wind(self.u)
            t0 = time.perf_counter()
            sim.advance(n)
            best = min(best, time.perf_counter() - t0)
        return best


def scipy_system(case: Case, n_intervals: int):
    """rhs and analytic Jacobian of y = (x, x') for the same semi-discrete system."""
    sys_ = fd.build_system(case.params, n_intervals)
    n = sys_.n
    K = sys_.dense('K')
    c_lin, c3, c5 = fd.aero_coefficients(sys_, case.u)
    C = sys_.dense('Cs') + c_lin * np.eye(n)
    J0 = np.zeros((2 * n, 2 * n))
    J0[:n, n:] = np.eye(n)
    J0[n:, :n] = -K
    J0[n:, n:] = -C
    diag = (np.arange(n, 2 * n), np.arange(n, 2 * n))

    def rhs(t, y):
        x, v = y[:n], y[n:]
        v2 = v * v
        return np.concatenate([v, -(C @ v + K @ x + (c3 + c5 * v2) * v2 * v)])

    def jac(t, y):
        v2 = y[n:] ** 2
        J = J0.copy()
        J[diag] -= (3 * c3 + 5 * c5 * v2) * v2
        return J

    return rhs, jac, n


def _counting(method: str, counter: list):
    """The solve_ivp solver class ``method``, counting its accepted steps in counter[0]."""
    base = METHODS[method]

    class Counted(base):
        def step(self):
            counter[0] += 1
            return super().step()

    return Counted


def scipy_run(case: Case, method: str, rtol: float, t_end: float, a0: float,
              n_intervals: int = 128, window_periods: float = 10.0, sparse_jac: bool = False):
    """solve_ivp over (0, t_end) from a0 phi at rest; (wall, amplitude, frequency, sol).

    ``sol.n_steps`` is the number of accepted steps.
    """
    rhs, jac, n = scipy_system(case, n_intervals)
    if sparse_jac:
        dense_jac = jac

        def jac(t, y):
            return csc_matrix(dense_jac(t, y))

    phi = case.mode.on_grid(n_intervals)[1:-1]
    norm = phi @ phi
    y0 = np.concatenate([a0 * phi, np.zeros(n)])
    w = window_periods * case.period
    n_eval = int(round(w / 0.01)) + 1
    t_eval = np.linspace(t_end - w, t_end, n_eval)
    counter = [0]
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), y0, method=_counting(method, counter), jac=jac,
                    rtol=rtol, atol=ATOL_PER_RTOL * rtol, t_eval=t_eval)
    wall = time.perf_counter() - t0
    sol.n_steps = counter[0]
    if sol.status != 0:
        return wall, math.nan, math.nan, sol
    q = phi @ sol.y[:n] / norm
    qd = phi @ sol.y[n:] / norm
    return (wall, *envelope_stats(sol.t, q, qd, case.mode.omega), sol)


# --- the sections ------------------------------------------------------------------------------
def section_setup(case: Case):
    say('Integrator benchmark (bridge_sim.fd), case study of Di Nino & Luongo (2020)')
    say(f'  python {platform.python_version()}, numpy {np.__version__}, scipy '
        f'{scipy.__version__}, numba {getattr(fd.numba, "__version__", "absent")}; '
        f'{cpu_model()} ({platform.machine()}), {os.cpu_count()} CPUs, load average '
        + ' '.join(f'{x:.2f}' for x in os.getloadavg()))
    say('  one process, one thread: OPENBLAS_NUM_THREADS=1 (and OMP/MKL/NUMBA_NUM_THREADS=1) '
        'set before importing numpy')
    p = case.params
    say(f'  wind U = {U_BENCH:g} m/s (u = {case.u:.4f}, uc = {case.crit.uc:.4f}): '
        f'{case.crit.regime(case.u)} in {case.mode.label}, MSM a+ = {case.a_plus:.6f} span '
        f'= {case.a_plus * p.span:.3f} m')
    say(f'  time unit 1/Omega = {1 / p.Omega:.4f} s; one bridge hour = '
        f'{HOUR * p.Omega:.2f} time units = {round(HOUR * p.Omega / DT)} steps at dt = {DT:g}')
    t0 = time.perf_counter()
    sim = fd.FDSimulation(p, n_intervals=16, dt=DT, backend='numba')
    sim.set_mode(case.mode, 1e-3)
    sim.advance(1)
    progress(f'numba kernel compiled/loaded in {time.perf_counter() - t0:.2f} s (JIT warm-up, '
             'not timed below)')


def section_rtf(case: Case, quick: bool):
    say('')
    say('1. Real-time factor of the numba kernel, one bridge hour at U = 39 m/s, dt = 0.01')
    results = {}
    # N = 2048: a quarter hour, best of 3, scaled (a rate does not depend on the span; the
    # repeats protect against other processes on a shared machine)
    for n_int, repeats, span in ((128, 3, HOUR), (512, 3, HOUR), (2048, 3, HOUR / 4)):
        if quick:
            span = 300.0 if n_int < 2048 else 60.0
        t_end = case.to_dimless(span)
        steps = int(round(t_end / DT))
        wall = case.numba_wall(n_int, DT, t_end, 1e-3, repeats)
        rtf = span / wall
        per_node = wall / (steps * (n_int - 1))
        results[n_int] = (span, wall, rtf, per_node, steps)
        progress(f'N = {n_int:4d}: {steps} steps over {span:g} s of bridge time in '
                 f'{wall:.3f} s (best of {repeats})')
    # the state at the end of the N = 128 hour: galloping on a+
    _, amp, _ = case.numba_run(128, DT, case.to_dimless(results[128][0]), 1e-3)
    say('')
    say('       N   bridge [s]   wall [s]   wall per bridge hour [s]   real-time factor   '
        'us/step   ns/(step node)')
    for n_int, (span, wall, rtf, per_node, steps) in results.items():
        say(f'  {n_int:6d}   {span:10.0f}   {wall:8.3f}   {wall * HOUR / span:24.3f}   '
            f'{rtf:16.0f}   {1e6 * wall / steps:7.2f}   {1e9 * per_node:14.2f}')
    r = results[2048][3] / results[128][3]
    say(f'  cost per step per node, N = 2048 / N = 128: {r:.2f} (1 = exactly linear in N; '
        'the pentadiagonal LDL^T and Sherman-Morrison are O(N))')
    say('  N = 2048 ran a quarter of an hour (best of 3); its real-time factor is scaled from '
        'that span' if not quick else
        '  (--quick: spans shortened; the real-time factor is a rate, so it scales)')
    say(f'  end of the N = 128 run ({results[128][0]:g} s from a = 0.001 span at rest): FD '
        f'amplitude {amp:.6f} span, MSM a+ {case.a_plus:.6f} '
        f'({100 * (amp / case.a_plus - 1):+.3f} %)')
    return results


def section_dt(case: Case, quick: bool):
    say('')
    say('2. FD accuracy against dt (N = 128, U = 39 m/s, from 1.2 a+, settled limit cycle)')
    t_end = 60.0 if quick else 100.0  # dimensionless; ~30-50 relaxation times of a+
    dts = (0.04, 0.02, 0.01, 0.005, 0.0025)
    res = {}
    for dt in dts:
        _, amp, freq = case.numba_run(128, dt, t_end, 1.2 * case.a_plus, window_periods=20)
        res[dt] = (amp, freq)
        progress(f'dt = {dt:<6g}: amplitude {amp:.8f}, frequency {freq:.6f}')
    ref_a, ref_f = res[0.0025]
    # Richardson extrapolation with the observed order of each quantity (the frequency
    # converges at second order; the settled amplitude faster, the force being averaged
    # over the step's ends)
    def extrapolate(k):
        a, b, c = res[0.01][k], res[0.005][k], res[0.0025][k]
        p = math.log2(abs((a - b) / (b - c))) if b != c else 8.0
        return c + (c - b) / (2 ** p - 1)

    ex_a, ex_f = extrapolate(0), extrapolate(1)
    say(f'  run to t = {t_end:g} ({t_end / case.params.Omega:.0f} s), measured over the last 20 '
        'periods; reference dt = 0.0025')
    say('      dt    amplitude   err vs 0.0025   err vs dt->0   frequency   err vs 0.0025'
        '   err vs dt->0')
    for dt in dts:
        a, f = res[dt]
        say(f'  {dt:6g}   {a:.8f}   {100 * (a / ref_a - 1):+11.4f} %  '
            f'{100 * (a / ex_a - 1):+11.4f} %   {f:.6f}   {100 * (f / ref_f - 1):+11.4f} %  '
            f'{100 * (f / ex_f - 1):+11.4f} %')
    say('  observed order p = log2[(A(4h) - A(2h)) / (A(2h) - A(h))] (no reference needed):')
    for h in (0.01, 0.005, 0.0025):
        pa = math.log2(abs((res[4 * h][0] - res[2 * h][0]) / (res[2 * h][0] - res[h][0])))
        pf = math.log2(abs((res[4 * h][1] - res[2 * h][1]) / (res[2 * h][1] - res[h][1])))
        say(f'    h = {h:<6g}  (dt {4 * h:g}, {2 * h:g}, {h:g}): amplitude p = {pa:.2f}, '
            f'frequency p = {pf:.2f}')
    err01 = res[0.01][0] / ex_a - 1
    ferr = res[0.01][1] / ex_f - 1
    drift = abs(ferr) * case.mode.omega * HOUR * case.params.Omega
    say(f'  dt = 0.01: amplitude {100 * err01:+.3f} %, frequency {100 * ferr:+.4f} % '
        f'(trapezoidal rule: -(omega dt)^2/12 = {-100 * (case.mode.omega * DT) ** 2 / 12:.4f} %;'
        f' phase lag {drift:.1f} rad per bridge hour)')
    say(f'  dt = 0.02: amplitude {100 * (res[0.02][0] / ex_a - 1):+.3f} %; '
        f'dt = 0.005: {100 * (res[0.005][0] / ex_a - 1):+.3f} %')
    return res, ex_a


NUMBA_DTS = (0.04, 0.02, 0.01, 0.005)


def section_scipy(case: Case, quick: bool, rtf):
    say('')
    span = 60.0 if quick else SCIPY_SPAN
    t_end = case.to_dimless(span)
    say(f'3. solve_ivp on the same semi-discrete system (N = 128, 254 first-order ODEs), '
        f'{span:g} bridge seconds from 1.2 a+')
    say("   analytic dense Jacobian [[0, I], [-K, -(Cs + c I + diag f'(v))]] (the cable "
        'integral makes K and Cs dense: rank-one 1 1^T);')
    say(f'   atol = {ATOL_PER_RTOL:g} rtol; settled amplitude = mean lock-in (first-harmonic) '
        'amplitude over the last 10 periods')
    a0 = 1.2 * case.a_plus
    # reference: numba at small dt, Richardson-extrapolated, and a tight Radau run
    _, a_h, _ = case.numba_run(128, 0.0025, t_end, a0)
    _, a_h2, _ = case.numba_run(128, 0.00125, t_end, a0)
    ref = a_h2  # converged: it differs from dt = 0.0025 by ~1e-7 relative
    progress(f'reference: numba dt = 0.0025 {a_h:.8f}, dt = 0.00125 {a_h2:.8f} (used)')
    tight = 1e-7 if not quick else 1e-6
    w_t, a_t, _, sol = scipy_run(case, 'Radau', tight, t_end, a0)
    progress(f'cross-check: Radau rtol = {tight:g}: {a_t:.8f} ({100 * (a_t / ref - 1):+.4f} % '
             f'vs reference), {w_t:.1f} s, nfev {sol.nfev}')
    # numba over the same span: default dt and the largest dt that also meets 0.1 %
    numba = {}
    for dt in NUMBA_DTS:
        wall = case.numba_wall(128, dt, t_end, a0, repeats=5)
        _, amp, _ = case.numba_run(128, dt, t_end, a0)
        numba[dt] = (wall, amp, amp / ref - 1)
        progress(f'numba dt = {dt:<5g}: {wall * 1e3:.1f} ms (best of 5), amplitude {amp:.8f} '
                 f'({100 * (amp / ref - 1):+.4f} % vs reference)')
    say('')
    say('   method   rtol     jac      wall [s]  steps    nfev   njev    nlu   amplitude     '
        'vs reference')

    def row(method, rtol, sparse_jac=False):
        wall, amp, _, sol = scipy_run(case, method, rtol, t_end, a0, sparse_jac=sparse_jac)
        err = amp / ref - 1 if math.isfinite(amp) else math.nan
        ok = abs(err) <= MATCH
        say(f'   {method:<6}   {rtol:<8g} {"sparse" if sparse_jac else "dense":<7}'
            f'{wall:8.2f} {sol.n_steps:6d} {sol.nfev:7d} {sol.njev:6d} {sol.nlu:6d}   '
            f'{amp:.8f}  {100 * err:+8.4f} %  {"within 0.1 %" if ok else "no"}')
        return ok, (rtol, wall, amp, err, sol.n_steps)

    best = {}
    for method in ('BDF', 'Radau'):
        prev = None  # (ok, result) at the previous, looser tolerance
        for rtol in RTOLS:
            ok, res = row(method, rtol)
            if ok and prev is not None and prev[0]:
                best[method] = prev[1]
                # the chosen tolerance with a sparse (CSC) Jacobian; keep the faster
                ok_s, res_s = row(method, prev[1][0], sparse_jac=True)
                if ok_s and res_s[1] < prev[1][1]:
                    best[method] = res_s
                # time the chosen one once more (best of 2; the machine may be shared)
                rtol_b, wall_b, *rest = best[method]
                again = scipy_run(case, method, rtol_b, t_end, a0,
                                  sparse_jac=best[method] is res_s)[0]
                best[method] = (rtol_b, min(wall_b, again), *rest)
                break
            prev = (ok, res)
    say('   (each method scanned from loose to tight tolerance; chosen: the loosest one within '
        '0.1 % whose next')
    say('    tighter tolerance is within 0.1 % too, so that a lucky pass does not count; it is '
        'then repeated')
    say('    with a sparse Jacobian and the faster of the two is used below)')
    # the largest dt within 0.1 % whose next smaller dt is within 0.1 % too
    numba_match = next((a for a, b in zip(NUMBA_DTS, NUMBA_DTS[1:])
                        if abs(numba[a][2]) <= MATCH and abs(numba[b][2]) <= MATCH),
                       NUMBA_DTS[-1])
    say('')
    say(f'   wall times for the same {span:g} s span (x {HOUR / span:g} for one bridge hour):')
    for dt, (wall, _, err) in numba.items():
        say(f'     numba dt = {dt:<5g}  {wall * 1e3:8.2f} ms   amplitude {100 * err:+.4f} % vs '
            'reference' + ('   <- matched (within 0.1 %)' if dt == numba_match else ''))
    ratios = {}
    for method, (rtol, wall, _, err, steps) in best.items():
        r_match = wall / numba[numba_match][0]
        r_default = wall / numba[0.01][0]
        ratios[method] = (r_match, r_default)
        say(f'     {method:<6} rtol {rtol:<6g} {wall:8.2f} s    amplitude {100 * err:+.4f} %   '
            f'-> {r_match:6.0f}x slower than numba at dt = {numba_match:g}, {r_default:6.0f}x '
            f'than at dt = 0.01')
        n_numba = int(round(t_end / numba_match))
        say(f'            one bridge hour: {wall * HOUR / span:7.1f} s, real-time factor '
            f'{span / wall:7.1f}; {steps} steps (numba {n_numba}), '
            f'{1e3 * wall / steps:.2f} ms per step (numba '
            f'{1e6 * numba[numba_match][0] / n_numba:.1f} us)')
    return ratios, numba_match, numba


def section_summary(rtf, ratios, numba_match, numba, dt_res, ex_a):
    say('')
    say('4. Against the targets')

    def verdict(value, key):
        target, floor = TARGETS[key]
        if value >= target:
            return 'meets the target'
        return 'above the floor, below the target' if value >= floor else 'BELOW THE FLOOR'

    r128 = rtf[128][2]
    say(f'  real-time factor at N = 128: {r128:8.0f}   (target >= 10000, floor 2000): '
        f'{verdict(r128, "rtf")}')
    lin = rtf[2048][3] / rtf[128][3]
    say('  cost per step per node, N = 128 / 512 / 2048: '
        + ' / '.join(f'{1e9 * rtf[n][3]:.1f}' for n in (128, 512, 2048))
        + f' ns: ratio {lin:.2f}: ' + ('linear in N' if 0.5 <= lin <= 1.5 else 'NOT linear'))
    if ratios:
        method = min(ratios, key=lambda m: ratios[m][0])  # scipy's best method
        r_match, r_default = ratios[method]
        say(f'  speed-up over solve_ivp ({method}, its fastest within 0.1 %), matched accuracy '
            f'(numba dt = {numba_match:g}): {r_match:.0f}x   (target >= 250x, floor 50x): '
            f'{verdict(r_match, "speedup")}')
        say(f'  same, numba at the default dt = 0.01 (whose own amplitude error is '
            f'{100 * numba[0.01][2]:+.3f} %): {r_default:.0f}x: {verdict(r_default, "speedup")}')
    else:
        say('  speed-up over solve_ivp: no solve_ivp tolerance reached 0.1 %')
    say(f'  default dt = 0.01: settled amplitude {100 * (dt_res[0.01][0] / ex_a - 1):+.4f} % '
        'against dt -> 0; the validation tolerance against the MSM is 0.5 %')
    say(f'  total benchmark time {time.perf_counter() - T_START:.1f} s')


KERNEL_SPANS = ((128, HOUR), (512, HOUR / 4), (2048, HOUR / 16))


def kernel_cpu(case: Case, repeats: int = 5) -> dict:
    """Best-of-``repeats`` CPU seconds of one advance over each of KERNEL_SPANS (after
    a warm-up), {N: seconds}."""
    out = {}
    for n_int, span in KERNEL_SPANS:
        n = int(round(case.to_dimless(span) / DT))
        best = math.inf
        for k in range(repeats + 1):
            sim = fd.FDSimulation(case.params, n_intervals=n_int, dt=DT, backend='numba')
            sim.set_mode(case.mode, 1e-3)
            sim.set_wind(case.u)
            t0 = time.process_time()
            sim.advance(n if k else 10)
            if k:
                best = min(best, time.process_time() - t0)
        out[n_int] = best
    return out


def section_against(case: Case, tree: str, rounds: int = 2) -> None:
    """This tree's kernel against ``tree``'s, CPU time, rounds alternated (one run)."""
    import bridge_sim

    say(f'Kernel CPU time, this tree ({os.path.dirname(bridge_sim.__file__)}) against '
        f'{tree}; best of 5, rounds alternated')
    theirs, mine = rounds_against(__file__, '--kernel-cpu', tree, lambda: kernel_cpu(case),
                                  rounds, say)
    theirs = [{int(k): v for k, v in t.items()} for t in theirs]
    say('       N   bridge [s]   against [s CPU]   this tree [s CPU]   this / against')
    for n_int, span in KERNEL_SPANS:
        a = min(t[n_int] for t in theirs)
        b = min(m[n_int] for m in mine)
        say(f'  {n_int:6d}   {span:10.0f}   {a:15.4f}   {b:17.4f}   {b / a:14.3f}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='short spans (smoke test only)')
    ap.add_argument('--against', metavar='DIR', default=None,
                    help="only the kernel's CPU time against the checkout DIR's, alternated")
    ap.add_argument('--kernel-cpu', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    case = Case()
    if args.kernel_cpu:  # the child of --against: one JSON line
        import json

        print(json.dumps(kernel_cpu(case)))
        return 0
    if args.against:
        section_against(case, os.path.abspath(args.against))
        return 0
    section_setup(case)
    rtf = section_rtf(case, args.quick)
    dt_res, ex_a = section_dt(case, args.quick)
    ratios, numba_match, numba = section_scipy(case, args.quick, rtf)
    section_summary(rtf, ratios, numba_match, numba, dt_res, ex_a)
    import bench_accuracy  # benchmarks/ is on sys.path when this runs as a script

    bench_accuracy.section_bridges()
    if not args.quick:
        bench_accuracy.section_implicit()
    return 0


if __name__ == '__main__':
    sys.exit(main())
