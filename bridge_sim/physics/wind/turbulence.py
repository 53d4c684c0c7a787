"""Turbulent wind along the span: u' (along-wind) and w' (vertical) at the N+1 FD nodes.

Method: the spectral representation of a multivariate Gaussian process (Shinozuka &
Deodatis, Appl. Mech. Rev. 44, 1991; Deodatis, J. Eng. Mech. 122, 1996), evaluated with
the FFT. The cross-spectral matrix at wavenumber kappa is S(kappa) Coh(kappa), with the
Davenport (1961) coherence Coh_jk = exp(-C kappa |s_j - s_k|). On equally spaced nodes
that coherence is rho^|j-k|, rho = exp(-C kappa Delta_s), whose Cholesky factor is known
in closed form (an AR(1) recursion along the span), so a block costs O(M (N+1)) plus the
FFTs instead of (N+1)^3 per frequency.

Frozen turbulence (Taylor): the field is generated in the distance the air has travelled,
x = integral U dt [m], with unit variance, and scaled by sigma = I U at use. The reduced
spectra f S(f) / sigma^2 depend on f L / U only, so one stream serves every mean wind, and
a slowly changing mean wind (the demo's triangle) just travels through it faster.

Streaming: blocks of M samples (spacing dx) are generated on the fly, each an independent
SRM sample with its own seed (``default_rng([seed, component, block])``: reproducible and
random-access); consecutive blocks are joined by a constant-power crossfade (cos/sin
weights, a^2 + b^2 = 1) over ``overlap`` samples, which keeps the variance and the
zero-lag cross-covariance exact. Wavenumbers below 1/(M dx) are not represented.

Spectra (one-sided, in wavenumber kappa = f/U [1/m], integral 1):

- Kaimal, as in IEC 61400-1 ed. 3, Annex B: S(kappa) = 4 L / (1 + 6 kappa L)^(5/3);
- von Karman (ESDU 74031; Simiu & Scanlan, Wind Effects on Structures, 3rd ed.):
  u: 4 L / (1 + 70.8 (kappa L)^2)^(5/6);
  w: 4 L (1 + 755.2 (kappa L)^2) / (1 + 283.2 (kappa L)^2)^(11/6).

L is the integral length scale of the component. Defaults: L_u = 150 m (EN 1991-1-4
Annex B, eq. B.1, at z = 50 m in terrain category II gives 146 m); L_w / L_u = 0.66/8.1
and sigma_w / sigma_u = 0.5 (the IEC 61400-1 Kaimal ratios); Davenport decay constants
C_u = 10, C_w = 6.5 for span-wise (horizontal, across-wind) separation (Dyrbye & Hansen,
Wind Loads on Structures, 1997).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError


class TurbulenceError(PhysicsError, ValueError):
    """An invalid turbulence parameter."""


SPECTRA = ('kaimal', 'von_karman')
COMPONENTS = ('u', 'w')


def spectrum(kind: str, component: str, kappa, L: float):
    """One-sided normalised spectrum S(kappa) [m] (integral over kappa in (0, inf) is 1).

    kappa : ndarray [1/m], wavenumber f/U; L : integral length scale [m].
    """
    n = np.asarray(kappa, dtype=float) * L
    if kind == 'kaimal':
        return 4.0 * L / (1.0 + 6.0 * n) ** (5.0 / 3.0)
    if kind == 'von_karman':
        if component == 'u':
            return 4.0 * L / (1.0 + 70.8 * n * n) ** (5.0 / 6.0)
        return 4.0 * L * (1.0 + 755.2 * n * n) / (1.0 + 283.2 * n * n) ** (11.0 / 6.0)
    raise TurbulenceError(f'turbulence spectrum {kind!r}: expected one of {SPECTRA}')


def _positive(name, value, unit, *, allow_zero=False):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise TurbulenceError(f'{name} = {value!r} is not a number') from None
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        need = '>= 0' if allow_zero else '> 0'
        raise TurbulenceError(f'{name} = {value:g} {unit}: must be finite and {need}')
    return value


@dataclass(frozen=True)
class TurbulenceParams:
    """Turbulence description (SI). ``intensity`` = 0 means no turbulence (the default).

    intensity : I_u = sigma_u / U [1]; sigma_w = w_intensity_ratio sigma_u.
    length_scale : integral length scale L_u of u' [m]; L_w = w_length_ratio L_u.
    decay_u, decay_w : Davenport coherence decay constants C [1].
    dx : sampling of the frozen field along the wind [m]; block : samples per block
    (a power of two); overlap : crossfade samples between blocks.
    """

    intensity: float = 0.0
    length_scale: float = 150.0
    seed: int = 0
    spectrum: str = 'kaimal'
    w_intensity_ratio: float = 0.5
    w_length_ratio: float = 0.66 / 8.1
    decay_u: float = 10.0
    decay_w: float = 6.5
    dx: float = 1.0
    block: int = 8192
    overlap: int = 1024

    def __post_init__(self):
        _positive('turbulence_intensity', self.intensity, '(sigma_u/U)', allow_zero=True)
        if self.intensity > 1.0:
            raise TurbulenceError(
                f'turbulence_intensity = {self.intensity:g}: above 1 the quasi-steady load '
                'is meaningless; typical values are 0.05-0.2')
        _positive('turbulence_length_scale', self.length_scale, 'm')
        _positive('turbulence w_intensity_ratio', self.w_intensity_ratio, '', allow_zero=True)
        _positive('turbulence w_length_ratio', self.w_length_ratio, '')
        _positive('turbulence decay_u', self.decay_u, '', allow_zero=True)
        _positive('turbulence decay_w', self.decay_w, '', allow_zero=True)
        _positive('turbulence dx', self.dx, 'm')
        if self.spectrum not in SPECTRA:
            raise TurbulenceError(
                f'turbulence spectrum {self.spectrum!r}: expected one of {SPECTRA}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise TurbulenceError(f'turbulence_seed = {self.seed!r}: must be an integer >= 0')
        b, o = self.block, self.overlap
        if not (isinstance(b, int) and b >= 64 and b & (b - 1) == 0):
            raise TurbulenceError(f'turbulence block = {b!r}: must be a power of two >= 64')
        if not (isinstance(o, int) and 1 <= o <= b // 2):
            raise TurbulenceError(f'turbulence overlap = {o!r}: must be in [1, block/2]')

    @property
    def enabled(self) -> bool:
        return self.intensity > 0.0

    def length(self, component: str) -> float:
        """Integral length scale [m] of ``component`` ('u' or 'w')."""
        return self.length_scale * (1.0 if component == 'u' else self.w_length_ratio)

    def sigma_ratio(self, component: str) -> float:
        """sigma / U of ``component``."""
        return self.intensity * (1.0 if component == 'u' else self.w_intensity_ratio)

    def decay(self, component: str) -> float:
        return self.decay_u if component == 'u' else self.decay_w

    def target_spectrum(self, component: str, kappa):
        """Normalised (unit-variance) target S(kappa) [m] of ``component``."""
        return spectrum(self.spectrum, component, kappa, self.length(component))

    def target_coherence(self, component: str, kappa, separation):
        """Davenport coherence exp(-C kappa ds) (kappa [1/m], separation [m])."""
        return np.exp(-self.decay(component) * np.asarray(kappa) * np.asarray(separation))


class TurbulenceStream:
    """Unit-variance frozen field g_c(s_j, x) of one component on N+1 equally spaced nodes.

    ``samples(i0, i1)`` returns rows i0..i1-1 (x = i dx), shape (i1 - i0, N+1); the two
    latest blocks are cached, so reading forward (the normal use) generates each block
    once. ``at(x)`` interpolates linearly in x.
    """

    def __init__(self, params: TurbulenceParams, component: str, n_nodes: int,
                 node_spacing: float):
        if component not in COMPONENTS:
            raise TurbulenceError(f'component {component!r}: expected u or w')
        if n_nodes < 2 or not node_spacing > 0:
            raise TurbulenceError('a turbulence stream needs >= 2 nodes and a spacing > 0')
        self.p = params
        self.component = component
        self.n_nodes = int(n_nodes)
        self.node_spacing = float(node_spacing)
        M = params.block
        self.hop = M - params.overlap
        kappa = np.arange(M // 2 + 1) / (M * params.dx)
        self.kappa = kappa
        S = params.target_spectrum(component, kappa)
        amp = np.sqrt(2.0 * S / (M * params.dx)) * (M / 2.0)  # irfft scaling: see _block
        amp[0] = amp[-1] = 0.0  # no mean, no Nyquist term
        self._amp = amp
        self._rho = np.exp(-params.decay(component) * kappa * self.node_spacing)
        self._tail = np.sqrt(1.0 - self._rho**2)
        o = np.arange(params.overlap)
        theta = 0.5 * np.pi * (o + 0.5) / params.overlap
        self._fade_in = np.sin(theta)[:, None]
        self._fade_out = np.cos(theta)[:, None]
        self._cache: dict[int, np.ndarray] = {}
        self.blocks_generated = 0

    def _block(self, k: int) -> np.ndarray:
        """Independent SRM sample number k, shape (N+1, M), unit variance per node."""
        blk = self._cache.get(k)
        if blk is not None:
            return blk
        M = self.p.block
        rng = np.random.default_rng([self.p.seed, COMPONENTS.index(self.component), k])
        nf = M // 2 + 1
        # complex Gaussian coefficients, E|Z|^2 = 1, made coherent along the span by the
        # closed-form Cholesky factor of rho^|j-k| (AR(1) in j)
        xi = (rng.standard_normal((self.n_nodes, nf))
              + 1j * rng.standard_normal((self.n_nodes, nf))) * math.sqrt(0.5)
        Z = np.empty_like(xi)
        Z[0] = xi[0]
        for j in range(1, self.n_nodes):
            Z[j] = self._rho * Z[j - 1] + self._tail * xi[j]
        # irfft: x_i = (1/M) (2 Re sum_m c_m e^{2 pi i m i / M}) for interior m, so
        # c_m = (M/2) sqrt(2 S dkappa) Z_m gives sum_m sqrt(2 S dkappa) Re(Z e^{..}),
        # whose variance is sum_m S dkappa
        blk = np.fft.irfft(Z * self._amp, n=M, axis=1)  # (N+1, M): rows are nodes
        for old in [key for key in self._cache if key < k - 1]:
            del self._cache[old]
        self._cache[k] = blk
        self.blocks_generated += 1
        return blk

    def samples(self, i0: int, i1: int) -> np.ndarray:
        """Field rows i0 <= i < i1 (x = i dx), shape (i1 - i0, N+1), unit variance."""
        if i0 < 0 or i1 < i0:
            raise TurbulenceError(f'turbulence samples [{i0}, {i1}): need 0 <= i0 <= i1')
        out = np.empty((i1 - i0, self.n_nodes))
        H, O = self.hop, self.p.overlap
        i = i0
        while i < i1:
            k, o = divmod(i, H)
            if o < O and k >= 1:  # crossfade region: end of block k-1, start of block k
                j = min(i1, i + O - o)
                a, b = self._block(k - 1), self._block(k)
                sl = slice(o, o + j - i)
                out[i - i0:j - i0] = (self._fade_out[sl] * a[:, H + o:H + o + j - i].T
                                      + self._fade_in[sl] * b[:, sl].T)
            else:
                j = min(i1, (k + 1) * H)
                out[i - i0:j - i0] = self._block(k)[:, o:o + j - i].T
            i = j
        return out

    def at(self, x) -> np.ndarray:
        """Linear interpolation at travelled distances x [m] (ndarray, shape (m,), >= 0,
        non-decreasing in normal use); returns shape (m, N+1)."""
        x = np.asarray(x, dtype=float) / self.p.dx
        if x.size == 0:
            return np.zeros((0, self.n_nodes))
        lo = int(math.floor(x.min()))
        hi = int(math.floor(x.max())) + 2
        rows = self.samples(lo, hi)
        idx = np.floor(x).astype(np.int64) - lo
        frac = (x - np.floor(x))[:, None]
        return rows[idx] * (1.0 - frac) + rows[idx + 1] * frac


class TurbulentWind:
    """u'(s, t) and w'(s, t) [m/s] at the N+1 nodes for a mean wind U(t) [m/s].

    Call ``advance_air(U, dt)`` as time passes (it accumulates x = integral U dt), and
    ``field(x, U)`` to get (u', w'), each shape (m, N+1), at travelled distances x.
    """

    def __init__(self, params: TurbulenceParams, n_intervals: int, span: float):
        _positive('span', span, 'm')
        self.p = params
        self.n_nodes = int(n_intervals) + 1
        ds = float(span) / int(n_intervals)
        self.u = TurbulenceStream(params, 'u', self.n_nodes, ds)
        self.w = TurbulenceStream(params, 'w', self.n_nodes, ds)
        self.x = 0.0  # distance the air has travelled [m]

    def field(self, x, U):
        """(u', w') [m/s], each shape (m, N+1), at distances x (shape (m,)) and mean winds
        U (scalar or shape (m,)) [m/s]."""
        U = np.asarray(U, dtype=float)
        U = U[:, None] if U.ndim else U
        su = self.p.sigma_ratio('u') * U
        sw = self.p.sigma_ratio('w') * U
        return su * self.u.at(x), sw * self.w.at(x)


def joint_acceptance(phi, rho):
    """sum_jk phi_j phi_k rho^|j-k| for each rho (shape (m,)), in O(N m) (AR(1) sums)."""
    phi = np.asarray(phi, dtype=float)
    rho = np.asarray(rho, dtype=float)
    y = np.zeros_like(rho)
    total = np.zeros_like(rho)
    for p in phi:
        y = p + rho * y  # sum_{k <= j} rho^(j-k) phi_k
        total += p * y
    return 2.0 * total - np.sum(phi**2)


def buffeting_prediction(params, turb: TurbulenceParams, phi, omega: float,
                         zeta_omega: float, U: float, n_intervals: int,
                         n_freq: int = 200_001) -> float:
    """Linear frequency-domain RMS of the FD modal coordinate q = sum(x phi)/sum(phi^2).

    Modal equation (dimensionless time): q'' + 2 zeta_omega q' + omega^2 q = F, with
    F = sum_j phi_j b1 u w'_j / sum phi^2 the projected buffeting load. S_F follows from
    the target w spectrum, the Davenport coherence between the interior nodes (joint
    acceptance) and the linear interpolation of the frozen field (factor sinc^4(kappa dx)).
    zeta_omega = -(d0 + d1 u): structural plus aerodynamic damping rate of the mode.
    phi : shape (N-1,), the mode on the interior nodes. Returns the RMS of q (span
    fractions). The integral runs over 0..5 omega/(2 pi) with n_freq points (resolves
    the resonance for damping ratios >= 1e-4).
    """
    V = params.velocity_scale
    Om = params.Omega
    u = U / V
    fr = omega / (2 * np.pi)
    ft = np.linspace(0.0, 5.0 * fr, n_freq)[1:]  # cycles per unit dimensionless time
    f = ft * Om  # Hz
    kappa = f / U
    ds = params.span / n_intervals
    S_w = (turb.sigma_ratio('w') * U) ** 2 * turb.target_spectrum('w', kappa) / U  # m2/s2/Hz
    S_w = S_w * np.sinc(kappa * turb.dx) ** 4
    S_wt = S_w * Om / V**2  # of w'/V against ft
    rho = np.exp(-turb.decay('w') * kappa * ds)
    jaa = joint_acceptance(phi, rho)
    S_F = (params.b1 * u) ** 2 * S_wt * jaa / np.sum(phi**2) ** 2
    w = 2 * np.pi * ft
    H2 = 1.0 / ((omega**2 - w**2) ** 2 + (2 * zeta_omega * w) ** 2)
    return float(np.sqrt(np.trapezoid(H2 * S_F, ft)))
