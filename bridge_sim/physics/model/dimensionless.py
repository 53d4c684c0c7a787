"""A bridge given by its dimensionless groups (Di Nino & Luongo 2020, eqs. 6-8).

The paper's Table 1 follows from its printed groups (rho2 = 0.023997, Lambda2 = 1161.79,
b1, b3, b5, eta_b, eta_c, ce), which differ from what its own dimensional inputs give by
an unstated rounding. A file of groups reproduces the table exactly; the span l and the
time scale Omega [rad/s] are needed only to convert to SI (U = u Omega l, t = t~/Omega,
lengths times l). Example: ``bridge_sim/config/paper_dimensionless.yaml``::

    dimensionless:        # the groups, as printed in the paper
      rho2: 0.023997
      Lambda2: 1161.79
      eta_b: 0.0011
      eta_c: 0.000056
      ce: 0.223
      b1: -0.386264
      b3: -54.5443
      b5: 4978.17
    scale:                # SI conversion and the quasi-steady check
      span: 195.0         # l [m]
      Omega: 0.250768     # time scale [rad/s]
      strouhal: 0.06      # Strouhal number of the deck section [1]
      width: 2.0          # deck width b along the wind [m] (vortex shedding)
      sag: 19.5           # cable sag [m]: only to draw the cable

``DimensionlessParams`` offers the attributes of ``BridgeParams`` that the modes, MSM,
FD model, runtime and CLI use (rho2, Lambda2, eta_b_nd, ..., Omega, span, u_from_U, ...),
so either can be passed wherever a bridge is expected.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from bridge_sim.physics.model.params import (
    MIN_NORMAL,
    BridgeParams,
    ParameterError,
    check_group_ranges,
    echo,
)

# name: (unit, lower, upper, lower inclusive?)
_SPEC = (  # (section, name, unit, lower, upper, lower inclusive?)
    ('dimensionless', 'rho2', '1', 0.0, 1e3, False),
    ('dimensionless', 'Lambda2', '1', 0.0, 1e6, False),
    ('dimensionless', 'eta_b', '1', 0.0, 10.0, True),
    ('dimensionless', 'eta_c', '1', 0.0, 10.0, True),
    ('dimensionless', 'ce', '1', 0.0, 1e3, True),
    ('dimensionless', 'b1', '1', -1e3, 1e3, True),
    ('dimensionless', 'b3', '1', -1e8, 1e8, True),
    ('dimensionless', 'b5', '1', -1e12, 1e12, True),
    ('scale', 'span', 'm', 0.0, 1e4, False),
    ('scale', 'Omega', 'rad/s', 0.0, 1e3, False),
    ('scale', 'strouhal', '1', 0.0, 1.0, False),
    ('scale', 'width', 'm', 0.0, 100.0, False),
    ('scale', 'sag', 'm', 0.0, 1e4, False),
)
# name: (unit, lower, upper, lower inclusive?) per section of the file
_GROUPS = {n: tuple(spec) for sec, n, *spec in _SPEC if sec == 'dimensionless'}
_SCALE = {n: tuple(spec) for sec, n, *spec in _SPEC if sec == 'scale'}


def _number(section: str, name: str, value, spec, source: str) -> float:
    unit, lo, hi, lo_incl = spec
    what = f'{source}: {section}.{name} [{unit}]'
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ParameterError(f'{what} must be a plain number, got {echo(value)}') from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{what} must be a number, got {echo(value)}')
    if isinstance(value, int) and abs(value) > 10**300:  # float() would overflow
        raise ParameterError(f'{what} must be a physical value, got a huge integer')
    if not math.isfinite(value):
        raise ParameterError(f'{what} must be finite, got {value!r}')
    if value != 0 and abs(value) < MIN_NORMAL:
        raise ParameterError(f'{what} = {value!r} is subnormal (nonzero and below '
                             f'{MIN_NORMAL:.3g}): give 0 or a physical value')
    below = value < lo if lo_incl else value <= lo
    if below or value > hi:
        bound = '>=' if lo_incl else '>'
        raise ParameterError(f'{what} = {value!r} is outside its range ({bound} {lo:g} and '
                             f'<= {hi:g})')
    return float(value)


@dataclass(frozen=True)
class DimensionlessParams:
    """A bridge given by its dimensionless groups plus the scales for SI output."""

    rho2: float
    Lambda2: float
    eta_b_nd: float
    eta_c_nd: float
    ce_nd: float
    b1: float
    b3: float
    b5: float
    span: float  #: l [m]
    Omega: float  #: time scale [rad/s]
    strouhal: float
    width: float  #: [m]
    sag: float  #: [m], drawing only
    source: str = field(default='<dimensionless>', compare=False)

    def __post_init__(self):
        check_group_ranges(self.rho2, self.Lambda2, self.Omega)

    # --- what BridgeParams offers, for the physics and the CLI --------------------------
    ce_b_nd = math.nan  # the split of ce is not needed by the model
    ce_c_nd = math.nan

    @property
    def velocity_scale(self) -> float:
        """Omega l [m/s]: U = u Omega l."""
        return self.Omega * self.span

    def u_from_U(self, U):
        return U / self.velocity_scale

    def U_from_u(self, u):
        return u * self.velocity_scale

    def dimensionless(self) -> dict:
        return {'rho2': self.rho2, 'Lambda2': self.Lambda2, 'eta_b': self.eta_b_nd,
                'eta_c': self.eta_c_nd, 'ce_b': math.nan, 'ce_c': math.nan,
                'ce': self.ce_nd, 'b1': self.b1, 'b3': self.b3, 'b5': self.b5}

    def derived(self) -> dict:
        return {'Omega_rad_per_s': self.Omega, 'velocity_scale_m_per_s': self.velocity_scale}

    def inputs(self) -> dict:
        """What the file gave: the groups and the scales."""
        return {**{k: v for k, v in self.dimensionless().items() if k not in ('ce_b', 'ce_c')},
                'span': self.span, 'Omega': self.Omega, 'strouhal': self.strouhal,
                'width': self.width, 'sag': self.sag}

    def damping_si(self) -> dict:
        """No SI damping: the groups carry no mass or stiffness to give it units."""
        return dict.fromkeys(('eta_b', 'ce_b', 'eta_c', 'ce_c'), math.nan)

    def field_units(self) -> dict:
        """The groups and scales a sweep may vary (``Bridge``)."""
        return {f.name: '(dimensionless)' for f in dataclasses.fields(self)
                if f.name != 'source'}

    def cubic_coefficient(self) -> tuple[str, float]:
        """The cubic aerodynamic coefficient's field and value (``Bridge``): the group b3."""
        return 'b3', self.b3

    def replace(self, **changes) -> DimensionlessParams:
        return dataclasses.replace(self, **changes)

    def with_damping_nd(self, eta_b: float, ce_b: float, eta_c: float,
                        ce_c: float) -> DimensionlessParams:
        """A copy with these dimensionless damping coefficients (ce = ce_b + ce_c)."""
        return self.replace(eta_b_nd=float(eta_b), eta_c_nd=float(eta_c),
                            ce_nd=float(ce_b + ce_c))

    @classmethod
    def from_inputs(cls, inputs: dict, source: str = '<mapping>') -> DimensionlessParams:
        """The inverse of ``inputs()``: the groups and the scales in one flat mapping."""
        return cls.from_document({'dimensionless': {k: inputs.get(k) for k in _GROUPS},
                                  'scale': {k: inputs.get(k) for k in _SCALE}}, source)

    # --- files --------------------------------------------------------------------------
    @classmethod
    def from_document(cls, data: dict, source: str = '<mapping>') -> DimensionlessParams:
        """From ``{'dimensionless': {...groups}, 'scale': {...}}``; every field required."""
        extra = sorted(map(str, set(data) - {'dimensionless', 'scale'}))
        if extra:
            raise ParameterError(f'{source}: unknown top-level key(s) {echo(", ".join(extra))}'
                                 "; a dimensionless bridge file has 'dimensionless' and "
                                 "'scale'")
        values = {}
        for section, spec in (('dimensionless', _GROUPS), ('scale', _SCALE)):
            block = data.get(section)
            if not isinstance(block, dict):
                raise ParameterError(f'{source}: {section!r} must be a mapping of '
                                     f'{", ".join(spec)}, got {echo(block)}')
            unknown = sorted(map(str, set(block) - set(spec)))
            if unknown:
                raise ParameterError(f'{source}: unknown {section} key(s) '
                                     f'{echo(", ".join(unknown), 200)}; known: '
                                     f'{", ".join(spec)}')
            missing = [k for k in spec if k not in block]
            if missing:
                raise ParameterError(f'{source}: {section} is missing {", ".join(missing)}; '
                                     'every field is required')
            for name, s in spec.items():
                values[name] = _number(section, name, block[name], s, source)
        try:
            return cls(rho2=values['rho2'], Lambda2=values['Lambda2'],
                       eta_b_nd=values['eta_b'], eta_c_nd=values['eta_c'],
                       ce_nd=values['ce'], b1=values['b1'], b3=values['b3'], b5=values['b5'],
                       span=values['span'], Omega=values['Omega'],
                       strouhal=values['strouhal'], width=values['width'],
                       sag=values['sag'], source=source)
        except ParameterError as exc:
            raise ParameterError(f'{source}: {exc}') from None


def params_from_document(data, source: str = '<mapping>'):
    """The bridge a parsed bridge file describes (no file is read here: bridge_sim.io
    reads and bounds the file, then calls this).

    A document with a top-level ``dimensionless`` key gives a DimensionlessParams (the
    paper's printed groups, e.g. ``bridge_sim/config/paper_dimensionless.yaml``); a
    mapping under a single ``bridge`` key, or a bare mapping, a BridgeParams.
    """
    if isinstance(data, dict) and 'dimensionless' in data:
        return DimensionlessParams.from_document(data, source=source)
    if isinstance(data, dict) and set(data) == {'bridge'}:
        data = data['bridge']
    return BridgeParams.from_mapping(data, source=source)
