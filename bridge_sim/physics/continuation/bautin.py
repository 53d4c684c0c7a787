"""Two-parameter continuation in (u, A3): the Hopf and fold-of-cycles curves, Bautin point.

A3 here is the bridge's cubic aerodynamic coefficient, whatever field holds it
(``Bridge.cubic_coefficient``): A3 on an SI bridge, the group b3 on a dimensionless one
(b3 is A3 times a constant of the bridge, so every statement below holds for either).

The Hopf bifurcation of the FD model is subcritical because of the cubic aerodynamic
coefficient A3 (< 0 for the 2:1 rectangle: negative cubic damping, d3 > 0). As A3 rises
towards 0 the fold of cycles moves up to the Hopf point and its amplitude shrinks; they
meet at the Bautin (generalised Hopf) point, where the first Lyapunov coefficient
vanishes and the Hopf bifurcation turns from sub- to supercritical.

- Hopf curve: ``fd_hopf`` at each A3. The linearisation about rest has no A3 in it, so
  in (u, A3) the Hopf curve is the vertical line u = u_H; computing it at each A3 checks
  that (to round-off).
- Fold curve: natural-parameter continuation in A3 of the fold of cycles. At each A3
  the fold is solved directly, not stepped over: along the orbit family parametrised by
  its amplitude q0 (q at the phase section; Newton with u free), the fold is the zero of
  du/dq0, the u-component of the q-bordered tangent (from the exact monodromy); a secant
  on q0 finds it in 3-6 orbit corrections. The next A3's start is the last fold, its
  state scaled by the MSM's amplitude ratio and its wind shifted by the MSM's change.
- Bautin point: on both the MSM and the FD model the cubic coefficient of the normal
  form is proportional to c3 = b3/u (the only cubic term; the step's extrapolated
  correction is cubic through c3 alone), so the fold meets the Hopf line at A3 = 0. The
  fold curve is fitted near A3 = 0 by (a_fold/u_fold)^2 = k A3 (MSM: a^2 = -2 u^2 d3/d5
  at the fold, so (a/u)^2 is linear in A3) and u_H - u_fold = c A3^2 (MSM: proportional
  to d3^2); the fitted zero of (a_fold/u_fold)^2 is the FD Bautin point, reported with
  its distance from A3 = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.continuation.arclength import NewtonFailure, OrbitContinuation
from bridge_sim.physics.model.msm import ModalMSM


class BautinError(PhysicsError, RuntimeError):
    """The fold curve could not be followed (the message says where)."""


@dataclass
class FoldPoint:
    A3: float  # the cubic coefficient's value (A3 or b3: ``Bridge.cubic_coefficient``)
    u_fold: float
    amplitude: float  # first harmonic at the fold (span fraction)
    q0: float
    u_hopf: float
    msm_u_star: float
    msm_uc: float
    msm_a_fold: float
    corrections: int


def _orbit_q(oc, X, q0):
    """Orbit with q (at the section) fixed to q0, u free; returns (point, du/dq0)."""
    X, A, Phi, it = oc.correct(X, oc._q_row, q0)
    p = oc.make_point(X, A, Phi, it, oc._q_row)
    t = oc.tangent(A, oc._q_row)
    dq = float(oc._q_row @ t)
    return p, float(t[-1]) / dq


def fold_at(oc, X_guess, q_guess, tol=1e-7, max_iter=12):
    """The fold of cycles of ``oc`` (one A3) by secant on du/dq0 = 0 from q_guess."""
    m = 4 * oc.n
    qs = [q_guess, q_guess * 1.05]
    vals, pts = [], []
    X = np.array(X_guess, dtype=float)
    for q in qs:
        X = X.copy()
        X[:m] *= q / float(oc._q_row @ X)
        p, s = _orbit_q(oc, X, q)
        pts.append(p)
        vals.append(s)
        X = p.X
    for _ in range(max_iter):
        (q0, q1), (s0, s1) = qs[-2:], vals[-2:]
        if s1 == s0:
            break
        q = q1 - s1 * (q1 - q0) / (s1 - s0)
        q = min(max(q, 0.5 * q1), 1.5 * q1)  # keep the secant on this branch
        X = pts[-1].X.copy()
        X[:m] *= q / pts[-1].q0
        p, s = _orbit_q(oc, X, q)
        qs.append(q)
        vals.append(s)
        pts.append(p)
        if abs(q - q1) <= tol * q:
            break
    else:
        raise BautinError(f'the fold did not converge (du/dq = {vals[-1]:.3g} at q = '
                          f'{qs[-1]:.4g})')
    return pts[-1], len(qs)


def fold_curve(params, n_intervals, mode, A3_values, dt_target=0.01, progress=None):
    """Follow the fold of cycles in A3 (module doc); returns a list of FoldPoint.

    A3_values : sequence of values (< 0) of the cubic coefficient (``Bridge.
    cubic_coefficient``: A3, or b3 on a dimensionless bridge), the first the bridge's own
    or near it. Stops with the points so far (and a message) if a fold cannot be found.
    """
    name, _ = params.cubic_coefficient()
    out = []
    X, q = None, None
    message = ''
    for A3 in A3_values:
        pa = params.replace(**{name: float(A3)})
        msm = ModalMSM(pa, mode)
        if not msm.subcritical:
            message = (f'{name} = {A3:g}: the MSM Hopf point is not subcritical '
                       f'(d3 = {msm.d3:.3g})')
            break
        oc = OrbitContinuation(pa, n_intervals, mode, msm, dt_target=dt_target)
        a_fold = math.sqrt(-2 * msm.u_star**2 * msm.d3 / msm.d5)
        try:
            if X is None:
                start = oc.first_point(0.5 * a_fold)
                X, q = start.X, a_fold
            else:
                prev = out[-1]
                X = X.copy()
                q = prev.q0 * a_fold / prev.msm_a_fold
                X[-1] = prev.u_fold + (msm.u_star - prev.msm_u_star)
            p, n = fold_at(oc, X, q)
        except (NewtonFailure, BautinError) as exc:
            message = f'{name} = {A3:g}: no fold found ({exc})'
            break
        fp = FoldPoint(A3=float(A3), u_fold=p.u, amplitude=p.amplitude, q0=p.q0,
                       u_hopf=oc.hopf.u, msm_u_star=msm.u_star, msm_uc=msm.uc,
                       msm_a_fold=a_fold, corrections=n)
        out.append(fp)
        X = p.X
        if progress is not None:
            progress(fp)
    return out, message


def bautin_fit(points, k=4):
    """Fit the last k fold points: A3 where (a/u)^2 -> 0, and u_H - u_fold = c A3^2.

    Returns dict(A3_bautin, u_bautin, a2_slope, c_u, rel_residual_u): A3_bautin from a
    straight-line fit of (a_fold/u_fold)^2 against A3 (the FD Bautin point; MSM: 0).
    """
    if len(points) < 2:
        raise BautinError('need at least two fold points to locate the Bautin point')
    pts = points[-k:]
    A = np.array([p.A3 for p in pts])
    a2 = np.array([(p.amplitude / p.u_fold) ** 2 for p in pts])
    slope, icpt = np.polyfit(A, a2, 1)
    gap = np.array([p.u_hopf - p.u_fold for p in pts])
    c = float(np.sum(gap * A**2) / np.sum(A**4))
    resid = float(np.max(np.abs(gap - c * A**2) / np.abs(gap)))
    return {'A3_bautin': float(-icpt / slope), 'u_bautin': float(pts[-1].u_hopf),
            'a2_slope': float(slope), 'c_u': c, 'rel_residual_u': resid}
