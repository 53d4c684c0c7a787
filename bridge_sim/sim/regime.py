"""The dynamic regime of the bridge at a wind speed: one name for it everywhere.

``Regime`` is a ``StrEnum``, so its members compare equal to (and serialise as) the
plain strings that /diagnostics, recordings and the Rerun view have always carried.
"""
from __future__ import annotations

from enum import StrEnum

from bridge_sim.sim.severity import Severity


class Regime(StrEnum):
    STABLE = 'stable'  # only rest is stable
    BISTABLE = 'bistable'  # rest and the large cycle a+ are both stable (hysteresis)
    GALLOPING = 'galloping'  # rest is unstable: the deck gallops
    BEYOND = 'beyond single-mode theory'  # several modes can gallop: MSM does not apply
    # rest is unstable and no stable cycle exists (d3, d5 >= 0, or past the fold of a
    # d3 < 0 < d5 section): the model's motion grows until the FD runaway limit
    UNBOUNDED = 'unbounded growth'

    def __str__(self) -> str:
        return self.value

    @property
    def level(self) -> Severity:
        """Monitoring severity of this regime: OK at (possible) rest, WARN galloping.
        (A diverged integration is ERROR; that is a status, not a regime.)"""
        if self in (Regime.GALLOPING, Regime.BEYOND, Regime.UNBOUNDED):
            return Severity.WARN
        return Severity.OK

    @classmethod
    def parse(cls, text: str) -> Regime:
        """The member named by ``text`` (its value), or ValueError naming the choices."""
        try:
            return cls(str(text).strip())
        except ValueError:
            choices = ', '.join(repr(m.value) for m in cls)
            raise ValueError(f'unknown regime {text!r}; expected one of {choices}') from None
