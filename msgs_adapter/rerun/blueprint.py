"""The default layout of the view: one screen, the same for a live run and a recording."""
from __future__ import annotations

import rerun.blueprint as rrb

from .common import TIMELINE
from .diagram import DIAGRAM_BOUNDS
from .monitoring import ACCEL, ALARM, PSD, PSD_BOUNDS


def default_blueprint(*, exaggeration: float = 1.0, span: float = 195.0,
                      follow: bool = True, monitoring: bool = False,
                      fd_branch: bool = False) -> rrb.Blueprint:
    """3D deck and bifurcation diagram on top, time series and events below.

    ``span`` [m] places the 3D camera (an oblique view of the whole bridge). ``follow``:
    the time cursor follows the newest data (live runs; a recording opens at its end,
    with the whole hysteresis loop drawn); else it starts paused at the beginning.
    ``fd_branch``: the diagram also shows FD limit cycles (its title says so).
    ``monitoring`` adds a row for the virtual sensors: the mid-span acceleration with its
    alarm thresholds, the alarm level as a state timeline, and the acceleration's PSD.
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
    title = 'Bifurcation diagram a(U) (MSM' + (', FD points)' if fd_branch else ')')
    diagram = rrb.Spatial2DView(origin='bifurcation', name=title, visual_bounds=DIAGRAM_BOUNDS)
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
    rows = [
        rrb.Horizontal(deck, diagram, column_shares=[3, 2]),
        rrb.Horizontal(
            rrb.Vertical(amplitude, displacement, row_shares=[3, 2]),
            rrb.Vertical(wind, events, row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
    ]
    shares = [1, 1]
    if monitoring:
        # the threshold lines explain themselves by colour (amber warn, red error): no
        # legend over the data
        accel = rrb.TimeSeriesView(origin=ACCEL, name='Mid-span acceleration [m/s²] with '
                                   'warn (amber) and error (red) bands',
                                   plot_legend=rrb.PlotLegend(visible=False), axis_x=whole)
        alarm = rrb.StateTimelineView(origin=ALARM, name='Alarm level', time_view=whole)
        psd = rrb.Spatial2DView(origin=PSD, name='PSD of the mid-span acceleration',
                                visual_bounds=PSD_BOUNDS)
        rows.append(rrb.Horizontal(rrb.Vertical(accel, alarm, row_shares=[2, 1]), psd,
                                   column_shares=[3, 2]))
        shares = [1, 1, 1]
    return rrb.Blueprint(
        rrb.Vertical(*rows, row_shares=shares),
        rrb.TimePanel(timeline=TIMELINE, state='collapsed',
                      play_state='following' if follow else 'paused'),
        collapse_panels=True,
    )
