"""The calibrated twin: the design model updated from a bridge's identified modes, and
its whole bifurcation diagram forecast with bands (issue 32; docs/calibration.md).

Layer: beside ``bridge_sim.analysis`` and ``sim``; imports the physics (modes, MSM) and
the identification's results, never ROS, MCAP or a file (the CLI reads and writes).

API
---
Observations (``observations``)::

    Observation(wind_m_per_s, frequency_hz, frequency_std_hz, damping_ratio,
                damping_ratio_std, shape, channels, stations_m, duration_s, start_s=0.0,
                overlap=1.0)
        # one identified mode in one window; stations_m: each channel's position from the
        # left tower [m] or None (unknown: matched by frequency alone); overlap: windows'
        # worth of data shared with the record's other windows (its variances x overlap)
    observations_from_windows(windows, stations_m=None) -> list[Observation]
        # from identification WindowResults (one record's: overlap is computed among
        # them); stations_m {channel: m}; windows with no wind left out

Calibration (``fit``)::

    calibrate(design: BridgeParams, observations, *, free=DEFAULT_FREE, priors=None,
              progress=None) -> Calibration
        # free: bridge-file names (DEFAULT_FREE: eta_b, ce_b, eta_c, EbIb, EcAc, A1);
        # priors {name: relative std} over DEFAULT_PRIOR; progress(stage, done, total)
    Calibration
        .parameters      {name: (value, std)}  in the bridge file's units
        .covariance      ndarray (len(free), len(free)), units of the parameters, order .free
        .log_covariance  the same of ln|parameter| (what the fit and the sampling use)
        .free, .design, .params (the calibrated BridgeParams)
        .informed        {name: bool}: posterior std < INFORMED_RATIO (0.7) x prior std
        .information_ratio {name: posterior std / prior std}
        .matches         (Match: observation, mode, frequency_hz, damping_ratio, mac,
                          frequency_residual, damping_residual [sigmas]), ...
        .misfits         (Misfit: kind 'unmodelled mode' | 'residual', quantity, mode,
                          frequency_hz, windows, chi2, message), ...
        .chi2, .dof, .notes, .to_dict()
        .inflation       the covariance's factor for a poor fit (chi2 / 2n; 1: none)
        .warnings        what makes the bands less sure than they look: a poor fit, a
                         prior-data conflict (a free parameter > 3 prior stds away)
        .sampled         ((name, prior rel. std), ...): A3, A5 when not freed: held in
                         the fit, sampled from their prior by the forecast
        .forecast(winds_m_per_s=None, *, samples=400, confidence=0.90, seed=0,
                  progress=None) -> TwinForecast

Forecast (``forecast``)::

    TwinForecast(parameters, critical_wind: Band, fold_wind: Band,
                 amplitudes: ((wind, Band), ...), jump: Band, mode, bifurcation, ...)
    Band(value, low, high, share)    # value at the calibrated parameters, band: quantiles
                                     # of the samples holding it, share: their fraction
    .to_dict() -> {'parameters': {NAME: {value, std}},
                   'critical_wind_m_per_s': {value, low, high},
                   'fold_wind_m_per_s': {value, low, high},   # U* (subcritical) or the
                                                              # fold above Uc; null: none
                   'amplitude_m': [{wind_m_per_s, value, low, high, share,  # a+ [m]:
                                    unstable: {value, low, high, share}}],  # stable, a-
                   'mode': 'antisymmetric 1', 'bifurcation': one of msm.KINDS,
                   'jump_m': {value, low, high, wind_m_per_s},  # a+ at Uc
                   'notes': [...],  # what the bands do not hold (.notes): the fit's
                                    # warnings, a far extrapolation, windows past Uc
                   'method': {...}}
    .describe() -> str

Live (``live``)::

    LiveTwin(design, *, source='', free=DEFAULT_FREE, priors=None, samples=400,
             confidence=0.90, seed=0)
        .update(windows, stations_m=None, *, rms_mps2=None, wind_m_per_s=None) -> dict
        # recalibrated from every window so far; the 'bridge-sim-twin/1' document (the
        # monitor's monitor/twin); a failure keeps the last forecast, 'stale', and why

Every refusal is a ``CalibrationError`` (an AnalysisError: one line, what is wrong).
"""
from .fit import INFORMED_RATIO, Calibration, Match, Misfit, calibrate
from .forecast import Band, TwinForecast
from .model import DEFAULT_FREE, DEFAULT_PRIOR, FREEABLE
from .observations import CalibrationError, Observation, observations_from_windows

__all__ = ['DEFAULT_FREE', 'DEFAULT_PRIOR', 'FREEABLE', 'INFORMED_RATIO', 'Band',
           'Calibration', 'CalibrationError', 'Match', 'Misfit', 'Observation',
           'TwinForecast', 'calibrate', 'observations_from_windows']
