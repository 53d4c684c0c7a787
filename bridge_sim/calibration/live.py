"""The calibrated twin live: recalibrated from every window a monitor has identified so
far, its forecast as one JSON document (schema 'bridge-sim-twin/1', the monitor's
``monitor/twin`` topic; docs/calibration.md 'Live').

    twin = LiveTwin(design, source='design.yaml')
    doc = twin.update(windows, stations_m, rms_mps2=...)   # slow (about 1 s): a worker
    twin.doc                                                # the last document
    twin.forecast                                           # the last TwinForecast or None

Pure of ROS: the monitor node calls ``update`` in its worker thread and publishes ``doc``.
A calibration that fails (too few winds yet, no mode matching the model, a posterior too
wide) keeps the last forecast, marked ``stale``, and says why in ``reason``; before any
success ``forecast`` is null and ``reason`` says why.
"""
from __future__ import annotations

import math
import time

import numpy as np

from bridge_sim.calibration import model as M
from bridge_sim.calibration.fit import calibrate
from bridge_sim.calibration.forecast import default_winds, outcome
from bridge_sim.calibration.observations import CalibrationError, observations_from_windows
from bridge_sim.errors import BridgeSimError
from bridge_sim.io.output import finite_or_none
from bridge_sim.physics.model.params import BridgeParams

SCHEMA = 'bridge-sim-twin/1'
#: the a(U) diagram's winds: this many from below U* (or 0.7 Uc) to DIAGRAM_TOP x Uc,
#: with the forecast's default winds among them
DIAGRAM_POINTS = 24
DIAGRAM_TOP = 1.3


def diagram_winds(cal) -> list | None:
    """Winds [m/s] of the forecast's a+ / a-: a grid through the hysteresis range and
    past Uc (the diagram), the default winds included; None: the default winds (no Uc)."""
    central = outcome(cal.params, cal.mode_count, ())
    if not math.isfinite(central.uc):
        return None
    fold = central.fold
    low = 0.9 * fold if central.kind == 'subcritical' and math.isfinite(fold) \
        and fold < central.uc else 0.7 * central.uc
    grid = np.linspace(low, DIAGRAM_TOP * central.uc, DIAGRAM_POINTS)
    return sorted({round(float(u), 6) for u in (*grid, *default_winds(central)) if u > 0})


def deck_amplitude_m(rms_mps2: dict | None, frequency_hz: float | None) -> float | None:
    """The deck's amplitude [m] at the sensors: sqrt(2) x the largest channel's RMS
    acceleration / (2 pi f)^2, f the critical mode's frequency (a sinusoid's displacement
    amplitude; under buffeting, the size of the random response at rest). None without
    either. A lower bound when no sensor sits at the mode's antinode."""
    if not rms_mps2 or not frequency_hz or not frequency_hz > 0:
        return None
    top = max((v for v in rms_mps2.values() if v is not None and math.isfinite(v)),
              default=None)
    if top is None:
        return None
    return float(math.sqrt(2.0) * top / (2 * math.pi * frequency_hz) ** 2)


class LiveTwin:
    """See the module docstring. design: the design BridgeParams (CalibrationError if it
    is not an SI bridge); free, priors: as ``calibrate``; samples, confidence, seed: as
    ``Calibration.forecast``."""

    def __init__(self, design, *, source: str = '', free=M.DEFAULT_FREE, priors=None,
                 samples: int = 400, confidence: float = 0.90, seed: int = 0):
        if not isinstance(design, BridgeParams):
            raise CalibrationError(f'{source or "the design"}: a dimensionless bridge file '
                                   'cannot be calibrated; give an SI bridge file (bridge: '
                                   'with its geometry and coefficients)')
        self.fixed_notes = []
        if tuple(free) == M.DEFAULT_FREE:  # a design's zero (eta_c = 0) is left fixed
            free, self.fixed_notes = M.default_free(design)
        self.free, _ = M.check_free(design, free, priors)
        self.design, self.source, self.priors = design, source, priors
        self.samples, self.confidence, self.seed = samples, confidence, seed
        self.calibration = None
        self.forecast = None
        self.calibrated_windows = 0
        self.cpu_s = 0.0
        self.doc = self._doc(0, None, 'no window identified yet', None, None)

    def update(self, windows, stations_m=None, *, rms_mps2=None,
               wind_m_per_s=None) -> dict:
        """Recalibrate from ``windows`` (WindowResults, one stream: overlaps counted);
        stations_m {channel: m} or None; rms_mps2 {channel: RMS [m/s^2]} of the newest
        window and wind_m_per_s its mean wind (the operating point). The document."""
        t0 = time.thread_time()
        windows = list(windows)
        reason = None
        try:
            obs = observations_from_windows(windows, stations_m)
            if not obs:
                raise CalibrationError('no identified mode with a wind yet')
            cal = calibrate(self.design, obs, free=self.free, priors=self.priors)
            fc = cal.forecast(diagram_winds(cal), samples=self.samples,
                              confidence=self.confidence, seed=self.seed)
            self.calibration, self.forecast = cal, fc
            self.calibrated_windows = len(windows)
        except (CalibrationError, BridgeSimError) as exc:
            reason = str(exc)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            reason = f'the calibration failed: {type(exc).__name__}: {exc}'
        self.cpu_s += time.thread_time() - t0
        self.doc = self._doc(len(windows), stations_m, reason, rms_mps2, wind_m_per_s,
                             windows)
        return self.doc

    def _doc(self, n, stations_m, reason, rms, wind, windows=()) -> dict:
        cal, fc = self.calibration, self.forecast
        winds = sorted({round(float(w.wind_m_per_s), 3) for w in windows
                        if w.wind_m_per_s is not None})
        freq = None
        if cal is not None:
            try:
                freq = M.model_modes(cal.params, cal.mode_count)[fc.mode].frequency_hz
            except (CalibrationError, KeyError):
                freq = None
        amp = deck_amplitude_m(rms, freq)
        doc = {
            'schema': SCHEMA, 'design': self.source, 'windows': n,
            'calibrated_windows': self.calibrated_windows,
            'winds_m_per_s': winds,
            'max_wind_m_per_s': winds[-1] if winds else None,
            'stations': None if stations_m is None else dict(stations_m),
            'forecast': None if fc is None else fc.to_dict(),
            'reason': reason, 'stale': fc is not None and reason is not None,
            'critical_mode_frequency_hz': freq,
            'operating_point': {
                'wind_m_per_s': wind,
                'amplitude_m': amp if amp is not None else 0.0,
                'source': 'sensors' if amp is not None else 'at rest (no sensor RMS)'},
            'cpu_s': round(self.cpu_s, 3),
        }
        if cal is not None:
            d = cal.to_dict()
            doc['calibration'] = {k: d[k] for k in ('free', 'parameters', 'chi2', 'dof',
                                                    'misfits', 'notes')}
            doc['calibration']['notes'] = list(self.fixed_notes) + list(d['notes'])
            doc['calibration']['matches'] = len(cal.matches)
        else:
            doc['calibration'] = None
        return finite_or_none(doc)

    def critical_low_m_per_s(self) -> float | None:
        """The lower end of the twin's Uc band (its value where it has no band), or None
        (no forecast, or no Uc)."""
        if self.forecast is None:
            return None
        b = self.forecast.critical_wind
        x = b.low if b.low is not None else b.value
        return x if x is not None and math.isfinite(x) else None
