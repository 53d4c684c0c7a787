"""Monitoring entities: virtual-sensor acceleration with alarm thresholds, the alarm level
as a state timeline, and the acceleration's power spectral density (issue 16).

Drawn only from what a ``Frame.extra`` carries, and only once it carries it:

- ``accel_mid_mps2`` (float): vertical acceleration at mid-span [m/s²], on
  ``sensors/acceleration`` with the thresholds ``accel_warn_mps2`` and
  ``accel_error_mps2`` [m/s²] (when given) as the edges of their bands (±warn, ±error);
- ``alarm_level`` ('ok' | 'warn' | 'error'): ``sensors/alarm``, a StateChange per change;
- ``psd`` ({'f_hz': ndarray (k,), 'psd': ndarray (k,)}, [Hz], [(m/s²)²/Hz]): ``spectrum``,
  a line on a 2D canvas with a log10 PSD axis, the bridge's natural frequencies marked.
"""
from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge_sim.sim.frame import FrameExtra
from bridge_sim.sim.severity import Severity

from .common import C_AXES, C_ERROR, C_FD, C_MARK, C_OK, C_WARN, ui
from .diagram import dashes, log_axes, nice_step

ACCEL = 'sensors/acceleration'
ALARM = 'sensors/alarm'
PSD = 'spectrum'

ALARM_LEVELS = tuple(s.label for s in Severity)
ACCEL_SERIES = ('mid-span acceleration [m/s²]', 'warn +', 'warn -', 'error +', 'error -')

PSD_W, PSD_H = 100.0, 60.0
PSD_BOUNDS = rrb.VisualBounds2D(x_range=[-13.0, PSD_W + 6.0], y_range=[-PSD_H - 9.0, 13.0])
PSD_DECADES = 8  # at most this many decades below the peak are drawn


def _short_label(label: str) -> str:
    """'antisymmetric 1' -> 'A1', 'symmetric 2' -> 'S2' (other labels unchanged)."""
    kind, _, n = label.partition(' ')
    return {'antisymmetric': 'A', 'symmetric': 'S'}.get(kind, kind + ' ') + n


class MonitoringView:
    """Logs the sensor entities of frames that carry them (see the module docstring).

    ``natural_frequencies``: {label: f [Hz]} marked on the PSD, or a callable returning
    it (called once, at the first PSD).
    """

    def __init__(self, natural_frequencies):
        self._modes = natural_frequencies
        self.active = False
        self._alarm = None
        self._psd_key = None
        self._canvas = None  # (f_max, log10 top, decades)
        self.psd_problem = None

    def frame(self, rec: rr.RecordingStream, extra: FrameExtra) -> bool:
        """Log what ``extra`` has; True the first time it had anything (send a layout)."""
        accel, level, psd = extra.accel_mid_mps2, extra.alarm_level, extra.psd
        if not extra.monitoring:
            return False
        first = not self.active
        if first:
            self._log_static(rec)
            self.active = True
        if accel is not None:
            warn = _num(extra.accel_warn_mps2)
            err = _num(extra.accel_error_mps2)
            rec.log(ACCEL, rr.Scalars([_num(accel), warn, -warn, err, -err]))
        if level is not None and Severity(level).label != self._alarm:
            self._alarm = Severity(level).label
            rec.log(ALARM, rr.StateChange(state=self._alarm))
        if psd is not None:
            self._log_psd(rec, psd)
        return first

    def _log_static(self, rec):
        rec.log(ACCEL, rr.SeriesLines(names=list(ACCEL_SERIES),
                                      colors=[C_FD, C_WARN, C_WARN, C_ERROR, C_ERROR],
                                      widths=[1.5, 1.0, 1.0, 1.0, 1.0]), static=True)
        rec.log(ALARM, rr.StateConfiguration(values=list(ALARM_LEVELS),
                                             labels=['OK', 'WARN', 'ERROR'],
                                             colors=[C_OK, C_WARN, C_ERROR]), static=True)

    # --- spectrum -----------------------------------------------------------------------
    def _log_psd(self, rec, psd):
        # a sink must not stop the node: a malformed PSD is skipped, said once in the log
        try:
            f = np.asarray(psd.f_hz, dtype=float)
            p = np.asarray(psd.psd, dtype=float)
        except (AttributeError, TypeError, ValueError):
            return self._bad_psd(rec, 'must be a Psd of two arrays, got '
                                 f'{type(psd).__name__}')
        if f.shape != p.shape or f.ndim != 1:
            return self._bad_psd(rec, 'f_hz and psd must be 1-D arrays of one length, got '
                                 f'shapes {f.shape} and {p.shape}')
        ok = np.isfinite(f) & np.isfinite(p) & (f > 0) & (p > 0)
        f, p = f[ok], p[ok]
        if f.size < 2:
            return
        key = (f.size, f[0], f[-1], float(p.sum()))
        if key == self._psd_key:
            return  # the same spectrum attached to another frame
        self._psd_key = key
        y = np.log10(p)
        top = math.ceil(float(y.max()))
        if self._canvas is None or f[-1] > self._canvas[0] * 1.0001 or top > self._canvas[1]:
            fmax = float(f[-1]) if self._canvas is None else max(self._canvas[0], float(f[-1]))
            top = top if self._canvas is None else max(top, self._canvas[1])
            low = max(math.floor(float(y.min())), top - PSD_DECADES)
            self._canvas = (fmax, top, max(top - low, 1))
            self._log_canvas(rec)
        fmax, top, dec = self._canvas
        sy = PSD_H / dec
        xy = np.column_stack([f * PSD_W / fmax, -np.clip(y - (top - dec), 0.0, dec) * sy])
        rec.log(f'{PSD}/line', rr.LineStrips2D(xy[None].astype(np.float32), colors=[C_FD],
                                               radii=[ui(1.5)], draw_order=20.0))

    def _bad_psd(self, rec, what: str) -> None:
        if not self.psd_problem:
            self.psd_problem = f'Frame.extra.psd {what}: not drawn'
            rec.log('log/events', rr.TextLog(self.psd_problem, level=rr.TextLogLevel.WARN))

    def _log_canvas(self, rec):
        fmax, top, dec = self._canvas
        sx, sy = PSD_W / fmax, PSD_H / dec
        step = max(1, round(nice_step(dec / 5)))
        y_ticks = np.arange(step, dec + 1e-9, step, dtype=float)
        log_axes(rec, f'{PSD}/axes', x_ticks=np.arange(0.0, fmax + 1e-9, nice_step(fmax / 6)),
                 x_scale=sx, y_ticks=y_ticks, y_scale=sy, x_title='frequency f [Hz]',
                 y_title='PSD [(m/s²)²/Hz]',
                 y_labels=[f'1e{int(top - dec + t)}' for t in y_ticks], width=PSD_W,
                 height=PSD_H)
        modes = self._modes() if callable(self._modes) else (self._modes or {})
        self._modes = modes
        marks, labels, guides = [], [], []
        inside = [(label, fn) for label, fn in sorted(modes.items(), key=lambda kv: kv[1])
                  if 0 < fn <= fmax]
        for i, (label, fn) in enumerate(inside):
            X = fn * sx
            # labels at three heights in turn: neighbouring modes do not overlap
            marks.append([X, -PSD_H * (0.88 - 0.08 * (i % 3))])
            labels.append(f'{_short_label(label)} {fn:.3g} Hz')
            guides += dashes(np.array([[X, 0.0], [X, -PSD_H]]), dash=1.0, gap=1.0)
        # static: the marks stay put while the line updates (a resized canvas re-logs them)
        rec.log(f'{PSD}/modes', rr.Points2D(np.array(marks).reshape(-1, 2), colors=[C_MARK],
                                            radii=[ui(3.0)], labels=labels, show_labels=True),
                static=True)
        rec.log(f'{PSD}/modes/guides', rr.LineStrips2D(guides, colors=[C_AXES],
                                                       radii=[ui(0.5)]), static=True)


def _num(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x if math.isfinite(x) else math.nan
