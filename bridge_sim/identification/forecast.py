"""Damping against wind, and the forecast of the critical (galloping) wind.

Below a Hopf bifurcation the critical mode's total damping ratio falls linearly with the
mean wind and vanishes at Uc (flight-flutter practice: identify the damping at several
speeds, fit the trend, extrapolate to zero). Per mode:

    zeta = a + b U      (weighted least squares)
    Uc = -a / b

Weights. The scatter of a damping ratio identified from T seconds of ambient response
grows with the damping itself: var(zeta) ~ c zeta / (f T) (the asymptotic variance of a
damping estimate from a randomly excited mode; for one mode under white noise the
Cramer-Rao bound is zeta / (2 omega T)). Each window's jackknife std is a noisy (9
degrees of freedom) measurement of that: weighting each point by its own std lets a
window whose std came out small by chance pull the fit. So the stds are smoothed: the
model c zeta_fit(U) / T, with zeta_fit from the line (iterated) and c fitted to all the
windows' jackknife stds at once (geometric mean). On simulated records (1 h per wind,
60 four-wind forecasts) this cut the forecast scatter from 6.1 % to 5.3 % of Uc.
``smooth=False`` weights by each window's own std.

The 90 % band of Uc is Fieller's: the U where |a + b U| <= t sqrt(var(a + b U)), t the
normal quantile when the points scatter as their stds say (reduced chi^2 <= 1), else the
covariance is scaled by chi^2 and t is Student's with (points - 2) degrees of freedom. It
is a bounded interval only when the slope is significantly non-zero (b^2 > t^2 var(b));
otherwise there is no forecast, and the refusal says why. Other refusals: fewer than
``min_windows`` windows with a wind speed, a wind range narrower than ``min_range`` of
the highest wind, a slope that is not negative. Modes are followed across windows by
frequency (within ``FREQ_MATCH``).

The critical mode is the one with the lowest forecast. A mode whose damping falls but
whose trend was refused (not significant) and whose line crosses zero below that
forecast is named in ``Outlook.cautions``: it may gallop first, and more data at high
wind would tell.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FREQ_MATCH = 0.03   # relative frequency difference of one mode across windows
MIN_WINDOWS = 3
MIN_RANGE = 0.15    # wind range / highest wind
STD_FLOOR = 0.25    # of the mean |damping|: the smoothed-std model's lowest damping


@dataclass(frozen=True)
class Trend:
    """One mode's damping against wind: zeta = intercept + slope U, and its forecast."""

    frequency_hz: float
    winds: tuple
    dampings: tuple
    stds: tuple
    intercept: float
    slope: float
    covariance: tuple  # ((var a, cov), (cov, var b))
    critical_wind_m_per_s: float | None
    low_m_per_s: float | None
    high_m_per_s: float | None
    reason: str | None  # why there is no forecast (None when there is one)

    def to_dict(self) -> dict:
        return {'mode_frequency_hz': self.frequency_hz, 'windows_used': len(self.winds),
                'intercept': _f(self.intercept), 'slope_per_m_per_s': _f(self.slope),
                'critical_wind_m_per_s': self.critical_wind_m_per_s,
                'low_m_per_s': self.low_m_per_s, 'high_m_per_s': self.high_m_per_s,
                'reason': self.reason}


@dataclass(frozen=True)
class Forecast:
    """The mode that gallops first: its forecast critical wind and 90 % band [m/s]."""

    critical_wind_m_per_s: float
    low_m_per_s: float
    high_m_per_s: float
    mode_frequency_hz: float
    windows_used: int
    max_wind_m_per_s: float
    margin_m_per_s: float  # critical wind - highest wind seen
    confidence: float

    def to_dict(self) -> dict:
        return {'critical_wind_m_per_s': self.critical_wind_m_per_s,
                'low_m_per_s': self.low_m_per_s, 'high_m_per_s': self.high_m_per_s,
                'mode_frequency_hz': self.mode_frequency_hz,
                'windows_used': self.windows_used,
                'max_wind_m_per_s': self.max_wind_m_per_s,
                'margin_m_per_s': self.margin_m_per_s, 'confidence': self.confidence}


@dataclass(frozen=True)
class Caution:
    """A mode whose damping falls toward zero before the forecast's, on a trend that is
    not significant: it may gallop first."""

    frequency_hz: float
    crossing_m_per_s: float  # where its (insignificant) line reaches zero damping
    windows_used: int

    @property
    def text(self) -> str:
        return (f'mode {self.frequency_hz:.4g} Hz: damping falls toward zero at about '
                f'{self.crossing_m_per_s:.3g} m/s, but its trend is not significant '
                f'({self.windows_used} windows): it may gallop first; more windows at '
                'high wind would tell')

    def to_dict(self) -> dict:
        return {'mode_frequency_hz': self.frequency_hz,
                'crossing_m_per_s': self.crossing_m_per_s,
                'windows_used': self.windows_used, 'text': self.text}


@dataclass(frozen=True)
class Outlook:
    """The result of ``forecast``: the forecast or None, the reason, every mode's trend."""

    forecast: Forecast | None
    reason: str | None
    trends: tuple
    cautions: tuple = ()  # of Caution: with a forecast, refused trends crossing zero first

    def describe(self) -> str:
        """One line: the forecast with its band and margin, or why there is none; then
        any caution."""
        fc = self.forecast
        if fc is None:
            text = f'forecast: none ({self.reason})'
        else:
            text = (f'forecast: mode {fc.mode_frequency_hz:.4f} Hz gallops first at '
                    f'{fc.critical_wind_m_per_s:.1f} m/s (90 % band {fc.low_m_per_s:.1f}-'
                    f'{fc.high_m_per_s:.1f} m/s, {fc.windows_used} windows); margin '
                    f'{fc.margin_m_per_s:.1f} m/s from the highest wind seen '
                    f'({fc.max_wind_m_per_s:.1f} m/s)')
        return '; '.join([text, *(f'caution: {c.text}' for c in self.cautions)])

    @property
    def earliest_m_per_s(self) -> float | None:
        """The lowest wind at which a mode may gallop: the forecast band's lower end, or a
        caution's zero crossing if lower (None without a forecast). An early warning
        errs early: the monitor's WARN is on this."""
        if self.forecast is None:
            return None
        return min([self.forecast.low_m_per_s, *(c.crossing_m_per_s for c in self.cautions)])


def _f(x):
    return float(x) if x is not None and math.isfinite(x) else None


def smoothed_stds(winds, dampings, stds, durations=None, iterations: int = 3):
    """The damping stds of the weights: c sqrt(max(zeta_fit, floor) / T), zeta_fit the
    weighted line through the points, c the geometric mean of std / sqrt(zeta_fit / T)
    over the windows (see the module's docstring); floor = STD_FLOOR x mean |zeta|."""
    U, z, s = (np.asarray(v, float) for v in (winds, dampings, stds))
    T = np.ones_like(U) if durations is None else np.asarray(durations, float)
    floor = STD_FLOOR * float(np.mean(np.abs(z)))
    X = np.column_stack([np.ones_like(U), U])
    sm = s
    for _ in range(iterations):
        w = 1 / sm**2
        a, b = np.linalg.solve(X.T @ (w[:, None] * X), X.T @ (w * z))
        shape = np.sqrt(np.maximum(a + b * U, floor) / T)
        sm = float(np.exp(np.mean(np.log(s / shape)))) * shape
    return sm


def overlap_correlation(spans) -> np.ndarray:
    """R_ij = overlap of windows i and j / sqrt(T_i T_j) [spans: (start_s, end_s)]: the
    correlation of two estimates from overlapping stretches of one record (each an
    average over its window; a Gram matrix of the windows' indicators, so positive
    semi-definite). Disjoint windows: the identity."""
    sp = np.asarray(spans, float).reshape(-1, 2)
    lo = np.maximum(sp[:, None, 0], sp[None, :, 0])
    hi = np.minimum(sp[:, None, 1], sp[None, :, 1])
    T = sp[:, 1] - sp[:, 0]
    return np.clip(hi - lo, 0.0, None) / np.sqrt(np.outer(T, T))


def fit_trend(winds, dampings, stds, *, confidence: float = 0.90,
              min_windows: int = MIN_WINDOWS, min_range: float = MIN_RANGE,
              frequency_hz: float = math.nan, spans=None, overlapping: bool = False,
              smooth: bool = True) -> Trend:
    """Weighted fit of damping ratio against mean wind [m/s] and its zero crossing.

    ``spans`` [s] ((start, end) per window; None: windows of one length) give the window
    lengths of the smoothed stds (``smooth``, see the module's docstring). With
    ``overlapping`` (windows cut from one stream on one clock, as the live monitor's:
    window 1800 s every 600 s) they also give the correlation of overlapping windows
    (``overlap_correlation``), and the fit is generalised least squares: treating such
    windows as independent would narrow the band by about sqrt(window / hop). Windows
    from separate records (each with its own time origin) must not say ``overlapping``.
    ``stds`` are the windows' own."""
    from scipy.stats import norm
    from scipy.stats import t as student

    U = np.asarray(winds, float)
    z = np.asarray(dampings, float)
    s = np.asarray(stds, float)
    sp = (np.column_stack([np.zeros_like(U), np.ones_like(U)]) if spans is None
          else np.asarray(spans, float).reshape(-1, 2))
    T = sp[:, 1] - sp[:, 0]
    ok = (np.isfinite(U) & np.isfinite(z) & np.isfinite(s) & (s > 0) & np.isfinite(T)
          & (T > 0))
    U, z, s, T = U[ok], z[ok], s[ok], T[ok]
    R = overlap_correlation(sp[ok]) if overlapping and spans is not None else np.eye(len(U))
    base = dict(frequency_hz=float(frequency_hz), winds=tuple(U), dampings=tuple(z),
                stds=tuple(s))
    nan2 = ((math.nan, math.nan), (math.nan, math.nan))

    def refuse(reason, a=math.nan, b=math.nan, cov=nan2):
        return Trend(**base, intercept=a, slope=b, covariance=cov,
                     critical_wind_m_per_s=None, low_m_per_s=None, high_m_per_s=None,
                     reason=reason)

    if len(U) < min_windows:
        return refuse(f'{len(U)} window(s) with a wind speed and a damping std; a trend '
                      f'needs {min_windows} or more')
    span = float(U.max() - U.min())
    if span < min_range * U.max():
        return refuse(f'winds span only {U.min():.3g}-{U.max():.3g} m/s (a range of '
                      f'{span / U.max():.0%} of the highest; {min_range:.0%} needed): too '
                      'narrow to extrapolate')
    sd = smoothed_stds(U, z, s, T) if smooth else s
    # generalised least squares with V = diag(sd) R diag(sd) (R = I: weighted LS)
    W = np.linalg.pinv(sd[:, None] * R * sd[None, :], hermitian=True)
    X = np.column_stack([np.ones_like(U), U])
    N = X.T @ W @ X
    cov = np.linalg.inv(N)
    a, b = cov @ (X.T @ W @ z)
    dof = len(U) - 2
    r = z - a - b * U
    chi2 = float(r @ W @ r) / dof if dof > 0 else 1.0
    if chi2 > 1.0:  # more scatter than the stds say: trust the residuals (Birge ratio)
        cov = cov * chi2
        tq = float(student.ppf(0.5 + confidence / 2, dof))
    else:  # the stds explain the scatter: take them as known
        tq = float(norm.ppf(0.5 + confidence / 2))
    covt = ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1])))
    if not b < 0:
        return refuse(f'damping does not fall with the wind (slope {b:+.3g} per m/s): no '
                      'approach to galloping seen', a, b, covt)
    # Fieller: (b^2 - t^2 Vbb) U^2 + 2 (a b - t^2 Vab) U + (a^2 - t^2 Vaa) <= 0
    qa = b * b - tq * tq * cov[1, 1]
    qb = 2 * (a * b - tq * tq * cov[0, 1])
    qc = a * a - tq * tq * cov[0, 0]
    if qa <= 0:
        return refuse(f'slope {b:.3g} +- {math.sqrt(cov[1, 1]):.2g} per m/s is not '
                      f'significantly negative at {confidence:.0%}: the {confidence:.0%} '
                      'band of the critical wind is unbounded', a, b, covt)
    disc = qb * qb - 4 * qa * qc
    uc = -a / b
    if disc < 0:  # cannot happen with qa > 0 (the estimate is inside); guard round-off
        return refuse('the fit gives no band for the critical wind', a, b, covt)
    r = math.sqrt(disc)
    lo, hi = sorted(((-qb - r) / (2 * qa), (-qb + r) / (2 * qa)))
    if uc <= 0:
        return refuse(f'the fit crosses zero damping at {uc:.3g} m/s, not above calm', a, b,
                      covt)
    return Trend(**base, intercept=float(a), slope=float(b), covariance=covt,
                 critical_wind_m_per_s=float(uc), low_m_per_s=float(lo),
                 high_m_per_s=float(hi), reason=None)


def track_modes(windows, freq_match: float = FREQ_MATCH):
    """Follow modes across windows by frequency: a list of (frequency_hz, [(wind, mode,
    (start_s, end_s))]), one mode per window at most (the nearest), windows without a
    wind left out."""
    items = sorted(((m.frequency_hz, w.wind_m_per_s, m, i,
                     (float(w.start_s), float(w.end_s)))
                    for i, w in enumerate(windows) if w.wind_m_per_s is not None
                    for m in w.modes), key=lambda x: x[0])
    groups = []
    for f, U, m, i, T in items:
        if groups and f <= groups[-1][0][-1] * (1 + freq_match):
            groups[-1][0].append(f)
            groups[-1][1].append((U, m, i, T))
        else:
            groups.append(([f], [(U, m, i, T)]))
    out = []
    for fs, members in groups:
        fm = float(np.median(fs))
        best = {}
        for U, m, i, T in members:  # one per window: the nearest the group's median
            if i not in best or abs(m.frequency_hz - fm) < abs(best[i][1].frequency_hz - fm):
                best[i] = (U, m, T)
        out.append((fm, [best[k] for k in sorted(best)]))
    return out


def forecast(windows, *, confidence: float = 0.90, min_windows: int = MIN_WINDOWS,
             min_range: float = MIN_RANGE, overlapping: bool = False,
             smooth: bool = True) -> Outlook:
    """The forecast critical wind from identified windows (``WindowResult``s with a wind).

    Every mode seen in ``min_windows`` windows or more gets a Trend; the critical mode is
    the one with the lowest forecast critical wind. Outlook.forecast is None (and
    Outlook.reason says why) when no mode gives a forecast. ``overlapping``: the windows
    come from one stream on one clock and may overlap; ``smooth``: the weights' stds
    smoothed (both: see ``fit_trend``)."""
    with_wind = [w for w in windows if w.wind_m_per_s is not None]
    if not with_wind:
        return Outlook(None, 'no window has a wind speed (no wind topic or column, or no '
                       'valid reading): the damping cannot be set against the wind', ())
    trends = []
    for fm, pts in track_modes(with_wind):
        if len(pts) < min_windows:
            continue
        trends.append(fit_trend([p[0] for p in pts], [p[1].damping_ratio for p in pts],
                                [p[1].damping_ratio_std for p in pts],
                                spans=[p[2] for p in pts], overlapping=overlapping,
                                smooth=smooth,
                                confidence=confidence,
                                min_windows=min_windows, min_range=min_range,
                                frequency_hz=fm))
    good = [t for t in trends if t.reason is None]
    if not good:
        if not trends:
            return Outlook(None, f'no mode was identified in {min_windows} or more windows '
                           f'with a wind speed ({len(with_wind)} such window(s))', ())
        why = '; '.join(f'{t.frequency_hz:.4g} Hz: {t.reason}' for t in trends)
        return Outlook(None, f'no forecast: {why}', tuple(trends))
    best = min(good, key=lambda t: t.critical_wind_m_per_s)
    umax = max(w.wind_m_per_s for w in with_wind)
    fc = Forecast(best.critical_wind_m_per_s, best.low_m_per_s, best.high_m_per_s,
                  best.frequency_hz, len(best.winds), float(umax),
                  float(best.critical_wind_m_per_s - umax), confidence)
    return Outlook(fc, None, tuple(trends), _cautions(trends, best.critical_wind_m_per_s))


def _cautions(trends, below: float = math.inf) -> tuple:
    """Refused trends whose damping falls and whose line crosses zero above calm and
    below ``below`` [m/s]: they may gallop first."""
    out = []
    for t in trends:
        if t.reason is None or not (t.slope < 0 and t.intercept > 0):
            continue
        u = -t.intercept / t.slope
        if u < below:
            out.append(Caution(float(t.frequency_hz), float(u), len(t.winds)))
    return tuple(out)
