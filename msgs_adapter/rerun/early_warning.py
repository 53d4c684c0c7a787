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
- ``early_warning/log``: one line per window and per forecast;
- ``early_warning/twin`` (``update_twin(doc)``, a monitor/twin document, schema
  'bridge-sim-twin/1'): the calibrated twin's predicted bifurcation diagram a(U) on a
  2D canvas: rest (stable up to Uc, dashed past it), a+ (the stable cycle, solid) and
  a- (the unstable one, dashed) of the critical mode with their bands (thin edges and
  a bar at each forecast wind), Uc and the fold wind with their bands on the wind axis,
  and the operating point (the last window's mean wind, the deck's amplitude from the
  sensors, else at rest); redrawn at each recalibration. It draws what the document
  holds: no physics here.
"""
from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge_sim.io.paths import controls_escaped, plain

from .common import C_MARK, C_OK, C_STABLE, C_UNSTABLE, C_WARN, TIMELINE, ui
from .diagram import dashes, log_axes, nice_ceil, nice_step

ROOT = 'early_warning'
W, H = 100.0, 60.0
BOUNDS = rrb.VisualBounds2D(x_range=[-13.0, W + 6.0], y_range=[-H - 9.0, 13.0])
PALETTE = [(80, 160, 230), (46, 204, 113), (231, 76, 60), (155, 89, 182), (241, 196, 15),
           (26, 188, 156), (230, 126, 34), (149, 165, 166)]


C_BAND = (120, 120, 120)


def blueprint(twin: bool = False) -> rrb.Blueprint:
    """The view's layout; ``twin``: with the calibrated twin's diagram beside the
    damping canvas."""
    damping = rrb.Spatial2DView(origin=f'{ROOT}/damping', name='damping against wind',
                                visual_bounds=BOUNDS)
    top = damping if not twin else rrb.Horizontal(damping, rrb.Spatial2DView(
        origin=f'{ROOT}/twin', name='calibrated twin: a(U)', visual_bounds=BOUNDS))
    return rrb.Blueprint(rrb.Vertical(
        top,
        rrb.Horizontal(rrb.TimeSeriesView(origin=f'{ROOT}/damping_ratio', name='damping'),
                       rrb.TimeSeriesView(origin=f'{ROOT}/frequency', name='frequency')),
        rrb.TextLogView(origin=f'{ROOT}/log', name='monitor'), row_shares=[3, 2, 1]))


class EarlyWarningView:
    def __init__(self, rec: rr.RecordingStream, margin_warn_m_per_s: float = 5.0):
        self.rec = rec
        self.margin_warn = float(margin_warn_m_per_s)  # band low end - highest wind [m/s]
        self._scale = None
        self._twin_scale = None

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
        rec.log(f'{ROOT}/log', rr.TextLog(controls_escaped(text), level='WARN'
                                          if self._warn(outlook) else 'INFO'))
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

    # --- the calibrated twin ------------------------------------------------------------
    def update_twin(self, doc: dict) -> None:
        """Draw one monitor/twin document: the predicted a(U) with its bands and the
        operating point (module docstring); a document without a forecast logs why."""
        rec, log = self.rec, self.rec.log
        fc = doc.get('forecast')
        if not fc:
            log(f'{ROOT}/log', rr.TextLog(f"twin: none ({plain(doc.get('reason'), 300)})",
                                          level='INFO'))
            return
        uc, fold = fc['critical_wind_m_per_s'], fc['fold_wind_m_per_s']
        amps = fc.get('amplitude_m') or []
        op = doc.get('operating_point') or {}
        u_op, a_op = op.get('wind_m_per_s'), op.get('amplitude_m') or 0.0
        us = [r['wind_m_per_s'] for r in amps] + [x for x in (uc['value'], uc['high'], u_op)
                                                  if x is not None]
        tops = [x for r in amps for x in (r['value'], r['high']) if x is not None]
        if not us:
            return
        u_max = nice_ceil(1.05 * max(us))
        a_max = nice_ceil(1.1 * max(tops + [a_op, 1e-3]))
        sx, sy = W / u_max, H / a_max
        if self._twin_scale != (u_max, a_max):
            self._twin_scale = (u_max, a_max)
            log_axes(rec, f'{ROOT}/twin/axes',
                     x_ticks=np.arange(0, u_max + 1e-9, nice_step(u_max / 5)), x_scale=sx,
                     y_ticks=np.arange(0, a_max + 1e-9, nice_step(a_max / 5))[1:],
                     y_scale=sy, x_title='mean wind U [m/s]',
                     y_title='limit-cycle amplitude a [m]')

        def xy(u, a):
            return [min(u, u_max) * sx, -min(a, a_max) * sy]

        def runs(key, sub=None):  # consecutive winds where the quantity exists
            out, cur = [], []
            for r in amps:
                v = r.get(sub) if sub else r
                x = None if v is None else v.get(key)
                if x is None:
                    if len(cur) > 1:
                        out.append(np.array(cur))
                    cur = []
                else:
                    cur.append(xy(r['wind_m_per_s'], x))
            if len(cur) > 1:
                out.append(np.array(cur))
            return out

        u_c = uc['value']
        rest = [np.array([[0.0, 0.0], xy(u_c, 0.0)])] if u_c is not None else []
        log(f'{ROOT}/twin/rest', rr.LineStrips2D(rest, colors=[C_STABLE], radii=ui(2.0)))
        log(f'{ROOT}/twin/rest_unstable', rr.LineStrips2D(
            dashes(np.array([xy(u_c, 0.0), [W, 0.0]])) if u_c is not None else [],
            colors=[C_UNSTABLE], radii=ui(1.5)))
        log(f'{ROOT}/twin/a_plus', rr.LineStrips2D(runs('value'), colors=[C_STABLE],
                                                   radii=ui(2.0)))
        log(f'{ROOT}/twin/a_minus', rr.LineStrips2D(
            [d for r in runs('value', 'unstable') for d in dashes(r)], colors=[C_UNSTABLE],
            radii=ui(1.5)))
        edges = runs('low') + runs('high') + runs('low', 'unstable') + \
            runs('high', 'unstable')
        bars = [[xy(r['wind_m_per_s'], b['low']), xy(r['wind_m_per_s'], b['high'])]
                for r in amps for b in (r, r.get('unstable') or {})
                if b.get('low') is not None and b.get('high') is not None]
        log(f'{ROOT}/twin/band', rr.LineStrips2D(edges + bars, colors=[C_BAND],
                                                 radii=ui(0.75)))
        marks, labels, spans = [], [], []
        for name, b in (('Uc', uc), ('U*' if fc['bifurcation'] == 'subcritical' else 'fold',
                                     fold)):
            if b['value'] is None:
                continue
            marks.append(xy(b['value'], 0.0))
            labels.append(f"{name} {b['value']:.1f} m/s")
            if b['low'] is not None:
                spans.append([xy(b['low'], 0.0), xy(b['high'], 0.0)])
        warn = self._twin_warns(doc)
        log(f'{ROOT}/twin/bands', rr.LineStrips2D(spans, colors=[C_WARN if warn else C_OK],
                                                  radii=ui(5.0)))
        log(f'{ROOT}/twin/markers', rr.Points2D(marks, colors=[C_MARK], radii=ui(5.0),
                                                labels=labels, show_labels=True))
        if u_op is not None:
            src = op.get('source') or ''
            log(f'{ROOT}/twin/now', rr.Points2D(
                [xy(u_op, a_op)], colors=[C_WARN], radii=ui(6.0),
                labels=[f'now {u_op:.1f} m/s, {a_op:.3g} m ({src})'], show_labels=True))
        band = '' if uc['low'] is None else f" [{uc['low']:.1f}, {uc['high']:.1f}]"
        fold_text = 'none' if fold['value'] is None else f"{fold['value']:.1f} m/s"
        log(f'{ROOT}/log', rr.TextLog(
            f"twin: Uc {u_c:.1f} m/s{band} ({fc['mode']}, {fc['bifurcation']}), fold "
            f"{fold_text}, from {doc.get('calibrated_windows')} window(s)"
            + (f"; now: {plain(doc['reason'], 300)}" if doc.get('reason') else ''),
            level='WARN' if warn else 'INFO'))

    def _twin_warns(self, doc) -> bool:
        """The monitor's rule for the twin: its Uc band's lower end within the margin of
        the highest wind seen."""
        fc, top = doc.get('forecast'), doc.get('max_wind_m_per_s')
        if not fc or top is None:
            return False
        b = fc['critical_wind_m_per_s']
        low = b['low'] if b['low'] is not None else b['value']
        return low is not None and low - top < self.margin_warn
