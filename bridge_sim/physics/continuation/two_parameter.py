"""Two-parameter continuation: the FD Hopf and fold-of-cycles curves against one bridge
parameter (damping, stiffness, mass, an aerodynamic coefficient, ...).

The codimension-one points are continued themselves along the parameter p, each as the
solution of its own augmented system, started from the previous p's solution:

- Hopf point: (phi, omega, u) with Q(i omega, u; p) phi = 0, e^H phi = 1
  (``fd.linear.fd_hopf``; the FD map's eigenvalue crossing, exact for every dt), from the
  previous p's wind extrapolated by the last two points (or shifted by the MSM's change);
- fold of cycles: the periodic orbit (z, dt, u) of the M-step FD map with the extra
  condition du/dq0 = 0 along the orbit family (``bautin.fold_at``: q0 fixed per
  correction, a secant on q0), from the previous p's fold orbit, scaled by the MSM's
  amplitude ratio and shifted by the MSM's change of u*.

No one-parameter diagram is run: each p costs one Hopf solve per candidate mode and 3-6
orbit corrections for the fold.

Detection along the curves (then localisation by secant on the parameter):

- mode change: the mode with the lowest FD Hopf wind changes between two values; located
  where the two modes' FD Hopf winds are equal;
- Bautin point: the critical mode's first Lyapunov coefficient (the MSM's d3, the sign
  of the normal form's cubic term; the FD model's cubic term is proportional to the same
  b3 / u) changes sign, so the Hopf bifurcation turns supercritical and the fold of cycles
  ends on the Hopf curve. The MSM value is located by bisection; the FD estimate is where
  (a_fold / u_fold)^2, linear in d3 near the point, extrapolates to zero from the last two
  FD folds.

Target wind: the lowest wind at which galloping can persist, U* (the fold of cycles of a
subcritical bridge; the Hopf wind where there is no fold), is solved for p by Illinois
regula falsi between the two grid values that bracket the target, each evaluation one fold
(or Hopf) solve from the nearest point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.continuation.arclength import NewtonFailure, OrbitContinuation
from bridge_sim.physics.continuation.bautin import BautinError, fold_at
from bridge_sim.physics.fd.linear import HopfError, fd_hopf
from bridge_sim.physics.model.msm import ModalMSM, analyse_modes
from bridge_sim.physics.model.params import ParameterError

CANDIDATE_RATIO = 1.5  # modes whose MSM uc is within this factor of the lowest are solved
TARGET_RTOL = 1e-6  # relative tolerance on U* at the target
MAX_TARGET_ITER = 12


class TwoParameterError(PhysicsError, RuntimeError):
    """The curves could not be started (the message says where and why)."""


@dataclass
class CurvePoint:
    """The Hopf point and the fold of cycles of the critical mode at one parameter value."""

    value: float
    mode: str
    hopf_u: float
    hopf_U: float  # [m/s]
    hopf_omega: float
    msm_uc: float
    msm_u_star: float  # NaN when the MSM bifurcation is not subcritical
    kind: str  # the MSM's kind of Hopf bifurcation (msm.KINDS)
    d3: float  # MSM cubic coefficient (first Lyapunov coefficient's sign)
    fold_u: float = math.nan
    fold_U: float = math.nan  # [m/s]
    fold_amplitude_m: float = math.nan
    fold_amplitude: float = math.nan  # span fraction
    fold_q0: float = math.nan
    msm_fold_amplitude: float = math.nan  # span fraction
    corrections: int = 0
    note: str = ''
    X: np.ndarray | None = field(default=None, repr=False)  # fold orbit (z, dt, u)
    steps: int = 0  # steps per period of the fold orbit

    @property
    def has_fold(self) -> bool:
        return math.isfinite(self.fold_u)

    @property
    def persist_U(self) -> float:
        """U* [m/s]: the lowest wind at which galloping can persist (fold, else Hopf)."""
        return self.fold_U if self.has_fold else self.hopf_U


@dataclass
class SpecialValue:
    kind: str  # 'mode-change' or 'bautin'
    value: float  # parameter value (FD; NaN if it could not be estimated)
    U_m_per_s: float
    note: str = ''
    msm_value: float = math.nan


@dataclass
class Curves:
    name: str
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    target: dict | None = None
    message: str = ''
    meta: dict = field(default_factory=dict)


class TwoParameter:
    """Hopf and fold curves of ``base`` against ``name`` at N = ``n_intervals``.

    mode : a Mode to follow throughout, or None for the critical one at each value (then
    mode changes are detected). dt_target : the time step the orbits' steps per period
    are chosen from.
    """

    def __init__(self, base, name: str, n_intervals: int, dt_target: float, mode=None):
        self.base = base
        self.name = name
        self.n = int(n_intervals)
        self.dt_target = float(dt_target)
        self.fixed_mode = mode
        self.corrections = 0

    def bridge(self, value: float):
        return self.base.replace(**{self.name: float(value)})

    # --- the MSM side (cheap, used for planning and predictors) -----------------------
    def msm_candidates(self, value: float) -> list:
        pa = self.bridge(value)
        if self.fixed_mode is not None:
            return [ModalMSM(pa, self.fixed_mode)]
        ms = [m for m in analyse_modes(pa, 4) if math.isfinite(m.uc)]
        if not ms:
            return []
        lo = min(m.uc for m in ms)
        return sorted((m for m in ms if m.uc <= CANDIDATE_RATIO * lo), key=lambda m: m.uc)

    def msm_persist_U(self, value: float) -> float:
        """The MSM's U* [m/s] at ``value`` (u* if subcritical, else uc); NaN if no mode
        can gallop."""
        ms = self.msm_candidates(value)
        if not ms:
            return math.nan
        m = ms[0]
        return m.U_star if m.subcritical else m.Uc

    # --- the FD points ----------------------------------------------------------------
    def _hopf(self, pa, msm, guess):
        return fd_hopf(pa, self.n, msm.mode, msm.uc if guess is None else guess)

    def point(self, value: float, prev: CurvePoint | None = None,
              prev2: CurvePoint | None = None) -> CurvePoint:
        """The Hopf point and the fold at ``value``, continued from ``prev`` (and
        ``prev2`` for the Hopf predictor) when they are the same mode."""
        pa = self.bridge(value)
        cands = self.msm_candidates(value)
        if not cands:
            raise TwoParameterError(f'{self.name} = {value:g}: no mode can gallop '
                                    f'(b1 = {pa.b1:g})')
        best = None
        for msm in cands:
            guess = None
            if prev is not None and prev.mode == msm.mode.label:
                guess = prev.hopf_u + (msm.uc - prev.msm_uc)
                if prev2 is not None and prev2.mode == prev.mode and prev.value != prev2.value:
                    slope = (prev.hopf_u - prev2.hopf_u) / (prev.value - prev2.value)
                    guess = prev.hopf_u + slope * (value - prev.value)
            try:
                h = self._hopf(pa, msm, guess)
            except HopfError:
                try:
                    h = self._hopf(pa, msm, None)
                except HopfError:
                    continue
            if best is None or h.u < best[1].u:
                best = (msm, h)
        if best is None:
            raise TwoParameterError(f'{self.name} = {value:g}: no FD Hopf point found near '
                                    'the MSM critical winds')
        msm, h = best
        p = CurvePoint(value=float(value), mode=msm.mode.label, hopf_u=h.u,
                       hopf_U=float(pa.U_from_u(h.u)), hopf_omega=h.omega, msm_uc=msm.uc,
                       msm_u_star=msm.u_star, kind=msm.kind, d3=msm.d3)
        if msm.subcritical:
            self._fold(p, pa, msm, h.u, prev if prev is not None and prev.mode == p.mode
                       and prev.has_fold else None)
        return p

    def _fold(self, p: CurvePoint, pa, msm, u_hopf, prev):
        a_fold = math.sqrt(-2 * msm.u_star**2 * msm.d3 / msm.d5)
        p.msm_fold_amplitude = a_fold
        try:
            oc = OrbitContinuation(pa, self.n, msm.mode, msm, dt_target=self.dt_target,
                                   u_hopf_guess=u_hopf)
            m = 4 * oc.n
            orbit = None
            if prev is not None:  # continued from the previous value's fold
                X = prev.X.copy()
                X[m] = prev.X[m] * prev.steps / oc.sm.steps  # the period, new M
                X[m + 1] = prev.fold_u + (msm.u_star - prev.msm_u_star)
                q = prev.fold_q0 * a_fold / prev.msm_fold_amplitude
                try:
                    orbit, n = fold_at(oc, X, q)
                except (NewtonFailure, BautinError):
                    orbit = None  # too far from the last fold: start afresh below
            if orbit is None:
                start = oc.first_point(0.5 * a_fold)
                orbit, n = fold_at(oc, start.X, a_fold)
        except (NewtonFailure, BautinError, HopfError) as exc:
            p.note = f'no FD fold of cycles found ({exc})'
            return
        self.corrections += n
        p.fold_u = orbit.u
        p.fold_U = float(pa.U_from_u(orbit.u))
        p.fold_amplitude_m = orbit.amplitude * pa.span
        p.fold_amplitude = orbit.amplitude
        p.fold_q0 = orbit.q0
        p.corrections = n
        p.X = orbit.X
        p.steps = oc.sm.steps

    # --- the curves -------------------------------------------------------------------
    def run(self, values, target_wind: float | None = None, progress=None) -> Curves:
        cv = Curves(self.name)
        prev = prev2 = None
        for v in values:
            try:
                p = self.point(v, prev, prev2)
            except TwoParameterError as exc:
                cv.message = str(exc)
                break
            if prev is not None:
                self._detect(cv, prev, p)
            cv.points.append(p)
            if progress is not None:
                progress(p)
            prev2, prev = prev, p
        if target_wind is not None and cv.points:
            try:
                cv.target = self.solve_target(cv.points, target_wind)
            except TwoParameterError as exc:
                cv.message = cv.message or str(exc)
        cv.meta.update({'n_intervals': self.n, 'dt_target': self.dt_target,
                        'orbit_corrections': self.corrections})
        return cv

    def _detect(self, cv: Curves, a: CurvePoint, b: CurvePoint):
        if a.mode != b.mode:
            cv.special.append(self._mode_change(a, b))
        elif (a.d3 > 0) != (b.d3 > 0):
            cv.special.append(self._bautin(cv.points + [b], a, b))

    def _mode_change(self, a: CurvePoint, b: CurvePoint) -> SpecialValue:
        """Where the two modes' FD Hopf winds cross, by secant on the parameter."""
        def gap(value):
            pa = self.bridge(value)
            ms = {m.mode.label: m for m in analyse_modes(pa, 4)}
            ha = fd_hopf(pa, self.n, ms[a.mode].mode, ms[a.mode].uc)
            hb = fd_hopf(pa, self.n, ms[b.mode].mode, ms[b.mode].uc)
            return ha.u - hb.u, pa.U_from_u(ha.u)
        try:
            lo, hi = a.value, b.value
            g_lo, g_hi = gap(lo)[0], gap(hi)[0]
            x, U = lo, a.hopf_U
            for _ in range(30):
                x = hi - g_hi * (hi - lo) / (g_hi - g_lo)
                g, U = gap(x)
                if abs(g) <= 1e-10 or abs(hi - lo) <= 1e-9 * abs(x):
                    break
                if (g > 0) == (g_lo > 0):
                    lo, g_lo = x, g
                    g_hi *= 0.5
                else:
                    hi, g_hi = x, g
                    g_lo *= 0.5
        except (HopfError, KeyError, ZeroDivisionError) as exc:
            return SpecialValue('mode-change', math.nan, math.nan,
                                f'{a.mode} -> {b.mode}; not located ({exc})')
        return SpecialValue('mode-change', float(x), float(U),
                            f'the critical mode changes from {a.mode} to {b.mode}',
                            self._msm_crossing(a, b))

    def _msm_crossing(self, a: CurvePoint, b: CurvePoint) -> float:
        """Where the two modes' MSM critical winds are equal (bisection)."""
        def gap(value):
            ms = {m.mode.label: m.uc for m in analyse_modes(self.bridge(value), 4)}
            return ms[a.mode] - ms[b.mode]
        lo, hi = a.value, b.value
        try:
            s_lo = gap(lo) > 0
            if (gap(hi) > 0) == s_lo:
                return math.nan
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if (gap(mid) > 0) == s_lo:
                    lo = mid
                else:
                    hi = mid
        except KeyError:
            return math.nan
        return 0.5 * (lo + hi)

    def _bautin(self, pts, a: CurvePoint, b: CurvePoint) -> SpecialValue:
        """MSM: d3 = 0 by bisection; FD: (a_fold/u_fold)^2 extrapolated to zero."""
        def d3(value):
            return ModalMSM(self.bridge(value), self._mode_of(a.mode, value)).d3
        lo, hi = a.value, b.value
        s_lo = d3(lo) > 0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if (d3(mid) > 0) == s_lo:
                lo = mid
            else:
                hi = mid
        msm_value = 0.5 * (lo + hi)
        folds = [p for p in pts if p.mode == a.mode and p.has_fold]
        near = sorted(folds, key=lambda p: abs(p.value - msm_value))[:2]
        fd_value = math.nan
        if len(near) == 2:
            y = [(p.fold_amplitude / p.fold_u) ** 2 for p in near]
            x = [p.value for p in near]
            if y[0] != y[1]:
                fd_value = x[0] - y[0] * (x[1] - x[0]) / (y[1] - y[0])
        U = b.hopf_U if b.d3 <= 0 else a.hopf_U
        turns = 'supercritical' if b.d3 <= 0 else 'subcritical'
        return SpecialValue('bautin', float(fd_value), float(U),
                            f'the Hopf bifurcation turns {turns} ({a.mode}); FD value '
                            'extrapolated from the two nearest folds', msm_value)

    def _mode_of(self, label, value):
        for m in analyse_modes(self.bridge(value), 4):
            if m.mode.label == label:
                return m.mode
        raise TwoParameterError(f'mode {label} not found at {self.name} = {value:g}')

    def solve_target(self, pts, U_target: float) -> dict:
        """The parameter value where U* = U_target (module doc), or TwoParameterError."""
        for a, b in zip(pts, pts[1:]):
            fa, fb = a.persist_U - U_target, b.persist_U - U_target
            if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0:
                break
        else:
            raise TwoParameterError(
                f'no value of {self.name} in the range brings U* to {U_target:g} m/s (FD U* '
                f'{min(p.persist_U for p in pts):.3f} ... {max(p.persist_U for p in pts):.3f}'
                ' m/s)')
        if fa == 0 or fb == 0:
            p = a if fa == 0 else b
            return self._target_doc(p, U_target, 0)
        lo, hi = (a, fa), (b, fb)
        p, it = None, 0
        while it < MAX_TARGET_ITER:
            it += 1
            (pl, gl), (ph, gh) = lo, hi
            x = ph.value - gh * (ph.value - pl.value) / (gh - gl)
            near = pl if abs(x - pl.value) <= abs(x - ph.value) else ph
            p = self.point(x, near)
            g = p.persist_U - U_target
            if not math.isfinite(g):
                raise TwoParameterError(f'{self.name} = {x:g}: {p.note or "no U* found"}')
            if abs(g) <= TARGET_RTOL * U_target:
                break
            if (g > 0) == (gl > 0):
                lo, hi = (p, g), (ph, gh * 0.5)
            else:
                lo, hi = (pl, gl * 0.5), (p, g)
        return self._target_doc(p, U_target, it)

    def _target_doc(self, p: CurvePoint, U_target: float, iterations: int) -> dict:
        msm_value = self._msm_target(p.value, U_target)
        return {'wind_m_per_s': float(U_target), 'name': self.name, 'value': p.value,
                'U_star_m_per_s': p.persist_U, 'mode': p.mode, 'msm_value': msm_value,
                'iterations': iterations}

    def _msm_target(self, near: float, U_target: float) -> float:
        """The MSM's value of the parameter with U* = U_target (secant from ``near``)."""
        from scipy.optimize import brentq

        def g(x):
            return self.msm_persist_U(x) - U_target
        for w in (0.02, 0.05, 0.1, 0.2, 0.4):
            lo, hi = near * (1 - w), near * (1 + w)
            if near == 0:
                lo, hi = -w, w
            try:
                glo, ghi = g(lo), g(hi)
            except ParameterError:  # an unphysical trial value: widen no further
                break
            if math.isfinite(glo) and math.isfinite(ghi) and glo * ghi <= 0:
                return float(brentq(g, lo, hi, xtol=1e-12 * max(1.0, abs(near))))
        return math.nan
