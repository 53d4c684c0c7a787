"""The bifurcation diagram a(U): MSM limit-cycle branches on a hand-drawn 2D canvas.

A Rerun plot view cannot take the wind as its x axis (its x is a timeline), so the diagram
is drawn as 2D primitives with its own axes, ticks and labels on a fixed canvas (plot
units, not metres): U in [0, U_max] maps to [0, PLOT_W], a in [0, a_max] to [0, PLOT_H];
Rerun's 2D y axis points down, hence -a. The blueprint's visual bounds therefore do not
depend on the bridge.

Optionally, points of the FD model's own limit-cycle branches (``bridge-sim continue
--json``) are drawn over the MSM curves: stable ones filled, unstable ones as rings.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .common import (
    C_AXES,
    C_MARK,
    C_STABLE,
    C_UNSTABLE,
    ViewerError,
    ui,
)

PLOT_W = 100.0
PLOT_H = 60.0
DIAGRAM_BOUNDS = rrb.VisualBounds2D(x_range=[-13.0, PLOT_W + 6.0], y_range=[-PLOT_H - 9.0, 13.0])

C_FD_STABLE = (255, 255, 255)
C_FD_UNSTABLE = (255, 140, 200)
RING_RADIUS = 0.9  # plot units (of 100 x 60): an unstable FD point's ring
RING_SEGMENTS = 12


def fd_branch_points(points: Iterable) -> list[tuple[float, float, bool]]:
    """Check FD branch points: a list of (U [m/s], amplitude [m], stable), finite, >= 0."""
    out = []
    for k, p in enumerate(points):
        try:
            U, a, stable = p
            U, a = float(U), float(a)
        except (TypeError, ValueError):
            raise ViewerError(f'FD branch point {k}: expected (U_m_per_s, amplitude_m, '
                              f'stable), got {_short(p)}') from None
        if not (math.isfinite(U) and math.isfinite(a) and U >= 0 and a >= 0):
            raise ViewerError(f'FD branch point {k}: U and amplitude must be finite and >= 0, '
                              f'got U = {U!r}, amplitude = {a!r}')
        if not isinstance(stable, (bool, np.bool_)):
            raise ViewerError(f'FD branch point {k}: stable must be true or false, '
                              f'got {_short(stable)}')
        out.append((U, a, bool(stable)))
    return out


def load_fd_branch(path: str | Path) -> list[tuple[float, float, bool]]:
    """The branch points of a ``bridge-sim continue --json`` file, as for fd_branch_points.

    Reads ``branch[*].U_m_per_s``, ``.amplitude_m`` and ``.stable``; ViewerError naming the
    file and the first thing wrong with it.
    """
    from bridge_sim.errors import BridgeSimError
    from bridge_sim.io.branch import load_branch

    p = Path(path)
    try:  # the one input path and the branch schema (bridge_sim.io.branch)
        pts = load_branch(p, flag='--branch', what='--branch').points()
    except BridgeSimError as exc:
        raise ViewerError(str(exc)) from None
    try:
        return fd_branch_points(pts)
    except ViewerError as exc:
        raise ViewerError(f'--branch {p}: {exc}') from None


def _short(v, n: int = 80) -> str:
    text = repr(v)
    return text if len(text) <= n else text[: n - 3] + '...'


class BifurcationDiagram:
    """The MSM limit-cycle amplitudes a(U) [m] vs wind U [m/s], on a fixed 2D canvas.

    ``fd_branch``: optional FD limit-cycle points (see ``fd_branch_points``); the canvas
    grows to hold them.
    """

    def __init__(self, params, msm, n: int = 400, fd_branch: Iterable | None = None):
        self.params, self.msm = params, msm
        self.fd_branch = [] if fd_branch is None else fd_branch_points(fd_branch)
        l = float(params.span)
        self.Uc = float(msm.Uc)
        self.U_star = float(msm.U_star)
        self.U_max = 1.5 * self.Uc if math.isfinite(self.Uc) else 60.0
        if self.fd_branch:
            self.U_max = max(self.U_max, 1.05 * max(U for U, _, _ in self.fd_branch))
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
        if self.fd_branch:
            top = max(top, max(a for _, a, _ in self.fd_branch))
        self.a_max = nice_ceil(1.1 * top)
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
            dashed.extend(dashes(np.array([[uc_x, 0.0], [PLOT_W, 0.0]])))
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
                dashed.extend(dashes(pts))
        log('bifurcation/branches/stable', rr.LineStrips2D(
            solid, colors=[C_STABLE], radii=[ui(2.0)], draw_order=10.0), static=True)
        log('bifurcation/branches/unstable', rr.LineStrips2D(
            dashed, colors=[C_UNSTABLE], radii=[ui(1.5)], draw_order=10.0), static=True)
        log_axes(rec, 'bifurcation/axes', x_ticks=_ticks(self.U_max, 6), x_scale=self.sx,
                 y_ticks=_ticks(self.a_max, 5)[1:], y_scale=self.sy,
                 x_title='wind speed U [m/s]', y_title='limit-cycle amplitude a [m]')
        self._log_markers(rec)
        if self.fd_branch:
            self.log_fd_branch(rec)

    def _log_markers(self, rec):
        """Markers at Uc and U*, with guide lines."""
        marks, labels, guides = [], [], []
        if math.isfinite(self.Uc) and self.Uc <= self.U_max:
            a_c = self.a_plus_at(self.Uc)
            marks.append([self.Uc * self.sx, 0.0])
            labels.append(f'Uc = {self.Uc:.1f} m/s')
            if math.isfinite(a_c):
                guides.append([[self.Uc * self.sx, 0.0], [self.Uc * self.sx, -a_c * self.sy]])
        if math.isfinite(self.U_star) and self.U_star < self.Uc:
            a_s = self.a_plus_at(self.U_star * (1 + 1e-9))
            marks.append([self.U_star * self.sx, -a_s * self.sy if math.isfinite(a_s) else 0])
            labels.append(f'U* = {self.U_star:.1f} m/s')
            guides.append([[self.U_star * self.sx, 0.0],
                           [self.U_star * self.sx, -a_s * self.sy]])
        if marks:
            rec.log('bifurcation/markers', rr.Points2D(
                marks, colors=[C_MARK], radii=[ui(5.0)], labels=labels, show_labels=True,
                draw_order=[25.0]), static=True)
        if guides:
            g = [d for seg in guides for d in dashes(np.array(seg), dash=1.0, gap=1.0)]
            rec.log('bifurcation/markers/guides', rr.LineStrips2D(
                g, colors=[C_MARK], radii=[ui(0.75)], draw_order=6.0), static=True)

    def fd_branch_xy(self):
        """(stable points, unstable points) of the FD branch on the canvas, arrays (k, 2)."""
        st = [self.to_plot(U, a) for U, a, s in self.fd_branch if s]
        un = [self.to_plot(U, a) for U, a, s in self.fd_branch if not s]
        return np.array(st, dtype=float).reshape(-1, 2), np.array(un, dtype=float).reshape(-1, 2)

    def log_fd_branch(self, rec: rr.RecordingStream):
        """The FD limit-cycle points (static): stable filled, unstable as rings."""
        st, un = self.fd_branch_xy()
        rec.log('bifurcation/fd_branch/stable', rr.Points2D(
            st, colors=[C_FD_STABLE], radii=[ui(3.5)], draw_order=15.0), static=True)
        t = np.linspace(0.0, 2 * np.pi, RING_SEGMENTS + 1)
        ring = RING_RADIUS * np.column_stack([np.cos(t), np.sin(t)])
        rec.log('bifurcation/fd_branch/unstable', rr.LineStrips2D(
            [ring + p for p in un], colors=[C_FD_UNSTABLE], radii=[ui(1.0)],
            draw_order=15.0), static=True)
        # the top left of the canvas: below U* and above rest, nothing else is drawn
        legend = np.array([[0.2 * PLOT_W, -0.92 * PLOT_H], [0.2 * PLOT_W, -0.72 * PLOT_H]])
        rec.log('bifurcation/fd_branch/legend', rr.Points2D(
            legend, colors=[C_FD_STABLE, C_FD_UNSTABLE], radii=[ui(3.5), ui(0.1)],
            labels=['FD limit cycle, stable', 'FD limit cycle, unstable'], show_labels=True,
            draw_order=[15.0]), static=True)
        rec.log('bifurcation/fd_branch/legend/ring', rr.LineStrips2D(
            [ring + legend[1]], colors=[C_FD_UNSTABLE], radii=[ui(1.0)], draw_order=15.0),
            static=True)

    def a_plus_at(self, U):
        """MSM stable amplitude a+ [m] at wind U [m/s] (nan where there is none)."""
        cyc = self.msm.cycles(float(self.params.u_from_U(U)))
        return cyc[0].amplitude * float(self.params.span) if cyc else math.nan


def log_axes(rec, path: str, *, x_ticks, x_scale: float, y_ticks, y_scale: float,
             x_title: str, y_title: str, y_labels=None, width: float = PLOT_W,
             height: float = PLOT_H):
    """Axes, ticks, tick labels and titles of a canvas plot at ``path`` (static).

    Ticks are data values; ``*_scale`` maps them to plot units. ``y_labels`` overrides the
    y tick labels (e.g. powers of ten on a log axis).
    """
    log = rec.log
    x_ticks, y_ticks = np.asarray(x_ticks, float), np.asarray(y_ticks, float)
    log(path, rr.LineStrips2D([[[0.0, 0.0], [width, 0.0]], [[0.0, 0.0], [0.0, -height]]],
                              colors=[C_AXES], radii=[ui(1.0)], draw_order=5.0), static=True)
    tick = 1.2
    marks = [[[X, 0.0], [X, tick]] for X in x_ticks * x_scale]
    marks += [[[0.0, Y], [-tick, Y]] for Y in -y_ticks * y_scale]
    log(f'{path}/ticks', rr.LineStrips2D(marks, colors=[C_AXES], radii=[ui(1.0)]), static=True)
    log(f'{path}/x_labels', rr.Points2D(
        [[X, tick + 2.5] for X in x_ticks * x_scale], radii=[ui(0.1)], colors=[C_AXES],
        labels=[f'{u:g}' for u in x_ticks], show_labels=True), static=True)
    ylab = [f'{a:g}' for a in y_ticks] if y_labels is None else list(y_labels)
    log(f'{path}/y_labels', rr.Points2D(
        [[-tick - 4.5, Y] for Y in -y_ticks * y_scale], radii=[ui(0.1)], colors=[C_AXES],
        labels=ylab, show_labels=True), static=True)
    log(f'{path}/titles', rr.Points2D(
        [[width * 0.5, tick + 7.5], [22.0, -height - 5.0]], radii=[ui(0.1)], colors=[C_AXES],
        labels=[x_title, y_title], show_labels=True), static=True)


def _ticks(top: float, count: int):
    step = nice_step(top / count)
    return np.arange(0.0, top + 1e-9 * max(top, 1.0), step)


def nice_step(raw: float) -> float:
    """The smallest of 1, 2, 2.5, 5 (x 10^k) at least ``raw``."""
    if not raw > 0:
        return 1.0
    e = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 2.5, 5, 10):
        if raw <= m * e:
            return m * e
    return 10 * e


def nice_ceil(x: float) -> float:
    step = nice_step(x / 5)
    return step * math.ceil(x / step)


def dashes(pts, dash: float = 1.6, gap: float = 1.0):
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
