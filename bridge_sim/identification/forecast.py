"""Damping against wind, and the forecast of the critical (galloping) wind.

Below a Hopf bifurcation the critical mode's total damping ratio falls linearly with the
mean wind and vanishes at Uc (flight-flutter practice: identify the damping at several
speeds, fit the trend, extrapolate to zero). Per mode:

    zeta = a + b U      (weighted least squares)
    Uc = -a / b

Weights. The scatter of a damping ratio identified from T seconds of ambient response
grows with the damping itself: var(zeta) ~ c zeta / (f T) (the asymptotic variance of a
damping estimate from a randomly excited mode; for one mode under white noise the
Cramer-Rao bound is zeta / (omega T), docs/identification.md "The floor": the issue's
zeta / (2 omega T) is half of it, below what any estimator reaches). Each window's
jackknife std is a noisy (9 degrees of freedom) measurement of that: weighting each
point by its own std lets a window whose std came out small by chance pull the fit. So
the stds are smoothed: the model c zeta_fit(U) / T, with zeta_fit from the line
(iterated) and c fitted to all the windows' jackknife stds at once (geometric mean). On
simulated records (1 h per wind, 60 four-wind forecasts) this cut the forecast scatter
from 6.1 % to 5.3 % of Uc.
``smooth=False`` weights by each window's own std.

The 90 % band of Uc is Fieller's: the U where |a + b U| <= t sqrt(var(a + b U)), t the
normal quantile when the points scatter as their stds say (reduced chi^2 <= 1), else the
covariance is scaled by chi^2 and t is Student's with (points - 2) degrees of freedom
(for overlapping windows, Satterthwaite's: see ``fit_trend``). It
is a bounded interval only when the slope is significantly non-zero (b^2 > t^2 var(b));
otherwise there is no forecast, and the refusal says why. Other refusals: fewer than
``min_windows`` windows with a wind speed, a wind range narrower than ``min_range`` of
the highest wind, a slope that is not negative. Modes are followed across windows by
frequency, shape (MAC) and damping, one mode of a window to a track at most
(``tracking``).

What governs is chosen by risk. Each track gets a ``TrackSummary`` whose ``low_m_per_s``
is the lowest wind at which its damping may reach zero at the stated confidence: a
forecast's band lower end; for a falling trend that is not yet significant (a
*caution*) the lowest wind, from the lowest it was seen at, where zero lies inside the
band of its line (the same Fieller set, unbounded above); for a track not seen to fall,
the same above the highest wind seen (usually far, or none); whatever the status, the
lower of that and the same wind under a second law, zeta = a + c U^2 (``shape_hedge``:
a damping that steepens toward Uc). ``Outlook.earliest_m_per_s`` is the lowest such wind
over all tracks, the one the monitor's WARN is on (``Governing.bound_track`` is the
track it comes from); a caution is never dropped in favour of another mode's confident
forecast. ``Outlook.governing`` names the mode most likely to reach zero first
(``first_probabilities``: every track's fitted laws drawn from their covariances), which
is the bound track unless the lines say otherwise, and says why ('lowest band end',
'non-significant falling trend bounds the warning', 'most likely to reach zero damping
first', ...). ``Outlook.forecast`` stays the significant trend with the lowest
forecast critical wind (the critical mode, when one is significant), and
``Outlook.cautions`` names the falling, not significant trends that may gallop before it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .tracking import track_modes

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
    quantile: float = math.nan  # t of the band (normal or Student's, see fit_trend)

    def zero_from(self, u_from: float) -> float | None:
        """The lowest wind >= u_from [m/s] at which zero damping lies inside the line's
        band (|a + b U| <= t sd(a + b U), Fieller's set); None when there is none (or no
        fit)."""
        (vaa, vab), (_, vbb) = self.covariance
        a, b, t = self.intercept, self.slope, self.quantile
        if not all(math.isfinite(v) for v in (a, b, t, vaa, vab, vbb, u_from)):
            return None
        qa = b * b - t * t * vbb
        qb = 2 * (a * b - t * t * vab)
        qc = a * a - t * t * vaa
        if qa * u_from * u_from + qb * u_from + qc <= 0:
            return float(u_from)
        if qa == 0:
            u = -qc / qb if qb != 0 else math.nan
            return float(u) if u > u_from else None
        disc = qb * qb - 4 * qa * qc
        if disc < 0:
            return None
        roots = sorted(((-qb - math.sqrt(disc)) / (2 * qa), (-qb + math.sqrt(disc)) / (2 * qa)))
        above = [u for u in roots if u > u_from]
        return float(above[0]) if above else None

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
    cautions: tuple = ()  # of Caution: falling trends not significant, crossing zero first
    tracks: tuple = ()    # of TrackSummary: every track seen in two windows or more
    governing: Governing | None = None  # the track the warning is on, and why
    max_wind_m_per_s: float | None = None  # the highest window wind seen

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
        parts = [text, *(f'caution: {c.text}' for c in self.cautions)]
        g = self.governing
        for k, t in enumerate(self.tracks):  # (the governing track's why says it)
            if t.under_resolved_windows and (g is None or k != g.track):
                parts.append(f'mode {t.frequency_hz:.4g} Hz is under-resolved in '
                             f'{t.under_resolved_windows} of its {t.windows} windows (too '
                             'few periods for its damping: its stds are raised, a longer '
                             'window resolves it)')
        if g is not None:
            parts.append(f'{g.headline()} ({g.why})')
        return '; '.join(parts)

    @property
    def earliest_m_per_s(self) -> float | None:
        """The lowest wind at which any mode may reach zero damping at the stated
        confidence: the governing track's ``low_m_per_s`` (None when no track bounds
        it). An early warning errs early: the monitor's WARN is on this."""
        return None if self.governing is None else self.governing.earliest_m_per_s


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
    (``overlap_correlation``), and the weighted fit's covariance is taken on it (the
    sandwich estimator; Student's t with Satterthwaite's degrees of freedom): treating such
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

    def refuse(reason, a=math.nan, b=math.nan, cov=nan2, quantile=math.nan):
        return Trend(**base, intercept=a, slope=b, covariance=cov,
                     critical_wind_m_per_s=None, low_m_per_s=None, high_m_per_s=None,
                     reason=reason, quantile=quantile)

    if len(U) < min_windows:
        return refuse(f'{len(U)} window(s) with a wind speed and a damping std; a trend '
                      f'needs {min_windows} or more')
    span = float(U.max() - U.min())
    if span < min_range * U.max():
        return refuse(f'winds span only {U.min():.3g}-{U.max():.3g} m/s (a range of '
                      f'{span / U.max():.0%} of the highest; {min_range:.0%} needed): too '
                      'narrow to extrapolate')
    sd = smoothed_stds(U, z, s, T) if smooth else s
    # weighted least squares; with overlapping windows its covariance is the sandwich
    # A X' W V W X A on V = diag(sd) R diag(sd) (R = I: the usual A). Not generalised
    # least squares on V: R of windows one hop apart is nearly singular (windows of 3
    # hops: its spectrum has a zero), and its inverse put huge weights on combinations
    # of windows that R says are noise-free, which SSI estimates (not averages of their
    # hops) are not: over 70 windows of 3 h steps the slope's std came out 4.6x the
    # independent fit's, where sqrt(window / hop) = 1.7x is the overlap's cost
    X = np.column_stack([np.ones_like(U), U])
    W = np.diag(1 / sd**2)
    A = np.linalg.inv(X.T @ W @ X)
    a, b = A @ (X.T @ W @ z)
    V = sd[:, None] * R * sd[None, :]
    cov = A @ X.T @ W @ V @ W @ X @ A
    r = z - a - b * U
    # the Birge ratio against the residuals' expected r' W r under V (n - 2 when R = I)
    M = np.eye(len(U)) - X @ A @ X.T @ W
    BV = M.T @ W @ M @ V
    expected = float(np.trace(BV))
    # Satterthwaite's degrees of freedom of r' W r (n - 2 when R = I)
    dof = expected * expected / float(np.trace(BV @ BV)) if len(U) > 2 else 0.0
    chi2 = float(r @ W @ r) / expected if dof > 0 and expected > 0 else 1.0
    if chi2 > 1.0:  # more scatter than the stds say: trust the residuals (Birge ratio)
        cov = cov * chi2
        tq = float(student.ppf(0.5 + confidence / 2, dof))
    else:  # the stds explain the scatter: take them as known
        tq = float(norm.ppf(0.5 + confidence / 2))
    covt = ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1])))
    if not b < 0:
        return refuse(f'damping does not fall with the wind (slope {b:+.3g} per m/s): no '
                      'approach to galloping seen', a, b, covt, tq)
    # Fieller: (b^2 - t^2 Vbb) U^2 + 2 (a b - t^2 Vab) U + (a^2 - t^2 Vaa) <= 0
    qa = b * b - tq * tq * cov[1, 1]
    qb = 2 * (a * b - tq * tq * cov[0, 1])
    qc = a * a - tq * tq * cov[0, 0]
    if qa <= 0:
        return refuse(f'slope {b:.3g} +- {math.sqrt(cov[1, 1]):.2g} per m/s is not '
                      f'significantly negative at {confidence:.0%}: the {confidence:.0%} '
                      'band of the critical wind is unbounded', a, b, covt, tq)
    disc = qb * qb - 4 * qa * qc
    uc = -a / b
    if disc < 0:  # cannot happen with qa > 0 (the estimate is inside); guard round-off
        return refuse('the fit gives no band for the critical wind', a, b, covt, tq)
    r = math.sqrt(disc)
    lo, hi = sorted(((-qb - r) / (2 * qa), (-qb + r) / (2 * qa)))
    if uc <= 0:
        return refuse(f'the fit crosses zero damping at {uc:.3g} m/s, not above calm', a, b,
                      covt, tq)
    return Trend(**base, intercept=float(a), slope=float(b), covariance=covt,
                 critical_wind_m_per_s=float(uc), low_m_per_s=float(lo),
                 high_m_per_s=float(hi), reason=None, quantile=tq)


@dataclass(frozen=True)
class TrackSummary:
    """One track's trend as the early warning reads it (JSON ``tracks[]``). ``low_m_per_s``
    is the lowest wind at which its damping may reach zero at the stated confidence:
    the band's lower end of a forecast; for a caution (a falling trend not yet
    significant) the lowest wind from its lowest seen at which zero lies in the band of
    its line (Fieller's set); for a track not seen to fall, the same above its highest
    wind, if any, or that highest wind itself when its damping there cannot be told from
    zero ('undetermined'). ``high_m_per_s``: the band's upper end (None when unbounded)."""

    frequency_hz: float
    mac_min: float | None
    windows: int
    slope_per_m_per_s: float | None
    critical_wind_m_per_s: float | None
    low_m_per_s: float | None
    high_m_per_s: float | None
    status: str
    reason: str | None
    under_resolved_windows: int = 0
    low_from: str | None = None  # 'line' or 'U^2 law' (``shape_hedge``): which set it

    def to_dict(self) -> dict:
        return {'frequency_hz': self.frequency_hz, 'mac_min': self.mac_min,
                'windows': self.windows, 'slope_per_m_per_s': self.slope_per_m_per_s,
                'critical_wind_m_per_s': self.critical_wind_m_per_s,
                'low_m_per_s': self.low_m_per_s, 'high_m_per_s': self.high_m_per_s,
                'status': self.status, 'reason': self.reason,
                'under_resolved_windows': self.under_resolved_windows,
                'low_from': self.low_from}


@dataclass(frozen=True)
class Governing:
    """The mode the warning names, and the wind it is on.

    ``earliest_m_per_s`` is the lowest ``low_m_per_s`` over all tracks, cautions included
    (the warning: never later than any track's band end); ``bound_track`` is the track
    it comes from. ``track`` is the mode named as governing: the one most likely to reach
    zero damping first (``p_first``, ``first_probabilities``), which is the bound track
    unless the lines of the tracks say otherwise; ``status`` is the named track's."""

    track: int                  # index into Outlook.tracks: the mode named
    frequency_hz: float
    earliest_m_per_s: float     # the lowest wind at which any mode may reach zero damping
    status: str
    why: str
    bound_track: int = -1       # the track whose band end is earliest_m_per_s (-1: track)
    bound_frequency_hz: float = math.nan
    bound_status: str = ''
    p_first: float | None = None  # the named track's probability of reaching zero first

    def headline(self, digits: int = 1) -> str:
        """'warning on mode F Hz from U m/s', or, when the mode named is not the one
        whose band end the warning is on, 'mode F Hz governs (P = p); warning from U
        m/s, on mode G Hz'."""
        u = f'{self.earliest_m_per_s:.{digits}f} m/s'
        if self.bound_track < 0 or self.bound_track == self.track:
            return f'warning on mode {self.frequency_hz:.4g} Hz from {u}'
        return (f'mode {self.frequency_hz:.4g} Hz governs (P = {self.p_first:.2f}); '
                f'warning from {u}, on mode {self.bound_frequency_hz:.4g} Hz')

    def to_dict(self) -> dict:
        return {'track': self.track, 'mode_frequency_hz': self.frequency_hz,
                'earliest_m_per_s': self.earliest_m_per_s, 'status': self.status,
                'why': self.why, 'bound_track': self.bound_track,
                'bound_mode_frequency_hz': _f(self.bound_frequency_hz),
                'bound_status': self.bound_status, 'p_first': self.p_first}


FIRST_SAMPLES = 4000  # draws of every track's line in ``first_probabilities``


def _crossings(t: Trend, rng, square: bool = False) -> np.ndarray:
    """FIRST_SAMPLES draws of the lowest wind U >= 0 at which t's law reaches zero
    (inf: none): (a, b) from the fit's normal law; 0 when a <= 0, else -a / b when b < 0
    (its square root for the U^2 law)."""
    if t is None or not all(math.isfinite(v) for v in
                            (t.intercept, t.slope, *t.covariance[0], t.covariance[1][1])):
        return np.full(FIRST_SAMPLES, np.inf)
    cov = np.array(t.covariance, float)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    d = rng.standard_normal((FIRST_SAMPLES, 2)) * np.sqrt(np.clip(w, 0, None))
    a, b = np.array([t.intercept, t.slope])[:, None] + v @ d.T
    with np.errstate(divide='ignore', invalid='ignore'):
        c = np.where(a <= 0, 0.0, np.where(b < 0, -a / b, np.inf))
    return np.sqrt(c) if square else c


def first_probabilities(trends, squares=None) -> np.ndarray:
    """P(track k's damping reaches zero first) [one per trend; NaN without a fit]: each
    track's line (and its U^2 law, ``square_law``, when given: the earlier of the two
    laws' crossings, as its warning takes the lower of their band ends) drawn from its
    fit's normal law (the covariance as the band's, Birge-scaled), and counted over the
    draws where some track crosses zero. A fixed generator: the same windows give the
    same probabilities. The tracks are drawn independently (their estimates come from
    different poles)."""
    P = np.full(len(trends), math.nan)
    ok = [k for k, t in enumerate(trends) if t is not None and math.isfinite(t.slope)]
    if not ok:
        return P
    rng = np.random.default_rng(12345)
    cross = np.empty((len(ok), FIRST_SAMPLES))
    for j, k in enumerate(ok):
        cross[j] = _crossings(trends[k], rng)
        if squares is not None and squares[k] is not None:
            cross[j] = np.minimum(cross[j], _crossings(squares[k], rng, square=True))
    first = np.argmin(cross, axis=0)
    some = np.isfinite(cross.min(axis=0))
    n = int(some.sum())
    if n:
        P[ok] = [float(np.sum(first[some] == j)) / n for j in range(len(ok))]
    return P


def shape_hedge(trend: Trend, spans=None, overlapping: bool = False,
                confidence: float = 0.90, square: Trend | None = None) -> float | None:
    """The lowest wind [m/s] at which zero damping lies in the band of a second law of
    the same two parameters, zeta = a + c U^2 (Fieller's set in U^2), searched from
    where the line's is (``_summary``): from the lowest wind seen when the line falls
    (a forecast or a caution), from the highest when it does not; None without a fit
    (fewer than 3 windows) or when the set holds no such wind. When the U^2 law's fall
    is significant this is its band's lower end.

    A straight line is the quasi-steady theory's law (aerodynamic damping proportional to
    U), but a damping that steepens toward Uc (a section whose slope of the lift curve
    grows, an aeroelastic frequency shift) makes the line cross zero late, and four or
    five winds below 0.85 Uc cannot resolve a third parameter (the quadratic's curvature
    is not significant with one or two degrees of freedom). The U^2 law is concave: it
    crosses zero no later than the line through the same points when the truth is linear
    (about 4 % earlier for points spread over 0.45-0.85 Uc), and exactly where a law
    steepening as 1 - (U/Uc)^2 does. Every track's warning takes the lower of the two,
    whatever its status: on such a law the line alone let the live monitor reassure
    falsely in 9 of 170 outlooks of the battery's quadratic_steep (cautions whose line
    crossed zero at 55-62 m/s against Uc = 40, and, on modelled streams, tracks whose
    line rose by chance early in the stream), so the warning may err early on a linear
    truth and does not err late on a steepening one. The forecast (``Outlook.forecast``)
    stays the line's."""
    q = square if square is not None else square_law(trend, spans, overlapping,
                                                      confidence)
    if q is None:
        return None
    U = np.asarray(trend.winds, float)
    if q.reason is None and q.low_m_per_s is not None and q.low_m_per_s > 0:
        return math.sqrt(q.low_m_per_s)  # a significant fall: its band's lower end
    if not math.isfinite(q.slope):
        return None
    u_from = float(U.min() if trend.slope < 0 else U.max())
    low = q.zero_from(u_from * u_from)
    return None if low is None or low <= 0 else math.sqrt(low)


def square_law(trend: Trend, spans=None, overlapping: bool = False,
               confidence: float = 0.90) -> Trend | None:
    """The fit of zeta = a + c U^2 to a track's windows (a Trend in U^2: its winds are
    U^2, its slope c), as ``fit_trend`` makes it; None with fewer than 3 windows or no
    line."""
    U = np.asarray(trend.winds, float)
    if len(U) < 3 or not math.isfinite(trend.slope):
        return None
    return fit_trend(U * U, trend.dampings, trend.stds, confidence=confidence, spans=spans,
                     overlapping=overlapping, min_windows=3, min_range=0.0,
                     frequency_hz=trend.frequency_hz)


def _lower(low, hedge):
    """(the lower of the line's and the U^2 law's warning winds, which one)."""
    if hedge is not None and (low is None or hedge < low):
        return hedge, 'U^2 law'
    return low, None if low is None else 'line'


def _summary(track, trend, under: int, hedge: float | None = None) -> TrackSummary:
    n = len(track.members)
    base = dict(frequency_hz=track.frequency_hz, mac_min=track.mac_min, windows=n,
                slope_per_m_per_s=_f(trend.slope), under_resolved_windows=under)
    if trend.reason is None:
        low, source = _lower(trend.low_m_per_s, hedge)
        return TrackSummary(**base, critical_wind_m_per_s=trend.critical_wind_m_per_s,
                            low_m_per_s=low, high_m_per_s=trend.high_m_per_s,
                            status='forecast', reason=None, low_from=source)
    if not math.isfinite(trend.slope):
        status = 'narrow wind range' if 'too narrow' in trend.reason else 'too few windows'
        return TrackSummary(**base, critical_wind_m_per_s=None, low_m_per_s=None,
                            high_m_per_s=None, status=status, reason=trend.reason)
    a, b = trend.intercept, trend.slope
    cross = -a / b if b != 0 and -a / b > 0 else None
    if b < 0:
        low, source = _lower(trend.zero_from(min(trend.winds)), hedge)
        return TrackSummary(**base, critical_wind_m_per_s=_f(cross), low_m_per_s=low,
                            high_m_per_s=None, status='caution', reason=trend.reason,
                            low_from=source)
    top = max(trend.winds)
    low = trend.zero_from(top)
    if low is not None and low <= top:
        return TrackSummary(**base, critical_wind_m_per_s=None, low_m_per_s=float(top),
                            high_m_per_s=None, status='undetermined',
                            reason=f'{trend.reason}; its damping at {top:.3g} m/s cannot '
                            'be told from zero')
    low, source = _lower(low, hedge)
    return TrackSummary(**base, critical_wind_m_per_s=None, low_m_per_s=low,
                        high_m_per_s=None, status='not falling', reason=trend.reason,
                        low_from=source)


def _governing(summaries, fc, confidence: float, trends=None,
               squares=None) -> Governing | None:
    cands = [(s.low_m_per_s, s.status != 'forecast', k) for k, s in enumerate(summaries)
             if s.low_m_per_s is not None]
    if not cands:
        return None
    low, _, kb = min(cands)
    s = summaries[kb]
    conf = f'{100 * confidence:.0f} %'
    if s.status == 'forecast':
        why = (f'lowest band end: its {conf} band of the critical wind starts at {low:.3g} '
               'm/s, the lowest wind at which any mode may reach zero damping')
        if s.low_from == 'U^2 law':
            why += (' (from the U^2 law, which would hold if the damping steepened toward '
                    "Uc; the line's band starts higher)")
        if fc is not None and fc.mode_frequency_hz != s.frequency_hz:
            why += (f' (mode {fc.mode_frequency_hz:.4g} Hz has the lowest forecast, '
                    f'{fc.critical_wind_m_per_s:.3g} m/s, but its band starts higher)')
    elif s.status == 'caution':
        why = (f'non-significant falling trend bounds the warning: its damping falls '
               f'(slope {s.slope_per_m_per_s:.3g} per m/s) but not yet significantly; at '
               f'{conf} it may reach zero from {low:.3g} m/s')
        if s.low_from == 'U^2 law':
            why += (' (from the U^2 law, which would hold if the damping steepened toward '
                    "Uc; the line's set starts higher)")
        if fc is not None:
            why += (f', below the band of the forecast mode {fc.mode_frequency_hz:.4g} Hz '
                    f'(from {fc.low_m_per_s:.3g} m/s)')
        why += '; more windows at high wind would tell'
    elif s.status == 'undetermined':
        why = (f'its damping is not seen to fall, but at {low:.3g} m/s, the highest wind '
               f'seen, it cannot be told from zero at {conf}')
    else:
        law = 'U^2 law' if s.low_from == 'U^2 law' else 'line'
        why = (f'its damping is not seen to fall, but at {conf} its {law} may reach zero '
               f'from {low:.3g} m/s, lower than any other track')
    if s.under_resolved_windows:
        why += (f'; under-resolved in {s.under_resolved_windows} of its {s.windows} '
                'windows (too few periods for its damping: stds raised to the floor)')
    # the mode named: the one most likely to reach zero first, among the falling tracks
    # (forecasts and cautions); the warning stays on the lowest band end (kb)
    P = (first_probabilities(trends, squares) if trends is not None
         else np.full(len(summaries), math.nan))
    k = kb
    falling = [j for j, t in enumerate(summaries)
               if t.status in ('forecast', 'caution') and math.isfinite(P[j])]
    if s.status in ('forecast', 'caution') and falling:
        k = max(falling, key=lambda j: (P[j], j == kb))
    p = float(P[k]) if math.isfinite(P[k]) else None
    if k != kb:
        n = summaries[k]
        why = (f'most likely to reach zero damping first (P = {P[k]:.2f} against '
               f'{P[kb]:.2f} for mode {s.frequency_hz:.4g} Hz, from the spread of the '
               f'lines; {n.status}'
               + (f', forecast {n.critical_wind_m_per_s:.3g} m/s' if n.status == 'forecast'
                  else '') + f'); the warning is on mode {s.frequency_hz:.4g} Hz: ' + why)
    return Governing(k, summaries[k].frequency_hz, float(low), summaries[k].status, why,
                     kb, s.frequency_hz, s.status, p)


def _under(window, mode) -> bool:
    return any(abs(f - mode.frequency_hz) <= 1e-9 * max(f, 1.0)
               for f in getattr(window, 'under_resolved', ()))


def forecast(windows, *, confidence: float = 0.90, min_windows: int = MIN_WINDOWS,
             min_range: float = MIN_RANGE, overlapping: bool = False,
             smooth: bool = True) -> Outlook:
    """The forecast critical wind and the early warning from identified windows
    (``WindowResult``s with a wind).

    Modes are followed across windows by frequency, shape and damping (``tracking``);
    every track seen in ``min_windows`` windows or more gets a Trend, every track in two
    or more a ``TrackSummary``. Outlook.forecast is the significant trend with the lowest
    forecast critical wind (None, and Outlook.reason says why, when no trend is
    significant). Outlook.earliest_m_per_s, the warning, is the lowest ``low_m_per_s``
    over all tracks, cautions included (a falling trend that is not yet significant
    bounds the warning; it is never dropped for another mode's confident forecast);
    Outlook.governing names the mode most likely to reach zero first and the track that
    wind comes from (``Governing``). ``overlapping``: the windows come from one stream
    on one clock and may overlap; ``smooth``: the weights' stds smoothed (both: see
    ``fit_trend``)."""
    with_wind = [w for w in windows if w.wind_m_per_s is not None]
    if not with_wind:
        return Outlook(None, 'no window has a wind speed (no wind topic or column, or no '
                       'valid reading): the damping cannot be set against the wind', ())
    trends, summaries, fits, squares = [], [], [], []
    for tr in track_modes(with_wind):
        if len(tr.members) < 2:
            continue
        ms = tr.members
        t = fit_trend([m.wind_m_per_s for m in ms], [m.mode.damping_ratio for m in ms],
                      [m.mode.damping_ratio_std for m in ms], spans=[m.span for m in ms],
                      overlapping=overlapping, smooth=smooth, confidence=confidence,
                      min_windows=min_windows, min_range=min_range,
                      frequency_hz=tr.frequency_hz)
        if len(ms) >= min_windows:
            trends.append(t)
        fits.append(t if len(ms) >= min_windows else None)
        sq = (square_law(t, [m.span for m in ms], overlapping, confidence)
              if len(ms) >= min_windows else None)
        squares.append(sq)
        hedge = (shape_hedge(t, spans=[m.span for m in ms], overlapping=overlapping,
                             confidence=confidence, square=sq)
                 if len(ms) >= min_windows else None)
        summaries.append(_summary(tr, t, sum(_under(with_wind[m.window], m.mode)
                                             for m in ms), hedge))
    good = [t for t in trends if t.reason is None]
    fc = None
    if good:
        best = min(good, key=lambda t: t.critical_wind_m_per_s)
        umax = max(w.wind_m_per_s for w in with_wind)
        fc = Forecast(best.critical_wind_m_per_s, best.low_m_per_s, best.high_m_per_s,
                      best.frequency_hz, len(best.winds), float(umax),
                      float(best.critical_wind_m_per_s - umax), confidence)
    gov = _governing(summaries, fc, confidence, fits, squares)
    cautions = tuple(Caution(s.frequency_hz, s.critical_wind_m_per_s, s.windows)
                     for s in summaries if s.status == 'caution'
                     and s.critical_wind_m_per_s is not None
                     and (fc is None or s.critical_wind_m_per_s < fc.critical_wind_m_per_s
                          or (s.low_m_per_s is not None and s.low_m_per_s < fc.low_m_per_s)))
    reason = None
    if fc is None:
        if not trends:
            reason = (f'no mode was identified in {min_windows} or more windows with a wind '
                      f'speed ({len(with_wind)} such window(s))')
        else:
            reason = 'no forecast: ' + '; '.join(f'{t.frequency_hz:.4g} Hz: {t.reason}'
                                                 for t in trends)
    return Outlook(fc, reason, tuple(trends), cautions, tuple(summaries), gov,
                   float(max(w.wind_m_per_s for w in with_wind)))
