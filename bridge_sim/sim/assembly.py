"""Frame assembly: the runtime's state at one instant as a ``Frame``, in SI units."""
from __future__ import annotations

import numpy as np

from bridge_sim.sim.frame import Frame, FrameExtra, Regime


class FrameAssembler:
    """Builds the frames of one run: ``x_m`` is the run's node positions, shared by every
    frame (read-only); ``reported`` the number of modes on deck/mode_amplitudes (the
    first envelopes); ``tracked`` the index of the tracked mode's envelope."""

    def __init__(self, span_m: float, n_intervals: int, reported: int, tracked: int):
        self.span_m = float(span_m)
        self.x_m = np.linspace(0.0, span_m, n_intervals + 1)
        self.x_m.flags.writeable = False  # shared by every frame
        self.reported = reported
        self.tracked = tracked
        self.frames = 0  # frames built with a monitor (its PSD is attached to every k-th)

    def build(self, stamp_ns: int, *, sim_time_s: float, wind: float, z: np.ndarray,
              envelopes: np.ndarray, msm_amplitude: float, steady_amplitude_m: float,
              regime: Regime, monitor=None) -> Frame:
        """A Frame of span-fraction state ``z`` and ``envelopes`` (the projected modes'),
        the MSM's amplitude (span fraction) and the monitor's row (None: none)."""
        span = self.span_m
        extra = FrameExtra()
        if monitor is not None:
            self.frames += 1
            from bridge_sim.sim.monitoring import PSD_EVERY  # loaded with the monitor

            extra = monitor.frame_extra(with_psd=self.frames % PSD_EVERY == 1)
        extra.mode_amplitudes_m = envelopes[:self.reported] * span
        return Frame(
            stamp_ns=int(stamp_ns), sim_time_s=sim_time_s, wind_speed=wind, x_m=self.x_m,
            z_m=z * span, modal_amplitude_m=float(envelopes[self.tracked]) * span,
            msm_amplitude_m=msm_amplitude * span, steady_amplitude_m=steady_amplitude_m,
            regime=regime, extra=extra)
