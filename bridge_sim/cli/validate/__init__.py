"""Validate the finite-difference model against the MSM prediction (paper Sec. 6.3, Fig. 5).

Two models are checked, each against its own reference, so that a failure names the
right one (docs/validation.md, "validate: checks, output, exit codes"):

1. Discretisation check (full run only): the FD model against its own dt -> 0 limit.
   At the amplitude table's first, middle and last wind the FD map's exact periodic
   orbit (the continuation's shooting Newton, no settling noise) is solved at dt, dt/2
   and dt/4 on the run's grid; the measured order of convergence extrapolates it to
   dt -> 0 (``bridge_sim.analysis.convergence``). The step's own error is compared with
   the bound of the error model (``bridge_sim.physics.fd.accuracy``): beyond it a WARN,
   beyond 0.1 % a FAIL (the step is too coarse for this bridge), as is a cycle that
   takes steps on the scheme's stiff, second-order branch.
2. Model check: the MSM a+ against the converged FD. At winds across the paper's range
   u = 0.55 ... 0.90 (U = 26.9 ... 44.0 m/s; for another bridge the same span relative to
   u* and uc, kept below the next mode's uc where single-mode theory stops, and below the
   fold of a d3 < 0 < d5 section) the FD model (N = 128 intervals by default, dt
   following the bridge: 0.01 for the case study) starts in the mode shape at rest, once
   above the MSM upper branch a+(u) (at 1.2 a+) and once below it (0.8 a+, or half-way
   between the unstable branch a- and a+ where that is higher), and runs until settled;
   its amplitude, corrected by the step's own error from check 1, is compared with a+.
   Within 0.5 % it passes. Beyond that but within 0.5 eps^2 (eps: the largest rate of the
   MSM's amplitude equation over omega, its small parameter; the first-order theory
   neglects O(eps^2)) it passes with a WARN stating the MSM's error and eps: a property
   of the theory at that eps (a light deck, eps = 0.22), not of the FD. Beyond both, FAIL.
   The regimes (Fig. 5a-c: decay below u*, bistability between u* and uc, growth above
   uc) are judged alike, each FD history beside the MSM's eq. 27 from the same start.

Amplitude: the FD state is projected on the mode shape phi (q = x.phi / phi.phi); the
amplitude is the first-harmonic amplitude of q over the last period (the lock-in
estimate of ``bridge_sim.physics.model.envelope``, the one definition used everywhere),
the MSM's a. Settled: ``bridge_sim.analysis.settling``'s rule (10-period Hann windows,
1e-5 relative twice in a row, the separatrix guard); at rest: below 1e-3 of the start.
A run that does neither within its time limit (30 of its slowest MSM e-folding times, at
least 3000 dimensionless units = 3.3 bridge hours of the case study; --max-time SECONDS
sets it) is unsettled (a failure). The plan: ``bridge_sim.analysis.validation``.

Exit code 0: PASS, every check within its tolerance (WARN lines, if any, say where the
MSM or the step is off within what the theory or the 0.1 % limit allows); 1: FAIL (a
run did not settle or ended in the wrong regime, the FD's own step error exceeds 0.1 %,
or the converged FD differs from the MSM by more than 0.5 % and 0.5 eps^2); 2: a bad
option or bridge file (the message names it), or a bridge whose critical mode has no
stable cycle to validate. A --dt with an expected error past 0.1 % or stiff steps is
warned about (refused past omega dt = 0.5).

With --out DIR: fd_vs_msm.csv (the amplitude table, with each row's step error, converged
amplitude, eps and verdict), regimes.csv, regime_histories.csv (SI) and two PNG plots:
bifurcation.png (a+ and a- in metres vs U in m/s, stable solid, unstable dashed, the FD
points) and regimes.png (modal displacement in metres vs time in seconds).

Examples:
  bridge-sim validate                       full run: 15 winds x 2 starts, 3 checks (~12 s)
  bridge-sim validate --out results/        also write the CSV tables and plots
  bridge-sim validate --quick               3 winds, one start each, no discretisation check
  bridge-sim validate --quick --config bridge_sim/config/stiff_deck.yaml
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from bridge_sim.cli import common as C
from bridge_sim.cli.validate.outputs import check_out_dir

MIN_DT = 1e-5  # 1000 times finer than the case study's 0.01: the runs would take ~1000x


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--out', metavar='DIR', default=None,
                        help='write the CSV tables and PNG plots into DIR (created if needed)')
    parser.add_argument('--force', action='store_true',
                        help='replace the files of an earlier run in --out DIR')
    parser.add_argument('--n-intervals', metavar='N', type=C.integer(4, 4096), default=128,
                        help='FD subintervals along the span (default 128, as the paper)')
    dt_type = C.real(MIN_DT, 0.1, hint='dimensionless; a smaller step needs too many steps '
                     'to run')
    parser.add_argument('--dt', metavar='DT', type=dt_type, default=None,
                        help='FD time step, dimensionless (1/Omega units); default: the '
                        "bridge's recommended step (omega dt <= 0.088, the cycle's "
                        'aerodynamic damping on the fourth-order branch, error bound 1e-4; '
                        '0.01 for the case study)')
    parser.add_argument('--max-time', metavar='SECONDS', type=C.real(1.0, 1e8), default=None,
                        help='time limit of each run in bridge seconds; default: 30 of its '
                        'slowest growth or decay times (MSM), at least 3000 dimensionless '
                        'units (3.3 h of the case study)')
    parser.add_argument('--quick', action='store_true',
                        help=f'{V_QUICK} winds, one start each (for tests)')


V_QUICK = 3  # analysis.validation.QUICK_WINDS (not imported: --help stays light)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def main(args) -> int:
    from bridge_sim.analysis import validation as V
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.fd import accuracy
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.physics.model.msm import critical_mode

    t_start = time.perf_counter()
    out_dir = check_out_dir(args.out, args.force)
    params = load_params(args.config)
    crit = critical_mode(params)
    if not math.isfinite(crit.uc):
        raise V.ValidationError(f'b1 = {params.b1:g} >= 0: no mode gallops, nothing to '
                                'validate')
    winds = V.sweep_winds(params, crit, args.quick)
    for u in winds:
        if not crit.steady_amplitude(u) > 0:
            raise V.ValidationError(
                f'the MSM predicts no stable limit cycle of the {crit.mode.label} mode at '
                f'u = {u:.4f} (d3 = {crit.d3:.4g}, d5 = {crit.d5:.4g}: the amplitude equation '
                'does not saturate); there is no amplitude to validate'
            )
    if args.dt is None:
        dt = accuracy.recommended_time_step(params)
    else:
        dt = args.dt
        try:
            warning = accuracy.check_time_step(params, dt)
        except ValueError as exc:
            raise V.ValidationError(f'--dt: {exc}') from None
        if warning:
            _progress(f'validate: warning: --dt: {warning}')
    max_time = None if args.max_time is None else args.max_time * params.Omega
    from bridge_sim.io import inputs_checked

    inputs_checked('validate')
    sim = FDSimulation(params, n_intervals=args.n_intervals, dt=dt)
    l, Om = params.span, params.Omega
    plan = [(u, label, a0) for u in winds
            for label, a0 in V.sweep_starts(crit, u, args.quick)]
    regimes = V.regime_plan(crit, winds)
    # the full run's discretisation check: exact FD orbits at dt, dt/2, dt/4 at the
    # table's first, middle and last wind (analysis.convergence)
    from bridge_sim.analysis import convergence as K
    from bridge_sim.analysis.verdict import Verdict

    check_us = [] if args.quick else K.check_winds(winds)
    total = len(plan) + len(regimes)

    star = (f'u* = {crit.u_star:.4f} ({crit.U_star:.2f} m/s)' if crit.subcritical
            else f'{crit.kind}, no u*')
    _progress(f'validate: {crit.mode.label} mode, {star}, uc = {crit.uc:.4f} '
              f'({crit.Uc:.2f} m/s); FD N = {sim.n_intervals}, dt = {sim.dt:g} '
              f'({accuracy.step_error(params, sim.dt).describe()}), backend '
              f'{sim.backend}; {total} runs'
              + (f' and the discretisation check at {len(check_us)} winds' if check_us
                 else ''))
    t0 = time.perf_counter()
    sim.set_mode(crit.mode, 1e-3)
    sim.advance(2)  # compile (or load) the numba kernel before timing anything
    _progress(f'  kernel ready in {time.perf_counter() - t0:.1f} s')

    starts = [(u, a0, label) for u, label, a0 in plan]
    finished = [0]

    def report(step):
        def on_done(k, run):
            finished[0] += 1
            u = run.u
            _progress(f'[{finished[0]:2d}/{total}] u = {u:.4f} ({params.U_from_u(u):5.2f} m/s)'
                      f' from {run.name}{step}: {run.outcome} at t = {run.t_end / Om:4.0f} s, '
                      f'a = {run.amplitude:.6f} ({100 * V.rel(run.amplitude, crit.a_plus(u)):+.3f}'
                      f' % vs MSM)  (total {time.perf_counter() - t_start:4.1f} s)')
        return on_done

    _progress(f'  amplitude sweep: {len(plan)} runs together on the batched kernel')
    runs = V.settle_all(params, crit, sim.n_intervals, sim.dt, starts, report(''), max_time)
    checks, failures, warnings = [], [], []
    for u in check_us:
        t0 = time.perf_counter()
        c = K.check(params, crit, K.check_grid(sim.n_intervals), sim.dt, float(u),
                    crit.a_plus(u))
        checks.append(c)
        _progress(f'  discretisation check {c.describe(params.U_from_u(u))} '
                  f'({time.perf_counter() - t0:.1f} s)')
        if c.verdict is Verdict.FAIL:
            failures.append(f'discretisation: {c.describe(params.U_from_u(u))}'
                            + ('' if not c.amplitudes else
                               f', more than {100 * K.DT_TOLERANCE:g} %: the time step is '
                               'too coarse for this bridge'))
        elif c.verdict is Verdict.WARN:
            warnings.append(f'discretisation: {c.describe(params.U_from_u(u))}: beyond the '
                            "error model's bound")
    rows = []
    for (u, label, _), run in zip(plan, runs):
        point = V.Point(run, crit.a_plus(u), V.msm_epsilon(crit, u), K.error_at(checks, u))
        rows.append(point)
        where = f'u = {u:.4f} ({params.U_from_u(u):.2f} m/s) from {label}'
        if point.verdict is Verdict.FAIL:
            failures.append(f'{where}: {run.outcome}, a = {run.amplitude:.6g} '
                            f'({100 * point.model_rel:+.3f} % vs MSM, beyond '
                            f"{100 * V.TOLERANCE:g} % and the theory's "
                            f'{100 * V.msm_allowance(point.eps):.2g} %) {run.message}'.strip())
        elif point.verdict is Verdict.WARN:
            warnings.append(f'model: {where}: {V.msm_warning(point.model_rel, point.eps)}')

    reg_runs = []
    for k, (key, desc, u, a0, expected) in enumerate(regimes, finished[0] + 1):
        run = V.settle(sim, crit, u, a0, name=key, record=True, max_time=max_time)
        reg = V.judge_regime(crit, key, desc, expected, run, l)
        reg_runs.append(reg)
        if not reg.ok:
            failures.append(f'regime {key}: {reg.why}')
        elif reg.warn:
            warnings.append(f'model: regime {key}: {reg.warn}')
        _progress(f'[{k:2d}/{total}] regime {key} u = {u:.4f} ({params.U_from_u(u):5.2f} m/s) '
                  f'from a0 = {a0 * l:.3f} m: {run.outcome} at t = {run.t_end / Om:6.0f} s '
                  f'{run.wall:5.2f} s (total {time.perf_counter() - t_start:5.1f} s)')

    from bridge_sim.cli.validate.tables import format_convergence, format_regimes, format_sweep

    print(format_sweep(params, crit, sim, rows))
    print()
    if checks:
        print(format_convergence(params, checks, sim.n_intervals))
        print()
    print(format_regimes(params, crit, reg_runs))
    if out_dir is not None:
        from bridge_sim.cli.validate.outputs import write_outputs

        written = write_outputs(out_dir, params, crit, sim, rows, reg_runs)
        print()
        print('wrote ' + ', '.join(str(p) for p in written))
    print()
    for w in warnings:
        print(f'validate: WARN {w}')
    if failures:
        print(f'validate: FAIL ({len(failures)} checks):')
        for f in failures:
            print(f'  {f}')
        return 1
    worst = max(abs(r.model_rel) for r in rows)
    disc = (f'the FD within {100 * max(abs(c.error) for c in checks):.4f} % of its '
            f'dt -> 0 limit at {len(checks)} winds, ' if checks else
            'no discretisation check (--quick), ')
    print(f'validate: PASS{f" with {len(warnings)} warnings" if warnings else ""}: {disc}'
          f'{len(rows)} FD amplitudes within {100 * worst:.3f} % of the MSM a+ (tolerance '
          f"{100 * V.TOLERANCE:g} %, or {V.MSM_EPS2:g} eps^2 where the MSM's eps is "
          f'large: a WARN), {len(reg_runs)} regime runs as predicted '
          f'({time.perf_counter() - t_start:.1f} s)')
    return 0
