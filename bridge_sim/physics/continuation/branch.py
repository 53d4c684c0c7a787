"""A branch of periodic orbits as data: points, special points, the JSON document and
CSV table that bridge_sim.io.branch writes and reads.

JSON shape (other tools read it; SI beside dimensionless):

    {"hopf": {"u": ..., "U_m_per_s": ..., ...},
     "fold": {"u": ..., "U_m_per_s": ..., "amplitude": ..., "amplitude_m": ...} | null,
     "bifurcations": [{"kind": ..., "u": ..., "U_m_per_s": ..., ...}, ...],
     "branch": [{"u": ..., "U_m_per_s": ..., "amplitude": ..., "amplitude_m": ...,
                 "period_s": ..., "stable": true, "floquet": [[re, im], ...], ...}, ...],
     "meta": {...}}

``floquet`` lists the leading multipliers (largest modulus first, the trivial one
included) as [re, im] pairs (with meta.method 'krylov': of the converged Ritz values,
the exterior multipliers; krylov.py); ``trivial_multiplier_error`` is |mu_trivial - 1|.
``amplitude`` is the node's definition (the first harmonic of the modal coordinate, here
over one exact period), ``amplitude_envelope`` the period mean of sqrt(q^2 + (q'/w)^2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

FLOQUET_KEPT = 8  # leading multipliers written per point


@dataclass
class OrbitPoint:
    """One periodic orbit of the FD map (dimensionless unless named otherwise)."""

    u: float
    dt: float
    steps: int
    amplitude: float  # node's definition: first harmonic of q over one exact period
    amplitude_envelope: float  # period mean of sqrt(q^2 + (q'/omega)^2)
    q0: float  # q at the phase section q' = 0 (the continuation's amplitude coordinate)
    multipliers: np.ndarray = field(repr=False)  # all Floquet multipliers, complex
    trivial_index: int = 0
    newton_iterations: int = 0
    X: np.ndarray = field(default=None, repr=False)  # (z, dt, u)
    tangent: np.ndarray = field(default=None, repr=False)

    @property
    def period(self) -> float:
        return self.dt * self.steps

    @property
    def trivial_error(self) -> float:
        return float(abs(self.multipliers[self.trivial_index] - 1.0))

    @property
    def nontrivial(self) -> np.ndarray:
        return np.delete(self.multipliers, self.trivial_index)

    @property
    def n_unstable(self) -> int:
        return int(np.sum(np.abs(self.nontrivial) > 1.0))

    @property
    def stable(self) -> bool:
        return self.n_unstable == 0

    @property
    def max_multiplier(self) -> complex:
        nt = self.nontrivial
        return complex(nt[np.argmax(np.abs(nt))])


@dataclass
class SpecialPoint:
    kind: str  # 'hopf' | 'fold' | 'period-doubling' | 'neimark-sacker' | 'branch-point'
    u: float
    amplitude: float = math.nan
    multiplier: complex = complex('nan')
    period: float = math.nan
    note: str = ''


@dataclass
class Branch:
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    hopf: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    status: str = 'running'  # 'complete' | 'partial'
    message: str = ''

    @property
    def fold(self):
        return next((s for s in self.special if s.kind == 'fold'), None)


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def branch_to_dict(branch: Branch, params) -> dict:
    """The JSON document (module doc); params converts to SI (span, Omega)."""
    span, Om = params.span, params.Omega

    def U(u):
        return _num(params.U_from_u(u))

    pts = []
    for p in branch.points:
        order = np.argsort(-np.abs(p.multipliers))[:FLOQUET_KEPT]
        pts.append({
            'u': _num(p.u), 'U_m_per_s': U(p.u),
            'amplitude': _num(p.amplitude), 'amplitude_m': _num(p.amplitude * span),
            'amplitude_envelope': _num(p.amplitude_envelope),
            'amplitude_envelope_m': _num(p.amplitude_envelope * span),
            'period': _num(p.period), 'period_s': _num(p.period / Om),
            'dt': _num(p.dt), 'steps_per_period': p.steps,
            'stable': bool(p.stable), 'unstable_multipliers': p.n_unstable,
            'floquet': [[_num(m.real), _num(m.imag)] for m in p.multipliers[order]],
            'trivial_multiplier_error': _num(p.trivial_error),
            'newton_iterations': p.newton_iterations,
        })
    bifs = []
    for s in branch.special:
        if s.kind == 'hopf':
            continue
        bifs.append({
            'kind': s.kind, 'u': _num(s.u), 'U_m_per_s': U(s.u),
            'amplitude': _num(s.amplitude), 'amplitude_m': _num(s.amplitude * span),
            'period_s': _num(s.period / Om),
            'multiplier': [_num(s.multiplier.real), _num(s.multiplier.imag)],
            'note': s.note,
        })
    fold = branch.fold
    return {
        'hopf': _clean(branch.hopf),
        'fold': None if fold is None else {
            'u': _num(fold.u), 'U_m_per_s': U(fold.u), 'amplitude': _num(fold.amplitude),
            'amplitude_m': _num(fold.amplitude * span), 'period_s': _num(fold.period / Om)},
        'bifurcations': bifs,
        'branch': pts,
        'meta': _clean(dict(branch.meta, status=branch.status, message=branch.message)),
    }


def _clean(d: dict) -> dict:
    """Floats made plain and JSON-safe (non-finite -> null)."""
    return {k: _num(v) if isinstance(v, float) else v for k, v in d.items()}


CSV_FIELDS = ('u', 'U_m_per_s', 'amplitude', 'amplitude_m', 'amplitude_envelope', 'period_s',
              'dt', 'steps_per_period', 'stable', 'unstable_multipliers',
              'max_multiplier_abs', 'trivial_multiplier_error', 'newton_iterations')


def csv_rows(branch: Branch, params) -> list[list]:
    """The CSV table of the points: the header CSV_FIELDS, then one row per point
    (bridge_sim.io.branch writes it)."""
    doc = branch_to_dict(branch, params)
    rows = [list(CSV_FIELDS)]
    for p, row in zip(branch.points, doc['branch']):
        row = dict(row, max_multiplier_abs=abs(p.max_multiplier))
        rows.append([row[k] for k in CSV_FIELDS])
    return rows
