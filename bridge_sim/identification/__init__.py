"""Operational modal analysis and the galloping early warning, from the sensors alone.

Physics-free (numpy and scipy only): it works on any bridge's accelerometers and never
looks at the model's state. ``bridge_sim/identification/ruff.toml`` and
``tests/test_architecture.py`` keep it so.

API
---
Data (``record``)::

    Record(time_s (n,), acc (n, k) [m/s^2], channels, wind_time_s=None, wind_m_per_s=None)
    read_csv(path, *, time_column='time_s', wind_column='wind_m_per_s') -> Record
                                                # time [s or ISO], optional wind, one column
                                                # per sensor [m/s^2]
    prepare(record, *, resample=False, channels=None) -> Record
        # NaN / flat channels dropped, offsets (gravity) removed, repeats and unsorted
        # stamps fixed, gaps kept as NaN (skipped), uneven stamps refused or resampled;
        # Record.notes: one line per thing done; Record.fs [Hz]

Identification (``window``, ``ssi``)::

    identify_window(acc (n, k), fs, *, channels=None, fmin_hz=0.1, fmax_hz=None,
                    block_rows=None, max_order=60, blocks=10, start_s=0.0,
                    wind_m_per_s=None) -> WindowResult
    identify_record(record, window_s=None, *, progress=None, **options)
        -> (list[WindowResult], notes)
    WindowResult(start_s, end_s, wind_m_per_s, modes: tuple[Mode], notes, diagram)
    Mode(frequency_hz, damping_ratio, frequency_std_hz, damping_ratio_std, shape,
         channels, order, stable_orders)

Forecast (``forecast``)::

    forecast(windows, *, confidence=0.9, min_windows=3, min_range=0.15) -> Outlook
    Outlook(forecast: Forecast | None, reason: str | None, trends: tuple[Trend],
            cautions, tracks: tuple[TrackSummary], governing: Governing | None)
    .earliest_m_per_s    # the lowest wind at which any mode may reach zero damping
    track_modes(windows) -> list[Track]   # modes across windows by frequency and shape
    Forecast(critical_wind_m_per_s, low_m_per_s, high_m_per_s, mode_frequency_hz,
             windows_used, max_wind_m_per_s, margin_m_per_s, confidence)
    fit_trend(winds, dampings, stds, *, confidence=0.9, ...) -> Trend  # one mode

``to_dict()`` of WindowResult, Mode and Forecast gives the JSON of ``bridge-sim
identify``. Every user-facing error is an ``IdentificationError`` (a BridgeSimError).
Live (``live``)::

    SlidingWindows(window_s=, hop_s=, start_delay_s=0, max_windows=100, **forecast_opts)
    .add(channel, stamps_s, values); .add_wind(t_s, wind_m_per_s)
    .next_window() -> Window | None   # due windows on one grid; Window.identify(**opts)
    .accept(WindowResult | None, reason) -> Outlook   # the forecast on the kept windows

``bridge_sim.ros.monitor`` (``bridge-sim monitor``) runs it on a bridge's Imu topics.
"""
from .csvfile import read_csv
from .errors import IdentificationError
from .forecast import (
    Forecast,
    Governing,
    Outlook,
    TrackSummary,
    Trend,
    fit_trend,
    forecast,
)
from .record import Record, prepare
from .ssi import Diagram, Mode
from .tracking import Track, track_modes
from .window import WindowResult, identify_record, identify_window

__all__ = ['Diagram', 'Forecast', 'Governing', 'IdentificationError', 'Mode', 'Outlook',
           'Record', 'Track', 'TrackSummary', 'Trend', 'WindowResult', 'fit_trend',
           'forecast', 'identify_record', 'identify_window', 'prepare', 'read_csv',
           'track_modes']
