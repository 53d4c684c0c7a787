"""The wind the runtime is given: checked, calm winds as exactly 0, rejections counted.

A wind speed is the mean speed normal to the bridge [m/s]. NaN, infinite, negative and
above-maximum values are refused (``WindRejected``) and the last valid wind is kept.
"""
from __future__ import annotations

import math

from bridge_sim.errors import SimError

#: Winds below this are calm [m/s]: the aerodynamic force is switched off. Below a cup
#: anemometer's starting threshold (about 0.5 m/s) no real wind is measured, and the
#: quasi-steady force's (b3/U) v^3 and (b5/U^3) v^5 terms blow up as U -> 0 (the theory
#: needs |v_t| << U), so every tiny, subnormal or -0.0 wind maps to exactly 0.
CALM_WIND_M_PER_S = 0.5


class WindRejected(SimError, ValueError):
    """A wind speed that is NaN, infinite, negative or above the maximum."""


class WindInput:
    """The current wind [m/s] (``value``), the maximum accepted and the count of
    rejected values."""

    def __init__(self, max_wind_speed: float):
        self.max_wind_speed = float(max_wind_speed)
        self.value = 0.0
        self.rejected = 0

    def check(self, U) -> float:
        """The wind speed U [m/s] if valid (calm winds as exactly 0), else WindRejected."""
        try:
            U = float(U)
        except (TypeError, ValueError, OverflowError):
            raise WindRejected(f'wind speed {str(U)[:40]!r} is not a number') from None
        if not math.isfinite(U):
            raise WindRejected(f'wind speed {U} m/s is not finite')
        if U < 0:
            raise WindRejected(
                f'wind speed {U:g} m/s is negative (the topic carries the mean speed '
                'normal to the bridge, >= 0)'
            )
        if U > self.max_wind_speed:
            raise WindRejected(
                f'wind speed {U:g} m/s exceeds max_wind_speed = {self.max_wind_speed:g} m/s'
            )
        return 0.0 if U < CALM_WIND_M_PER_S else U

    def set(self, U) -> float:
        """Check and take a wind speed [m/s]; on WindRejected the last valid one stays."""
        try:
            self.value = self.check(U)
        except WindRejected:
            self.rejected += 1
            raise
        return self.value
