"""RerunSink: draws the node's ``Frame``s and ``Event``s into a Rerun recording.

Everything logs to a ``rerun.RecordingStream`` given by the caller, never to Rerun's
global recording (``rr.log``), so two streams can coexist in one process.

Entities (all lengths in metres, wind in m/s; 3D: x along the span, y = 0, z up):

- ``bridge/towers``, ``bridge/rest`` (static): towers at x = 0 and x = l, deck and cable
  at rest (the cable a parabola of sag ``params.sag`` hanging from the tower tops).
- ``bridge/deck`` (per frame): the deck line (x, 0, z * exaggeration).
- ``bridge/cable`` (per frame): cable and hangers, displaced with the deck (the model's
  hangers are inextensible, so cable and deck share one displacement).
- ``series/wind`` (U), ``series/amplitude`` (FD modal amplitude, MSM amplitude, steady
  a+ at the current wind), ``series/displacement`` (midspan, quarter span), per frame:
  time series, one entity per plot and one named instance per series (``SERIES``).
- ``bifurcation/...`` (static): the MSM bifurcation diagram (``diagram.py``), optionally
  with FD limit-cycle points. Per frame: ``bifurcation/operating_point`` (FD and MSM
  amplitude at the current wind) and ``bifurcation/trail`` (the path of the FD point, over
  the whole run or the last ``trail_s`` seconds, so a hysteresis loop is drawn as it
  happens).
- ``sensors/...``, ``spectrum/...``: virtual sensors, alarms and PSD, when the frames
  carry them (``monitoring.py``).
- ``log/events``: ``Event``s as TextLog lines with levels.

Time: one timeline, ``sim_time``, an absolute timestamp (the frames' ``stamp_ns``).
"""
from __future__ import annotations

import collections
import math

import numpy as np
import rerun as rr

from bridge_sim.io.paths import controls_escaped
from bridge_sim.sim.frame import Event, Frame, Severity

from .blueprint import default_blueprint
from .common import (
    C_CABLE,
    C_DECK,
    C_FD,
    C_MID,
    C_MSM,
    C_QUARTER,
    C_REST,
    C_STEADY,
    C_TOWER,
    C_WIND,
    LEVELS,
    TIMELINE,
    ViewerError,
    ui,
)
from .diagram import BifurcationDiagram
from .monitoring import MonitoringView
from .viewer import Viewer

# The operating point's trail keeps a point only where the path has moved TRAIL_STEP plot
# units (of 100 x 60) from the last one kept, and is logged only when it changes, so a
# loop costs a few hundred points whatever the frame rate; past TRAIL_MAX points every
# other one is dropped (a whole-run trail stays bounded).
TRAIL_STEP = 0.6
TRAIL_MAX = 2000
N_HANGERS = 24
MAX_EXAGGERATION = 1e6  # past this a float32 deck is noise
MAX_TRAIL_S = 1e9  # s (32 years): any longer trail is the whole run; None says so

# entity, series names, colours, widths; the order is the order of values in frame()
SERIES = (
    ('series/wind', ['wind speed U [m/s]'], [C_WIND], [2.0]),
    # FD drawn wider than MSM: where they agree (most of the time) both stay visible
    ('series/amplitude', ['FD modal amplitude [m]', 'MSM amplitude [m]',
                          'steady a+ at this wind [m]'], [C_FD, C_MSM, C_STEADY], [3.5, 1.5, 1.5]),
    ('series/displacement', ['midspan [m]', 'quarter span [m]'], [C_MID, C_QUARTER],
     [1.5, 1.5]),
)


class RerunSink:
    """Draws ``Frame``s and ``Event``s into a Rerun recording (implements ``Sink``).

    Parameters
    ----------
    rec : Viewer or rr.RecordingStream
        Where to log: what ``start_viewer`` returns (``close()`` then also stops a server
        it started), or any stream the caller made (``close()`` flushes and disconnects it).
    params : BridgeParams
        The bridge (span, sag, ...), SI units.
    msm : ModalMSM
        MSM analysis of the critical mode: its branches are the bifurcation diagram.
    exaggeration : float
        Factor applied to the deck (and cable) displacement in the 3D view only; 1 is true
        scale (up to MAX_EXAGGERATION). Shown in the deck's label and the 3D view's name.
        Time series stay in m.
    trail_s : float or None
        Length of the operating point's trail on the bifurcation diagram [s of simulated
        time], up to MAX_TRAIL_S; None (default) keeps the whole run.
    send_blueprint : bool
        Send ``default_blueprint(...)`` to the stream on construction (and again with the
        monitoring row when the first frame with sensor data arrives).
    fd_branch : iterable of (U [m/s], amplitude [m], stable), optional
        FD limit-cycle points (``bridge-sim continue``) drawn over the MSM curves.
    natural_frequencies : dict {label: Hz}, optional
        Marked on the PSD plot (``bridge_sim.sim.description.natural_frequencies_hz``, or
        the recording's description); default: the critical mode's alone (``msm``). The
        sink computes no physics: the MSM values are passed in.
    """

    def __init__(self, rec, params, msm, *, exaggeration: float = 1.0,
                 trail_s: float | None = None, send_blueprint: bool = True,
                 fd_branch=None, natural_frequencies: dict | None = None):
        self.viewer = rec if isinstance(rec, Viewer) else None
        if self.viewer is not None:
            rec = self.viewer.rec
        if not isinstance(rec, rr.RecordingStream):
            raise ViewerError('rec must be a Viewer (from start_viewer) or a '
                              f'rerun.RecordingStream, got {type(rec).__name__}')
        checks = [('exaggeration', exaggeration, MAX_EXAGGERATION)] + (
            [] if trail_s is None else [('trail_s', trail_s, MAX_TRAIL_S)])
        for name, value, top in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and 0 < value <= top):
                raise ViewerError(f'{name} must be a positive number up to {top:g}, got '
                                  f'{str(value)[:40]}')
        self.rec = rec
        self.params = params
        self.msm = msm
        self.exaggeration = float(exaggeration)
        self.trail_s = None if trail_s is None else float(trail_s)
        self.send_blueprint = bool(send_blueprint)
        self.frames = 0
        self.events = 0
        self._closed = False
        self._span = float(params.span)
        self._trail = collections.deque()  # (stamp_ns, X, Y) in plot units
        self._trail_ns = None if trail_s is None else int(self.trail_s * 1e9)
        self._grid_key = None
        self.diagram = BifurcationDiagram(params, msm, fd_branch=fd_branch)
        self.monitoring = MonitoringView(
            natural_frequencies if natural_frequencies is not None else self._modes_hz)
        self._log_static()
        if self.send_blueprint:
            rec.send_blueprint(self.blueprint())

    def blueprint(self):
        """The layout for this sink (with the monitoring row once sensor data came)."""
        return default_blueprint(exaggeration=self.exaggeration, span=self._span,
                                 monitoring=self.monitoring.active,
                                 fd_branch=bool(self.diagram.fd_branch))

    def _modes_hz(self) -> dict:
        return {self.msm.mode.label: float(self.msm.frequency_hz)}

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
            colors=[C_TOWER], radii=[ui(4.0)]), static=True)
        xs = np.linspace(0.0, l, 97)
        rest_deck = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
        rest_cable = np.column_stack([xs, np.zeros_like(xs), self._cable_rest_z(xs)])
        log('bridge/rest', rr.LineStrips3D([rest_deck, rest_cable], colors=[C_REST],
                                           radii=[ui(0.75)]), static=True)
        if self.exaggeration == 1.0:
            deck_label = 'deck (true scale)'
        else:
            deck_label = f'deck (displacement x{self.exaggeration:g})'
        log('bridge/deck', rr.LineStrips3D.from_fields(
            colors=[C_DECK], radii=[ui(3.0)], labels=[deck_label], show_labels=True),
            static=True)
        log('bridge/cable', rr.LineStrips3D.from_fields(colors=[C_CABLE], radii=[ui(1.5)]),
            static=True)

        # One entity per plot, one instance per series: a log call costs about 25-50 us
        # whatever its size, so six series in three calls.
        for path, names, colors, widths in SERIES:
            log(path, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True)

        self.diagram.log_static(rec)
        log('bifurcation/operating_point', rr.Points2D.from_fields(
            colors=[C_FD, C_MSM], radii=[ui(6.0), ui(4.0)], labels=['FD', 'MSM'],
            show_labels=True, draw_order=[30.0]), static=True)
        log('bifurcation/trail', rr.LineStrips2D.from_fields(
            colors=[C_FD], radii=[ui(1.5)], draw_order=20.0), static=True)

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
        """Log one publish tick: 8 log calls (benchmarks/bench_rerun.py measures them)."""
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
        shown = frame.extra.monitoring and self.monitoring.frame(rec, frame.extra)
        if shown and self.send_blueprint:
            rec.send_blueprint(self.blueprint())  # now with the monitoring row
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
        level = LEVELS[Severity(event.level)]
        self.rec.set_time(TIMELINE, timestamp=np.datetime64(int(event.stamp_ns), 'ns'))
        # the net under io.paths.plain: a name that reached the text another way
        self.rec.log('log/events', rr.TextLog(controls_escaped(str(event.text)), level=level))
        self.events += 1

    def close(self) -> None:
        """Flush and disconnect the stream (the file is complete after this), and stop a
        server ``start_viewer`` started for it; idempotent."""
        if self._closed:
            return
        self._closed = True
        if self.viewer is not None:
            self.viewer.close()
        else:
            self.rec.flush()
            self.rec.disconnect()


def _probe(x, at: float):
    """(i, w) with value(at) = z[i] + w (z[i+1] - z[i]) on the grid x (linear)."""
    i = int(np.clip(np.searchsorted(x, at) - 1, 0, len(x) - 2))
    return i, float((at - x[i]) / (x[i + 1] - x[i]))
