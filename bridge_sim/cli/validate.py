"""Validate the finite-difference model against the MSM prediction (paper Sec. 6.3, Fig. 5).

Two checks, both on the critical mode (antisymmetric 1 for the case study):

1. Limit-cycle amplitudes (Fig. 5d). At winds across the paper's range u = 0.55 ... 0.90
   (U = 26.9 ... 44.0 m/s; for another bridge the same span relative to u* and uc, kept
   below the next mode's uc where single-mode theory stops, and below the fold of a
   d3 < 0 < d5 section) the FD model (N = 128 intervals by default, dt following the
   bridge: omega dt = 0.088, 0.01 for the case study) starts in the mode shape at rest,
   once above the MSM upper branch a+(u) (at 1.2 a+) and once below it (0.8 a+, or
   half-way between the unstable branch a- and a+ where that is higher), and runs until
   settled. The settled FD amplitude is printed beside a+(u) with the relative difference;
   the full run repeats the first start at dt/2 and prints the Richardson extrapolation
   dt -> 0 too, which separates the time step's error from the MSM's.
2. The three regimes (Fig. 5a-c): below u* a large start decays to rest; between u* and
   uc (bistable) a start below a- decays and a start between a- and a+ grows to a+;
   above uc a small start grows to a+. Each FD history is compared with the MSM
   amplitude equation (eq. 27) integrated from the same start.

Amplitude: the FD state is projected on the mode shape phi (q = x.phi / phi.phi); the
amplitude is the first-harmonic amplitude of q over the last period (the lock-in
estimate of ``bridge_sim.physics.model.envelope``, the one definition used everywhere), which
is the MSM's a and, unlike sqrt(q^2 + (q'/omega)^2), does not ripple with the cycle's
third harmonic. Settled: the Hann-weighted mean of that amplitude over 10 periods changes by
less than 1e-5 (relative) from one window to the next, twice in a row; decayed to rest:
the window mean is below 1e-3 of the start. A run that does neither within 3000
dimensionless time units (3.3 bridge hours) counts as unsettled (a failure).

The exit code is 1 if any settled FD amplitude differs from the MSM a+ by more than
0.5 %, if a run does not settle, or if a regime ends in the wrong state. With the
default dt the FD amplitudes sit 0.01-0.07 % above a+ (the time step's share of that is
at most (omega dt)^4 = 6e-5: the amplitude converges at about fourth order in dt, since
the aerodynamic force is averaged over each step's ends; what remains is the FD grid's
and the first-order MSM's). A --dt whose expected error (omega dt)^4 exceeds 0.1 % is
warned about; past omega dt = 0.5 it is refused (``bridge_sim.physics.fd.accuracy``).
Exit code 2: a bad option or bridge file (the message names it), or a bridge whose
critical mode has no stable cycle to validate.

With --out DIR it writes fd_vs_msm.csv (the amplitude table), regimes.csv (one row per
regime run), regime_histories.csv (their time histories, SI) and two PNG plots:
bifurcation.png (a+ and a- in metres vs U in m/s, stable solid, unstable dashed, with
the FD points) and regimes.png (modal displacement in metres vs time in seconds).

Examples:
  bridge-sim validate                       full run: 15 winds x 2 starts (~5 s)
  bridge-sim validate --out results/        also write the CSV tables and plots
  bridge-sim validate --quick               3 winds, one start each (~2 s)
  bridge-sim validate --n-intervals 256     a finer FD grid
  bridge-sim validate --quick --config bridge_sim/config/stiff_deck.yaml
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bridge_sim.cli import common as C
from bridge_sim.errors import BridgeSimError

TOLERANCE = 0.005  # FD vs MSM amplitude, relative
WINDOW_PERIODS = 10
SAMPLES_PER_PERIOD = 16
SETTLE_RTOL = 1e-5
SETTLE_REPEATS = 2
REST_FRACTION = 1e-3
MAX_TIME = 3000.0  # dimensionless (1 bridge hour = 903)
START_ABOVE = 1.2
START_BELOW = 0.8

# Fig. 5d spans u = 0.55 ... 0.90; relative to the case study's u* = 0.532 and
# uc = 0.699 that is u* + 0.107 (uc - u*) ... uc + 1.2 (uc - u*).
PAPER_WINDS = (0.55, 0.90)
REL_WINDS = (0.107, 1.2)
N_WINDS = 15
QUICK_WINDS = 3


class ValidationError(BridgeSimError, ValueError):
    """The validation cannot be set up for this bridge or these options."""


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
                        help='FD time step, dimensionless (1/Omega units); default: '
                        'omega dt = 0.088 for the critical mode (0.01 for the case study)')
    parser.add_argument('--quick', action='store_true',
                        help=f'{QUICK_WINDS} winds, one start each (for tests)')


# --- one FD run until settled --------------------------------------------------------------
@dataclass
class Run:
    """One FD run from the mode shape at rest; amplitudes are span fractions."""

    name: str
    u: float
    a0: float
    outcome: str = ''  # 'cycle' | 'rest' | 'unsettled' | 'diverged'
    amplitude: float = math.nan  # last window mean of the envelope
    drift: float = math.nan  # relative change over the last window
    t_end: float = 0.0  # dimensionless
    wall: float = 0.0  # [s]
    message: str = ''
    t: np.ndarray = field(default=None, repr=False)  # sample times (recorded runs)
    q: np.ndarray = field(default=None, repr=False)  # modal coordinate
    env: np.ndarray = field(default=None, repr=False)  # its envelope
    msm_a: np.ndarray = field(default=None, repr=False)  # MSM a(t) from the same start


@dataclass
class Point:
    """One row of the amplitude table: an FD run at dt and, optionally, at dt/2."""

    run: Run
    a_plus: float  # MSM upper branch at run.u
    half: Run | None = None  # same start at dt/2 (full run only)

    @property
    def rel(self) -> float:
        return _rel(self.run.amplitude, self.a_plus)

    @property
    def ok(self) -> bool:
        return self.run.outcome == 'cycle' and abs(self.rel) <= TOLERANCE

    @property
    def extrapolated(self) -> float:
        """Richardson dt -> 0 from dt and dt/2 (fourth order: the settled amplitude's
        observed order, see benchmarks/bench_integrator.py); NaN without the dt/2 run."""
        if self.half is None or self.half.outcome != 'cycle':
            return math.nan
        return self.half.amplitude + (self.half.amplitude - self.run.amplitude) / 15.0


@dataclass(frozen=True)
class Windows:
    """How a run is sampled and judged (module doc): every ``stride`` steps, windows of
    ``n_win`` samples averaged with Hann ``weights``, at most ``max_windows``; ``phi``
    (norm ``norm``) the critical mode on the interior nodes."""

    stride: int
    n_win: int
    weights: np.ndarray
    phi: np.ndarray
    norm: float
    max_windows: int

    @classmethod
    def plan(cls, mode, dt: float, n_intervals: int) -> Windows:
        period = 2 * math.pi / mode.omega
        stride = max(1, round(period / (SAMPLES_PER_PERIOD * dt)))
        n_win = max(8, round(WINDOW_PERIODS * period / (stride * dt)))
        weights = np.hanning(n_win + 2)[1:-1]
        phi = mode.on_grid(n_intervals)[1:-1]
        return cls(stride, n_win, weights / weights.sum(), phi, float(phi @ phi),
                   math.ceil(MAX_TIME / (n_win * stride * dt)))


def judge_window(run: Run, m: float, first: bool, calm: int) -> tuple[str, int]:
    """One window's verdict on ``run`` from its Hann mean m of the envelope: sets
    run.amplitude and run.drift (against the previous window unless ``first``); returns
    ('rest' | 'cycle' | '', the count of calm windows in a row)."""
    if not first:
        run.drift = abs(m - run.amplitude) / m if m > 0 else 0.0
    run.amplitude = m
    if m < REST_FRACTION * run.a0:
        return 'rest', calm
    calm = calm + 1 if run.drift < SETTLE_RTOL else 0
    return ('cycle' if calm >= SETTLE_REPEATS else ''), calm


def settle(sim, crit, u: float, a0: float, name: str = '', record: bool = False) -> Run:
    """Run ``sim`` from ``a0`` times the mode shape at wind u until settled (module doc)."""
    from bridge_sim.physics.fd.simulation import IntegrationError
    from bridge_sim.physics.model.envelope import LockInEnvelope
    from bridge_sim.physics.model.msm import AmplitudeIntegrator

    mode = crit.mode
    run = Run(name, u, a0)
    dt = sim.dt
    wp = Windows.plan(mode, dt, sim.n_intervals)
    stride, n_win, phi, norm = wp.stride, wp.n_win, wp.phi, wp.norm
    lock = LockInEnvelope(mode.omega, stride * dt)

    sim.set_mode(mode, a0)
    sim.set_wind(u)
    amp = AmplitudeIntegrator(crit, a0) if record else None
    ts, qs, envs, msm = [], [], [], []
    if record:
        ts, qs, envs, msm = [0.0], [a0], [a0], [a0]
    env = np.empty(n_win)
    calm = 0
    start = time.perf_counter()
    try:
        for w in range(wp.max_windows):
            for i in range(n_win):
                sim.advance(stride)
                q = (sim.x @ phi) / norm
                env[i] = lock.update(q, (sim.v @ phi) / norm)
                if record:
                    ts.append(sim.t)
                    qs.append(q)
                    envs.append(env[i])
                    msm.append(amp.advance(u, stride * dt))
            verdict, calm = judge_window(run, float(wp.weights @ env), w == 0, calm)
            if verdict:
                run.outcome = verdict
                break
        else:
            run.outcome = 'unsettled'
            run.message = f'not settled after t = {sim.t:g} (drift {run.drift:.2g})'
    except IntegrationError as exc:
        run.outcome = 'diverged'
        run.message = str(exc)
    run.t_end = sim.t
    run.wall = time.perf_counter() - start
    if record:
        run.t, run.q, run.env, run.msm_a = map(np.asarray, (ts, qs, envs, msm))
    return run


# --- the plan --------------------------------------------------------------------------------
def wind_range(params, crit) -> tuple[float, float]:
    """(lo, hi) of the amplitude table's winds (dimensionless); ValidationError if the
    critical mode has no stable cycle anywhere."""
    from bridge_sim.physics.model.msm import analyse_modes

    if getattr(params, 'is_dimensionless', False) is False and params == _case_study():
        return PAPER_WINDS
    others = sorted(a.uc for a in analyse_modes(params, 4) if a is not crit)
    next_uc = next((u for u in others if u > crit.uc), math.inf)
    kind = crit.kind
    if kind == 'unbounded':
        raise ValidationError(
            f'the MSM predicts no stable limit cycle of the {crit.mode.label} mode '
            f'(d3 = {crit.d3:.4g}, d5 = {crit.d5:.4g} >= 0: the amplitude equation does not '
            'saturate); there is no amplitude to validate'
        )
    if kind == 'subcritical':
        span = crit.uc - crit.u_star
        lo, hi = crit.u_star + REL_WINDS[0] * span, crit.uc + REL_WINDS[1] * span
    else:
        lo, hi = 1.05 * crit.uc, 1.3 * crit.uc
    # single-mode theory: stay below half-way to the next mode's uc
    hi = min(hi, crit.uc + 0.5 * (next_uc - crit.uc))
    fold = crit.fold_u
    if math.isfinite(fold):  # d3 < 0 < d5: the stable cycle ends at the fold
        hi = min(hi, crit.uc + 0.8 * (fold - crit.uc))
    if kind != 'subcritical':
        lo = min(lo, crit.uc + 0.25 * (hi - crit.uc))
    return lo, hi


def _case_study():
    from bridge_sim.physics.model.params import BridgeParams

    return BridgeParams()


def sweep_winds(params, crit, quick: bool) -> np.ndarray:
    """Winds of the amplitude table (dimensionless)."""
    lo, hi = wind_range(params, crit)
    return np.linspace(lo, hi, QUICK_WINDS if quick else N_WINDS)


def sweep_starts(crit, u: float, quick: bool) -> list[tuple[str, float]]:
    ap, am = (float(b[0]) for b in crit.branches(u))
    starts = [(f'{START_ABOVE:.2f} a+', START_ABOVE * ap)]
    if not quick:
        below = START_BELOW * ap
        label = f'{START_BELOW:.2f} a+'
        if math.isfinite(am) and below < am + 0.5 * (ap - am):
            below = am + 0.5 * (ap - am)
            label = f'{below / ap:.2f} a+'
        starts.append((label, below))
    return starts


def regime_plan(crit, winds=None) -> list[tuple[str, str, float, float, str]]:
    """(key, description, u, a0, expected outcome) for Fig. 5a-c; ``winds``: the
    amplitude table's winds (the soft case's galloping run uses their middle one)."""
    uc, us = crit.uc, crit.u_star
    span = uc - us
    u_soft = float(np.median(winds)) if winds is not None else 1.15 * uc
    # "large": above any cycle at that wind, the size of the jump at uc (or of the cycle
    # in the middle of the table when the bifurcation is soft), inside the basin
    a_big = START_ABOVE * crit.steady_amplitude(1.001 * uc if crit.subcritical else u_soft)
    a_big = min(a_big, 0.8 * crit.basin((0.85 * us) if crit.subcritical else 0.85 * uc))
    if crit.subcritical:
        plan = [('a', 'u < u*: large start', 0.85 * us, a_big, 'rest')]
    else:
        plan = [('a', 'u < uc: large start', 0.85 * uc, a_big, 'rest')]
    if crit.subcritical:
        ub = 0.5 * (us + uc)
        ap, am = (float(b[0]) for b in crit.branches(ub))
        plan.append(('b-small', 'u* < u < uc: start below a-', ub, 0.7 * am, 'rest'))
        plan.append(('b-large', 'u* < u < uc: start between a- and a+', ub,
                     am + 0.3 * (ap - am), 'cycle'))
        uc_run = uc + 0.6 * span
        if winds is not None:
            uc_run = min(uc_run, float(np.max(winds)))
    else:
        uc_run = u_soft
    plan.append(('c', 'u > uc: small start', uc_run, 0.05 * crit.a_plus(uc_run), 'cycle'))
    return plan


#: the files --out DIR receives (issue 12.9: never overwritten without --force)
OUTPUT_FILES = ('fd_vs_msm.csv', 'regimes.csv', 'regime_histories.csv', 'bifurcation.png',
                'regimes.png')


def _check_out_dir(out, force: bool = False) -> Path | None:
    """--out DIR, checked before any work by the one output path (bridge_sim.io): a
    directory, or creatable as one, reached through no symbolic link, whose output files
    do not exist yet (unless ``force``) and are regular files if they do."""
    from bridge_sim.io import check_output_dir, check_output_file

    if out is None:
        return None
    path = check_output_dir(out, '--out', create=False)
    if path.is_dir():
        for f in OUTPUT_FILES:
            check_output_file(path / f, f'--out {f}:', force=force)
    return path


# --- reporting ---------------------------------------------------------------------------------
def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _rel(fd, msm):
    return (fd - msm) / msm


def main(args) -> int:
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.fd import accuracy
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.physics.model.msm import critical_mode

    t_start = time.perf_counter()
    out_dir = _check_out_dir(args.out, args.force)
    params = load_params(args.config)
    crit = critical_mode(params)
    if not math.isfinite(crit.uc):
        raise ValidationError(f'b1 = {params.b1:g} >= 0: no mode gallops, nothing to validate')
    winds = sweep_winds(params, crit, args.quick)
    for u in winds:
        if not crit.steady_amplitude(u) > 0:
            raise ValidationError(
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
            raise ValidationError(f'--dt: {exc}') from None
        if warning:
            _progress(f'validate: warning: --dt: {warning}')
    from bridge_sim.io import inputs_checked

    inputs_checked('validate')
    sim = FDSimulation(params, n_intervals=args.n_intervals, dt=dt)
    # the full run repeats the first start of each wind at dt/2 to separate the time
    # step's error from the MSM's (Richardson extrapolation to dt -> 0)
    sim_half = None if args.quick else FDSimulation(params, n_intervals=args.n_intervals,
                                                    dt=dt / 2)
    l, Om = params.span, params.Omega
    plan = [(u, label, a0, i == 0 and sim_half is not None) for u in winds
            for i, (label, a0) in enumerate(sweep_starts(crit, u, args.quick))]
    regimes = regime_plan(crit, winds)
    refined = [i for i, (*_, refine) in enumerate(plan) if refine]
    total = len(plan) + len(refined) + len(regimes)

    star = (f'u* = {crit.u_star:.4f} ({crit.U_star:.2f} m/s)' if crit.subcritical
            else f'{crit.kind}, no u*')
    _progress(f'validate: {crit.mode.label} mode, {star}, uc = {crit.uc:.4f} '
              f'({crit.Uc:.2f} m/s); FD N = {sim.n_intervals}, dt = {sim.dt:g} '
              f'(omega dt = {crit.omega * sim.dt:.3f}, expected error <= '
              f'{100 * accuracy.step_accuracy(params, sim.dt):.2g} %), backend '
              f'{sim.backend}; {total} runs')
    t0 = time.perf_counter()
    sim.set_mode(crit.mode, 1e-3)
    sim.advance(2)  # compile (or load) the numba kernel before timing anything
    _progress(f'  kernel ready in {time.perf_counter() - t0:.1f} s')

    from bridge_sim.cli.validate_batch import settle_all

    starts = [(u, a0, label) for u, label, a0, _ in plan]
    finished = [0]

    def report(step):
        def on_done(k, run):
            finished[0] += 1
            u = run.u
            _progress(f'[{finished[0]:2d}/{total}] u = {u:.4f} ({params.U_from_u(u):5.2f} m/s)'
                      f' from {run.name}{step}: {run.outcome} at t = {run.t_end / Om:4.0f} s, '
                      f'a = {run.amplitude:.6f} ({100 * _rel(run.amplitude, crit.a_plus(u)):+.3f}'
                      f' % vs MSM)  (total {time.perf_counter() - t_start:4.1f} s)')
        return on_done

    _progress(f'  amplitude sweep: {len(plan)} runs together on the batched kernel'
              + (f', then {len(refined)} at dt/2' if refined else ''))
    runs = settle_all(params, crit, sim.n_intervals, sim.dt, starts, report(''))
    halves = {}
    if refined:
        done_half = settle_all(params, crit, sim_half.n_intervals, sim_half.dt,
                               [starts[i] for i in refined], report(' at dt/2'))
        halves = dict(zip(refined, done_half))
    rows, failures = [], []
    for i, ((u, label, _, _), run) in enumerate(zip(plan, runs)):
        point = Point(run, crit.a_plus(u), halves.get(i))
        rows.append(point)
        if not point.ok:
            failures.append(f'u = {u:.4f} from {label}: {run.outcome}, a = '
                            f'{run.amplitude:.6g} ({100 * point.rel:+.3f} % vs MSM) '
                            f'{run.message}'.strip())

    reg_runs = []
    for k, (key, desc, u, a0, expected) in enumerate(regimes, finished[0] + 1):
        run = settle(sim, crit, u, a0, name=key, record=True)
        target = crit.steady_amplitude(u) if expected == 'cycle' else 0.0
        ok = run.outcome == expected
        if ok and expected == 'cycle':
            ok = abs(_rel(run.amplitude, target)) <= TOLERANCE
        reg_runs.append((key, desc, expected, target, run, ok))
        if not ok:
            if run.outcome == expected:  # the right state, the wrong amplitude
                why = (f'cycle at a = {run.amplitude * l:.4f} m, '
                       f'{100 * _rel(run.amplitude, target):+.3f} % vs MSM (tolerance '
                       f'{100 * TOLERANCE:g} %)')
            else:
                why = (f'expected {expected}, got {run.outcome} (a = {run.amplitude * l:.4g} m) '
                       f'{run.message}').strip()
            failures.append(f'regime {key}: {why}')
        _progress(f'[{k:2d}/{total}] regime {key} u = {u:.4f} ({params.U_from_u(u):5.2f} m/s) '
                  f'from a0 = {a0 * l:.3f} m: {run.outcome} at t = {run.t_end / Om:6.0f} s '
                  f'{run.wall:5.2f} s (total {time.perf_counter() - t_start:5.1f} s)')

    print(format_sweep(params, crit, sim, rows))
    print()
    print(format_regimes(params, crit, reg_runs))
    if out_dir is not None:
        written = write_outputs(out_dir, params, crit, sim, rows, reg_runs)
        print()
        print('wrote ' + ', '.join(str(p) for p in written))
    print()
    if failures:
        print(f'validate: FAIL ({len(failures)} of {total} runs):')
        for f in failures:
            print(f'  {f}')
        return 1
    worst = max(abs(r.rel) for r in rows)
    print(f'validate: PASS: {len(rows)} FD amplitudes within {100 * worst:.3f} % of the MSM '
          f'a+ (tolerance {100 * TOLERANCE:g} %), {len(reg_runs)} regime runs as predicted '
          f'({time.perf_counter() - t_start:.1f} s)')
    return 0


def format_sweep(params, crit, sim, rows) -> str:
    l, Om = params.span, params.Omega
    out = [f'FD settled amplitude vs MSM a+ (Fig. 5d): {crit.mode.label} mode, FD N = '
           f'{sim.n_intervals}, dt = {sim.dt:g}; tolerance {100 * TOLERANCE:g} %',
           '      u  U [m/s]  start     MSM a+      FD a       diff  dt->0 diff  a+ [m]  '
           'FD [m]  settled [s]   drift  ok']
    for r in rows:
        run = r.run
        ex = r.extrapolated
        ex_txt = f'{100 * _rel(ex, r.a_plus):+8.3f} %' if math.isfinite(ex) else f'{"":>10}'
        out.append(f'  {run.u:.4f}  {params.U_from_u(run.u):6.2f}  {run.name:<8}'
                   f'{r.a_plus:>9.6f}{run.amplitude:>10.6f}  {100 * r.rel:+7.3f} %  {ex_txt}'
                   f'{r.a_plus * l:>8.4f}{run.amplitude * l:>8.4f}{run.t_end / Om:>12.0f}'
                   f'{run.drift:>9.1e}  {"ok" if r.ok else "FAIL"}')
    if any(math.isfinite(r.extrapolated) for r in rows):
        out.append(f'  dt->0: Richardson extrapolation of the runs at dt = {sim.dt:g} and '
                   f'{sim.dt / 2:g} (the settled amplitude converges at about 4th order)')
    return '\n'.join(out)


def format_regimes(params, crit, reg_runs) -> str:
    l, Om = params.span, params.Omega
    out = ['Regimes (Fig. 5a-c): FD from the mode shape at rest vs the MSM prediction',
           '  case     u       U [m/s]  regime      a0 [m]  expected  FD       '
           'final a [m]  MSM [m]  t [s]  ok',
           ]
    for key, _, expected, target, run, ok in reg_runs:
        out.append(f'  {key:<8}{run.u:.4f}  {params.U_from_u(run.u):6.2f}    '
                   f'{crit.regime(run.u):<10}{run.a0 * l:>8.3f}  {expected:<9} '
                   f'{run.outcome:<9}{run.amplitude * l:>10.5f}{target * l:>9.4f}'
                   f'{run.t_end / Om:>7.0f}  {"ok" if ok else "FAIL"}')
    for i in range(0, len(reg_runs), 2):
        out.append(('  cases: ' if i == 0 else '         ')
                   + '; '.join(f'{k}: {d}' for k, d, *_ in reg_runs[i:i + 2]))
    return '\n'.join(out)


# --- files ------------------------------------------------------------------------------------
def write_outputs(out: Path, params, crit, sim, rows, reg_runs) -> list[Path]:
    """The CSV tables and the two PNG plots; returns the paths written."""
    from bridge_sim.io import atomic_output, check_output_dir

    check_output_dir(out, '--out')
    l, Om = params.span, params.Omega
    paths = []

    p = out / 'fd_vs_msm.csv'
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['u', 'U_m_per_s', 'start', 'a0', 'msm_a_plus', 'fd_a', 'rel_diff',
                    'msm_a_plus_m', 'fd_a_m', 'outcome', 'settled_t_s', 'drift',
                    'n_intervals', 'dt', 'fd_a_half_dt', 'fd_a_extrapolated',
                    'rel_diff_extrapolated', 'ok'])
        for r in rows:
            run, ap = r.run, r.a_plus
            half = r.half.amplitude if r.half is not None else math.nan
            ex = r.extrapolated
            w.writerow([f'{run.u:.6f}', f'{params.U_from_u(run.u):.4f}', run.name,
                        f'{run.a0:.8e}', f'{ap:.8e}', f'{run.amplitude:.8e}', f'{r.rel:.6e}',
                        f'{ap * l:.6f}', f'{run.amplitude * l:.6f}', run.outcome,
                        f'{run.t_end / Om:.2f}', f'{run.drift:.3e}', sim.n_intervals,
                        sim.dt, f'{half:.8e}', f'{ex:.8e}', f'{_rel(ex, ap):.6e}',
                        int(r.ok)])
    paths.append(p)

    p = out / 'regimes.csv'
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['case', 'description', 'u', 'U_m_per_s', 'msm_regime', 'a0_m',
                    'expected', 'outcome', 'fd_final_a_m', 'msm_steady_a_m', 'end_t_s', 'ok'])
        for key, desc, expected, target, run, ok in reg_runs:
            w.writerow([key, desc, f'{run.u:.6f}', f'{params.U_from_u(run.u):.4f}',
                        crit.regime(run.u), f'{run.a0 * l:.6f}', expected, run.outcome,
                        f'{run.amplitude * l:.6f}', f'{target * l:.6f}',
                        f'{run.t_end / Om:.2f}', int(ok)])
    paths.append(p)

    p = out / 'regime_histories.csv'
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['case', 't_s', 'q_m', 'fd_envelope_m', 'msm_a_m'])
        for key, _, _, _, run, _ in reg_runs:
            for t, q, e, a in zip(run.t / Om, run.q * l, run.env * l, run.msm_a * l):
                w.writerow([key, f'{t:.3f}', f'{q:.6e}', f'{e:.6e}', f'{a:.6e}'])
    paths.append(p)

    from bridge_sim.cli.validate_plots import plots

    paths += plots(out, params, crit, sim, rows, reg_runs)
    return paths
