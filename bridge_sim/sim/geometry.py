"""Where the bridge's parts are drawn: the cable's rest shape and the hanger nodes.

One definition for every view (Rerun, RViz/Foxglove markers): the cable is a parabola of
sag ``sag`` hanging from tower tops ``clearance + sag`` above the deck, and with
inextensible hangers it moves with the deck's displacement.
"""
from __future__ import annotations

import numpy as np

#: hangers drawn (the model's hangers are continuous; a few lines show them)
N_HANGERS = 23


def clearance(span: float) -> float:
    """Height of the cable above the deck at midspan [m] (drawing only)."""
    return max(2.0, 0.01 * float(span))


def cable_rest_z(x_m, span: float, sag: float) -> np.ndarray:
    """Cable height above the undisplaced deck at positions ``x_m`` [m], shape of x_m."""
    s = 2.0 * np.asarray(x_m, dtype=float) / float(span) - 1.0
    return clearance(span) + float(sag) * s * s


def hanger_nodes(n_nodes: int, count: int = N_HANGERS) -> np.ndarray:
    """Indices of the deck nodes that carry a drawn hanger (towers excluded)."""
    idx = np.linspace(0, n_nodes - 1, count + 2).round().astype(int)[1:-1]
    return np.unique(idx)
