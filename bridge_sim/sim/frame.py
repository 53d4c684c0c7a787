"""The one small interface between the simulation loop and its outputs.

The node builds a ``Frame`` per new simulation state and hands it to every attached sink
(ROS publishers, the in-process MCAP recorder, the Rerun view); it never knows which ones
are attached. Replay builds the same frames from a recording, so a recording and a live
run draw the same view. ``Diag`` names the /diagnostics keys once, for the writer (the
node) and the readers (the view, tests, benchmarks).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from bridge_sim.sim.regime import Regime
from bridge_sim.sim.severity import Severity

__all__ = ['Diag', 'Event', 'Frame', 'FrameExtra', 'Psd', 'Regime', 'Severity', 'Sink']


@dataclass
class Psd:
    """A power spectral density: frequencies [Hz] and the PSD [(m/s^2)^2/Hz]."""

    f_hz: np.ndarray
    psd: np.ndarray


@dataclass
class FrameExtra:
    """What a frame carries besides the deck's state; None where it is not known (no
    sensors, or a recording that lacks it)."""

    mode_amplitudes_m: np.ndarray | None = None  # A1, S1, A2, S2 (deck/mode_amplitudes) [m]
    accel_mid_mps2: float | None = None  # latest reading of the sensor nearest mid-span
    alarm_level: Severity | None = None  # the acceleration alarm's level
    accel_warn_mps2: float | None = None  # its thresholds
    accel_error_mps2: float | None = None
    psd: Psd | None = None  # the mid sensor's spectrum, on every PSD_EVERY-th frame
    wind_interpolated: bool = False  # rebuilt from a recording: wind between two samples
    from_recording: bool = False  # rebuilt from a recording

    @property
    def monitoring(self) -> bool:
        """True if it carries any of the monitoring row's values."""
        return (self.accel_mid_mps2 is not None or self.alarm_level is not None
                or self.psd is not None)


@dataclass
class Frame:
    """The bridge's state at one simulation instant, in SI units.

    stamp_ns : epoch-anchored simulation time (start wall time + simulated seconds) [ns]
    x_m, z_m : ndarray, shape (N+1,): node positions along the span from tower to tower
               and vertical deck displacement (up positive) [m]. ``x_m`` is shared by
               every frame of a run (read-only); ``z_m`` is a fresh array per frame.
    """

    stamp_ns: int
    sim_time_s: float  # simulated seconds since the start (not reset by ~/reset) [s]
    wind_speed: float  # [m/s]
    x_m: np.ndarray
    z_m: np.ndarray
    modal_amplitude_m: float  # FD state's envelope on the critical mode [m]
    msm_amplitude_m: float  # MSM amplitude equation under the same wind history [m]
    steady_amplitude_m: float  # stable a+ at the current wind, 0 where only rest [m]
    regime: Regime
    extra: FrameExtra = field(default_factory=FrameExtra)


@dataclass
class Event:
    """Something a user should see as a log line: regime change, rejected wind, ..."""

    stamp_ns: int
    level: Severity  # as a log line: level.log_name, 'info' | 'warn' | 'error'
    text: str


class Sink(Protocol):
    def frame(self, frame: Frame) -> None: ...

    def event(self, event: Event) -> None: ...

    def close(self) -> None: ...


class Diag:
    """Keys of the node's /diagnostics values (DiagnosticStatus.values), written by the
    node and read back by the view. Numbers are written with ``repr`` (17 significant
    digits), so they round-trip exactly."""

    REGIME = 'regime'
    STATUS = 'status'
    WIND = 'wind_speed [m/s]'
    UC = 'Uc [m/s]'
    U_STAR = 'U* [m/s]'
    NEXT_UC = 'next mode Uc [m/s]'
    CRITICAL_MODE = 'critical_mode'
    MODAL_AMPLITUDE = 'modal_amplitude [m]'
    MSM_AMPLITUDE = 'msm_amplitude [m]'
    STEADY_AMPLITUDE = 'steady_amplitude [m]'
    SIM_TIME = 'sim_time [s]'
    RTF_REQUESTED = 'real_time_factor requested'
    RTF_ACHIEVED = 'real_time_factor achieved'
    STEP_TIME = 'step_time [us]'
    TICK_TIME = 'tick_time [ms]'
    OVERRUNS = 'overruns'
    REJECTED_WIND = 'rejected_wind'
    QS_RATIO = 'quasi_steady_ratio'
    QS_VALID = 'quasi_steady_valid'
    N_INTERVALS = 'n_intervals'
    TIME_STEP = 'time_step [s]'
    ERROR = 'error'
    # the sensor alarm (with sensors on): its level and thresholds, so a recording
    # rebuilds the alarm the node ran (msgs_adapter.rerun.monitoring_replay)
    ALARM_LEVEL = 'alarm_level'
    ALARM_WARN = 'alarm_accel_warn [m/s^2]'
    ALARM_ERROR = 'alarm_accel_error [m/s^2]'
    ALARM_WINDOW = 'alarm_window [s]'  # the hysteresis (absent before issue 27: 5 s, 10 s)
    ALARM_HOLD = 'alarm_hold [s]'
    # what the Imu readings carry besides the dynamics: 9.80665 (REP 145, the default)
    # or 0.0 (sensor_remove_gravity), so a reader subtracts the right value
    SENSOR_GRAVITY = 'sensor_gravity [m/s^2]'
