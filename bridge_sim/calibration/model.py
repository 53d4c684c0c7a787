"""The model side of the twin: which bridge-file parameters may be freed, their priors,
and what the model predicts for an identified mode (its frequency, its damping ratio at
a wind, its shape at the sensors), from the project's modes and MSM."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.calibration.observations import CalibrationError
from bridge_sim.errors import PhysicsError
from bridge_sim.physics.model.msm import ModalMSM, analyse_modes
from bridge_sim.physics.model.params import BridgeParams, ParameterError

#: what ``calibrate`` frees by default (docs/calibration.md 'What is freed' says why):
#: the deck's Kelvin-Voigt and external damping and the cable's Kelvin-Voigt damping
#: (the structural damping: Kelvin-Voigt grows with omega, external falls with it, the
#: cable's shows in the symmetric modes only), the two stiffnesses (antisymmetric modes
#: do not stretch the cable: EbIb; symmetric ones do: EcAc) and the linear aerodynamic
#: coefficient A1, shared by every mode. ce_c is left out: only ce_b + ce_c enters the
#: model, so the two cannot be told apart; mb, mc: frequencies and damping depend on
#: EbIb/m, EcAc/m, ce/m and A1/m only, so a mass scale is the stiffnesses' and A1's.
DEFAULT_FREE = ('eta_b', 'ce_b', 'eta_c', 'EbIb', 'EcAc', 'A1')

#: the prior relative std (in log space: ln|p| ~ N(ln|p_design|, rel^2)) of each field
#: that may be freed; ``--prior NAME=REL`` changes one. The design's uncertainty as the
#: issue puts the plausible ranges (structural damping +-40 %, A1 +-20 %, stiffness
#: +-8 %), each range's half-width taken as one std: a design off by the whole range is
#: one std from its prior (a uniform draw over the range has a std of half-width / sqrt 3).
#: Widening them costs little on synthetic truths (damping 0.5, stiffness 0.15, A1 0.3:
#: Uc scatter 3.8 % against 3.4 %, docs/calibration.md); the masses like the stiffnesses.
#: A3 and A5 come from the same wind-tunnel test as A1: 0.2 like it. No pre-critical
#: record informs them, so their prior is what the forecast samples (fit.
#: sampled_from_prior) and what the U*, a+ and jump bands hold; --prior A3=REL states a
#: wind tunnel's own (0.5 gave U* bands of 12-47 m/s on the case study)
DEFAULT_PRIOR = {'eta_b': 0.4, 'ce_b': 0.4, 'eta_c': 0.4, 'ce_c': 0.4,
                 'EbIb': 0.08, 'EcAc': 0.08, 'mb': 0.08, 'mc': 0.08,
                 'A1': 0.2, 'A3': 0.2, 'A5': 0.2, 'sag': 0.05, 'depth': 0.1,
                 'air_density': 0.05}

FREEABLE = tuple(DEFAULT_PRIOR)
#: a prior's relative std: at least 1e-6 (a subnormal one, 5e-324, made the prior's
#: residual theta / std infinite and the covariance's eigenvalues fail to converge: a
#: traceback), at most 5 (e^5: flat)
PRIOR_RANGE = (1e-6, 5.0)

#: a model mode is a candidate for an identified one within this relative frequency
FREQUENCY_TOLERANCE = 0.15
#: ... and, where the station positions are known, at a MAC of this at least
MAC_MIN = 0.6
#: the model's own frequency error (relative std), added to the identified frequency's
#: std in quadrature: the continuous model against the bridge it stands for (the FD
#: grid, the shallow-cable theory); without it a 0.02 % jackknife std would let the
#: frequencies alone decide the stiffnesses and call every small model error a misfit.
#: An FD bridge at N = 64 sits 0.07-0.40 % off the first four modes (benchmarks/
#: bench_twin.py): within it. It is one error of a mode in all its windows, not one a
#: window (fit._Problem: it does not average away over the windows)
FREQUENCY_MODEL_STD = 0.005
MAX_MODES = 8  # a kind: past the 8th antisymmetric and symmetric modes nothing is matched


def check_free(design, free, priors=None) -> tuple[tuple, np.ndarray]:
    """(free names, prior relative stds) after the checks: one-line CalibrationError for
    an unknown name, a name given twice, a design value of 0 (no scale to free in
    log space) or a bad prior."""
    if not isinstance(design, BridgeParams):
        raise CalibrationError('the design bridge must be an SI bridge file (BridgeParams): '
                               'a file of dimensionless groups has no stiffness, mass or '
                               'A1 to calibrate; convert it to SI first')
    free = tuple(str(n).strip() for n in free)
    if not free:
        raise CalibrationError('nothing to free: give at least one parameter '
                               f'({", ".join(FREEABLE)})')
    for n in free:
        if n not in DEFAULT_PRIOR:
            raise CalibrationError(f'--free {n[:40]!r}: not a parameter calibrate can free; '
                                   f'choose from {", ".join(FREEABLE)}')
    dup = sorted({n for n in free if free.count(n) > 1})
    if dup:
        raise CalibrationError(f'--free names {", ".join(dup)} more than once')
    priors = dict(priors or {})
    for n in priors:
        if n not in DEFAULT_PRIOR:
            raise CalibrationError(f'--prior {str(n)[:40]!r}: not a parameter calibrate can '
                                   f'free; choose from {", ".join(FREEABLE)}')
        v = priors[n]
        lo, hi = PRIOR_RANGE
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not \
                (math.isfinite(v) and lo <= v <= hi):
            raise CalibrationError(f'--prior {n}={v!r}: the relative std must be a number '
                                   f'in [{lo:g}, {hi:g}] (0.2 = 20 %; to hold a parameter at '
                                   'its design value, leave it out of --free)')
    for n in free:
        if getattr(design, n) == 0:
            raise CalibrationError(f'--free {n}: its design value is 0, so it has no scale '
                                   'to calibrate (the fit works on ln|value|); give a '
                                   'design value, or leave it fixed')
    return free, np.array([float(priors.get(n, DEFAULT_PRIOR[n])) for n in free])


def default_free(design) -> tuple[tuple, list]:
    """(the default free parameters a design can have, notes): DEFAULT_FREE without
    those whose design value is 0 (a bridge without cable damping, eta_c = 0: a 0 has no
    scale for the fit, which works on ln|value|), each left fixed with a note. Asked for
    by name (--free) such a parameter is refused instead (check_free)."""
    zero = [n for n in DEFAULT_FREE if getattr(design, n, None) == 0]
    notes = [f'{n} is 0 in the design: left fixed (the fit scales a design value; give one '
             'to calibrate it)' for n in zero]
    return tuple(n for n in DEFAULT_FREE if n not in zero), notes


def with_theta(design: BridgeParams, free, theta) -> BridgeParams:
    """The design with each free parameter scaled by exp(theta) (its sign kept)."""
    try:
        return design.replace(**{n: getattr(design, n) * math.exp(t)
                                 for n, t in zip(free, theta)})
    except ParameterError as exc:
        raise CalibrationError(f'the fit left the physical range: {exc}') from None
    except OverflowError:
        raise CalibrationError('the fit diverged (a parameter scaled beyond e^700)') from None


def short_label(label: str) -> str:
    """'antisymmetric 1' -> 'A1', 'symmetric 2' -> 'S2'."""
    kind, n = label.split()
    return ('A' if kind == 'antisymmetric' else 'S') + n


@dataclass(frozen=True)
class ModelMode:
    """A model mode as the twin uses it: label, frequency [Hz], d0, d1 and omega
    (dimensionless, ModalMSM's), the velocity scale Omega l [m/s], and the msm."""

    label: str
    frequency_hz: float
    d0: float
    d1: float
    omega: float
    velocity_scale: float
    msm: ModalMSM

    def damping_ratio(self, wind_m_per_s):
        """-(d0 + d1 u) / omega at the wind(s) [1] (u = U / (Omega l))."""
        u = np.asarray(wind_m_per_s, float) / self.velocity_scale
        return -(self.d0 + self.d1 * u) / self.omega

    def shape_at(self, stations_m, span: float) -> np.ndarray:
        """The mode's shape at positions from the left tower [m]."""
        return np.asarray(self.msm.mode.shape(np.asarray(stations_m, float) / span - 0.5))


def mode_count(design: BridgeParams, top_hz: float) -> int:
    """Modes of each kind enough to reach 1.2 times ``top_hz``, at least 2 (MAX_MODES
    at most)."""
    count = 2
    while count < MAX_MODES:
        if max(m.frequency_hz for m in analyse_modes(design, count)) >= 1.2 * top_hz:
            break
        count += 1
    return count


def model_modes(params: BridgeParams, count: int) -> dict:
    """{label: ModelMode} of the first ``count`` modes of each kind; CalibrationError
    where the mode solver cannot find them (a bridge far out of its range)."""
    vs = params.velocity_scale
    try:
        msms = analyse_modes(params, count)
    except PhysicsError as exc:
        raise CalibrationError(f"the model's modes cannot be found here: {exc}") from None
    return {a.mode.label: ModelMode(a.mode.label, a.frequency_hz, a.d0, a.d1, a.mode.omega,
                                    vs, a) for a in msms}


def mac(a, b) -> float:
    """Modal assurance criterion of two real shapes at the same points."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(all='ignore'):
        den = float(a @ a) * float(b @ b)
        value = float((a @ b) ** 2 / den) if den > 0 else 0.0
    return value if math.isfinite(value) else 0.0  # a shape that cannot be evaluated
