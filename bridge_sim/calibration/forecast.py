"""The calibrated model's forecast with bands: the posterior sampled, each sample's MSM
in closed form (the critical mode, Uc, the kind, U* or the fold, a+ at the chosen winds,
the jump at Uc), the bands the quantiles of the samples."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.calibration import model as M
from bridge_sim.calibration.observations import CalibrationError
from bridge_sim.errors import PhysicsError
from bridge_sim.physics.model.msm import analyse_modes

#: default forecast winds: these fractions of the way from U* to Uc (a subcritical
#: bridge's hysteresis range; at U* itself a+ is the fold, where half the samples have
#: no cycle), then these fractions of Uc
BETWEEN = (0.25, 0.5, 0.75)
DEFAULT_FRACTIONS = (1.0, 1.05, 1.1, 1.2)
#: the forecast extrapolates far when the highest wind recorded is below this fraction
#: of the forecast Uc (the issue's records reach 0.85 Uc; at 0.6 the damping line is
#: followed over more than its own length in the wind): a note says so
FAR_BELOW = 0.6


@dataclass(frozen=True)
class Band:
    """A value (at the calibrated parameters) and its band (quantiles of the samples);
    None where the quantity does not exist; share: the fraction of samples it exists in."""

    value: float | None
    low: float | None
    high: float | None
    share: float = 1.0

    def to_dict(self) -> dict:
        return {'value': self.value, 'low': self.low, 'high': self.high}


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _band(value, samples, confidence) -> Band:
    s = np.asarray(samples, float)
    ok = s[np.isfinite(s)]
    share = float(ok.size / s.size) if s.size else 0.0
    if ok.size < 2:
        return Band(_finite(value), None, None, share)
    a = (1 - confidence) / 2
    lo, hi = np.quantile(ok, [a, 1 - a])
    return Band(_finite(value), float(lo), float(hi), share)


@dataclass(frozen=True)
class Outcome:
    """What one set of parameters gives: the critical mode's label, Uc, kind, U* (or
    the fold above Uc), a+ (the stable cycle) and a- (the unstable one, the edge of the
    rest state's or the cycle's basin) at the winds [m, NaN: none] and the jump at Uc."""

    mode: str
    uc: float
    kind: str
    fold: float
    amplitudes: tuple
    jump: float
    unstable: tuple = ()


def outcome(params, count: int, winds) -> Outcome:
    """The MSM of ``params``' critical mode (lowest Uc of the first ``count`` modes of
    each kind)."""
    crit = min(analyse_modes(params, count), key=lambda a: a.uc)
    uc = crit.Uc
    kind = crit.kind
    fold = crit.U_star if kind == 'subcritical' else \
        crit.fold_U if kind == 'supercritical with fold' else math.nan
    span = params.span
    amps, unstable = [], []
    for U in winds:
        cyc = crit.cycles(params.u_from_U(U))
        amps.append(max((c.amplitude for c in cyc if c.stable), default=math.nan) * span)
        unstable.append(max((c.amplitude for c in cyc if not c.stable), default=math.nan)
                        * span)
    if not math.isfinite(uc):
        jump = math.nan
    elif kind == 'subcritical':
        jump = crit.a_plus(crit.uc * (1 + 1e-9)) * span
    elif kind == 'unbounded':
        jump = math.inf
    else:
        jump = 0.0  # a soft onset: the cycle grows from zero
    return Outcome(crit.mode.label, float(uc), kind, float(fold), tuple(amps), float(jump),
                   tuple(unstable))


@dataclass(frozen=True)
class TwinForecast:
    """The forecast of the calibrated twin (``to_dict``: the issue's JSON keys)."""

    parameters: dict                 # {name: (value, std)}
    critical_wind: Band              # Uc [m/s]
    fold_wind: Band                  # U* (subcritical) or the fold above Uc [m/s]
    amplitudes: tuple                # ((wind [m/s], Band [m]), ...): a+, the stable cycle
    jump: Band                       # a+ at Uc [m]: what the deck jumps to
    mode: str
    bifurcation: str
    samples: int
    confidence: float
    seed: int
    mode_share: dict = field(default_factory=dict)
    bifurcation_share: dict = field(default_factory=dict)
    dropped: int = 0
    sampled: tuple = ()              # ((name, prior rel. std), ...): not fitted, sampled
    unstable: tuple = ()             # (Band [m], ...) at the same winds: a-, the unstable
    notes: tuple = ()                # what the bands do not hold (a poor fit, a far
    #                                  extrapolation, winds past Uc, a band no free
    #                                  parameter moves): one line each

    def to_dict(self) -> dict:
        return {
            'parameters': {n: {'value': v, 'std': s} for n, (v, s) in self.parameters.items()},
            'critical_wind_m_per_s': self.critical_wind.to_dict(),
            'fold_wind_m_per_s': self.fold_wind.to_dict(),
            'amplitude_m': [{'wind_m_per_s': float(u), **b.to_dict(), 'share': b.share,
                             **({'unstable': {**self.unstable[j].to_dict(),
                                              'share': self.unstable[j].share}}
                                if j < len(self.unstable) else {})}
                            for j, (u, b) in enumerate(self.amplitudes)],
            'mode': self.mode,
            'bifurcation': self.bifurcation,
            'jump_m': {**self.jump.to_dict(), 'wind_m_per_s': self.critical_wind.value},
            'notes': list(self.notes),
            'method': {
                'name': 'posterior sampling through the closed-form MSM',
                'posterior': 'Laplace (Gaussian in ln|parameter|) at the MAP of a '
                             'Levenberg-Marquardt fit with Gaussian priors',
                'samples': self.samples, 'dropped_samples': self.dropped,
                'confidence': self.confidence, 'seed': self.seed,
                'band': 'central quantiles of the samples',
                'critical_mode_share': self.mode_share,
                'sampled_from_prior': dict(self.sampled),
                'bifurcation_share': self.bifurcation_share,
                'fold_wind': 'U* (turning point below Uc) for a subcritical bifurcation, '
                             'the fold above Uc for supercritical with fold, else null',
            },
        }

    def describe(self) -> str:
        def b(x, unit, f='.2f'):
            if x.value is None:
                return 'none'
            band = '' if x.low is None else f' [{x.low:{f}} - {x.high:{f}}]'
            return f'{x.value:{f}}{band} {unit}'
        pct = f'{100 * self.confidence:.0f} %'
        kind = self.bifurcation if self.critical_wind.value is not None else \
            'no critical wind at the central estimate (no mode gallops)'
        lines = [f'calibrated forecast ({pct} bands, {self.samples} samples): critical '
                 f'{self.mode} at {b(self.critical_wind, "m/s")}, {kind}',
                 f'  fold wind {b(self.fold_wind, "m/s")}; jump at Uc '
                 f'{b(self.jump, "m", ".3f")}']
        for j, (u, a) in enumerate(self.amplitudes):
            low = self.unstable[j] if j < len(self.unstable) else None
            tail = '' if low is None or low.value is None else \
                f'; a- (unstable) {b(low, "m", ".3f")}'
            lines.append(f'  a+ at {u:.2f} m/s: {b(a, "m", ".3f")}{tail}')
        lines += [f'  warning: {n}' for n in self.notes]
        return '\n'.join(lines)


def default_winds(central: Outcome) -> list:
    """BETWEEN U* and Uc (when U* exists) and DEFAULT_FRACTIONS of Uc: from where the
    deck may gallop to beyond the onset."""
    out = []
    if math.isfinite(central.uc):
        if central.kind == 'subcritical' and math.isfinite(central.fold):
            out += [central.fold + f * (central.uc - central.fold) for f in BETWEEN]
        out += [f * central.uc for f in DEFAULT_FRACTIONS]
    return [float(u) for u in out]


def propagate(cal, winds_m_per_s=None, *, samples: int = 400, confidence: float = 0.90,
              seed: int = 0, progress=None) -> TwinForecast:
    """The forecast of ``cal`` (a Calibration) with bands from ``samples`` draws of its
    posterior (ln|parameter| ~ N(theta, log_covariance)); progress('forecast', done,
    total) every 50 samples."""
    if not (isinstance(samples, int) and samples >= 20):
        raise CalibrationError(f'samples = {samples!r}: give an integer of 20 at least')
    if not (isinstance(confidence, float) and 0 < confidence < 1):
        raise CalibrationError(f'confidence = {confidence!r}: a fraction in (0, 1)')
    central = outcome(cal.params, cal.mode_count, ())
    if winds_m_per_s is None:
        winds = default_winds(central)
    else:
        winds = [float(u) for u in winds_m_per_s]
        if not all(math.isfinite(u) and u > 0 for u in winds):
            raise CalibrationError(f'forecast winds {winds_m_per_s!r}: each a finite wind '
                                   '> 0 [m/s]')
    central = outcome(cal.params, cal.mode_count, winds)
    rng = np.random.default_rng(seed)
    C = 0.5 * (cal.log_covariance + cal.log_covariance.T)
    w, V = np.linalg.eigh(C)
    L = V * np.sqrt(np.clip(w, 0, None))
    draws = cal.theta + rng.standard_normal((samples, len(cal.free))) @ L.T
    # the parameters the fit holds but the forecast depends on (A3, A5): their prior,
    # drawn after the fitted ones so those are the same draws as without them
    extra = tuple(getattr(cal, 'sampled', ()))
    names = tuple(cal.free) + tuple(n for n, _ in extra)
    if extra:
        spread = np.array([r for _, r in extra])
        draws = np.hstack([draws, rng.standard_normal((samples, len(extra))) * spread])
    ucs, folds, jumps, modes, kinds, amps, unst = [], [], [], [], [], [], []
    dropped = 0
    for k, t in enumerate(draws):
        try:
            p = M.with_theta(cal.design, names, t)
            o = outcome(p, cal.mode_count, winds)
        except (CalibrationError, PhysicsError):  # a sample out of the model's range
            dropped += 1
            continue
        ucs.append(o.uc)
        folds.append(o.fold)
        jumps.append(o.jump)
        modes.append(o.mode)
        kinds.append(o.kind)
        amps.append(o.amplitudes)
        unst.append(o.unstable)
        if progress is not None and (k + 1) % 50 == 0:
            progress('forecast', k + 1, samples)
    if not ucs:
        raise CalibrationError('every posterior sample left the physical range: the '
                               'posterior is too wide to forecast from; fix more parameters')
    amps = np.array(amps, float).reshape(len(ucs), len(winds))
    unst = np.array(unst, float).reshape(len(ucs), len(winds))
    kept = len(ucs)
    share = {m: modes.count(m) / kept for m in sorted(set(modes))}
    kshare = {m: kinds.count(m) / kept for m in sorted(set(kinds))}
    uc_band = _band(central.uc, ucs, confidence)
    notes = list(getattr(cal, 'warnings', ())) + _limits(cal, central, uc_band, folds)
    return TwinForecast(
        notes=tuple(notes),
        parameters=cal.parameters,
        critical_wind=uc_band,
        fold_wind=_band(central.fold, folds, confidence),
        amplitudes=tuple((u, _band(central.amplitudes[j], amps[:, j], confidence))
                         for j, u in enumerate(winds)),
        jump=_band(central.jump, jumps, confidence),
        mode=central.mode, bifurcation=central.kind, samples=samples,
        confidence=confidence, seed=seed, mode_share=share, bifurcation_share=kshare,
        dropped=dropped, sampled=extra,
        unstable=tuple(_band(central.unstable[j], unst[:, j], confidence)
                       for j in range(len(winds))))


def _limits(cal, central: Outcome, uc_band: Band, folds) -> list:
    """What the forecast's bands do not hold, from where the records lie: winds far
    below the forecast Uc (an extrapolation the wind law's error is not in), windows at
    or past it (a galloping deck's cycle is no decaying mode: the linear law does not
    hold there), a Uc band that no free parameter moves (zero width)."""
    out = []
    winds = [o.wind_m_per_s for o in cal.observations]
    top = max(winds, default=math.nan)
    uc = central.uc
    if math.isfinite(uc) and uc > 0 and math.isfinite(top):
        if top < FAR_BELOW * uc:
            out.append(f'the highest wind recorded, {top:.1f} m/s, is {100 * top / uc:.0f} % '
                       f'of the forecast Uc {uc:.1f} m/s: the forecast extrapolates the '
                       'damping law far past the records, and the bands hold the '
                       "parameters' uncertainty, not the law's own error; records nearer "
                       'Uc narrow and check it')
        past = sorted({round(u, 1) for u in winds if u >= uc})
        if past:
            out.append(f'window(s) at {", ".join(f"{u:g}" for u in past)} m/s at or past '
                       f'the forecast Uc {uc:.1f} m/s: either the deck was at rest there '
                       'and the forecast is too low, or it galloped there, a cycle whose '
                       'identified damping does not follow the linear law fitted here '
                       '(calibrate on the windows below that wind)')
    if uc_band.low is not None and uc_band.high is not None and \
            uc_band.high - uc_band.low <= 1e-9 * max(abs(uc_band.high), 1.0):
        out.append(f'no free parameter ({", ".join(cal.free)}) moves Uc: its band has no '
                   "width and holds none of the design's uncertainty; free the damping and "
                   'A1 (the default --free) for a band')
    return out
