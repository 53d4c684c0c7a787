"""Dimensional inputs of the bridge and the dimensionless groups derived from them.

Di Nino & Luongo (2020), Sec. 2 and eqs. (6)-(8): every quantity here is SI unless its
name says otherwise; dimensionless groups carry no unit and use the paper's scaling
(length by the span l, time by 1/Omega, Omega = sqrt(T0/m)/l).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from bridge_sim.errors import BridgeSimError


class ParameterError(BridgeSimError, ValueError):
    """A bridge parameter is missing, of the wrong type, or outside its range."""


# name: (unit, lower bound, upper bound, lower inclusive?) -- bounds are physical sanity
# limits, wide enough for any real bridge, narrow enough to catch unit slips.
_FIELDS = {
    'span': ('m', 0.0, 1e4, False),
    'EbIb': ('N m^2', 0.0, 1e16, False),
    'EcAc': ('N', 0.0, 1e14, False),
    'mb': ('kg/m', 0.0, 1e6, False),
    'mc': ('kg/m', 0.0, 1e6, False),
    'sag': ('m', 0.0, 1e4, False),
    'eta_b': ('s', 0.0, 10.0, True),
    'ce_b': ('N s/m^2', 0.0, 1e7, True),
    'eta_c': ('s', 0.0, 10.0, True),
    'ce_c': ('N s/m^2', 0.0, 1e7, True),
    'depth': ('m', 0.0, 100.0, False),
    'A1': ('1', -1e3, 1e3, True),
    'A3': ('1', -1e7, 1e7, True),
    'A5': ('1', -1e9, 1e9, True),
    'air_density': ('kg/m^3', 0.0, 10.0, False),
    'strouhal': ('1', 0.0, 1.0, False),
    'width': ('m', 0.0, 100.0, False),
    'g': ('m/s^2', 0.0, 100.0, False),
}

# Irvine's theory of the shallow parabolic cable holds for sag/span up to about 1/8.
SAG_RATIO_MAX = 1.0 / 8.0


@dataclass(frozen=True)
class BridgeParams:
    """Dimensional inputs of the single-span suspension bridge (SI units).

    Defaults are the case study of Di Nino & Luongo (2020), Sec. 6 and Appendix A.
    Construction validates every field; derived quantities are properties.
    """

    span: float = 195.0  #: l [m]
    EbIb: float = 2.4e9  #: deck bending stiffness [N m^2]
    EcAc: float = 4.75e9  #: cable axial stiffness [N]
    mb: float = 917.86  #: deck mass per unit length [kg/m]
    mc: float = 177.6  #: cable mass per unit length [kg/m]
    sag: float = 19.5  #: cable sag d [m]
    eta_b: float = 0.0044  #: deck Kelvin-Voigt coefficient [s]
    ce_b: float = 55.88  #: deck external damping [N s/m^2]
    eta_c: float = 0.00022  #: cable Kelvin-Voigt coefficient [s]
    ce_c: float = 6.29  #: cable external damping [N s/m^2]
    depth: float = 1.0  #: deck depth D normal to the wind, in b_i [m]
    A1: float = -3.47  #: aerodynamic coefficient of (v_t/U) [1]
    A3: float = -490.25  #: aerodynamic coefficient of (v_t/U)^3 [1]
    A5: float = 44744.21  #: aerodynamic coefficient of (v_t/U)^5 [1]
    air_density: float = 1.25  #: rho_a [kg/m^3]
    strouhal: float = 0.06  #: Strouhal number of the deck section [1]
    width: float = 2.0  #: deck width b along the wind, for vortex shedding [m]
    g: float = 9.81  #: gravity [m/s^2]
    source: str = field(default='case study (Di Nino & Luongo 2020)', compare=False)

    def __post_init__(self):
        for name, (unit, lo, hi, lo_incl) in _FIELDS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(
                    f'{name} [{unit}] must be a number, got {value!r} ({type(value).__name__})'
                )
            if not math.isfinite(value):
                raise ParameterError(f'{name} [{unit}] must be finite, got {value!r}')
            below = value < lo if lo_incl else value <= lo
            if below or value > hi:
                bound = '>=' if lo_incl else '>'
                raise ParameterError(
                    f'{name} [{unit}] = {value!r} is outside its range ({bound} {lo:g} and '
                    f'<= {hi:g} {unit}); check the value and its unit'
                )
            object.__setattr__(self, name, float(value))
        ratio = self.sag / self.span
        if ratio > SAG_RATIO_MAX:
            raise ParameterError(
                f'sag [m] = {self.sag:g} gives sag/span = {ratio:.3f}, beyond the range of '
                f"Irvine's shallow-cable theory (sag/span <= 1/8)"
            )

    # --- dimensional derived quantities -------------------------------------------------
    @property
    def m(self) -> float:
        """Total mass per unit length m = mb + mc [kg/m]."""
        return self.mb + self.mc

    @property
    def T0(self) -> float:
        """Cable prestress T0 = m g l^2 / (8 d) [N]."""
        return self.m * self.g * self.span**2 / (8.0 * self.sag)

    @property
    def k(self) -> float:
        """Cable curvature k = m g / T0 [1/m]."""
        return self.m * self.g / self.T0

    @property
    def Omega(self) -> float:
        """Time scale Omega = sqrt(T0/m) / l [rad/s]: t_dimless = Omega t."""
        return math.sqrt(self.T0 / self.m) / self.span

    @property
    def velocity_scale(self) -> float:
        """Omega l [m/s]: U = u Omega l."""
        return self.Omega * self.span

    def b_dim(self, i: int) -> float:
        """Dimensional aerodynamic coefficient b_i = rho_a D A_i / 2 [kg/m^2]."""
        return 0.5 * self.air_density * self.depth * {1: self.A1, 3: self.A3, 5: self.A5}[i]

    # --- dimensionless groups, eqs. (6)-(8) ---------------------------------------------
    @property
    def rho2(self) -> float:
        """Beam-to-cable stiffness ratio rho^2 = EbIb / (T0 l^2)."""
        return self.EbIb / (self.T0 * self.span**2)

    @property
    def Lambda2(self) -> float:
        """Irvine-Caughey parameter Lambda^2 = (k l)^2 EcAc / T0."""
        return (self.k * self.span) ** 2 * self.EcAc / self.T0

    @property
    def eta_b_nd(self) -> float:
        return self.eta_b * self.Omega

    @property
    def eta_c_nd(self) -> float:
        return self.eta_c * self.Omega

    def _ce_nd(self, ce: float) -> float:
        return ce * self.Omega * self.span**2 / self.T0

    @property
    def ce_b_nd(self) -> float:
        return self._ce_nd(self.ce_b)

    @property
    def ce_c_nd(self) -> float:
        return self._ce_nd(self.ce_c)

    @property
    def ce_nd(self) -> float:
        """Total external damping ce = ce_b + ce_c, dimensionless."""
        return self._ce_nd(self.ce_b + self.ce_c)

    def _b_nd(self, i: int) -> float:
        return self.b_dim(i) * self.Omega**2 * self.span**3 / self.T0

    @property
    def b1(self) -> float:
        return self._b_nd(1)

    @property
    def b3(self) -> float:
        return self._b_nd(3)

    @property
    def b5(self) -> float:
        return self._b_nd(5)

    # --- conversions --------------------------------------------------------------------
    def u_from_U(self, U):
        """Dimensionless wind u from the wind speed U [m/s]."""
        return U / self.velocity_scale

    def U_from_u(self, u):
        """Wind speed U [m/s] from the dimensionless wind u."""
        return u * self.velocity_scale

    def dimensionless(self) -> dict:
        """Every dimensionless group, keyed as in the paper."""
        return {
            'rho2': self.rho2,
            'Lambda2': self.Lambda2,
            'eta_b': self.eta_b_nd,
            'eta_c': self.eta_c_nd,
            'ce_b': self.ce_b_nd,
            'ce_c': self.ce_c_nd,
            'ce': self.ce_nd,
            'b1': self.b1,
            'b3': self.b3,
            'b5': self.b5,
        }

    def derived(self) -> dict:
        """Dimensional derived quantities [SI]."""
        return {
            'm_kg_per_m': self.m,
            'T0_N': self.T0,
            'k_per_m': self.k,
            'Omega_rad_per_s': self.Omega,
            'velocity_scale_m_per_s': self.velocity_scale,
        }

    def replace(self, **changes) -> BridgeParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # --- files --------------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: dict, source: str = '<mapping>') -> BridgeParams:
        """Build from a mapping of field names to numbers; unknown keys are errors."""
        if not isinstance(data, dict):
            raise ParameterError(f'{source}: expected a mapping of parameters, got {data!r}')
        known = set(_FIELDS)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(
                f'{source}: unknown parameter(s) {", ".join(map(str, unknown))}; '
                f'known: {", ".join(sorted(known))}'
            )
        values = {}
        for key, value in data.items():
            unit = _FIELDS[key][0]
            if isinstance(value, str):
                try:
                    value = float(value)
                except ValueError:
                    raise ParameterError(
                        f'{source}: {key} [{unit}] must be a plain number in {unit} '
                        f'(no unit suffix), got {value!r}'
                    ) from None
            values[key] = value
        try:
            return cls(**values, source=source)
        except ParameterError as exc:
            raise ParameterError(f'{source}: {exc}') from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> BridgeParams:
        """Load a bridge file: a YAML mapping, optionally under a top-level 'bridge' key."""
        import yaml

        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ParameterError(f'cannot read bridge file {path}: {exc.strerror}') from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ParameterError(f'{path}: not valid YAML ({exc})') from None
        if isinstance(data, dict) and set(data) == {'bridge'}:
            data = data['bridge']
        return cls.from_mapping(data, source=str(path))

    @classmethod
    def case_study(cls) -> BridgeParams:
        """The paper's case study, read from the YAML file shipped with the package."""
        ref = resources.files('bridge_sim') / 'config' / 'case_study.yaml'
        with resources.as_file(ref) as p:
            return cls.from_yaml(p)

    @staticmethod
    def field_units() -> dict:
        return {name: spec[0] for name, spec in _FIELDS.items()}


def load_params(path: str | Path | None = None) -> BridgeParams:
    """The bridge in ``path``, or the paper's case study when ``path`` is None/empty."""
    return BridgeParams.case_study() if not path else BridgeParams.from_yaml(path)
