"""The early warning in Rerun: identified damping against mean wind, live (issue 21).

``EarlyWarningView(rec).update(result, outlook)`` after each window the monitor
identified (``bridge_sim.identification`` WindowResult and Outlook):

- ``early_warning/damping``: a 2D canvas (a plot view cannot take the wind as its x axis):
  every mode's damping ratio [%] against the window's mean wind [m/s], a point per window
  with its std as a vertical bar, the fitted line of each trend down to zero damping,
  the forecast critical wind and its band on the wind axis; redrawn on each update
  (a few dozen points), axes rescaled to what has been seen;
- ``early_warning/frequency`` and ``early_warning/damping_ratio``: scalar series on the
  sensor time (TIMELINE, the windows' end stamps), one series per tracked mode;
- ``early_warning/log``: one line per window and per forecast.
"""
from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .common import C_MARK, C_OK, C_UNSTABLE, C_WARN, TIMELINE, ui
from .diagram import log_axes, nice_ceil, nice_step

ROOT = 'early_warning'
W, H = 100.0, 60.0
BOUNDS = rrb.VisualBounds2D(x_range=[-13.0, W + 6.0], y_range=[-H - 9.0, 13.0])
PALETTE = [(80, 160, 230), (46, 204, 113), (231, 76, 60), (155, 89, 182), (241, 196, 15),
           (26, 188, 156), (230, 126, 34), (149, 165, 166)]


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Vertical(
        rrb.Spatial2DView(origin=f'{ROOT}/damping', name='damping against wind',
                          visual_bounds=BOUNDS),
        rrb.Horizontal(rrb.TimeSeriesView(origin=f'{ROOT}/damping_ratio', name='damping'),
                       rrb.TimeSeriesView(origin=f'{ROOT}/frequency', name='frequency')),
        rrb.TextLogView(origin=f'{ROOT}/log', name='monitor'), row_shares=[3, 2, 1]))


class EarlyWarningView:
    def __init__(self, rec: rr.RecordingStream, margin_warn_m_per_s: float = 5.0):
        self.rec = rec
        self.margin_warn = float(margin_warn_m_per_s)  # band low end - highest wind [m/s]
        self._scale = None

    def _warn(self, outlook) -> bool:
        """The monitor's rule: the lowest wind at which any mode may reach zero damping
        (the governing track's, cautions included) within the margin of the highest wind."""
        low = getattr(outlook, 'earliest_m_per_s', None)
        top = getattr(outlook, 'max_wind_m_per_s', None)
        if low is None or top is None:
            fc = outlook.forecast
            return fc is not None and fc.low_m_per_s - fc.max_wind_m_per_s < self.margin_warn
        return low - top < self.margin_warn

    def update(self, result, outlook) -> None:
        """Draw one monitor update (result None: the window failed; outlook may be None)."""
        rec = self.rec
        if result is not None:
            rec.set_time(TIMELINE, timestamp=np.datetime64(int(round(result.end_s * 1e9)),
                                                           'ns'))
            for m in result.modes:
                key = f'{m.frequency_hz:.3f}Hz'
                rec.log(f'{ROOT}/frequency/{key}', rr.Scalars(m.frequency_hz))
                rec.log(f'{ROOT}/damping_ratio/{key}', rr.Scalars(m.damping_ratio))
            wind = 'none' if result.wind_m_per_s is None else f'{result.wind_m_per_s:.2f} m/s'
            rec.log(f'{ROOT}/log', rr.TextLog(
                f'window {result.start_s:.0f}-{result.end_s:.0f} s, wind {wind}: '
                + (', '.join(f'{m.frequency_hz:.4f} Hz {100 * m.damping_ratio:.2f} %'
                             for m in result.modes) or 'no mode'), level='INFO'))
        if outlook is None:
            return
        fc = outlook.forecast
        gov = getattr(outlook, 'governing', None)
        text = (f'forecast {fc.critical_wind_m_per_s:.1f} m/s [{fc.low_m_per_s:.1f}, '
                f'{fc.high_m_per_s:.1f}]' if fc is not None else f'{outlook.reason}')
        if gov is not None:  # the lowest wind any mode may reach zero damping (cautions too)
            text += (f'; warning on mode {gov.frequency_hz:.3g} Hz from '
                     f'{gov.earliest_m_per_s:.1f} m/s ({gov.status})')
        rec.log(f'{ROOT}/log', rr.TextLog(text, level='WARN' if self._warn(outlook)
                                          else 'INFO'))
        self._canvas(outlook)

    def _canvas(self, outlook) -> None:
        trends = outlook.trends
        if not trends:
            return
        fc = outlook.forecast
        winds = [u for t in trends for u in t.winds]
        top_u = max(winds + [t.critical_wind_m_per_s or 0 for t in trends
                             if t.critical_wind_m_per_s is not None
                             and t.critical_wind_m_per_s < 3 * max(winds)])
        top_z = max(z + s for t in trends for z, s in zip(t.dampings, t.stds)) * 100
        u_max, z_max = nice_ceil(1.1 * top_u), nice_ceil(1.1 * max(top_z, 1e-3))
        sx, sy = W / u_max, H / z_max
        if self._scale != (u_max, z_max):  # the axes change only when the data outgrow them
            self._scale = (u_max, z_max)
            log_axes(self.rec, f'{ROOT}/damping/axes',
                     x_ticks=np.arange(0, u_max + 1e-9, nice_step(u_max / 5)), x_scale=sx,
                     y_ticks=np.arange(0, z_max + 1e-9, nice_step(z_max / 5)), y_scale=sy,
                     x_title='mean wind [m/s]', y_title='damping ratio [%]')
        pts, cols, bars, lines, lcols = [], [], [], [], []
        for k, t in enumerate(trends):
            c = PALETTE[k % len(PALETTE)]
            for u, z, s in zip(t.winds, t.dampings, t.stds):
                pts.append([u * sx, -100 * z * sy])
                cols.append(c)
                bars.append([[u * sx, -100 * (z - s) * sy], [u * sx, -100 * (z + s) * sy]])
            if math.isfinite(t.slope) and math.isfinite(t.intercept):
                end = t.critical_wind_m_per_s if t.critical_wind_m_per_s is not None \
                    and t.critical_wind_m_per_s <= u_max else u_max
                us = np.array([0.0, end])
                zs = np.clip(100 * (t.intercept + t.slope * us), 0, z_max)
                lines.append(np.column_stack([us * sx, -zs * sy]))
                lcols.append(c)
        log = self.rec.log
        log(f'{ROOT}/damping/windows', rr.Points2D(pts, colors=cols, radii=ui(4.0),
                                                   labels=None))
        log(f'{ROOT}/damping/stds', rr.LineStrips2D(bars, colors=cols, radii=ui(1.0)))
        log(f'{ROOT}/damping/trends', rr.LineStrips2D(lines, colors=lcols, radii=ui(1.5)))
        if fc is not None and fc.critical_wind_m_per_s <= u_max:
            hi = min(fc.high_m_per_s, u_max)
            warn = self._warn(outlook)
            log(f'{ROOT}/damping/forecast', rr.LineStrips2D(
                [[[fc.low_m_per_s * sx, 0.0], [hi * sx, 0.0]]],
                colors=[C_WARN if warn else C_OK], radii=ui(5.0)))
            log(f'{ROOT}/damping/forecast/critical', rr.Points2D(
                [[fc.critical_wind_m_per_s * sx, 0.0]], colors=[C_UNSTABLE], radii=ui(6.0),
                labels=[f'Uc {fc.critical_wind_m_per_s:.1f} m/s'], show_labels=True))
        else:
            log(f'{ROOT}/damping/forecast', rr.Clear(recursive=True))
        log(f'{ROOT}/damping/now', rr.Points2D(
            [[max(winds) * sx, 0.0]], colors=[C_MARK], radii=ui(3.0),
            labels=['highest wind'], show_labels=True))
