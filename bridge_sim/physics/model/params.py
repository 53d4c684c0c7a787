"""Dimensional inputs of the bridge and the dimensionless groups derived from them.

Di Nino & Luongo (2020), Sec. 2 and eqs. (6)-(8): every quantity here is SI unless its
name says otherwise; dimensionless groups carry no unit and use the paper's scaling
(length by the span l, time by 1/Omega, Omega = sqrt(T0/m)/l).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from bridge_sim.errors import PhysicsError


class ParameterError(PhysicsError, ValueError):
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

# Ranges of the dimensionless groups the mode solver and the FD model are tested on
# (tests/test_modes.py goes down to rho2 = 1e-7; real bridges: rho2 ~ 1e-6 ... 1,
# Lambda2 ~ 1 ... 5000).
RHO2_RANGE = (1e-8, 1e3)
LAMBDA2_RANGE = (1e-6, 1e6)
OMEGA_RANGE = (1e-4, 1e3)  # time scale Omega [rad/s]

# Calm: below this dimensionless wind u = U / (Omega l) the aerodynamic force is taken as
# zero, exactly as at u = 0 (for the case study U < 0.049 m/s; 0.13 m/s for a 1400 m
# span). Why a floor and why zero: the quasi-steady force -(1/2) rho_a D U^2 sum A_i
# (v_t/U)^i is a wind-tunnel fit valid for small angles of attack |v_t|/U; at fixed deck
# velocity its cubic and quintic terms (b3/u) v_t^3 + (b5/u^3) v_t^5 diverge as u -> 0
# (b5/u^3 overflows to inf for u below ~1e-100 and raises ZeroDivisionError when u^3
# underflows to 0), whereas the real force tends to the bounded still-air drag
# -(1/2) rho_a D C_D |v_t| v_t, which this model neglects at u = 0 too. So there is no
# physical limit to continue the polynomial into: below the floor the wind is calm and
# the deck is damped by its structure alone. The floor is 1e-3 because every FD and MSM
# operation is finite and tested there and above (tests/test_physics_wind_floor.py), and
# far below any wind at which the model is used (uc ~ 0.7). Every float is accepted:
# -0.0, subnormals and 1e-300 are calm.
CALM_WIND = 1e-3

MIN_NORMAL = 2.2250738585072014e-308  # the smallest normal double; below it, subnormal


def aerodynamic_wind(u: float) -> float:
    """The wind the aerodynamic terms see: u, or 0.0 below CALM_WIND (calm)."""
    u = float(u)
    return u if u >= CALM_WIND else 0.0


# A bridge file is a few hundred bytes; refuse anything much larger before parsing it.
ECHO_CHARS = 60  # an error message echoes at most this much of a user's value


def echo(value, limit: int = ECHO_CHARS) -> str:
    """repr(value), cut to ``limit`` characters: error messages never amplify input."""
    if isinstance(value, (dict, list, tuple, set)) and len(value) > 20:
        return f'<{type(value).__name__} of {len(value)} items>'
    text = repr(value) if not isinstance(value, str) else repr(value[: limit + 1])
    return text if len(text) <= limit else text[: limit - 3] + '...'


def _check_field(name: str, value, source: str = '') -> None:
    unit, lo, hi, lo_incl = _FIELDS[name]
    where = f'{source}: ' if source else ''
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(
            f'{where}{name} [{unit}] must be a number, got {echo(value)} '
            f'({type(value).__name__})'
        )
    if isinstance(value, int) and abs(value) > 10**300:  # float() would overflow
        raise ParameterError(f'{where}{name} [{unit}] must be a physical value, got a '
                             f'{len(str(abs(value))) if abs(value) < 10**4000 else "huge"}'
                             '-digit integer')
    if not math.isfinite(value):
        raise ParameterError(f'{where}{name} [{unit}] must be finite, got {value!r}')
    if value != 0 and abs(value) < MIN_NORMAL:
        raise ParameterError(f'{where}{name} [{unit}] = {value!r} is subnormal (nonzero and '
                             f'below {MIN_NORMAL:.3g}): give 0 or a physical value')
    below = value < lo if lo_incl else value <= lo
    if below or value > hi:
        bound = '>=' if lo_incl else '>'
        raise ParameterError(
            f'{where}{name} [{unit}] = {value!r} is outside its range ({bound} {lo:g} and '
            f'<= {hi:g} {unit}); check the value and its unit'
        )


def check_group_ranges(rho2: float, Lambda2: float, Omega: float) -> None:
    """ParameterError unless rho2, Lambda2 and Omega are inside their tested ranges."""
    for key, value, (lo, hi) in (('rho2', rho2, RHO2_RANGE),
                                 ('Lambda2', Lambda2, LAMBDA2_RANGE),
                                 ('Omega [rad/s]', Omega, OMEGA_RANGE)):
        if not (lo <= value <= hi):
            raise ParameterError(
                f'the inputs give {key} = {value:.3g}, outside the range this model is '
                f'tested on ({lo:g} ... {hi:g}); check span, masses, sag and stiffnesses '
                'and their units'
            )


#: the dimensionless groups as the paper keys them, and the attribute holding each
GROUP_ATTRIBUTES = (('rho2', 'rho2'), ('Lambda2', 'Lambda2'), ('eta_b', 'eta_b_nd'),
                    ('eta_c', 'eta_c_nd'), ('ce_b', 'ce_b_nd'), ('ce_c', 'ce_c_nd'),
                    ('ce', 'ce_nd'), ('b1', 'b1'), ('b3', 'b3'), ('b5', 'b5'))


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
        for name in _FIELDS:
            value = getattr(self, name)
            _check_field(name, value)
            object.__setattr__(self, name, float(value))
        ratio = self.sag / self.span
        if ratio > SAG_RATIO_MAX:
            raise ParameterError(
                f'sag [m] = {self.sag:g} gives sag/span = {ratio:.3g}, beyond the range of '
                f"Irvine's shallow-cable theory (sag/span <= 1/8)"
            )
        self._check_groups()

    def _check_groups(self):
        """The derived groups must be finite and inside the range the mode solver and the
        FD model are tested on (tiny spans or masses otherwise underflow or overflow)."""
        try:
            groups = {'Omega [rad/s]': self.Omega, **self.dimensionless()}
        except (ArithmeticError, ValueError):
            groups = {'Omega [rad/s]': math.nan}
        for key, value in groups.items():
            if not math.isfinite(value):
                raise ParameterError(
                    f'the inputs give a non-finite {key} ({value!r}): check span, masses '
                    'and stiffnesses and their units'
                )
        check_group_ranges(self.rho2, self.Lambda2, self.Omega)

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
        return {key: getattr(self, attr) for key, attr in GROUP_ATTRIBUTES}

    def derived(self) -> dict:
        """Dimensional derived quantities [SI]."""
        return {
            'm_kg_per_m': self.m,
            'T0_N': self.T0,
            'k_per_m': self.k,
            'Omega_rad_per_s': self.Omega,
            'velocity_scale_m_per_s': self.velocity_scale,
        }

    def cubic_coefficient(self) -> tuple[str, float]:
        """The cubic aerodynamic coefficient's field and value (``Bridge``): A3 [1]."""
        return 'A3', self.A3

    def replace(self, **changes) -> BridgeParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def damping_si(self) -> dict:
        """The Kelvin-Voigt and external damping coefficients in SI (``Bridge``)."""
        return {'eta_b': self.eta_b, 'ce_b': self.ce_b, 'eta_c': self.eta_c, 'ce_c': self.ce_c}

    def inputs(self) -> dict:
        """The dimensional inputs, keyed as in the YAML file [SI]."""
        return {name: getattr(self, name) for name in _FIELDS}

    def with_damping_nd(self, eta_b: float, ce_b: float, eta_c: float,
                        ce_c: float) -> BridgeParams:
        """A copy with these dimensionless damping coefficients, converted to SI."""
        Om, l, T0 = self.Omega, self.span, self.T0
        return self.replace(eta_b=float(eta_b / Om), ce_b=float(ce_b * T0 / (Om * l**2)),
                            eta_c=float(eta_c / Om), ce_c=float(ce_c * T0 / (Om * l**2)))

    # --- files --------------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: dict, source: str = '<mapping>') -> BridgeParams:
        """Build from a mapping of every field name to a number; unknown keys are errors.

        All fields are required (a file with only ``span`` used to take the other 17 from
        the case study silently): the message lists the missing ones. Values given are
        checked first, so a wrong value is named even when fields are missing too.
        """
        if not isinstance(data, dict):
            raise ParameterError(f'{source}: expected a mapping of parameters, got '
                                 f'{echo(data)} ({type(data).__name__})')
        known = set(_FIELDS)
        unknown = sorted(map(str, set(data) - known))
        if unknown:
            raise ParameterError(
                f'{source}: unknown parameter(s) {echo(", ".join(unknown), 200)}; '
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
                        f'(no unit suffix), got {echo(value)}'
                    ) from None
            _check_field(key, value, source)
            values[key] = value
        missing = [name for name in _FIELDS if name not in values]
        if missing:
            raise ParameterError(
                f'{source}: missing parameter(s) {", ".join(missing)}; a bridge file must '
                'give every field (copy bridge_sim/config/case_study.yaml and edit it)'
            )
        try:
            return cls(**values, source=source)
        except ParameterError as exc:
            raise ParameterError(f'{source}: {exc}') from None

    @classmethod
    def case_study(cls) -> BridgeParams:
        """The paper's case study (the defaults; bridge_sim/config/case_study.yaml holds
        the same numbers, tests/test_params.py checks it)."""
        return cls()

    @staticmethod
    def field_units() -> dict:
        return {name: spec[0] for name, spec in _FIELDS.items()}
