"""Virtual accelerometers on the deck: vertical acceleration at stations along the span.

The acceleration is the FD model's own: at a step end the semi-discrete equation
x'' = q - (Cs x' + (ce + b1 u) x' + f(x') + K x) (``physics.fd.simulation``) gives
x'' at every interior node from the state, exactly as the trapezoidal scheme balances it at the
step ends (no finite differences of published displacements). Only the rows of the nodes
next to the stations are evaluated, plus the two rank-one sums: O(N) per sample. A station
between two nodes takes the linear interpolation of their accelerations; the towers
(s = 0, l) do not move.

Sensor model (a MEMS structural accelerometer, AC-coupled: gravity removed): white noise
of density ``noise_density`` [m/s^2/sqrt(Hz)] over the band 0..rate/2, i.e. a standard
deviation noise_density sqrt(rate / 2) per sample, plus a constant bias per sensor drawn
once from N(0, bias^2). The default density 2.5e-4 m/s^2/sqrt(Hz) is 25 ug/sqrt(Hz), the
figure of the ADXL355 data sheet (Analog Devices, rev. B), a common structural-monitoring
MEMS part. The honest variance of a reading is noise^2 + bias^2 (the bias is unknown to
the reader).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_sim.errors import PhysicsError
from bridge_sim.physics.fd.simulation import FDSimulation, aero_coefficients

DEFAULT_NOISE_DENSITY = 2.5e-4  # m/s^2/sqrt(Hz): 25 ug/sqrt(Hz) (ADXL355)
DEFAULT_RATE = 100.0  # Hz


class SensorError(PhysicsError, ValueError):
    """An invalid sensor parameter."""


@dataclass(frozen=True)
class Station:
    """One accelerometer: ``name``, position ``s_m`` [m] from the left tower."""

    name: str
    s_m: float

    @property
    def frame_id(self) -> str:
        return f'sensor_{self.name}'


def default_stations(span: float) -> tuple[Station, ...]:
    """Quarter, mid and three-quarter span."""
    return (Station('quarter', 0.25 * span), Station('mid', 0.5 * span),
            Station('three_quarter', 0.75 * span))


def make_stations(span: float, positions=None, names=None) -> tuple[Station, ...]:
    """Stations at ``positions`` [m] (default: quarter, mid, three-quarter span), checked
    to lie strictly inside the span; ``names`` default to 's<metres>'."""
    if positions is None or len(positions) == 0:
        return default_stations(span)
    out = []
    for i, s in enumerate(positions):
        try:
            s = float(s)
        except (TypeError, ValueError):
            raise SensorError(f'sensor station {s!r} is not a number (metres from the left '
                              'tower)') from None
        if not (math.isfinite(s) and 0.0 < s < span):
            raise SensorError(
                f'sensor station {s:g} m is outside the span (0, {span:g}) m: give metres '
                'from the left tower, strictly between the towers')
        name = names[i] if names is not None and i < len(names) else f's{s:g}'.replace('.', '_')
        if not name or not all(c.isalnum() or c == '_' for c in name):
            raise SensorError(f'sensor name {name!r}: use letters, digits and _ (it becomes '
                              'a topic name)')
        out.append(Station(name, s))
    if len({st.name for st in out}) != len(out):
        raise SensorError('sensor names must be unique')
    return tuple(out)


def _band_rows(band, rows, n):
    """Dense rows ``rows`` of the symmetric pentadiagonal ``band``, shape (len(rows), n)."""
    d, e, f = band
    R = np.zeros((len(rows), n))
    for k, i in enumerate(rows):
        R[k, i] = d[i]
        if i >= 1:
            R[k, i - 1] = e[i - 1]
        if i + 1 < n:
            R[k, i + 1] = e[i]
        if i >= 2:
            R[k, i - 2] = f[i - 2]
        if i + 2 < n:
            R[k, i + 2] = f[i]
    return R


class StationAccelerometer:
    """Noise-free vertical acceleration [m/s^2] of an ``FDSimulation`` at stations.

    ``accel(sim, load=None, damp=None)`` -> ndarray shape (n_stations,) (``accel_many``:
    of several states at once). ``load`` and
    ``damp`` (shape (N-1,), dimensionless) are the external load and the extra damping
    coefficient that act at this instant (the turbulence), as passed to the integrator.
    """

    def __init__(self, sim: FDSimulation, stations, span: float, omega: float):
        sys = sim.sys
        n, N = sys.n, sys.n_intervals
        self.stations = tuple(stations)
        pos = np.array([st.s_m / span * N for st in self.stations])  # node coordinate
        left = np.clip(np.floor(pos).astype(int), 0, N - 1)
        self._w = pos - left
        nodes = sorted({int(j) for j in np.concatenate([left, left + 1]) if 1 <= j <= N - 1})
        self._rows = np.array(nodes, dtype=int) - 1  # interior index of each node used
        col = {j: k for k, j in enumerate(nodes)}
        # station value = sum of (weight x node acceleration); tower nodes contribute 0
        self._P = np.zeros((len(self.stations), len(nodes)))
        for i, (j, w) in enumerate(zip(left, self._w)):
            if int(j) in col:
                self._P[i, col[int(j)]] += 1.0 - w
            if int(j) + 1 in col:
                self._P[i, col[int(j) + 1]] += w
        # station rows of K and Cs with their rank-one (cable) terms folded in, so a
        # sample costs two (k x n) mat-vecs plus node-wise terms on a few rows
        ones = self._P.sum(axis=1)[:, None]
        self._WK = self._P @ _band_rows(sys.K, self._rows, n) + sys.k_rank1 * ones
        self._WC = self._P @ _band_rows(sys.Cs, self._rows, n) + sys.c_rank1 * ones
        self.sys = sys
        self.scale = span * omega**2  # dimensionless acceleration -> m/s^2

    def accel(self, sim: FDSimulation, load=None, damp=None):
        return self.accel_many(sim.x[None], sim.v[None], sim.u,
                               None if load is None else np.asarray(load)[None],
                               None if damp is None else np.asarray(damp)[None])[0]

    def accel_many(self, x, v, u: float, load=None, damp=None):
        """``accel`` of m states at once: x, v shape (m, N-1) at wind ``u``, load and damp
        (m, N-1) or None -> shape (m, n_stations). The sensors' samples of a whole
        ``advance`` are formed here together (a few matrix products instead of a dozen
        numpy calls per sample)."""
        c_lin, c3, c5 = aero_coefficients(self.sys, u)
        vr = v[:, self._rows]
        v2 = vr * vr
        node = (c_lin + (c3 + c5 * v2) * v2) * vr  # node-wise damping and aerodynamics
        if load is not None:
            node -= load[:, self._rows]
        if damp is not None:
            node += damp[:, self._rows] * vr
        a = x @ self._WK.T
        a += v @ self._WC.T
        a += node @ self._P.T
        return a * -self.scale


class SensorNoise:
    """Seeded noise and bias for ``n`` sensors sampled at ``rate`` [Hz]."""

    def __init__(self, n: int, rate: float, noise_density: float = DEFAULT_NOISE_DENSITY,
                 bias: float = 0.0, seed: int = 0):
        for name, value in (('sensor noise_density', noise_density), ('sensor bias', bias)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise SensorError(f'{name} = {value!r}: must be finite and >= 0')
        self.sigma = float(noise_density) * math.sqrt(0.5 * rate)
        self.bias_std = float(bias)
        self._rng = np.random.default_rng([int(seed), 16])
        self.bias = self._rng.normal(0.0, 1.0, n) * self.bias_std

    @property
    def variance(self) -> float:
        """Variance of a reading's error [(m/s^2)^2]: noise plus the unknown bias."""
        return self.sigma**2 + self.bias_std**2

    def measure(self, true):
        """Readings for true accelerations ``true`` (shape (n,) or (m, n))."""
        true = np.asarray(true, dtype=float)
        return true + self.bias + self.sigma * self._rng.standard_normal(true.shape)
