"""Monitoring without ROS: turbulent buffeting, virtual accelerometers, alarms, PSD.

``Monitor`` is created once from a ``MonitoringConfig`` and drives the runtime's
``FDSimulation``: ``advance(sim, n_steps, t0_s)`` replaces ``sim.advance(n_steps)``. It
adds the turbulent load at every step (if the intensity is > 0), samples the sensors at
their rate (which must divide the integrator's step rate) and updates the alarm level.

Turbulent load (dimensionless, per interior node, linearised about the mean wind): the
linear quasi-steady term b1 U (v_t/U) with the instantaneous speed U + u' and the
relative vertical velocity v_t - w' becomes b1 (u + u') (v_t - w'), i.e. the mean-wind
term b1 u v_t already in the FD model plus

    external load  q = b1 (u + u') w'      (buffeting by the vertical gust)
    extra damping  c = b1 u'                (the dynamic pressure's u' modulation)

The cubic and quintic terms keep the mean wind and the deck's own velocity (the
polynomial describes the motion-induced force; linear buffeting theory, Davenport 1962,
uses the slope A1 for the gust's angle of attack). Both enter the trapezoidal step as the
average of their values at the step's two ends (``FDSimulation.advance(load=, damp=)``),
so the scheme stays implicit, second order, and bit-identical without turbulence.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from bridge_sim.errors import SimError
from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.params import BridgeParams, aerodynamic_wind
from bridge_sim.physics.observation.sensors import (
    DEFAULT_NOISE_DENSITY,
    DEFAULT_RATE,
    SensorNoise,
    StationAccelerometer,
    make_stations,
)
from bridge_sim.physics.observation.spectra import SpectrumError, welch_psd
from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulentWind
from bridge_sim.sim.alarms import AlarmChange, AlarmMonitor, AlarmParams
from bridge_sim.sim.frame import FrameExtra, Psd

#: steps of turbulent load computed at once (and reused while the wind stays the same)
LOAD_AHEAD = 512
#: frames with monitoring carry the Welch PSD on frames 1, 1 + PSD_EVERY, ... (the live
#: run, ``BridgeRuntime.frame``, and the view of a recording, ``monitoring_replay``)
PSD_EVERY = 50
#: sensor names of the stations the node names by word, by fraction of the span
NAMED_STATIONS = {0.25: 'quarter', 0.5: 'mid', 0.75: 'three_quarter'}


class MonitoringError(SimError, ValueError):
    """Monitoring parameters that do not fit the runtime."""


def station_name(fraction: float) -> str:
    """Sensor name (and topic segment) of a station at ``fraction`` of the span, as the
    node names them: 'quarter', 'mid', 'three_quarter', else 'at_<percent>_pct' to 4
    significant digits with '_' for the point (1/3 -> 'at_33_33_pct'), more where 4 would
    round onto a support (0.9999999 -> 'at_99_99999_pct'), never in exponent form
    (2e-7 -> 'at_0_00002_pct': a topic segment has no '-')."""
    named = NAMED_STATIONS.get(round(fraction, 6))
    if named is not None:
        return named
    pct = fraction * 100
    for digits in range(4, 17):  # more digits only where 4 would round onto a support
        text = f'{pct:.{digits}g}'
        if 'e' in text:
            text = f'{pct:.{max(0, digits - 1 - math.floor(math.log10(abs(pct))))}f}'
            text = text.rstrip('0').rstrip('.') if '.' in text else text
        if 0.0 < float(text) < 100.0 or not 0.0 < pct < 100.0:
            break
    return f'at_{text}_pct'.replace('.', '_')


def station_fraction(name: str, span: float) -> float | None:
    """The inverse of ``station_name`` (to its 4 digits), and of ``make_stations``'
    default 's<metres>' (span [m]): the station's fraction of the span, or None where the
    name does not say or says a place outside the span."""
    named = {v: k for k, v in NAMED_STATIONS.items()}
    if name in named:
        return named[name]
    m = re.fullmatch(r'at_([0-9e_-]+)_pct', name)
    if m:
        text, scale = m.group(1), 0.01
    elif re.fullmatch(r's[0-9][0-9_]*', name):
        text, scale = name[1:], 1.0 / span
    else:
        return None
    try:
        x = float(text.replace('_', '.')) * scale
    except ValueError:
        return None
    return x if 0.0 < x < 1.0 else None


@dataclass(frozen=True)
class MonitoringConfig:
    """Every monitoring parameter (SI). ``sensor_rate`` = 0 disables the sensors."""

    turbulence_intensity: float = 0.0
    turbulence_length_scale: float = 150.0  # m
    turbulence_seed: int = 0
    turbulence_spectrum: str = 'kaimal'
    sensor_stations: tuple = ()  # m from the left tower; () = quarter, mid, 3/4 span
    sensor_names: tuple = ()
    sensor_rate: float = DEFAULT_RATE  # Hz
    sensor_noise_density: float = DEFAULT_NOISE_DENSITY  # m/s^2/sqrt(Hz)
    sensor_bias: float = 0.0  # m/s^2, std of each sensor's constant bias
    sensor_seed: int = 0
    alarm: AlarmParams = field(default_factory=AlarmParams)
    psd_window: float = 600.0  # s of samples kept for psd()


@dataclass(frozen=True)
class SensorBatch:
    """Samples of one ``advance`` call: times_s (m,), accel (m, k) [m/s^2], names (k,)."""

    times_s: np.ndarray
    accel: np.ndarray
    names: tuple
    variance: float  # (m/s^2)^2, of each reading's error

    def __len__(self):
        return len(self.times_s)


_NO_TIMES = np.zeros(0)
_NO_TIMES.flags.writeable = False


@dataclass(frozen=True)
class MonitorOutput:
    samples: SensorBatch
    alarms: list  # AlarmChange, in time order


class Monitor:
    """See the module docstring. ``params``: the bridge; ``n_intervals``, ``time_step``
    [s]: the runtime's FD grid and integrator step."""

    def __init__(self, params: BridgeParams, n_intervals: int, time_step: float,
                 config: MonitoringConfig | None = None):
        c = MonitoringConfig() if config is None else config
        self.config = c
        self.params = params
        self.time_step = float(time_step)
        self.turb = TurbulenceParams(
            intensity=c.turbulence_intensity, length_scale=c.turbulence_length_scale,
            seed=c.turbulence_seed, spectrum=c.turbulence_spectrum)
        self.wind = TurbulentWind(self.turb, n_intervals, params.span) \
            if self.turb.enabled else None
        self.n_intervals = int(n_intervals)
        step_rate = 1.0 / self.time_step
        rate = float(c.sensor_rate)
        if not (math.isfinite(rate) and rate >= 0):
            raise MonitoringError(f'sensor_rate = {rate!r} Hz: must be >= 0 (0 = no sensors)')
        if rate > step_rate * (1 + 1e-9):
            raise MonitoringError(
                f'sensor_rate = {rate:g} Hz is above the integrator step rate {step_rate:g} '
                f'Hz (time_step {self.time_step:g} s): lower sensor_rate or time_step')
        self.decimation = 0
        self.stations = ()
        if rate > 0:
            dec = step_rate / rate
            if abs(dec - round(dec)) > 1e-6 * dec:
                raise MonitoringError(
                    f'sensor_rate = {rate:g} Hz must divide the step rate {step_rate:g} Hz '
                    f'(time_step {self.time_step:g} s): use {step_rate:g}/k Hz for an '
                    'integer k')
            self.decimation = int(round(dec))
            self.stations = make_stations(params.span, c.sensor_stations or None,
                                          c.sensor_names or None)
        self.rate = rate
        self.names = tuple(st.name for st in self.stations)
        self._mid = int(np.argmin([abs(st.s_m - 0.5 * params.span) for st in self.stations])
                        ) if self.stations else 0
        self.noise = SensorNoise(len(self.stations), rate or 1.0, c.sensor_noise_density,
                                 c.sensor_bias, c.sensor_seed)
        if not (c.psd_window > 0 and math.isfinite(c.psd_window)):
            raise MonitoringError(f'psd_window = {c.psd_window!r} s: must be > 0')
        self.alarm = AlarmMonitor(c.alarm)
        self._acc = None  # built on the first advance (needs the simulation)
        self._phase = 0
        nbuf = max(16, int(c.psd_window * rate)) if rate else 16
        self._buf = np.zeros((nbuf, max(1, len(self.stations))))
        self._nbuf = 0  # samples written in total
        self.air_m = 0.0  # distance the air has travelled [m] (frozen turbulence)
        self._cache = None  # [u, next row, load rows, damp rows]
        self._V = params.velocity_scale
        self._b1 = params.b1

    # --- the step ---------------------------------------------------------------------------
    def _loads(self, sim: FDSimulation, n: int):
        """Load and damping rows at the n+1 step ends, each shape (n+1, N-1), or None.

        Rows are computed LOAD_AHEAD steps at a time at the current wind and sliced
        (a change of wind recomputes them from the current position of the air)."""
        if self.wind is None:
            return None, None
        c = self._cache
        if c is None or c[0] != sim.u or c[1] + n + 1 > len(c[2]):
            # look ahead only while the wind holds (a ramp changes it at every call)
            m = n if c is None or c[0] != sim.u else max(n, LOAD_AHEAD)
            U = aerodynamic_wind(sim.u) * self._V  # calm: no aerodynamic force at all
            xs = self.air_m + U * self.time_step * np.arange(m + 1)
            up, wp = self.wind.field(xs, U)
            up = up[:, 1:-1] / self._V
            wp = wp[:, 1:-1] / self._V
            load = self._b1 * (U / self._V + up) * wp
            damp = self._b1 * up
            c = self._cache = [sim.u, 0, load, damp]
        i = c[1]
        return c[2][i:i + n + 1], c[3][i:i + n + 1]

    def advance(self, sim: FDSimulation, n_steps: int, t0_s: float | None = None,
                galloping: bool = False, amplitude_m: float = 0.0) -> MonitorOutput:
        """Advance ``sim`` by ``n_steps`` with the turbulence; sample the sensors.

        t0_s : bridge time [s] of the state before the call (sample stamps are t0_s plus
        whole steps); None = sim.t / Omega. galloping, amplitude_m [m]: the runtime's
        regime and modal amplitude for the alarm (WARN when galloping or past
        alarm.amplitude_warn). Raises IntegrationError like ``sim.advance`` (the state
        is restored to the end of the last completed chunk).
        """
        if t0_s is None:
            t0_s = sim.t / self.params.Omega
        n = int(n_steps)
        if self.stations and self._acc is None:
            self._acc = StationAccelerometer(sim, self.stations, self.params.span,
                                             self.params.Omega)
            # samples on the run's grid (every decimation-th step from t = 0), also for a
            # monitor built mid-run (new parameters): no gap or doubled sample at the change
            self._phase = int(round(t0_s / self.time_step)) % self.decimation
        load, damp = self._loads(sim, max(n, 0))
        changes = []
        # the state at each sample, kept as the steps go; the accelerations of them all
        # are formed at the end (``accel_many``), one sample costing two row copies
        n_samples = (self._phase + n) // self.decimation if self.decimation and n > 0 else 0
        if n_samples:
            xs = np.empty((n_samples, sim.x.size))
            vs = np.empty((n_samples, sim.v.size))
            at = np.empty(n_samples, dtype=np.intp)  # steps done at each sample
        j = 0
        done = 0
        while done < n:
            k = n - done
            if self.decimation:
                k = min(k, self.decimation - self._phase)
            if load is None:
                sim.advance(k)
            else:
                sim.advance(k, load=load[done:done + k + 1], damp=damp[done:done + k + 1])
            done += k
            if not self.decimation:
                continue
            self._phase += k
            if self._phase == self.decimation:
                self._phase = 0
                xs[j] = sim.x
                vs[j] = sim.v
                at[j] = done
                j += 1
        if load is not None and n > 0:
            self.air_m += aerodynamic_wind(sim.u) * self._V * self.time_step * n
            self._cache[1] += n
        k = len(self.stations)
        if not n_samples:
            # no sample in these steps (most calls: the runtime's sampler advances a step
            # or two at a time, the sensors sample every few): nothing to measure, alarm
            # or keep, and no noise drawn (an empty draw leaves the generator as it is)
            return MonitorOutput(SensorBatch(_NO_TIMES, np.zeros((0, k)), self.names,
                                             self.noise.variance), [])
        times = t0_s + at * self.time_step
        true = self._acc.accel_many(xs, vs, sim.u, None if load is None else load[at],
                                    None if damp is None else damp[at]) \
            if k and n_samples else np.zeros((n_samples, k))
        meas = self.noise.measure(true) if k else true
        peaks = np.max(np.abs(meas), axis=1).tolist() if k else [0.0] * n_samples
        for t, peak in zip(times.tolist(), peaks):
            ch = self.alarm.update(t, peak, galloping, amplitude_m)
            if ch is not None:
                changes.append(ch)
        self._store(meas)
        batch = SensorBatch(times, meas, self.names, self.noise.variance)
        return MonitorOutput(batch, changes)

    def _store(self, meas):
        m, cap = len(meas), len(self._buf)
        if m == 0 or not self.stations:
            return
        if m >= cap:
            self._buf[:] = meas[-cap:]
            self._nbuf = cap * (self._nbuf // cap + 2)  # full, oldest at index 0
            return
        i = self._nbuf % cap
        first = min(m, cap - i)
        self._buf[i:i + first] = meas[:first]
        self._buf[:m - first] = meas[first:]
        self._nbuf += m

    # --- on demand --------------------------------------------------------------------------
    def history(self) -> np.ndarray:
        """The kept samples in time order, shape (m, n_sensors) [m/s^2]."""
        cap = len(self._buf)
        if self._nbuf < cap:
            return self._buf[:self._nbuf].copy()
        i = self._nbuf % cap
        return np.concatenate([self._buf[i:], self._buf[:i]])

    def psd(self, name: str = 'mid', segment_s: float | None = None):
        """Welch PSD of sensor ``name`` over the kept window: (f [Hz], S [(m/s^2)^2/Hz])."""
        if name not in self.names:
            raise MonitoringError(f'no sensor named {name!r}; sensors: {list(self.names)}')
        x = self.history()[:, self.names.index(name)]
        return welch_psd(x, self.rate, segment_s)

    @property
    def level(self):
        return self.alarm.level

    @property
    def mid_index(self) -> int:
        """Index of the sensor nearest mid-span (the one the view draws and the PSD is of)."""
        return self._mid

    def frame_extra(self, with_psd: bool = False,
                    segment_s: float | None = None) -> FrameExtra:
        """The monitoring row of a frame (what the Rerun view draws,
        msgs_adapter.rerun.monitoring): the latest reading of the sensor nearest mid-span,
        the alarm's thresholds and level and, if with_psd and enough samples are kept,
        the mid sensor's PSD."""
        out = FrameExtra(accel_warn_mps2=self.alarm.p.accel_warn,
                         accel_error_mps2=self.alarm.p.accel_error, alarm_level=self.alarm.level)
        if not self.stations or self._nbuf == 0:
            return out
        k = self._mid
        cap = len(self._buf)
        out.accel_mid_mps2 = float(self._buf[(self._nbuf - 1) % cap, k])
        if with_psd and min(self._nbuf, cap) >= 64:
            f, S = welch_psd(self.history()[:, k], self.rate, segment_s)
            out.psd = Psd(f, S)
        return out


def psd_of(x, fs: float, segment_s: float | None = None):
    """The PSD of readings ``x`` at ``fs`` [Hz] as the live monitor computes it
    (``frame_extra``), or None where there are too few samples (the view of an older
    recording rebuilds its PSD frames with it)."""
    try:
        f, S = welch_psd(np.asarray(x, dtype=float), fs, segment_s)
    except SpectrumError:
        return None
    return Psd(f, S)


__all__ = ['PSD_EVERY', 'AlarmChange', 'Monitor', 'MonitorOutput', 'MonitoringConfig',
           'SensorBatch', 'station_fraction', 'station_name']
