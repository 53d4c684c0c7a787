"""The Rerun view of the bridge: a live sink, a recording converter and viewer start-up.

Everything here logs to a ``rerun.RecordingStream`` passed in by the caller, never to
Rerun's global recording (``rr.log``), so two streams can coexist in one process.

Entities (all lengths in metres, wind in m/s; 3D: x along the span, y = 0, z up):

- ``bridge/towers``, ``bridge/rest`` (static): towers at x = 0 and x = l, deck and cable
  at rest (the cable a parabola of sag ``params.sag`` hanging from the tower tops).
- ``bridge/deck`` (per frame): the deck line (x, 0, z * exaggeration).
- ``bridge/cable`` (per frame): cable and hangers, displaced with the deck (the model's
  hangers are inextensible, so cable and deck share one displacement).
- ``series/wind`` (U), ``series/amplitude`` (FD modal amplitude, MSM amplitude, steady
  a+ at the current wind), ``series/displacement`` (midspan, quarter span), per frame:
  time series, one entity per plot and one named instance per series (``SERIES``).
- ``bifurcation/...`` (static): the MSM bifurcation diagram a(U) drawn as a 2D plot with
  its own axes (a Rerun plot view cannot take wind as its x axis): stable branches solid,
  unstable ones dashed, markers at Uc and U*. Per frame: ``bifurcation/operating_point``
  (FD and MSM amplitude at the current wind) and ``bifurcation/trail`` (the path of the FD
  point, over the whole run or the last ``trail_s`` seconds, so a hysteresis loop is
  drawn as it happens).
- ``log/events``: ``Event``s as TextLog lines with levels.

Time: one timeline, ``sim_time``, an absolute timestamp (the frames' epoch-anchored
``stamp_ns``).
"""
from __future__ import annotations

import atexit
import collections
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from urllib.parse import quote

import numpy as np
import rerun.blueprint as rrb

import rerun as rr
from bridge_sim.errors import BridgeSimError
from bridge_sim.sim import topics
from bridge_sim.sim.frame import Event, Frame

TIMELINE = 'sim_time'

# The bifurcation diagram is drawn on a fixed canvas (plot units, not metres) so that the
# blueprint's visual bounds do not depend on the bridge: U in [0, U_max] maps to
# [0, PLOT_W], a in [0, a_max] to [0, PLOT_H]; Rerun's 2D y axis points down, hence -a.
PLOT_W = 100.0
PLOT_H = 60.0
DIAGRAM_BOUNDS = rrb.VisualBounds2D(x_range=[-13.0, PLOT_W + 6.0], y_range=[-PLOT_H - 9.0, 13.0])

# The operating point's trail keeps a point only where the path has moved TRAIL_STEP plot
# units (of 100 x 60) from the last one kept, and is logged only when it changes, so a
# loop costs a few hundred points whatever the frame rate; past TRAIL_MAX points every
# other one is dropped (a whole-run trail stays bounded).
TRAIL_STEP = 0.6
TRAIL_MAX = 2000
N_HANGERS = 24

LEVELS = {
    'info': rr.TextLogLevel.INFO,
    'warn': rr.TextLogLevel.WARN,
    'warning': rr.TextLogLevel.WARN,
    'error': rr.TextLogLevel.ERROR,
    'debug': rr.TextLogLevel.DEBUG,
}

# colours (RGB)
C_DECK = (80, 160, 230)
C_CABLE = (220, 80, 70)
C_TOWER = (190, 190, 190)
C_REST = (90, 90, 90)
C_WIND = (52, 152, 219)
C_FD = (243, 156, 18)
C_MSM = (46, 204, 113)
C_STEADY = (180, 120, 220)
C_MID = (149, 165, 166)
C_QUARTER = (231, 76, 60)
C_STABLE = (80, 160, 230)
C_UNSTABLE = (231, 76, 60)
C_AXES = (200, 200, 200)
C_MARK = (241, 196, 15)


# entity, series names, colours, widths; the order is the order of values in frame()
SERIES = (
    ('series/wind', ['wind speed U [m/s]'], [C_WIND], [2.0]),
    # FD drawn wider than MSM: where they agree (most of the time) both stay visible
    ('series/amplitude', ['FD modal amplitude [m]', 'MSM amplitude [m]',
                          'steady a+ at this wind [m]'], [C_FD, C_MSM, C_STEADY], [3.5, 1.5, 1.5]),
    ('series/displacement', ['midspan [m]', 'quarter span [m]'], [C_MID, C_QUARTER],
     [1.5, 1.5]),
)


class ViewerError(BridgeSimError, ValueError):
    """A Rerun viewer or recording cannot be set up as asked, or an input is unusable."""


def _ui(points: float) -> float:
    """A radius in UI points (Rerun's convention: negative)."""
    return float(rr.components.Radius.ui_points(points))


# --- the live sink ------------------------------------------------------------------------
class RerunSink:
    """Draws ``Frame``s and ``Event``s into a Rerun recording (implements ``Sink``).

    Parameters
    ----------
    rec : rr.RecordingStream
        Where to log (from ``start_viewer`` or any stream the caller made).
    params : BridgeParams
        The bridge (span, sag, ...), SI units.
    msm : ModalMSM
        MSM analysis of the critical mode: its branches are the bifurcation diagram.
    exaggeration : float
        Factor applied to the deck (and cable) displacement in the 3D view only; 1 is true
        scale. Shown in the deck's label and the 3D view's name. Time series stay in m.
    trail_s : float or None
        Length of the operating point's trail on the bifurcation diagram [s of simulated
        time]; None (default) keeps the whole run.
    send_blueprint : bool
        Send ``default_blueprint(...)`` to the stream on construction.
    """

    def __init__(self, rec: rr.RecordingStream, params, msm, *, exaggeration: float = 1.0,
                 trail_s: float | None = None, send_blueprint: bool = True):
        if not isinstance(rec, rr.RecordingStream):
            raise ViewerError(f'rec must be a rerun.RecordingStream, got {type(rec).__name__}')
        checks = [('exaggeration', exaggeration)] + ([] if trail_s is None else [
            ('trail_s', trail_s)])
        for name, value in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ViewerError(f'{name} must be a positive finite number, got {value!r}')
        self.rec = rec
        self.params = params
        self.msm = msm
        self.exaggeration = float(exaggeration)
        self.trail_s = None if trail_s is None else float(trail_s)
        self.frames = 0
        self.events = 0
        self._closed = False
        self._span = float(params.span)
        self._trail = collections.deque()  # (stamp_ns, X, Y) in plot units
        self._trail_ns = None if trail_s is None else int(self.trail_s * 1e9)
        self._grid_key = None
        self.diagram = BifurcationDiagram(params, msm)
        self._log_static()
        if send_blueprint:
            rec.send_blueprint(default_blueprint(exaggeration=self.exaggeration,
                                                 span=self._span))

    # static context, once
    def _log_static(self):
        rec, p = self.rec, self.params
        log = rec.log
        l, sag = self._span, float(p.sag)
        self._clearance = max(2.0, 0.01 * l)  # cable at midspan, above the deck [m]
        top = self._clearance + sag
        foot = -0.12 * l
        log('bridge', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log('bridge/towers', rr.LineStrips3D(
            [[[0.0, 0.0, foot], [0.0, 0.0, top]], [[l, 0.0, foot], [l, 0.0, top]]],
            colors=[C_TOWER], radii=[_ui(4.0)]), static=True)
        xs = np.linspace(0.0, l, 97)
        rest_deck = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
        rest_cable = np.column_stack([xs, np.zeros_like(xs), self._cable_rest_z(xs)])
        log('bridge/rest', rr.LineStrips3D([rest_deck, rest_cable], colors=[C_REST],
                                           radii=[_ui(0.75)]), static=True)
        if self.exaggeration == 1.0:
            deck_label = 'deck (true scale)'
        else:
            deck_label = f'deck (displacement x{self.exaggeration:g})'
        log('bridge/deck', rr.LineStrips3D.from_fields(
            colors=[C_DECK], radii=[_ui(3.0)], labels=[deck_label], show_labels=True),
            static=True)
        log('bridge/cable', rr.LineStrips3D.from_fields(colors=[C_CABLE], radii=[_ui(1.5)]),
            static=True)

        # One entity per plot, one instance per series: a log call costs about 25-50 us
        # whatever its size, so six series in three calls.
        for path, names, colors, widths in SERIES:
            log(path, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True)

        self.diagram.log_static(rec)
        log('bifurcation/operating_point', rr.Points2D.from_fields(
            colors=[C_FD, C_MSM], radii=[_ui(6.0), _ui(4.0)], labels=['FD', 'MSM'],
            show_labels=True, draw_order=[30.0]), static=True)
        log('bifurcation/trail', rr.LineStrips2D.from_fields(
            colors=[C_FD], radii=[_ui(1.5)], draw_order=20.0), static=True)

    def _cable_rest_z(self, x):
        """Cable at rest: a parabola through the tower tops, sag params.sag [m]."""
        s = 2.0 * np.asarray(x, dtype=float) / self._span - 1.0
        return self._clearance + float(self.params.sag) * s * s

    def _grid(self, x):
        """Per-grid constants, recomputed only when the frames' x grid changes."""
        key = (len(x), float(x[0]), float(x[-1]))
        if key != self._grid_key:
            self._grid_key = key
            n = len(x)
            hangers = set(np.linspace(0, n - 1, N_HANGERS + 2).round().astype(int)[1:-1])
            # the cable strip visits node i, and at a hanger node goes down to the deck and
            # back up: src[k] is the deck node of strip point k, rest[k] its offset above
            src, rest = [], []
            zc = self._cable_rest_z(x)
            for i in range(n):
                src.append(i)
                rest.append(zc[i])
                if i in hangers:
                    src += [i, i]
                    rest += [0.0, zc[i]]
            self._cable_src = np.array(src)
            self._cable_rest = np.array(rest, dtype=np.float32)
            self._probes = [_probe(x, f * self._span) for f in (0.5, 0.25)]
        return self._cable_rest

    # Sink protocol
    def frame(self, frame: Frame) -> None:
        """Log one publish tick: 8 log calls, about 0.3-0.6 ms (tests measure it)."""
        if self._closed:
            return
        rec = self.rec
        log = rec.log
        rec.set_time(TIMELINE, timestamp=np.datetime64(int(frame.stamp_ns), 'ns'))
        x = np.asarray(frame.x_m, dtype=np.float64)
        z = np.asarray(frame.z_m, dtype=np.float64)
        cable_rest = self._grid(x)
        zs = z * self.exaggeration
        n = len(x)
        # (strips, points, 3) arrays take rerun's numpy fast path (no per-strip loop)
        deck = np.empty((1, n, 3), dtype=np.float32)
        deck[0, :, 0] = x
        deck[0, :, 1] = 0.0
        deck[0, :, 2] = zs
        log('bridge/deck', rr.LineStrips3D(deck))
        # Cable and hangers as ONE strip that dips from the cable to the deck and back at
        # each hanger: one log call instead of 25 strips (about 0.1 ms less per frame).
        cable = deck[0, self._cable_src]
        cable[:, 2] += cable_rest
        log('bridge/cable', rr.LineStrips3D(cable[None]))

        U = float(frame.wind_speed)
        a_fd = float(frame.modal_amplitude_m)
        a_msm = float(frame.msm_amplitude_m)
        log('series/wind', rr.Scalars(U))
        log('series/amplitude', rr.Scalars([a_fd, a_msm, float(frame.steady_amplitude_m)]))
        (im, wm), (iq, wq) = self._probes
        log('series/displacement', rr.Scalars([z[im] + wm * (z[im + 1] - z[im]),
                                               z[iq] + wq * (z[iq + 1] - z[iq])]))

        # the operating point needs both coordinates (a recording may lack the wind at first)
        if math.isfinite(U) and math.isfinite(a_fd):
            to_plot = self.diagram.to_plot
            pfd = to_plot(U, a_fd)
            pmsm = to_plot(U, a_msm) if math.isfinite(a_msm) else pfd
            log('bifurcation/operating_point', rr.Points2D([pfd, pmsm]))
            if self._trail_changed(int(frame.stamp_ns), pfd):
                pts = np.array([(px, py) for _, px, py in self._trail], dtype=np.float32)
                log('bifurcation/trail', rr.LineStrips2D(pts[None]))
        self.frames += 1

    def _trail_changed(self, stamp_ns: int, point) -> bool:
        """Update the trail with the FD point; True if it changed (then log it again)."""
        tr = self._trail
        changed = False
        if tr and stamp_ns < tr[-1][0]:
            tr.clear()  # time went backwards: a reset, or another recording
        if not tr or math.hypot(point[0] - tr[-1][1], point[1] - tr[-1][2]) >= TRAIL_STEP:
            tr.append((stamp_ns, point[0], point[1]))
            changed = True
        if self._trail_ns is not None:
            horizon = stamp_ns - self._trail_ns
            while len(tr) > 1 and tr[0][0] < horizon:
                tr.popleft()
                changed = True
        if len(tr) > TRAIL_MAX:
            last = tr[-1]
            kept = list(tr)[::2]
            self._trail = collections.deque(kept if kept[-1] is last else kept + [last])
        return changed

    def event(self, event: Event) -> None:
        if self._closed:
            return
        level = LEVELS.get(str(event.level).lower(), rr.TextLogLevel.INFO)
        self.rec.set_time(TIMELINE, timestamp=np.datetime64(int(event.stamp_ns), 'ns'))
        self.rec.log('log/events', rr.TextLog(str(event.text), level=level))
        self.events += 1

    def close(self) -> None:
        """Flush and disconnect the stream (the file is complete after this); idempotent."""
        if self._closed:
            return
        self._closed = True
        stop_viewer(self.rec)


def _probe(x, at: float):
    """(i, w) with value(at) = z[i] + w (z[i+1] - z[i]) on the grid x (linear)."""
    i = int(np.clip(np.searchsorted(x, at) - 1, 0, len(x) - 2))
    return i, float((at - x[i]) / (x[i + 1] - x[i]))


# --- bifurcation diagram ------------------------------------------------------------------
class BifurcationDiagram:
    """The MSM limit-cycle amplitudes a(U) [m] vs wind U [m/s], on a fixed 2D canvas."""

    def __init__(self, params, msm, n: int = 400):
        self.params, self.msm = params, msm
        l = float(params.span)
        self.Uc = float(msm.Uc)
        self.U_star = float(msm.U_star)
        self.U_max = 1.5 * self.Uc if math.isfinite(self.Uc) else 60.0
        U = np.linspace(0.0, self.U_max, n)
        if math.isfinite(self.U_star) and 0 < self.U_star < self.U_max:
            U = np.unique(np.concatenate([U, [self.U_star * (1 + 1e-9)]]))
        self.U = U
        upper = np.full(U.shape, np.nan)
        lower = np.full(U.shape, np.nan)
        up_stable = np.zeros(U.shape, bool)
        lo_stable = np.zeros(U.shape, bool)
        for i, Ui in enumerate(U):
            cyc = msm.cycles(float(params.u_from_U(Ui)))
            if cyc:
                upper[i], up_stable[i] = cyc[0].amplitude * l, cyc[0].stable
            if len(cyc) > 1:
                lower[i], lo_stable[i] = cyc[1].amplitude * l, cyc[1].stable
        self.upper, self.lower = upper, lower
        self.upper_stable, self.lower_stable = up_stable, lo_stable
        finite = upper[np.isfinite(upper)]
        top = float(finite.max()) if finite.size else 1.0
        self.a_max = _nice_ceil(1.1 * top)
        self.sx = PLOT_W / self.U_max
        self.sy = PLOT_H / self.a_max

    def to_plot(self, U: float, a: float):
        """Plot-canvas coordinates of (U [m/s], a [m]), clipped to the canvas."""
        X = min(max(U * self.sx, 0.0), PLOT_W * 1.02)
        Y = -min(max(a * self.sy, 0.0), PLOT_H * 1.05)
        return (X, Y)

    def _xy(self, U, a):
        return np.column_stack([np.asarray(U) * self.sx, -np.asarray(a) * self.sy])

    def _branch_pieces(self, a, stable):
        """Split a sampled branch into runs of equal stability: [(points, stable)]."""
        pieces = []
        ok = np.isfinite(a)
        i, n = 0, len(a)
        while i < n:
            if not ok[i]:
                i += 1
                continue
            j = i
            while j + 1 < n and ok[j + 1] and stable[j + 1] == stable[i]:
                j += 1
            pts = self._xy(self.U[i:j + 1], a[i:j + 1])
            pieces.append((pts, bool(stable[i])))
            i = j + 1
        return pieces

    def log_static(self, rec: rr.RecordingStream):
        log = rec.log
        solid, dashed = [], []
        # rest (a = 0): stable below Uc, unstable above
        uc_x = min(self.Uc, self.U_max) * self.sx if math.isfinite(self.Uc) else PLOT_W
        solid.append(np.array([[0.0, 0.0], [uc_x, 0.0]]))
        if uc_x < PLOT_W:
            dashed.extend(_dashes(np.array([[uc_x, 0.0], [PLOT_W, 0.0]])))
        pieces = self._branch_pieces(self.upper, self.upper_stable)
        pieces += self._branch_pieces(self.lower, self.lower_stable)
        # join the two branches where they are born together (at U*)
        if math.isfinite(self.U_star) and self.U_star < self.Uc:
            i = int(np.argmin(np.abs(self.U - self.U_star * (1 + 1e-9))))
            if np.isfinite(self.upper[i]):
                p = self._xy([self.U[i]], [self.upper[i]])
                pieces = [(np.vstack([p, pts]) if not st and len(pts) else pts, st)
                          for pts, st in pieces]
        for pts, st in pieces:
            if len(pts) < 2:
                continue
            if st:
                solid.append(pts)
            else:
                dashed.extend(_dashes(pts))
        log('bifurcation/branches/stable', rr.LineStrips2D(
            solid, colors=[C_STABLE], radii=[_ui(2.0)], draw_order=10.0), static=True)
        log('bifurcation/branches/unstable', rr.LineStrips2D(
            dashed, colors=[C_UNSTABLE], radii=[_ui(1.5)], draw_order=10.0), static=True)

        # axes, ticks and labels
        log('bifurcation/axes', rr.LineStrips2D(
            [[[0.0, 0.0], [PLOT_W, 0.0]], [[0.0, 0.0], [0.0, -PLOT_H]]],
            colors=[C_AXES], radii=[_ui(1.0)], draw_order=5.0), static=True)
        u_step = _nice_step(self.U_max / 6)
        a_step = _nice_step(self.a_max / 5)
        u_ticks = np.arange(0.0, self.U_max + 1e-9, u_step)
        a_ticks = np.arange(a_step, self.a_max + 1e-9, a_step)
        tick = 1.2
        marks = [[[X, 0.0], [X, tick]] for X in u_ticks * self.sx]
        marks += [[[0.0, Y], [-tick, Y]] for Y in -a_ticks * self.sy]
        log('bifurcation/axes/ticks', rr.LineStrips2D(marks, colors=[C_AXES],
                                                      radii=[_ui(1.0)]), static=True)
        log('bifurcation/axes/x_labels', rr.Points2D(
            [[X, tick + 2.5] for X in u_ticks * self.sx], radii=[_ui(0.1)],
            colors=[C_AXES], labels=[f'{u:g}' for u in u_ticks], show_labels=True),
            static=True)
        log('bifurcation/axes/y_labels', rr.Points2D(
            [[-tick - 4.5, Y] for Y in -a_ticks * self.sy], radii=[_ui(0.1)],
            colors=[C_AXES], labels=[f'{a:g}' for a in a_ticks], show_labels=True),
            static=True)
        log('bifurcation/axes/titles', rr.Points2D(
            [[PLOT_W * 0.5, tick + 7.5], [22.0, -PLOT_H - 5.0]], radii=[_ui(0.1)],
            colors=[C_AXES],
            labels=['wind speed U [m/s]', 'limit-cycle amplitude a [m]'], show_labels=True),
            static=True)

        # markers at Uc and U*, with guide lines
        marks, labels, guides = [], [], []
        if math.isfinite(self.Uc) and self.Uc <= self.U_max:
            a_c = self._a_plus_at(self.Uc)
            marks.append([self.Uc * self.sx, 0.0])
            labels.append(f'Uc = {self.Uc:.1f} m/s')
            if math.isfinite(a_c):
                guides.append([[self.Uc * self.sx, 0.0], [self.Uc * self.sx, -a_c * self.sy]])
        if math.isfinite(self.U_star) and self.U_star < self.Uc:
            a_s = self._a_plus_at(self.U_star * (1 + 1e-9))
            marks.append([self.U_star * self.sx, -a_s * self.sy if math.isfinite(a_s) else 0])
            labels.append(f'U* = {self.U_star:.1f} m/s')
            guides.append([[self.U_star * self.sx, 0.0],
                           [self.U_star * self.sx, -a_s * self.sy]])
        if marks:
            log('bifurcation/markers', rr.Points2D(
                marks, colors=[C_MARK], radii=[_ui(5.0)], labels=labels, show_labels=True,
                draw_order=[25.0]), static=True)
        if guides:
            g = [d for seg in guides for d in _dashes(np.array(seg), dash=1.0, gap=1.0)]
            log('bifurcation/markers/guides', rr.LineStrips2D(
                g, colors=[C_MARK], radii=[_ui(0.75)], draw_order=6.0), static=True)

    def _a_plus_at(self, U):
        cyc = self.msm.cycles(float(self.params.u_from_U(U)))
        return cyc[0].amplitude * float(self.params.span) if cyc else math.nan


def _nice_step(raw: float) -> float:
    if not raw > 0:
        return 1.0
    e = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 2.5, 5, 10):
        if raw <= m * e:
            return m * e
    return 10 * e


def _nice_ceil(x: float) -> float:
    step = _nice_step(x / 5)
    return step * math.ceil(x / step)


def _dashes(pts, dash: float = 1.6, gap: float = 1.0):
    """Split a polyline (plot units) into dashes of length ``dash`` with ``gap`` between."""
    pts = np.asarray(pts, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total <= 0:
        return []
    out = []
    start = 0.0
    while start < total:
        end = min(start + dash, total)
        ts = np.concatenate([[start], s[(s > start) & (s < end)], [end]])
        out.append(np.column_stack([np.interp(ts, s, pts[:, 0]), np.interp(ts, s, pts[:, 1])]))
        start += dash + gap
    return out


# --- blueprint ------------------------------------------------------------------------------
def default_blueprint(*, exaggeration: float = 1.0, span: float = 195.0,
                      follow: bool = True) -> rrb.Blueprint:
    """One screen: 3D deck and bifurcation diagram on top, time series and events below.

    ``span`` [m] places the 3D camera (an oblique view of the whole bridge). ``follow``:
    the time cursor follows the newest data (live runs; a recording opens at its end,
    with the whole hysteresis loop drawn); else it starts paused at the beginning.
    """
    scale = 'true scale' if exaggeration == 1.0 else f'displacement x{exaggeration:g}'
    l = float(span)
    deck = rrb.Spatial3DView(
        origin='bridge', name=f'Deck ({scale})',
        line_grid=rrb.LineGrid3D(visible=False),
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital,
                                       position=[0.28 * l, -0.64 * l, 0.16 * l],
                                       look_target=[0.5 * l, 0.0, 0.01 * l],
                                       eye_up=[0.0, 0.0, 1.0]),
    )
    diagram = rrb.Spatial2DView(origin='bifurcation', name='Bifurcation diagram a(U) (MSM)',
                                visual_bounds=DIAGRAM_BOUNDS)
    legend = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True)
    # the plots show the whole run (the viewer's default is a window around the cursor),
    # each on its own axis (linking to the global range would follow the time panel)
    whole = rrb.TimeAxis(link='Independent', view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()))
    amplitude = rrb.TimeSeriesView(origin='series/amplitude', name='Amplitude [m]',
                                   plot_legend=legend, axis_x=whole)
    displacement = rrb.TimeSeriesView(origin='series/displacement', name='Deck displacement [m]',
                                      plot_legend=legend, axis_x=whole)
    wind = rrb.TimeSeriesView(origin='series/wind', name='Wind speed [m/s]',
                              plot_legend=rrb.PlotLegend(visible=False), axis_x=whole)
    enc = rrb.encodings
    events = rrb.TextLogView(origin='log', name='Events', columns=rrb.TextLogColumns(
        timeline_columns=[enc.TimelineColumn(TIMELINE)],
        text_log_columns=[enc.TextLogColumn('LogLevel'), enc.TextLogColumn('Body'),
                          enc.TextLogColumn('EntityPath', visible=False)]))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(deck, diagram, column_shares=[3, 2]),
            rrb.Horizontal(
                rrb.Vertical(amplitude, displacement, row_shares=[3, 2]),
                rrb.Vertical(wind, events, row_shares=[1, 1]),
                column_shares=[3, 2],
            ),
            row_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, state='collapsed',
                      play_state='following' if follow else 'paused'),
        collapse_panels=True,
    )


# --- recordings -> frames ---------------------------------------------------------------------
# keys of the node's DiagnosticStatus values (bridge_sim.node), with fallbacks
_SIM_TIME_KEYS = ('sim_time [s]', 'sim_time_s', 'sim_time')
_WIND_KEYS = ('wind_speed [m/s]', 'wind_speed')
_ALARM_REGIMES = ('galloping', 'beyond single-mode theory')


_NUMBER = re.compile(r'[-+]?\d[\d.]*(?:[eE][-+]?\d+)?')


def _number(d: dict, keys) -> float | None:
    for key in keys:
        if key in d:
            try:
                value = float(d[key])
            except ValueError:
                return None
            return value if math.isfinite(value) else None
    return None


def _match(topic: str, name: str):
    """Namespace prefix of ``topic`` if it is ``name`` (relative) in some namespace."""
    if name.startswith('/'):
        return '' if topic == name or topic.endswith(name) else None
    if topic == name or topic == '/' + name:
        return '/'
    if topic.endswith('/' + name):
        return topic[: -len(name)]
    return None


def frames_from_messages(messages: Iterable, params, *, namespace: str | None = None,
                         msm=None) -> Iterator[Frame | Event]:
    """Rebuild the node's ``Frame``s (and ``Event``s) from recorded bridge topics.

    Parameters
    ----------
    messages : iterable
        Objects with ``topic``, ``type_name``, ``log_time_ns``, ``publish_time_ns``,
        ``data`` (CDR) and ``decode()`` (the rclpy message), in log-time order, e.g.
        ``msgs_adapter.mcap_io.read_messages(path)``.
    params : BridgeParams
        The bridge that was simulated (its span gives the x grid when only the
        displacement array was recorded; its MSM fills in what the recording lacks).
    namespace : str, optional
        The node's namespace ('/b1'). By default the first namespace in which a bridge
        topic appears; topics of other namespaces are skipped.
    msm : ModalMSM, optional
        The critical mode's MSM for ``params`` (computed when needed if not given).

    Yields
    ------
    Frame, one per publish tick, and Event, where /diagnostics reports a new 'regime'
    or a warn/error status (once per change of level or wording), and once (warn) if
    the recording's 'Uc [m/s]' is not that of ``params`` (the node ran another bridge).

    A tick is one deck sample (deck/points and/or deck/displacement with the same
    stamp); its stamp is the deck/points header stamp, else the /clock of that tick, else
    the log time. The node's scalar topics join the open tick until one of them repeats,
    so the order in which the node publishes within a tick does not matter. Scalars keep
    their last value across ticks; sim_time_s comes from the diagnostics' 'sim_time [s]'.

    The wind comes from the wind topic where it was recorded. Otherwise (the node's own
    recorder keeps only what the node publishes) from /diagnostics' 'wind_speed [m/s]',
    the wind the node applied, sampled at 1 Hz (wall) and on every regime change: frames
    between two samples are held back and get the wind interpolated linearly between
    them (``extra['wind'] == 'interpolated'``), so a fast run does not draw a staircase.
    Missing steady amplitude and regime are filled in from the MSM of ``params``.
    """
    conv = _Converter(params, namespace, msm)
    for m in messages:
        yield from conv.feed(m)
    yield from conv.finish()


class _Converter:
    """State of ``frames_from_messages``: the open tick, last values, held-back frames."""

    MAX_HELD = 5000  # frames held back waiting for a wind sample, at most

    def __init__(self, params, namespace, msm):
        self.params = params
        self.span = float(params.span)
        ns = None if namespace is None else '/' + namespace.strip('/') + '/'
        self.ns = '/' if ns == '//' else ns
        self._msm = msm
        self.values = {'modal': math.nan, 'msm': math.nan, 'steady': math.nan}
        self.wind = math.nan
        self.wind_topic = False  # a wind topic is in the recording: no interpolation
        self.wind_sample = None  # (stamp_ns, U) of the last diagnostics sample
        self.held: list[Frame] = []
        self.regime = None
        self.clock_ns = None
        self.offset_s = None
        self.offset_from = math.inf
        self.first_ns = None
        self.uc_checked = False
        self.problem = None
        self.tick = None

    def msm(self):
        if self._msm is None:
            from bridge_sim.physics.msm import critical_mode
            self._msm = critical_mode(self.params)
        return self._msm

    # --- dispatch -----------------------------------------------------------------------
    def feed(self, m) -> list:
        topic = m.topic
        if _match(topic, topics.DIAGNOSTICS) is not None:
            return self._diagnostics(m)
        if _match(topic, topics.CLOCK) is not None:
            return self._clock(m)
        for name, kind in _TOPIC_KINDS:
            prefix = _match(topic, name)
            if prefix is not None:
                if self.ns is None:
                    self.ns = prefix
                if prefix != self.ns:
                    return []
                msg = m.decode()
                if kind == 'wind':
                    return self._wind_msg(float(msg.data))
                if kind in ('points', 'disp'):
                    return self._deck(kind, msg, m)
                return self._scalar(kind, float(msg.data))
        return []

    def finish(self) -> list:
        out = self._close_tick()
        return out + self._release(self.held)

    # --- ticks --------------------------------------------------------------------------
    def _has_deck(self) -> bool:
        t = self.tick
        return t is not None and (t['z'] is not None or t['z_disp'] is not None)

    def _new_tick(self):
        self.tick = {'seen': set(), 'x': None, 'z': None, 'z_disp': None, 'stamp_ns': None,
                     'header': False}

    def _deck(self, kind, msg, m) -> list:
        from msgs_adapter.ros_msgs import displacement_from_msg, ns_from_time, points_from_msg

        out = []
        stamp = ns_from_time(msg.header.stamp) if kind == 'points' else None
        if self.tick is None:
            self._new_tick()
        t = self.tick
        new_stamp = stamp is not None and t['header'] and stamp != t['stamp_ns']
        if self._has_deck() and (kind in t['seen'] or new_stamp):
            out = self._close_tick()
            self._new_tick()
            t = self.tick
        if kind == 'points':
            t['x'], t['z'] = points_from_msg(msg)
            t['stamp_ns'], t['header'] = stamp, True
        else:
            t['z_disp'] = np.array(displacement_from_msg(msg), dtype=np.float64)
            if not t['header']:
                t['stamp_ns'] = self.clock_ns if self.clock_ns is not None else int(
                    m.log_time_ns)
        t['seen'].add(kind)
        return out

    def _scalar(self, kind, value) -> list:
        out = []
        if self.tick is None:
            self._new_tick()
        if self._has_deck() and kind in self.tick['seen']:
            out = self._close_tick()
            self._new_tick()
        self.values[kind] = value
        self.tick['seen'].add(kind)
        return out

    def _clock(self, m) -> list:
        from msgs_adapter.ros_msgs import ns_from_time

        self.clock_ns = ns_from_time(m.decode().clock)
        t = self.tick
        # the node publishes /clock after the deck in a tick: it dates an open tick that
        # has no header stamp (deck/displacement alone)
        if self._has_deck() and not t['header'] and 'clock' not in t['seen']:
            t['stamp_ns'] = self.clock_ns
            t['seen'].add('clock')
        return []

    def _close_tick(self) -> list:
        if not self._has_deck():
            return []
        t = self.tick
        self.tick = None
        z = t['z_disp'] if t['z_disp'] is not None else t['z']
        x = t['x'] if t['x'] is not None and len(t['x']) == len(z) else np.linspace(
            0.0, self.span, len(z))
        stamp = int(t['stamp_ns'])
        if self.first_ns is None:
            self.first_ns = stamp
        if self.offset_s is not None:
            sim_t = stamp * 1e-9 + self.offset_s
        else:
            sim_t = (stamp - self.first_ns) * 1e-9
        f = Frame(stamp_ns=stamp, sim_time_s=sim_t, wind_speed=self.wind, x_m=x, z_m=z,
                  modal_amplitude_m=self.values['modal'], msm_amplitude_m=self.values['msm'],
                  steady_amplitude_m=self.values['steady'], regime=self.regime,
                  extra={'source': 'recording'})
        if self.wind_topic:
            return self._release([f])
        self.held.append(f)
        if len(self.held) > self.MAX_HELD:  # no wind samples coming: hold the last one
            held, self.held = self.held, []
            return self._release(held)
        return []

    def _release(self, frames) -> list:
        """Fill in what the recording lacks, and hand the frames out."""
        for f in frames:
            U = f.wind_speed
            u = float(self.params.u_from_U(U)) if math.isfinite(U) and U >= 0 else math.nan
            if not math.isfinite(f.steady_amplitude_m) and math.isfinite(u):
                f.steady_amplitude_m = self.msm().steady_amplitude(u) * self.span
            if f.regime is None:
                f.regime = self.msm().regime(u) if math.isfinite(u) else 'unknown'
        if frames is self.held:
            self.held = []
        return list(frames)

    # --- wind ---------------------------------------------------------------------------
    def _wind_msg(self, value) -> list:
        if not (math.isfinite(value) and value >= 0):
            return []  # the node rejected it (counted in /diagnostics); keep the last wind
        self.wind = value
        out = []
        if not self.wind_topic:
            self.wind_topic = True
            for f in self.held:  # frames before the first wind message: the last sample
                if not math.isfinite(f.wind_speed):
                    f.wind_speed = value
            out = self._release(self.held)
        return out

    def _wind_sample(self, stamp, U) -> list:
        """A diagnostics wind sample: interpolate the frames held since the last one."""
        if self.wind_topic:
            # keep the topic's full-precision value unless the node applied another wind
            # (it rejects winds above its max_wind_speed); the status has 6 digits
            if not math.isclose(U, self.wind, rel_tol=2e-6, abs_tol=1e-9):
                self.wind = U
            return []
        self.wind = U
        prev = self.wind_sample
        self.wind_sample = (stamp, U)
        ready = [f for f in self.held if f.stamp_ns <= stamp]
        self.held = [f for f in self.held if f.stamp_ns > stamp]
        for f in ready:
            if prev is None or stamp <= prev[0]:
                f.wind_speed = U
            else:
                w = (f.stamp_ns - prev[0]) / (stamp - prev[0])
                f.wind_speed = prev[1] + min(max(w, 0.0), 1.0) * (U - prev[1])
                f.extra['wind'] = 'interpolated'
        for f in self.held:  # newer than this sample: hold it until the next one
            f.wind_speed = U
        return self._release(ready)

    # --- diagnostics ----------------------------------------------------------------------
    def _diagnostics(self, m) -> list:
        from msgs_adapter.ros_msgs import diagnostics_values, ns_from_time

        msg = m.decode()
        stamp = ns_from_time(msg.header.stamp) or int(m.log_time_ns)
        out = []
        ns = self.ns
        for name, d in diagnostics_values(msg).items():
            # another node's status (a namespaced bridge names itself in it)
            if ns not in (None, '/') and ns.rstrip('/') + '/' not in name + '/':
                continue
            sim_t = _number(d, _SIM_TIME_KEYS)
            # stamp = start + sim time: one offset for the run; the status values have 6
            # significant digits, so the smallest sim time gives the best estimate
            if sim_t is not None and (self.offset_s is None or abs(sim_t) <= self.offset_from):
                self.offset_s = sim_t - stamp * 1e-9
                self.offset_from = abs(sim_t)
            uc = _number(d, ('Uc [m/s]',))
            if uc is not None and not self.uc_checked:
                self.uc_checked = True
                ours = self.msm().Uc
                if not math.isclose(uc, ours, rel_tol=5e-3):
                    out.append(Event(stamp_ns=stamp, level='warn', text=(
                        f'the recording says Uc = {uc:.2f} m/s, this bridge has Uc = '
                        f'{ours:.2f} m/s: the node ran another bridge (pass its --config); '
                        'the diagram and filled-in values use this one')))
            wind = _number(d, _WIND_KEYS)
            regime = d.get('regime')
            if regime is not None and regime != self.regime:
                at = '' if wind is None else f' at wind {wind:.2f} m/s'
                text = (f'regime {regime}{at}' if self.regime is None
                        else f'regime {self.regime} -> {regime}{at}')
                level = 'warn' if regime in _ALARM_REGIMES else 'info'
                out.append(Event(stamp_ns=stamp, level=level, text=text))
            if regime is not None:
                # frames held back up to this stamp keep the regime they were in
                for f in self.held:
                    if f.regime is None and f.stamp_ns <= stamp:
                        f.regime = self.regime if self.regime is not None else regime
                self.regime = regime
            level = int(d.get('level', 0))
            # once per change of level or of the message's wording (not of its numbers:
            # 'behind real time: factor 180 of 200' changes every second)
            problem = (level, _NUMBER.sub('#', d.get('message', ''))) if level in (1, 2) \
                else None
            if problem is not None and problem != self.problem:
                out.append(Event(stamp_ns=stamp, level='warn' if level == 1 else 'error',
                                 text=f'{name}: {d.get("message", "")}'.strip()))
            self.problem = problem
            if wind is not None:
                out += self._wind_sample(stamp, wind)
        return out


_TOPIC_KINDS = (
    (topics.POINTS, 'points'),
    (topics.DISPLACEMENT, 'disp'),
    (topics.WIND, 'wind'),
    (topics.MODAL_AMPLITUDE, 'modal'),
    (topics.MSM_AMPLITUDE, 'msm'),
    (topics.MSM_STEADY, 'steady'),
)


# --- viewer start-up --------------------------------------------------------------------------
MODES = ('spawn', 'save', 'connect', 'serve', 'stdout')
_SERVERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_ALL_PROCS: list = []


def _rerun_executable() -> str:
    """The rerun binary itself (the console script wraps it in a child process)."""
    if os.environ.get('RERUN_CLI_PATH'):
        return os.environ['RERUN_CLI_PATH']
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / 'rerun'
        if binary.exists():
            return str(binary)
    except ImportError:
        pass
    here = Path(sys.executable).parent / 'rerun'
    if here.exists():
        return str(here)
    found = shutil.which('rerun')
    if not found:
        raise ViewerError('the rerun executable was not found (pip install rerun-sdk==0.41.0)')
    return found


def _port_in_use(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def _wait_for_port(host: str, port: int, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ViewerError(f'the rerun server exited (code {proc.returncode}) before '
                              f'listening on {host}:{port}: {_tail(proc)}'.rstrip(': '))
        if _port_in_use(host, port):
            return
        time.sleep(0.05)
    raise ViewerError(f'the rerun server did not listen on {host}:{port} within {timeout:g} s')


def _tail(proc: subprocess.Popen) -> str:
    log = getattr(proc, '_bridge_sim_log', None)
    if log is None:
        return ''
    log.seek(0)
    return log.read().decode(errors='replace').strip()[-800:]


def _start_server(args: list, host: str, ports: list, timeout: float,
                  detach: bool = False) -> subprocess.Popen:
    """Start ``rerun ARGS`` and wait until it listens on ``ports[0]``.

    Refuses ports that something already listens on (we would talk to it instead). Its
    output goes to a temporary file (a pipe nobody reads could fill and stall it); a
    detached process (a viewer window) outlives this one.
    """
    probe = '127.0.0.1' if host in ('0.0.0.0', '::') else host
    for port in ports:
        if _port_in_use(probe, port):
            raise ViewerError(f'port {port} on {probe} is in use (another Rerun viewer or '
                              'server?): choose other ports')
    env = dict(os.environ)
    env.setdefault('RERUN_ANALYTICS', '0')
    log = None if detach else tempfile.TemporaryFile()
    # its own process group, so that stopping it stops any child it has too
    proc = subprocess.Popen([_rerun_executable(), *args], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL if detach else log,
                            stderr=subprocess.DEVNULL if detach else subprocess.STDOUT,
                            env=env, start_new_session=True)
    proc._bridge_sim_log = log
    if not detach:
        _ALL_PROCS.append(proc)
    try:
        _wait_for_port(probe, ports[0], proc, timeout)
    except ViewerError:
        _terminate(proc)
        raise
    return proc


def _terminate(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    """Stop a server started by _start_server: its process group (it leads it)."""
    def signal_group(sig):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    if proc.poll() is None:
        signal_group(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            signal_group(signal.SIGKILL)
            proc.wait(timeout=timeout)
    else:
        signal_group(signal.SIGTERM)  # a child may outlive its parent
    log = getattr(proc, '_bridge_sim_log', None)
    if log is not None:
        log.close()
        proc._bridge_sim_log = None


@atexit.register
def _cleanup() -> None:
    for proc in _ALL_PROCS:
        try:
            _terminate(proc, timeout=2.0)
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            pass


def has_display() -> bool:
    return bool(os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY'))


def start_viewer(mode: str, target: str | None = None, *, application_id: str = 'bridge_sim',
                 recording_id: str | None = None, bind: str = '127.0.0.1',
                 grpc_port: int = 9876, web_port: int = 9090, blueprint=None,
                 announce: Callable[[str], None] | None = None,
                 log_time: bool = False, timeout: float = 15.0) -> rr.RecordingStream:
    """A new RecordingStream sending to a Rerun viewer or file (never the global one).

    Parameters
    ----------
    mode : 'spawn' | 'save' | 'connect' | 'serve' | 'stdout'
        spawn: start a native viewer on this machine (needs a display) listening on
        ``bind``:``grpc_port`` and stream to it. save: write the .rrd file ``target``.
        connect: stream to the viewer/proxy at URL ``target`` (default
        rerun+http://127.0.0.1:9876/proxy). serve: start ``rerun --serve-web`` bound to
        ``bind`` (127.0.0.1 unless asked; ``target`` may give the address too) with the
        gRPC proxy on ``grpc_port`` and the web viewer on ``web_port``, and stream to it.
        stdout: write the stream to standard output (pipe into ``rerun -``).
    blueprint : rrb.Blueprint, optional
        Default blueprint for the viewer; ``RerunSink`` also sends its own.
    announce : callable, optional
        Receives one line saying where to look (default: printed on stderr).
    log_time : bool
        Also record Rerun's wall-clock 'log_time' timeline. Off by default: 'sim_time'
        is the timeline that means something (and for a converted recording log_time
        would be the conversion's clock), and it costs about 10 us per log call.
    timeout : float
        Seconds to wait for a viewer or server started here to listen [s].

    Servers started here stop with ``stop_viewer(rec)`` (``RerunSink.close`` calls it) or
    when the interpreter exits.
    """
    say = announce or (lambda text: print(text, file=sys.stderr, flush=True))
    if mode not in MODES:
        raise ViewerError(f'viewer mode must be one of {", ".join(MODES)}, got {mode!r}')
    for name, port in (('grpc_port', grpc_port), ('web_port', web_port)):
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise ViewerError(f'{name} must be a TCP port number 1-65535, got {port!r}')
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    if not log_time:
        rec.set_log_time_enabled(False)
    if mode == 'save':
        if not target:
            raise ViewerError("viewer mode 'save' needs a file path (e.g. run.rrd)")
        path = Path(target)
        if path.suffix != '.rrd':
            raise ViewerError(f'the Rerun file must end in .rrd, got {str(path)!r}')
        if not path.parent.is_dir():
            raise ViewerError(f'cannot save {path}: directory {path.parent} does not exist')
        rec.save(str(path), default_blueprint=blueprint)
        say(f'rerun: saving to {path} (open it with: rerun {path})')
    elif mode == 'connect':
        url = target or f'rerun+http://127.0.0.1:{grpc_port}/proxy'
        if not url.startswith(('rerun://', 'rerun+http://', 'rerun+https://')):
            raise ViewerError(f'a Rerun URL looks like rerun+http://HOST:PORT/proxy, got {url!r}')
        rec.connect_grpc(url, default_blueprint=blueprint)
        say(f'rerun: streaming to {url}')
    elif mode == 'stdout':
        rec.stdout(default_blueprint=blueprint)
    elif mode == 'spawn':
        if not has_display():
            raise ViewerError("no display for a local viewer (DISPLAY is not set): use "
                              "'save PATH.rrd' and open the file elsewhere, or 'serve'")
        host = target or bind
        url = f'rerun+http://{_url_host(host)}:{grpc_port}/proxy'
        if _port_in_use(_url_host(host).strip('[]'), grpc_port):
            # like rr.spawn: a viewer already listening there gets the data
            rec.connect_grpc(url, default_blueprint=blueprint)
            say(f'rerun: streaming to the viewer already listening at {url}')
            return rec
        # Our own spawn instead of rec.spawn(): that one's viewer listens on 0.0.0.0.
        # The window stays open after the run ends (detached), like rr.spawn's.
        proc = _start_server(['--bind', host, '--port', str(grpc_port), '--expect-data-soon'],
                             host, [grpc_port], timeout, detach=True)
        rec.connect_grpc(url, default_blueprint=blueprint)
        say(f'rerun: viewer started (pid {proc.pid}), listening on {host}:{grpc_port}')
    else:  # serve
        host = target or bind
        proc = _start_server(['--serve-web', '--bind', host, '--port', str(grpc_port),
                              '--web-viewer-port', str(web_port)], host,
                             [grpc_port, web_port], timeout)
        _SERVERS[rec] = proc
        grpc = f'rerun+http://{_url_host(host)}:{grpc_port}/proxy'
        rec.connect_grpc(grpc, default_blueprint=blueprint)
        web_host = _url_host(host)
        say(f'rerun: web viewer at http://{web_host}:{web_port}/?url={quote(grpc, safe="")}'
            + ('' if host in ('127.0.0.1', 'localhost', '::1') else
               f'  (listening on {host}: reachable from other machines)'))
    return rec


def _url_host(host: str) -> str:
    if host in ('0.0.0.0', '::'):
        return '127.0.0.1'
    return f'[{host}]' if ':' in host else host


def viewer_process(rec: rr.RecordingStream) -> subprocess.Popen | None:
    """The viewer/server process ``start_viewer`` started for ``rec``, if any."""
    return _SERVERS.get(rec)


def stop_viewer(rec: rr.RecordingStream) -> None:
    """Flush and disconnect ``rec``; stop the server ``start_viewer`` started for it."""
    rec.flush()
    rec.disconnect()
    proc = _SERVERS.pop(rec, None)
    if proc is not None:
        _terminate(proc)
