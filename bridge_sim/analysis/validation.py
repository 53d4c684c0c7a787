"""validate's plan and judgement, as data: which FD runs to make, running them until
the settling rule (``analysis.settling``) says they are done, and whether they agree
with the MSM. ``bridge_sim.cli.validate`` only parses, calls, prints and writes.

The plan (``cli/validate.py``'s doc for the whole method): amplitude-table winds across
the paper's range u = 0.55 ... 0.90 (for another bridge the same span relative to u* and
uc, kept below the next mode's uc and the fold of a d3 < 0 < d5 section), two starts
each (1.2 a+ and 0.8 a+, or half-way between a- and a+ where that is higher), and the
three regimes of Fig. 5a-c. Each run's time limit follows its slowest MSM rate
(``settling.time_limit``), at least ``settling.MAX_TIME``; ``max_time`` overrides it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.analysis import settling as S
from bridge_sim.analysis.verdict import Verdict
from bridge_sim.errors import AnalysisError

TOLERANCE = 0.005  # FD vs MSM amplitude, relative
MSM_EPS2 = 0.5  # the first-order MSM may be off by up to 0.5 eps^2 (msm_allowance):
# measured FD (N = 128, dt -> 0) - MSM <= 0.19 eps^2 where eps >= 0.06 (light decks up to
# eps = 0.24, +0.69 %), the grid's 0.01-0.07 % below that
START_ABOVE = 1.2
START_BELOW = 0.8
# Fig. 5d spans u = 0.55 ... 0.90; relative to the case study's u* = 0.532 and
# uc = 0.699 that is u* + 0.107 (uc - u*) ... uc + 1.2 (uc - u*).
PAPER_WINDS = (0.55, 0.90)
REL_WINDS = (0.107, 1.2)
N_WINDS = 15
QUICK_WINDS = 3


class ValidationError(AnalysisError, ValueError):
    """The validation cannot be set up for this bridge or these options."""


@dataclass
class Run:
    """One FD run from the mode shape at rest; amplitudes are span fractions."""

    name: str
    u: float
    a0: float
    max_time: float = S.MAX_TIME  # dimensionless
    outcome: S.Outcome = S.Outcome.PENDING  # one of settling.OUTCOMES once finished
    amplitude: float = math.nan  # last window mean of the envelope
    drift: float = math.nan  # relative change over the last window
    t_end: float = 0.0  # dimensionless
    wall: float = 0.0  # [s]
    message: str = ''
    t: np.ndarray = field(default=None, repr=False)  # sample times (recorded runs)
    q: np.ndarray = field(default=None, repr=False)  # modal coordinate
    env: np.ndarray = field(default=None, repr=False)  # its envelope
    msm_a: np.ndarray = field(default=None, repr=False)  # MSM a(t) from the same start

    def judge(self, tracker: S.Tracker, window_mean: float) -> S.Outcome:
        verdict = tracker.update(window_mean)
        self.amplitude, self.drift = tracker.amplitude, tracker.drift
        return verdict

    def unsettled(self, t: float) -> None:
        self.outcome = S.Outcome.UNSETTLED
        self.message = (f'not settled after t = {t:g} (drift {self.drift:.2g}); a longer '
                        '--max-time lets it run on')


def rel(fd, msm):
    return (fd - msm) / msm


def msm_epsilon(crit, u: float, a: float | None = None) -> float:
    """The MSM's small parameter at wind u on its cycle a (a+ by default): the largest
    rate of its amplitude equation, |d0|, d1 u, |d3| a^2 / (4u), |d5| a^4 / (16 u^3),
    over omega. The first-order theory neglects terms of relative size O(eps^2)."""
    a = crit.a_plus(u) if a is None else a
    terms = [abs(crit.d0), crit.d1 * u]
    if math.isfinite(a) and a > 0:
        terms += [abs(crit.d3) * a * a / (4 * u), abs(crit.d5) * a**4 / (16 * u**3)]
    return max(terms) / crit.omega


def msm_allowance(eps: float) -> float:
    """How far the first-order MSM may be off where eps is large: MSM_EPS2 eps^2."""
    return MSM_EPS2 * eps * eps


def model_verdict(diff: float, eps: float) -> Verdict:
    """OK (within TOLERANCE), WARN (beyond it but within what the first-order theory's
    neglected O(eps^2) terms allow: the MSM's error, not the FD's) or FAIL."""
    if not math.isfinite(diff):
        return Verdict.FAIL
    if abs(diff) <= TOLERANCE:
        return Verdict.OK
    return Verdict.WARN if abs(diff) <= msm_allowance(eps) else Verdict.FAIL


@dataclass
class Point:
    """One row of the amplitude table: an FD run and the model check on it."""

    run: Run
    a_plus: float  # MSM upper branch at run.u
    eps: float = math.nan  # msm_epsilon at run.u
    dt_error: float = math.nan  # the FD's own step error here (discretisation check)

    @property
    def rel(self) -> float:
        return rel(self.run.amplitude, self.a_plus)

    @property
    def converged(self) -> float:
        """The FD amplitude corrected to dt -> 0 (the settled one without the check)."""
        if math.isfinite(self.dt_error):
            return self.run.amplitude / (1 + self.dt_error)
        return self.run.amplitude

    @property
    def model_rel(self) -> float:
        """The model check's difference: the MSM a+ against the converged FD."""
        return rel(self.converged, self.a_plus)

    @property
    def verdict(self) -> Verdict:
        if self.run.outcome != S.Outcome.CYCLE:
            return Verdict.FAIL
        return model_verdict(self.model_rel, self.eps)

    @property
    def ok(self) -> bool:
        return self.verdict is not Verdict.FAIL


@dataclass
class Regime:
    """One regime run of Fig. 5a-c and its verdict."""

    key: str
    description: str
    expected: S.Outcome  # REST | CYCLE
    target: float  # the MSM's steady amplitude (0 for rest)
    run: Run
    ok: bool = False
    why: str = ''
    warn: str = ''  # the MSM off beyond TOLERANCE but within its O(eps^2)


# --- time limits ------------------------------------------------------------------------------
def run_time_limit(crit, u: float, a0: float, max_time: float | None = None) -> float:
    """The time limit of one run: ``max_time`` if given, else ``settling.time_limit`` of
    the MSM's rates d(da/dt)/da at the start a0 and at the state it should end in."""
    if max_time is not None:
        return max_time
    end = crit.steady_amplitude(u) if crit.rate(a0, u) > 0 else 0.0
    if not end > 0:
        end = 0.0
    rates = [float(crit.rate_slope(a0, u)), float(crit.rate_slope(end, u))]
    limit = S.time_limit(rates)
    return limit if math.isfinite(limit) else 10 * S.MAX_TIME


# --- one FD run until settled -------------------------------------------------------------------
def settle(sim, crit, u: float, a0: float, name: str = '', record: bool = False,
           max_time: float | None = None) -> Run:
    """Run ``sim`` from ``a0`` times the mode shape at wind u until settled."""
    from bridge_sim.physics.fd.simulation import IntegrationError
    from bridge_sim.physics.model.envelope import LockInEnvelope
    from bridge_sim.physics.model.msm import AmplitudeIntegrator

    mode = crit.mode
    run = Run(name, u, a0, run_time_limit(crit, u, a0, max_time))
    dt = sim.dt
    wp = S.Windows.plan(mode.omega, dt, run.max_time)
    phi = mode.on_grid(sim.n_intervals)[1:-1]
    norm = float(phi @ phi)
    lock = LockInEnvelope(mode.omega, wp.stride * dt)
    tracker = S.Tracker(a0)

    sim.set_mode(mode, a0)
    sim.set_wind(u)
    amp = AmplitudeIntegrator(crit, a0) if record else None
    ts, qs, envs, msm = ([0.0], [a0], [a0], [a0]) if record else ([], [], [], [])
    env = np.empty(wp.n_win)
    start = time.perf_counter()
    try:
        for _ in range(wp.max_windows):
            for i in range(wp.n_win):
                sim.advance(wp.stride)
                q = (sim.x @ phi) / norm
                env[i] = lock.update(q, (sim.v @ phi) / norm)
                if record:
                    ts.append(sim.t)
                    qs.append(q)
                    envs.append(env[i])
                    msm.append(amp.advance(u, wp.stride * dt))
            verdict = run.judge(tracker, wp.mean(env))
            if verdict:
                run.outcome = verdict
                break
        else:
            run.unsettled(sim.t)
    except IntegrationError as exc:
        run.outcome = S.Outcome.DIVERGED
        run.message = str(exc)
    run.t_end = sim.t
    run.wall = time.perf_counter() - start
    if record:
        run.t, run.q, run.env, run.msm_a = map(np.asarray, (ts, qs, envs, msm))
    return run


def settle_all(params, crit, n_intervals: int, dt: float, starts, on_done=None,
               max_time: float | None = None) -> list[Run]:
    """``settle`` for every (u, a0, name) of ``starts`` at once on the batched kernel
    (``physics.fd.batch``: 8 members to a group of SIMD lanes; members are not coupled,
    and a member's state is the single-run kernel's bit for bit).
    Each member is judged by the same rule, window for window; a member that settles
    leaves the batch. Returns the runs in the order of ``starts``; ``on_done(index, run)``
    is called as each finishes."""
    from bridge_sim.physics.fd.batch import FDBatch
    from bridge_sim.physics.fd.simulation import OK
    from bridge_sim.physics.model.envelope import LockInEnvelope

    mode = crit.mode
    runs = [Run(name, u, a0, run_time_limit(crit, u, a0, max_time)) for u, a0, name in starts]
    if not runs:
        return runs
    wp = S.Windows.plan(mode.omega, dt, max(r.max_time for r in runs))
    phi = mode.on_grid(n_intervals)[1:-1]
    norm = float(phi @ phi)
    batch = FDBatch(params, [u for u, _, _ in starts], n_intervals, dt)
    batch.set_mode(mode.on_grid(n_intervals), [a0 for _, a0, _ in starts])
    locks = [LockInEnvelope(mode.omega, wp.stride * dt) for _ in runs]
    trackers = [S.Tracker(a0) for _, a0, _ in starts]
    alive = np.arange(len(runs))  # batch column -> run
    env = np.empty(wp.n_win)
    start = time.perf_counter()

    def finish(k, outcome, message='', t_end=None):
        run = runs[k]
        run.outcome = outcome
        run.message = message or run.message
        run.t_end = batch.t if t_end is None else t_end
        run.wall = time.perf_counter() - start
        if on_done is not None:
            on_done(k, run)

    for _ in range(wp.max_windows):
        samples, fail = batch.advance(wp.steps, wp.stride, phi)
        status = batch.status
        done = np.zeros(alive.size, dtype=bool)
        for j, k in enumerate(alive):
            run = runs[k]
            if status[j] != OK:
                finish(k, S.Outcome.DIVERGED, 'the FD state became non-finite or ran away at '
                       f't = {fail[j] * dt:g}', fail[j] * dt)
                done[j] = True
                continue
            q = samples[0, :, j] / norm
            qd = samples[1, :, j] / norm
            for i in range(wp.n_win):
                env[i] = locks[k].update(q[i], qd[i])
            verdict = run.judge(trackers[k], wp.mean(env))
            if verdict:
                finish(k, verdict)
                done[j] = True
            elif batch.t >= run.max_time - 0.5 * wp.steps * dt:
                run.unsettled(batch.t)
                finish(k, S.Outcome.UNSETTLED)
                done[j] = True
        alive = batch.retire(done, alive)
        if alive is None:
            break
    for k in (alive if alive is not None else ()):
        runs[k].unsettled(batch.t)
        finish(k, S.Outcome.UNSETTLED)
    return runs


# --- the plan ----------------------------------------------------------------------------------
def wind_range(params, crit) -> tuple[float, float]:
    """(lo, hi) of the amplitude table's winds (dimensionless); ValidationError if the
    critical mode has no stable cycle anywhere."""
    from bridge_sim.physics.model.msm import analyse_modes

    if params == _case_study():  # a DimensionlessParams never equals a BridgeParams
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
        plan = [('a', 'u < u*: large start', 0.85 * us, a_big, S.Outcome.REST)]
    else:
        plan = [('a', 'u < uc: large start', 0.85 * uc, a_big, S.Outcome.REST)]
    if crit.subcritical:
        ub = 0.5 * (us + uc)
        ap, am = (float(b[0]) for b in crit.branches(ub))
        plan.append(('b-small', 'u* < u < uc: start below a-', ub, 0.7 * am, S.Outcome.REST))
        plan.append(('b-large', 'u* < u < uc: start between a- and a+', ub,
                     am + 0.3 * (ap - am), S.Outcome.CYCLE))
        uc_run = uc + 0.6 * span
        if winds is not None:
            uc_run = min(uc_run, float(np.max(winds)))
    else:
        uc_run = u_soft
    plan.append(('c', 'u > uc: small start', uc_run, 0.05 * crit.a_plus(uc_run),
                 S.Outcome.CYCLE))
    return plan


def judge_regime(crit, key: str, desc: str, expected: str, run: Run, span: float) -> Regime:
    """A regime run's verdict: the expected state and, for a cycle, the MSM amplitude
    within TOLERANCE, or within the first-order theory's O(eps^2) (a warning)."""
    target = crit.steady_amplitude(run.u) if expected == S.Outcome.CYCLE else 0.0
    reg = Regime(key, desc, expected, target, run, run.outcome == expected)
    if reg.ok and expected == S.Outcome.CYCLE:
        diff = rel(run.amplitude, target)
        eps = msm_epsilon(crit, run.u, target)
        verdict = model_verdict(diff, eps)
        reg.ok = verdict is not Verdict.FAIL
        if verdict is Verdict.WARN:
            reg.warn = msm_warning(diff, eps)
    if not reg.ok:
        if run.outcome == expected:  # the right state, the wrong amplitude
            allowed = msm_allowance(msm_epsilon(crit, run.u, target))
            reg.why = (f'cycle at a = {run.amplitude * span:.4f} m, '
                       f'{100 * rel(run.amplitude, target):+.3f} % vs MSM (tolerance '
                       f'{100 * TOLERANCE:g} %, or {100 * allowed:.2g} % where the '
                       "MSM's eps is large)")
        else:
            reg.why = (f'expected {expected}, got {run.outcome} (a = '
                       f'{run.amplitude * span:.4g} m) {run.message}').strip()
    return reg


def msm_warning(diff: float, eps: float) -> str:
    """The WARN text: the first-order MSM is off by diff at eps (a property of the theory)."""
    side = 'below' if diff > 0 else 'above'
    return (f'the first-order MSM a+ is {100 * abs(diff):.3f} % {side} the converged FD here: '
            f'a property of the theory, first order in eps = {eps:.3f} (the largest rate of '
            f'its amplitude equation over omega; the terms it neglects are O(eps^2) = '
            f'{100 * eps * eps:.2g} %), not an error of the FD model')
