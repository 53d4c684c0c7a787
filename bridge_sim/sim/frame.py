"""The one small interface between the simulation loop and its outputs.

The node builds a ``Frame`` per publish tick and hands it to every attached sink (ROS
publishers, the in-process MCAP recorder, the Rerun view); it never knows which ones are
attached. Replay builds the same frames from a recording, so a recording and a live run
draw the same view.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class Frame:
    """The bridge's state at one publish tick, in SI units.

    stamp_ns : epoch-anchored simulation time (start wall time + simulated seconds) [ns]
    x_m, z_m : ndarray, shape (N+1,): node positions along the span from tower to tower
               and vertical deck displacement (up positive) [m]
    """

    stamp_ns: int
    sim_time_s: float  # simulated seconds since the start (or last reset) [s]
    wind_speed: float  # [m/s]
    x_m: np.ndarray
    z_m: np.ndarray
    modal_amplitude_m: float  # FD state's envelope on the critical mode [m]
    msm_amplitude_m: float  # MSM amplitude equation under the same wind history [m]
    steady_amplitude_m: float  # stable a+ at the current wind, 0 where only rest [m]
    regime: str  # 'stable' | 'bistable' | 'galloping' | 'beyond single-mode theory'
    extra: dict = field(default_factory=dict)


@dataclass
class Event:
    """Something a user should see as a log line: regime change, rejected wind, ..."""

    stamp_ns: int
    level: str  # 'info' | 'warn' | 'error'
    text: str


class Sink(Protocol):
    def frame(self, frame: Frame) -> None: ...

    def event(self, event: Event) -> None: ...

    def close(self) -> None: ...
