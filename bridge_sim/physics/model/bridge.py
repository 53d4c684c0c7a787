"""The bridge-parameter protocol: what every description of a bridge gives the rest of
the code, whether it came from SI inputs (``params.BridgeParams``) or from the paper's
dimensionless groups (``dimensionless.DimensionlessParams``). Code that needs a bridge
asks for a ``Bridge`` and calls these members; nothing tells the two classes apart by
a flag (issue 20: ``getattr(p, 'is_dimensionless')`` was checked in four places)."""
from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class Bridge(Protocol):
    span: float  #: l [m]
    Omega: float  #: time scale [rad/s]
    source: str  #: where the description came from (file path or a name)

    @property
    def velocity_scale(self) -> float: ...  # U = u * velocity_scale [m/s]

    def u_from_U(self, U): ...

    def U_from_u(self, u): ...

    def dimensionless(self) -> dict: ...  # rho2, Lambda2, eta_b, eta_c, ce_b, ce_c, ce, b1..

    def derived(self) -> dict: ...  # dimensional derived quantities it knows [SI]

    def inputs(self) -> dict: ...  # what its file gave, keyed as in the file

    def damping_si(self) -> dict: ...  # eta_b, ce_b, eta_c, ce_c in SI (NaN if unknown)

    def field_units(self) -> dict: ...  # the fields a sweep may vary, with their units

    def cubic_coefficient(self) -> tuple[str, float]: ...  # the field of the cubic
    # aerodynamic coefficient and its value: ('A3', A3) in SI, ('b3', b3) in groups (b3 is
    # A3 times a constant of the bridge, so either scales the cubic term alike)

    def replace(self, **changes) -> Bridge: ...

    def with_damping_nd(self, eta_b: float, ce_b: float, eta_c: float,
                        ce_c: float) -> Bridge: ...
