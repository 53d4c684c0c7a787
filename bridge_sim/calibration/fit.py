"""The calibration itself: identified modes matched to model modes, a Bayesian MAP fit of
the free parameters to every mode's frequency and damping at every wind at once, its
Laplace posterior, and what the model cannot fit."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from bridge_sim.calibration import model as M
from bridge_sim.calibration.observations import CalibrationError, Observation
from bridge_sim.physics.model.params import BridgeParams

#: a parameter is informed when its posterior std is below this fraction of its prior
#: std: the records then hold at least as much information on it as the prior
INFORMED_RATIO = 0.7
#: a matched mode whose frequency or damping residuals have a chi-square beyond this
#: tail probability is reported as a misfit: the model does not fit there
MISFIT_P = 1e-3
#: the winds must span this fraction of the highest at least (two winds at least): one
#: wind cannot tell the structural damping from the aerodynamic slope
MIN_WIND_SPREAD = 0.1
MAX_ITERATIONS = 40
#: modes of two windows closer than this (relative frequency) are the same unmodelled
#: mode in a misfit record
SAME_MODE = 0.03
#: a free parameter the records pull more than this many prior stds from its design
#: value is a prior-data conflict (two-sided tail 0.3 %): the design is off beyond its
#: prior, or a parameter held fixed is wrong and this one stands in for it
PRIOR_CONFLICT = 3.0


@dataclass(frozen=True)
class Match:
    """One identified mode against its model mode at the calibrated parameters
    (residuals in sigmas: (identified - model) / std)."""

    observation: Observation
    mode: str                   # the model mode's label ('antisymmetric 1')
    frequency_hz: float         # the model's
    damping_ratio: float        # the model's, at the window's wind
    mac: float | None           # at the stations; None where their positions are unknown
    frequency_residual: float   # sigmas
    damping_residual: float     # sigmas

    def to_dict(self) -> dict:
        o = self.observation
        return {'wind_m_per_s': o.wind_m_per_s, 'start_s': o.start_s, 'mode': self.mode,
                'identified': {'frequency_hz': o.frequency_hz,
                               'frequency_std_hz': o.frequency_std_hz,
                               'damping_ratio': o.damping_ratio,
                               'damping_ratio_std': o.damping_ratio_std},
                'model': {'frequency_hz': self.frequency_hz,
                          'damping_ratio': self.damping_ratio},
                'mac': self.mac,
                'residual_sigma': {'frequency': self.frequency_residual,
                                   'damping': self.damping_residual}}


@dataclass(frozen=True)
class Misfit:
    """What the model cannot fit. kind: 'unmodelled mode' (an identified mode with no
    counterpart in the model: not fitted) or 'residual' (a matched mode whose frequency
    or damping the calibrated model misses systematically); quantity: 'mode',
    'frequency' or 'damping'; the message says it in a line."""

    kind: str
    quantity: str
    frequency_hz: float
    windows: int
    mode: str | None
    message: str
    chi2: float | None = None

    def to_dict(self) -> dict:
        return {'kind': self.kind, 'quantity': self.quantity,
                'frequency_hz': self.frequency_hz, 'windows': self.windows,
                'mode': self.mode, 'chi2': self.chi2, 'message': self.message}


@dataclass(frozen=True, eq=False)  # arrays inside: compared by identity
class Calibration:
    """The calibrated twin (module ``bridge_sim.calibration``'s docstring)."""

    design: BridgeParams
    free: tuple
    theta: np.ndarray = field(repr=False)        # ln(value / design value)
    log_covariance: np.ndarray = field(repr=False)  # of theta, order ``free``
    prior_std: np.ndarray = field(repr=False)    # of theta
    params: BridgeParams
    matches: tuple
    misfits: tuple
    observations: tuple = field(repr=False)
    chi2: float = math.nan
    dof: int = 0
    iterations: int = 0
    mode_count: int = 2
    notes: tuple = ()
    #: the factor the covariance was multiplied by for a poor fit (1: none)
    inflation: float = 1.0
    #: what makes the forecast less sure than its bands say (a poor fit, a prior-data
    #: conflict): each a line; ``forecast`` carries them into its own notes
    warnings: tuple = ()
    #: ((name, prior relative std), ...): parameters the fit holds at their design value
    #: that the forecast still samples from their prior (A3 and A5 when not freed: no
    #: pre-critical record informs them, yet U*, a+ and the jump depend on them, so a
    #: forecast at their design values alone claimed bands it did not have)
    sampled: tuple = ()

    @property
    def parameters(self) -> dict:
        """{name: (value, std)} in the bridge file's units (std: |value| times the std
        of ln|value|)."""
        s = np.sqrt(np.diag(self.log_covariance))
        return {n: (float(getattr(self.params, n)), float(abs(getattr(self.params, n)) * si))
                for n, si in zip(self.free, s)}

    @property
    def covariance(self) -> np.ndarray:
        """The parameters' covariance in their units, order ``free``."""
        v = np.array([getattr(self.params, n) for n in self.free], float)
        return self.log_covariance * np.outer(v, v)

    @property
    def informed(self) -> dict:
        """{name: bool}: the posterior std below INFORMED_RATIO of the prior's."""
        r = self.information_ratio
        return {n: bool(r[n] < INFORMED_RATIO) for n in self.free}

    @property
    def information_ratio(self) -> dict:
        """{name: posterior std / prior std} (1: the records say nothing of it)."""
        s = np.sqrt(np.diag(self.log_covariance))
        return {n: float(si / p) for n, si, p in zip(self.free, s, self.prior_std)}

    def forecast(self, winds_m_per_s=None, *, samples: int = 400, confidence: float = 0.90,
                 seed: int = 0, progress=None):
        """The calibrated model's forecast with its bands (``TwinForecast``)."""
        from bridge_sim.calibration.forecast import propagate

        return propagate(self, winds_m_per_s, samples=samples, confidence=confidence,
                         seed=seed, progress=progress)

    def to_dict(self) -> dict:
        ratio, informed = self.information_ratio, self.informed
        params = self.parameters
        return {
            'free': list(self.free),
            'parameters': {n: {'value': params[n][0], 'std': params[n][1],
                               'design': float(getattr(self.design, n)),
                               'prior_relative_std': float(p),
                               'posterior_to_prior_std': ratio[n], 'informed': informed[n]}
                           for n, p in zip(self.free, self.prior_std)},
            'covariance': self.covariance.tolist(),
            'log_covariance': self.log_covariance.tolist(),
            'chi2': self.chi2, 'dof': self.dof, 'iterations': self.iterations,
            'covariance_inflation': self.inflation, 'warnings': list(self.warnings),
            'matches': [m.to_dict() for m in self.matches],
            'misfits': [m.to_dict() for m in self.misfits],
            'notes': list(self.notes),
        }


# --- matching ---------------------------------------------------------------------------


def _windows(observations):
    """Indices of the observations grouped by window: consecutive observations of the
    same start, wind and length (``observations_from_windows`` gives them window by
    window; two recordings whose windows share a start and a wind stay apart)."""
    groups: list[list[int]] = []
    last = None
    for i, o in enumerate(observations):
        key = (o.start_s, o.wind_m_per_s, o.duration_s)
        if key != last:
            groups.append([])
            last = key
        groups[-1].append(i)
    return groups


def _match(observations, modes: dict, span: float):
    """({observation index: (label, mac or None)}, {index: (nearest label, mac, why)})
    one-to-one within each window, by frequency and, where the stations are known,
    MAC (scipy's assignment on a cost of both)."""
    from scipy.optimize import linear_sum_assignment

    labels = list(modes)
    freqs = np.array([modes[k].frequency_hz for k in labels])
    matched, unmatched = {}, {}
    big = 1e6
    for idx in _windows(observations):
        cost = np.full((len(idx), len(labels)), big)
        macs = np.full((len(idx), len(labels)), np.nan)
        for r, i in enumerate(idx):
            o = observations[i]
            rel = np.abs(o.frequency_hz / freqs - 1)
            for c, k in enumerate(labels):
                if o.stations_m is not None:
                    macs[r, c] = M.mac(o.shape, modes[k].shape_at(o.stations_m, span))
                if rel[c] > M.FREQUENCY_TOLERANCE:
                    continue
                q = 1.0 if o.stations_m is None else macs[r, c]
                if q < M.MAC_MIN:
                    continue
                cost[r, c] = rel[c] / M.FREQUENCY_TOLERANCE + (1 - q)
        rows, cols = linear_sum_assignment(cost)
        taken = set()
        for r, c in zip(rows, cols):
            if cost[r, c] < big:
                i = idx[r]
                q = None if observations[i].stations_m is None else float(macs[r, c])
                matched[i] = (labels[c], q)
                taken.add(r)
        for r, i in enumerate(idx):
            if r in taken:
                continue
            o = observations[i]
            c = int(np.argmin(np.abs(np.log(o.frequency_hz / freqs))))
            q = None if o.stations_m is None else float(macs[r, c])
            rel = o.frequency_hz / freqs[c] - 1
            if abs(rel) > M.FREQUENCY_TOLERANCE:
                why = f'no model mode within {100 * M.FREQUENCY_TOLERANCE:.0f} %'
            elif q is not None and q < M.MAC_MIN:
                why = f"its shape is not the model's (MAC {q:.2f} < {M.MAC_MIN:g})"
                if abs(rel) < SAME_MODE:
                    why += (f' at {100 * abs(rel):.1f} % of its frequency: a mode the model '
                            'lacks, or the sensors are not as given (a position, a sign, '
                            'or a column in other units with no unit in its name)')
            else:
                why = 'another identified mode of its window took the model mode'
            unmatched[i] = (labels[c], q, rel, why)
    return matched, unmatched


def _unmodelled(observations, unmatched: dict, modes: dict) -> list:
    """One Misfit per unmodelled mode: the unmatched observations grouped by frequency.
    One seen in a single window of three or more is named as perhaps a spurious pole."""
    total = len(_windows(observations))
    groups: list[list[int]] = []
    for i in sorted(unmatched, key=lambda j: observations[j].frequency_hz):
        f = observations[i].frequency_hz
        if groups and abs(f / observations[groups[-1][0]].frequency_hz - 1) < SAME_MODE:
            groups[-1].append(i)
        else:
            groups.append([i])
    out = []
    for g in groups:
        f = float(np.mean([observations[i].frequency_hz for i in g]))
        label, q, rel, why = unmatched[g[0]]
        near = f'nearest model mode {M.short_label(label)} at ' \
               f'{modes[label].frequency_hz:.4g} Hz ({100 * rel:+.0f} %' + \
               ('' if q is None else f', MAC {q:.2f}') + ')'
        if len(g) == 1 and total >= 3:
            tail = (f'; seen in 1 of {total} windows only: perhaps a spurious pole of the '
                    'identification rather than a mode')
        elif why.startswith('another'):
            tail = ('; two identified modes on one model mode: a mode the model does not '
                    'have beside it (torsional, lateral) or one mode split in two by the '
                    'identification; not fitted')
        else:
            tail = ('. This model is vertical bending only (no torsion, no lateral sway): '
                    'the mode is not fitted, and the model is wrong about it')
        out.append(Misfit(
            kind='unmodelled mode', quantity='mode', frequency_hz=f, windows=len(g),
            mode=None, message=(
                f'identified mode at {f:.4g} Hz ({len(g)} of {total} windows) is not in '
                f'the model: {why}; {near}{tail}')))
    return out


# --- the fit ----------------------------------------------------------------------------


class _Problem:
    """The residual vector of the MAP fit at theta: each matched mode's frequencies
    (identified - model) whitened by their covariance, then its dampings (identified -
    model) / std, then the prior theta / prior_std.

    A mode's frequency errors: the identification's, independent between windows, and
    the model's own (FREQUENCY_MODEL_STD), one error of that mode in every window (the
    continuum against the bridge, the FD grid against the continuum: systematic), so
    the mode's frequencies across its windows have the covariance diag(s_i^2) + m m^T
    and a model error does not average away over windows (counted independently, it
    let an FD grid's 0.1-0.4 % offsets pin EbIb 1.1 % low at a std of 0.2 %)."""

    def __init__(self, design, free, prior_std, observations, matched, count):
        self.design, self.free, self.prior_std = design, free, prior_std
        self.count = count
        self.idx = sorted(matched)
        obs = [observations[i] for i in self.idx]
        self.labels = [matched[i][0] for i in self.idx]
        self.f = np.array([o.frequency_hz for o in obs])
        own = np.array([o.frequency_std_hz for o in obs]) * np.sqrt([o.overlap for o in obs])
        model = M.FREQUENCY_MODEL_STD * self.f
        self.sf = np.hypot(own, model)  # each frequency's own std (reported residuals)
        n = len(obs)
        self.whiten = np.zeros((n, n))  # block-diagonal: L^-1 of each mode's covariance
        self.groups = {}
        for k, label in enumerate(self.labels):
            self.groups.setdefault(label, []).append(k)
        for g in self.groups.values():
            C = np.diag(own[g] ** 2) + np.outer(model[g], model[g])
            self.whiten[np.ix_(g, g)] = np.linalg.inv(np.linalg.cholesky(C))
        self.z = np.array([o.damping_ratio for o in obs])
        self.sz = np.array([o.damping_std for o in obs])
        self.U = np.array([o.wind_m_per_s for o in obs])

    def predict(self, theta):
        p = M.with_theta(self.design, self.free, theta)
        modes = M.model_modes(p, self.count)
        f = np.array([modes[k].frequency_hz for k in self.labels])
        z = np.array([float(modes[k].damping_ratio(u)) for k, u in zip(self.labels, self.U)])
        return f, z, p, modes

    def residuals(self, theta):
        f, z, _, _ = self.predict(theta)
        return np.concatenate([self.whiten @ (self.f - f), (self.z - z) / self.sz,
                               np.asarray(theta) / self.prior_std])

    def jacobian(self, theta, r0, h=1e-6):
        J = np.empty((r0.size, len(theta)))
        for j in range(len(theta)):
            t = np.array(theta, float)
            t[j] += h
            J[:, j] = (self.residuals(t) - r0) / h
        return J


def _levenberg_marquardt(prob: _Problem, theta0, progress=None):
    """MAP by Levenberg-Marquardt on the residuals; (theta, r, J, iterations)."""
    theta = np.array(theta0, float)
    r = prob.residuals(theta)
    cost = float(r @ r)
    lam = 1e-3
    it = 0
    J = prob.jacobian(theta, r)
    for it in range(1, MAX_ITERATIONS + 1):
        g = J.T @ r
        H = J.T @ J
        improved = False
        for _ in range(12):
            A = H + lam * np.diag(np.maximum(np.diag(H), 1e-12))
            step = -np.linalg.solve(A, g)
            big = float(np.max(np.abs(step)))
            if big > 1.0:  # never more than a factor e a parameter in one step
                step /= big
            try:
                r_new = prob.residuals(theta + step)
            except CalibrationError:
                lam *= 10
                continue
            c_new = float(r_new @ r_new)
            if c_new < cost:
                theta, r, cost = theta + step, r_new, c_new
                lam = max(lam / 10, 1e-9)
                improved = True
                break
            lam *= 10
        if progress is not None:
            progress('fit', it, MAX_ITERATIONS)
        if not improved or float(np.max(np.abs(step))) < 1e-7:
            break
        J = prob.jacobian(theta, r)
    J = prob.jacobian(theta, r)
    return theta, r, J, it


def _residual_misfits(matches, frequency_chi2: dict) -> list:
    """A Misfit per matched mode and quantity whose residuals' chi-square is beyond
    MISFIT_P (the calibrated model misses them systematically); a frequency's chi-square
    is of its whitened residuals (``frequency_chi2`` {label: chi2}: its windows share
    the model's error)."""
    from scipy.stats import chi2 as chi2_dist

    out = []
    by_mode: dict = {}
    for m in matches:
        by_mode.setdefault(m.mode, []).append(m)
    for label, ms in by_mode.items():
        for quantity, attr in (('frequency', 'frequency_residual'),
                               ('damping', 'damping_residual')):
            z = np.array([getattr(m, attr) for m in ms])
            c2 = float(frequency_chi2[label]) if quantity == 'frequency' else float(z @ z)
            if chi2_dist.sf(c2, len(z)) >= MISFIT_P:
                continue
            f = float(np.mean([m.observation.frequency_hz for m in ms]))
            winds = np.array([m.observation.wind_m_per_s for m in ms])
            trend = ''
            if len(z) >= 3 and np.ptp(winds) > 0:
                slope = np.polyfit(winds, z, 1)[0] * np.ptp(winds)
                if abs(slope) > 2:
                    trend = (f', drifting {slope:+.1f} sigma across the winds: the '
                             f"{quantity} does not follow the model's law in the wind")
            out.append(Misfit(
                kind='residual', quantity=quantity, frequency_hz=f, windows=len(ms),
                mode=label, chi2=c2, message=(
                    f"the model does not fit {M.short_label(label)}'s {quantity} here: "
                    f'residuals {z.mean():+.1f} sigma on average, chi2 {c2:.0f} on '
                    f'{len(z)} window(s){trend}; check the design model (a missing '
                    'effect) or the identification of that mode')))
    return out


def calibrate(design: BridgeParams, observations, *, free=M.DEFAULT_FREE, priors=None,
              progress: Callable | None = None) -> Calibration:
    """Calibrate ``free`` parameters of ``design`` to the identified modes (module
    docstring). progress(stage, done, total) is called as the fit goes.

    Windows at or past the low end of the calibrated Uc's 90 % band (sampled) are
    left out and the fit redone, until none is (at most MAX_DROPS times), and a warning
    says so: a deck galloping there is a cycle whose identified damping (about 0) is not
    the linear law's negative value, and fitted it pulls Uc late, past the very wind
    where the deck galloped (a window at 1.3 Uc put the band's low end 13 % late); if
    the deck was at rest there instead, leaving the window out only makes the forecast
    earlier, the safe side."""
    obs = tuple(observations)
    try:
        return _calibrate_dropping(design, obs, free, priors, progress)
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:  # the net
        raise CalibrationError(f'the fit failed numerically ({type(exc).__name__}: {exc}): '
                               'check the priors and the recordings') from None


def _calibrate_dropping(design, obs, free, priors, progress) -> Calibration:
    cal = _calibrate(design, obs, free, priors, progress)
    dropped: list = []
    for _ in range(MAX_DROPS):
        low = _uc_low(cal)
        past = [o for o in cal.observations if math.isfinite(low) and o.wind_m_per_s >= low]
        if not past:
            break
        keep = tuple(o for o in cal.observations if o.wind_m_per_s < low)
        winds = sorted({round(o.wind_m_per_s, 3) for o in keep})
        if len(winds) < 2 or winds[-1] - winds[0] < MIN_WIND_SPREAD * winds[-1]:
            break  # too little would be left: the forecast's notes name those windows
        dropped += past
        cal = _calibrate(design, keep, free, priors, progress)
    if dropped:
        winds = sorted({round(o.wind_m_per_s, 1) for o in dropped})
        n = len({(o.start_s, o.wind_m_per_s, o.duration_s) for o in dropped})
        cal = replace(cal, warnings=(
            f'{n} window(s) at {", ".join(f"{u:g}" for u in winds)} m/s left out of the fit: '
            'at or past the low end of the calibrated Uc band, where the deck may gallop '
            '(a cycle, not a decaying mode: it would pull Uc late); the forecast is from '
            'the windows below',) + cal.warnings)
    return cal


#: the most times windows past the calibrated Uc are left out and the fit redone
MAX_DROPS = 3
#: posterior samples of Uc alone for the band's low end (about 1 ms each)
UC_LOW_SAMPLES = 200


def _uc_low(cal: Calibration, confidence: float = 0.90, samples: int = UC_LOW_SAMPLES
            ) -> float:
    """The low end of the calibrated Uc's band as ``forecast`` draws it (its posterior
    sampled, seed 0, the (1 - confidence) / 2 quantile of the samples' Uc: the band
    the forecast prints, Uc's alone); nan where no sample has a Uc."""
    from bridge_sim.calibration.forecast import outcome
    from bridge_sim.errors import PhysicsError

    rng = np.random.default_rng(0)
    C = 0.5 * (cal.log_covariance + cal.log_covariance.T)
    w, V = np.linalg.eigh(C)
    draws = cal.theta + rng.standard_normal((samples, len(cal.free))) @ \
        (V * np.sqrt(np.clip(w, 0, None))).T
    ucs = []
    for t in draws:
        try:
            ucs.append(outcome(M.with_theta(cal.design, cal.free, t), cal.mode_count, ()).uc)
        except (CalibrationError, PhysicsError):
            continue
    ucs = np.array([u for u in ucs if math.isfinite(u)])
    return float(np.quantile(ucs, (1 - confidence) / 2)) if ucs.size >= 20 else math.nan


def _calibrate(design, obs, free, priors, progress) -> Calibration:
    """One fit of ``calibrate`` on the observations as given."""
    free, prior_std = M.check_free(design, free, priors)
    if not obs:
        raise CalibrationError('no identified mode with a wind to calibrate on: the records '
                               'need a wind (wind/speed topic or wind column) and modes')
    winds = sorted({round(o.wind_m_per_s, 3) for o in obs})
    if len(winds) < 2 or winds[-1] - winds[0] < MIN_WIND_SPREAD * winds[-1]:
        raise CalibrationError(
            f'too few winds: the windows hold {", ".join(f"{u:g}" for u in winds)} m/s; '
            f'calibrating needs two winds at least, spread over {100 * MIN_WIND_SPREAD:.0f} '
            '% of the highest (one wind cannot tell structural damping from A1)')
    count = M.mode_count(design, max(o.frequency_hz for o in obs))
    span = design.span
    theta = np.zeros(len(free))
    notes = []
    if any(o.stations_m is None for o in obs):
        notes.append('station positions unknown for some windows: their modes are matched '
                     'by frequency alone (a torsional mode close to a vertical one would be '
                     "taken for it); give the positions (the recording's sensors)")
    matched, unmatched = _match(obs, M.model_modes(design, count), span)
    it_total = 0
    for _ in range(3):  # match at the design, fit, match again at the fit until it holds
        if not matched:
            near = ', '.join(f'{o.frequency_hz:.3g} Hz' for o in obs[:6])
            modes = M.model_modes(design, count)
            raise CalibrationError(
                f"no identified mode ({near}) matches a model mode (the design's: "
                + ', '.join(f'{M.short_label(k)} {m.frequency_hz:.3g} Hz'
                            for k, m in list(modes.items())[:6])
                + f'; within {100 * M.FREQUENCY_TOLERANCE:.0f} % in frequency'
                + (f' and MAC {M.MAC_MIN:g}' if any(o.stations_m for o in obs) else '')
                + '): check the design file and the sensors')
        prob = _Problem(design, free, prior_std, obs, matched, count)
        theta, r, J, its = _levenberg_marquardt(prob, theta, progress)
        it_total += its
        params = M.with_theta(design, free, theta)
        again, unmatched = _match(obs, M.model_modes(params, count), span)
        if again == matched:
            break
        matched = again
    prob = _Problem(design, free, prior_std, obs, matched, count)
    r = prob.residuals(theta)
    J = prob.jacobian(theta, r)
    H = J.T @ J
    cov = np.linalg.pinv(H, hermitian=True)
    f_model, z_model, params, modes = prob.predict(theta)
    n = len(prob.idx)
    rw, rz = r[:n], r[n:2 * n]
    rf = (prob.f - f_model) / prob.sf  # each frequency against its own std, as reported
    fchi2 = {label: float(rw[g] @ rw[g]) for label, g in prob.groups.items()}
    matches = tuple(Match(obs[i], prob.labels[k], float(f_model[k]), float(z_model[k]),
                          matched[i][1], float(rf[k]), float(rz[k]))
                    for k, i in enumerate(prob.idx))
    misfits = _unmodelled(obs, unmatched, modes) + _residual_misfits(matches, fchi2)
    warnings, inflation = _fit_quality(free, theta, prior_std, r, n)
    if len(wind_levels(winds)) == 2:
        warnings.append(two_winds_warning(wind_levels(winds)))
    if inflation > 1:
        cov = cov * inflation
    sampled = sampled_from_prior(design, free, priors)
    if sampled:
        notes.append(
            f'{" and ".join(n for n, _ in sampled)} not fitted (pre-critical records do not '
            'inform them): the forecast samples them from their priors ('
            + ', '.join(f'{n} {100 * r:.0f} %' for n, r in sampled)
            + "), so the U*, a+ and jump bands hold the design's uncertainty in them; "
            "give --prior A3=REL,A5=REL for your wind tunnel's")
    used = len({m.mode for m in matches})
    notes.append(f'{n} identified mode(s) in {len(_windows(obs))} window(s) fitted through '
                 f'{used} model mode(s); {len(unmatched)} not in the model')
    return Calibration(design=design, free=free, theta=theta, log_covariance=cov,
                       prior_std=prior_std, params=params, matches=matches,
                       misfits=tuple(misfits), observations=obs,
                       chi2=float(rw @ rw + rz @ rz), dof=max(2 * n - len(free), 0),
                       iterations=it_total, mode_count=count, notes=tuple(notes),
                       inflation=inflation, warnings=tuple(warnings), sampled=sampled)


#: the parameters that only the post-critical forecast depends on (the cubic and quintic
#: aerodynamic coefficients: the linear damping, Uc and every identified mode are
#: blind to them)
NONLINEAR_ONLY = ('A3', 'A5')


def sampled_from_prior(design, free, priors=None) -> tuple:
    """((name, prior relative std), ...) of NONLINEAR_ONLY parameters not in ``free``
    (and not 0 in the design): the forecast samples them from their prior (their
    posterior is their prior: no pre-critical record informs them), each
    ``priors[name]`` or DEFAULT_PRIOR's."""
    priors = dict(priors or {})
    return tuple((n, float(priors.get(n, M.DEFAULT_PRIOR[n]))) for n in NONLINEAR_ONLY
                 if n not in free and getattr(design, n) != 0)


#: windows whose mean winds differ by less than this fraction of the highest are at one
#: wind (a plateau's windows scatter by the gusts' share of their mean)
SAME_WIND = 0.02


def wind_levels(winds) -> list[float]:
    """The distinct winds of sorted ``winds``: a wind within SAME_WIND of the highest
    from the one before it is the same level (each level by its lowest)."""
    levels = []
    for u in winds:
        if not levels or u - levels[-1][-1] > SAME_WIND * winds[-1]:
            levels.append([u])
        else:
            levels[-1].append(u)
    return [g[0] for g in levels]


def two_winds_warning(winds) -> str:
    """The warning of a calibration on two winds only: each mode's damping line passes
    through two points, so nothing in the records checks the line (a third review:
    the Uc band held 29 of 36 such truths, and 5 of 36 read falsely safe)."""
    return (f'two winds only ({winds[0]:g} and {winds[-1]:g} m/s): a damping line through '
            'two winds has no residual to check it by, so the Uc band rests on the '
            'damping scatter the identification states (on two winds a review found '
            'the band late in 5 of 36 cases); record a third wind before trusting it')


def _fit_quality(free, theta, prior_std, r, n) -> tuple[list, float]:
    """(warnings, covariance inflation) of the fit whose residuals are ``r`` (n
    frequencies, n dampings, then the priors').

    A poor fit must widen the bands or warn, never reassure: when the whole chi-square
    (data and priors, 2n residuals' worth: the priors add as many residuals as
    parameters) is beyond MISFIT_P, the covariance is multiplied by chi2 / (2n) (the
    Birge ratio squared: the residuals' scatter taken as the noise's), and a warning
    says so and that the bands then hold only the free parameters' share of the error.
    A free parameter pulled beyond PRIOR_CONFLICT prior stds is named too."""
    from scipy.stats import chi2 as chi2_dist

    warnings = []
    total = float(r @ r)
    dof = max(2 * n, 1)
    inflation = 1.0
    if chi2_dist.sf(total, dof) < MISFIT_P:
        inflation = total / dof
        warnings.append(
            f'the calibrated model does not fit the records (chi2 {total:.0f} on {dof} '
            f'residuals): the covariance is widened {inflation:.1f}x (the bands '
            f'{math.sqrt(inflation):.1f}x), yet the bands hold only the uncertainty of the '
            f'free parameters ({", ".join(free)}): a parameter held fixed, or the model '
            'itself, is wrong here (see the misfits); free what they point at (the '
            'default --free frees the damping, stiffness and A1) before trusting them')
    for name, t, p in zip(free, theta, prior_std):
        k = abs(float(t)) / float(p)
        if k > PRIOR_CONFLICT:
            warnings.append(
                f'the records pull {name} to {math.exp(float(t)):.2f}x its design value, '
                f'{k:.1f} prior stds away: the design is off beyond its prior, or a '
                f'parameter held fixed is wrong and {name} stands in for it; its prior '
                f'still pulls it back, so the bands may be too narrow: widen --prior '
                f'{name}=... or free the parameter that is wrong')
    return warnings, inflation
