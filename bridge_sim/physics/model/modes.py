"""Natural modes of the undamped bridge (Di Nino & Luongo 2020, Sec. 3).

Eigenproblem on s in (-1/2, 1/2), dimensionless:

    rho2 phi'''' - phi'' - omega^2 phi = -Lambda2 * int(phi),   phi = phi'' = 0 at s = +-1/2

Antisymmetric modes leave the cable tension unchanged (int phi = 0) and are closed form;
symmetric modes come from the characteristic equation, whose roots are bracketed on a
fine grid and polished with Brent's method.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from bridge_sim.errors import PhysicsError

# Gauss-Legendre rule on (-1/2, 1/2) for the modal integrals; the integrands are smooth
# (cos, cosh, polynomials of them), so 200 nodes are exact to round-off for the first
# dozen modes.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(200)
_GL_X = 0.5 * _GL_X
_GL_W = 0.5 * _GL_W


class ModeError(PhysicsError, ValueError):
    """A requested mode does not exist or could not be found."""


@dataclass(frozen=True)
class Mode:
    """One natural mode: kind, index n (1-based within its kind), omega and its shape.

    ``coef`` holds the shape's coefficients: for antisymmetric modes (n,), for symmetric
    modes (B1, B2, B0, BN, beta1, beta2), all divided by cosh(beta2/2) so that they stay
    finite for cable-dominated spans (beta2 ~ 1/rho up to ~3000): the shape is
    (B1 cos beta1 s + B2 ch(s) + B0) / BN with ch(s) = cosh(beta2 s) / cosh(beta2/2),
    evaluated without overflow. The shape is normalised as in the paper: max |phi| = 1
    for antisymmetric modes, phi(0) = 1 (midspan) for symmetric ones.
    """

    kind: str  # 'antisymmetric' | 'symmetric'
    n: int
    omega: float  # dimensionless circular frequency
    coef: tuple = field(repr=False)

    @property
    def label(self) -> str:
        return f'{self.kind} {self.n}'

    def shape(self, s, deriv: int = 0):
        """phi^(deriv)(s) for s in [-1/2, 1/2] (paper's coordinate), deriv in 0, 2, 4."""
        s = np.asarray(s, dtype=float)
        if self.kind == 'antisymmetric':
            kk = 2.0 * self.n * math.pi
            return (-(kk**2)) ** (deriv // 2) * np.sin(kk * s)
        B1, B2, B0, BN, b1, b2 = self.coef
        c = np.cos(b1 * s)
        ch = _cosh_ratio(b2, s)
        if deriv == 0:
            return (B1 * c + B2 * ch + B0) / BN
        if deriv == 2:
            return (-B1 * b1**2 * c + B2 * b2**2 * ch) / BN
        if deriv == 4:
            return (B1 * b1**4 * c + B2 * b2**4 * ch) / BN
        raise ValueError(f'deriv must be 0, 2 or 4, got {deriv}')

    def on_grid(self, n_intervals: int):
        """phi at the FD nodes s_j = j/N - 1/2, j = 0..N; shape (N+1,)."""
        s = np.linspace(0.0, 1.0, n_intervals + 1) - 0.5
        phi = self.shape(s)
        phi[0] = phi[-1] = 0.0  # exact boundary condition, not round-off
        return phi

    @cached_property
    def integrals(self) -> dict:
        """The modal integrals over (-1/2, 1/2) used by the MSM and the damping fit."""
        p = self.shape(_GL_X)
        p2 = self.shape(_GL_X, 2)
        p4 = self.shape(_GL_X, 4)
        w = _GL_W
        return {
            'phi': float(w @ p),
            'phi2': float(w @ p**2),
            'phi4': float(w @ p**4),
            'phi6': float(w @ p**6),
            'phi_d2': float(w @ (p * p2)),
            'phi_d4': float(w @ (p * p4)),
        }


def _cosh_ratio(b2: float, s):
    """cosh(b2 s) / cosh(b2 / 2) for |s| <= 1/2, without overflow for large b2."""
    a = np.abs(s)
    return (np.exp(b2 * (a - 0.5)) + np.exp(-b2 * (a + 0.5))) / (1.0 + math.exp(-b2))


def antisymmetric_mode(rho2: float, n: int) -> Mode:
    """phi_n = sin(2 n pi s), omega_n = 2 n pi sqrt(1 + 4 n^2 pi^2 rho2)."""
    if n < 1:
        raise ModeError(f'mode index n must be >= 1, got {n}')
    omega = 2 * n * math.pi * math.sqrt(1.0 + 4 * n**2 * math.pi**2 * rho2)
    return Mode('antisymmetric', n, omega, (n,))


def _betas(rho2: float, omega: float):
    """(beta1, beta2) of a symmetric mode at omega.

    r - 1 is computed as 4 rho2 omega^2 / (1 + r): for cable-dominated spans (rho2 below
    about 1e-4) 1 + 4 rho2 omega^2 rounds to 1 near the scan start and r - 1 would be 0
    (beta1 = 0, a spurious root of the characteristic function); this form keeps full
    relative precision, beta1 -> omega as rho2 -> 0 (the taut-string limit).
    """
    omega = float(omega)
    q = 4.0 * rho2 * omega * omega
    r = math.sqrt(1.0 + q)
    return math.sqrt(q / (1.0 + r) / (2.0 * rho2)), math.sqrt((r + 1.0) / (2.0 * rho2))


def characteristic(rho2: float, Lambda2: float, omega: float) -> float:
    """Symmetric-mode characteristic function, multiplied through by cos(beta1/2).

    beta1 beta2 (beta1^2 + beta2^2)(Lambda2 - omega^2) / (2 Lambda2)
        = beta1^3 tanh(beta2/2) + beta2^3 tan(beta1/2)

    times 2 Lambda2 cos(beta1/2): continuous in omega (no poles of tan), and with the same
    roots (where cos(beta1/2) = 0 the right side is beta2^3 sin(beta1/2) != 0).
    """
    b1, b2 = _betas(rho2, omega)
    c = math.cos(0.5 * b1)
    lhs = b1 * b2 * (b1**2 + b2**2) * (Lambda2 - omega**2) * c
    rhs = 2.0 * Lambda2 * (b1**3 * math.tanh(0.5 * b2) * c + b2**3 * math.sin(0.5 * b1))
    return lhs - rhs


def symmetric_modes(rho2: float, Lambda2: float, count: int) -> list[Mode]:
    """The first ``count`` symmetric modes, by root bracketing of the characteristic.

    The scan starts just above omega = 0, where the characteristic function vanishes
    identically (beta1 = 0): that start is never a root. Roots are accepted only from a
    sign change strictly inside a scan interval (or an exact zero at an interval's right
    end, which then starts the next interval).
    """
    count = int(count)
    if count < 1:
        raise ModeError(f'count must be >= 1, got {count}')
    rho2, Lambda2 = float(rho2), float(Lambda2)
    if not (math.isfinite(rho2) and rho2 > 0 and math.isfinite(Lambda2) and Lambda2 > 0):
        raise ModeError(f'rho2 and Lambda2 must be finite and > 0, got {rho2!r}, {Lambda2!r}')
    # Symmetric omegas interlace the antisymmetric ones roughly as (2n-1) pi sqrt(1+...);
    # scan with a step well below the smallest root spacing, extending until enough roots.
    # The spacing of consecutive roots is at least about pi (string limit), and the
    # cable term moves the first root by at most that much.
    modes: list[Mode] = []

    def f(w):
        return characteristic(rho2, Lambda2, w)

    step = 0.05
    omega = 1e-3  # f(0) = 0 is the artificial start, not a mode
    f_lo = f(omega)
    limit = 10.0 * (2 * count + 2) * math.pi * math.sqrt(1 + (2 * count + 2) ** 2 * 10 * rho2)
    while len(modes) < count:
        hi = omega + step
        if hi > limit:
            raise ModeError(f'found only {len(modes)} symmetric modes below omega = {limit:g}')
        f_hi = f(hi)
        if f_hi == 0.0:
            root = hi
        elif f_lo != 0.0 and f_lo * f_hi < 0.0:
            root = brentq(f, omega, hi, xtol=1e-14, rtol=1e-15)
        else:
            root = None
        if root is not None:
            mode = _symmetric_mode(rho2, Lambda2, root, len(modes) + 1)
            if not all(math.isfinite(c) for c in mode.coef):
                raise ModeError(f'symmetric mode {len(modes) + 1} at omega = {root:g} has a '
                                f'non-finite shape (rho2 = {rho2:g}, Lambda2 = {Lambda2:g})')
            modes.append(mode)
        omega, f_lo = hi, f_hi
    return modes


def _symmetric_mode(rho2: float, Lambda2: float, omega: float, n: int) -> Mode:
    b1, b2 = _betas(rho2, omega)
    # the paper's B1 = b2^2 cosh(b2/2), B2 = b1^2 cos(b1/2), B0, all over cosh(b2/2)
    B1 = b2**2
    B2 = b1**2 * math.cos(0.5 * b1)
    B0 = (
        -2.0 * Lambda2 * (b2 * B1 * math.sin(0.5 * b1) + b1 * B2 * math.tanh(0.5 * b2))
        / (b1 * b2 * (Lambda2 - omega**2))
    )
    BN = B0 + B1 + B2 * float(_cosh_ratio(b2, 0.0))  # phi(0) = 1
    return Mode('symmetric', n, omega, (B1, B2, B0, BN, b1, b2))


def natural_modes(rho2: float, Lambda2: float, count: int = 4) -> list[Mode]:
    """The first ``count`` antisymmetric and ``count`` symmetric modes, sorted by omega."""
    modes = [antisymmetric_mode(rho2, n) for n in range(1, count + 1)]
    modes += symmetric_modes(rho2, Lambda2, count)
    return sorted(modes, key=lambda m: m.omega)


#: the spellings of a mode's kind (case-insensitive): with ``parse_mode_name``, the one
#: grammar of mode names (the node's initial_mode, the sweep's and continue's --mode)
KIND_NAMES = {'a': 'antisymmetric', 'anti': 'antisymmetric', 'antisymmetric': 'antisymmetric',
              's': 'symmetric', 'sym': 'symmetric', 'symmetric': 'symmetric'}
_MODE_NAME = re.compile(r'(antisymmetric|anti|a|symmetric|sym|s)[\s_-]*([0-9]+)', re.I)


def parse_mode_name(text) -> tuple[str, int] | None:
    """The mode a name means: None for 'critical' (or empty: the caller's critical mode),
    else (kind, index) from a kind (``KIND_NAMES``) and an index, apart or not, separated
    by spaces, '_' or '-': 'antisymmetric 2', 'symmetric_1', 'S2', 'a-1', 'sym 3'. An
    index of more than 9 digits is 10**9 (past any range a caller accepts). ModeError
    for anything else; the caller checks the index against its range."""
    t = str(text).strip()
    if t.lower() in ('', 'critical'):
        return None
    m = _MODE_NAME.fullmatch(t)
    if not m:
        raise ModeError(f"mode {t[:40]!r}: expected 'critical', 'antisymmetric N' or "
                        "'symmetric N' (or A1, S2, ...)")
    num = m.group(2)
    return KIND_NAMES[m.group(1).lower()], int(num) if len(num) <= 9 else 10**9


def get_mode(rho2: float, Lambda2: float, kind: str, n: int = 1) -> Mode:
    """Mode by kind (a spelling in ``KIND_NAMES``) and 1-based index."""
    k = KIND_NAMES.get(str(kind).lower())
    if k == 'antisymmetric':
        return antisymmetric_mode(rho2, n)
    if k == 'symmetric':
        if n < 1:
            raise ModeError(f'mode index n must be >= 1, got {n}')
        return symmetric_modes(rho2, Lambda2, n)[-1]
    raise ModeError(f"mode kind must be 'antisymmetric' or 'symmetric', got {kind!r}")


def galerkin_frequencies(rho2: float, Lambda2: float, n_terms: int = 400):
    """Independent check: eigenfrequencies from a sine-series Galerkin solve.

    Basis psi_k = sin(k pi x), x = s + 1/2 in [0, 1], which satisfies phi = phi'' = 0 at
    both ends. Stiffness (rho2 (k pi)^4 + (k pi)^2)/2 on the diagonal plus the rank-one
    cable term Lambda2 I_k I_m with I_k = int psi_k = (1 - cos k pi)/(k pi); mass 1/2.
    Returns (omega_antisymmetric, omega_symmetric), each sorted.
    """
    k = np.arange(1, n_terms + 1)
    kp = k * np.pi
    diag = 0.5 * (rho2 * kp**4 + kp**2)
    integ = (1.0 - np.cos(kp)) / kp
    even = k % 2 == 0  # sin(2 m pi x) is antisymmetric about midspan
    om_anti = np.sqrt(diag[even] / 0.5)
    odd = ~even
    K = np.diag(diag[odd]) + Lambda2 * np.outer(integ[odd], integ[odd])
    om_sym = np.sqrt(np.linalg.eigvalsh(K) / 0.5)
    return np.sort(om_anti), np.sort(om_sym)
