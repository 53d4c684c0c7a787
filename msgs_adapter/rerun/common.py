"""What the Rerun modules share: the timeline, the colours, the error, UI radii."""
from __future__ import annotations

import rerun as rr

from bridge_sim.sim.severity import Severity
from msgs_adapter.errors import ViewError

#: the one timeline: epoch-anchored simulation time (the frames' ``stamp_ns``)
TIMELINE = 'sim_time'

#: an event's severity -> the text log's level
LEVELS = {
    Severity.OK: rr.TextLogLevel.INFO,
    Severity.WARN: rr.TextLogLevel.WARN,
    Severity.ERROR: rr.TextLogLevel.ERROR,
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
C_OK = (46, 204, 113)
C_WARN = (241, 196, 15)
C_ERROR = (231, 76, 60)


class ViewerError(ViewError, ValueError):
    """A Rerun viewer or recording cannot be set up as asked, or an input is unusable."""


def ui(points: float) -> float:
    """A radius in UI points (Rerun's convention: negative)."""
    return float(rr.components.Radius.ui_points(points))
