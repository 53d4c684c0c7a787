"""The Rerun view of the bridge, one module per job:

- ``sink``: ``RerunSink``, draws Frames and Events (the node's live view and the
  recording converter use the same one);
- ``diagram``: the bifurcation diagram a(U) on its own 2D canvas, FD branch overlay;
- ``monitoring``: virtual-sensor acceleration, alarm timeline, PSD (when frames carry them);
- ``blueprint``: the default layout;
- ``frames``: a recording's messages -> Frames and Events;
- ``viewer``: where the stream goes (file, viewer, web viewer, stdout); ``Viewer`` owns
  the server process it started.

Everything logs to a ``rerun.RecordingStream`` passed in, never to Rerun's global one.
"""
from .blueprint import default_blueprint
from .common import TIMELINE, ViewerError
from .diagram import BifurcationDiagram, fd_branch_points, load_fd_branch
from .frames import frames_from_messages
from .monitoring import MonitoringView
from .old_recordings import parse_number
from .sink import RerunSink
from .viewer import (
    MODES,
    Viewer,
    has_display,
    rerun_executable,
    start_viewer,
    stop_viewer,
    viewer_process,
)

__all__ = [
    'MODES', 'TIMELINE', 'BifurcationDiagram', 'MonitoringView', 'RerunSink', 'Viewer',
    'ViewerError', 'default_blueprint', 'fd_branch_points', 'frames_from_messages',
    'has_display', 'load_fd_branch', 'parse_number', 'rerun_executable', 'start_viewer',
    'stop_viewer', 'viewer_process',
]
