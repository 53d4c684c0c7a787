"""The dynamic regime of the bridge at a wind speed: one name for it everywhere, and the
one rule that derives it (``regime_at``, used by the runtime and by the view of a
recording that lacks it) and the single-mode limit past which the MSM does not apply.

``Regime`` is a ``StrEnum``, so its members compare equal to (and serialise as) the
plain strings that /diagnostics, recordings and the Rerun view have always carried.
"""
from __future__ import annotations

from enum import StrEnum

from bridge_sim.errors import SimError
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


#: where the single-mode limit comes from by default
NEXT_MODE_SOURCE = "next mode's Uc (heuristic)"
#: where it comes from with a branch file
BRANCH_SOURCE = 'Floquet stability of the FD cycle (branch file)'


def regime_at(msm, u: float, wind_m_per_s: float, single_mode_limit: float) -> Regime:
    """The regime at dimensionless wind ``u`` (``wind_m_per_s`` in SI) of the mode whose
    MSM analysis is ``msm``: BEYOND past ``single_mode_limit`` [m/s], else the MSM's."""
    if wind_m_per_s > single_mode_limit:
        return Regime.BEYOND
    return Regime(msm.regime(u))


def limit_from_branch(U, stable, uc: float, label: str) -> tuple[float, str]:
    """The single-mode limit [m/s] from the FD limit cycles of ``bridge-sim continue``
    (winds ``U`` in branch order from the Hopf point, and their stability) of the mode
    ``label`` whose Uc is ``uc``: the wind where the stable cycle first loses stability (a
    Floquet multiplier leaves the unit circle: torus or period doubling, i.e. two-mode
    motion), or the branch's end if it never does; and a sentence saying what was found.
    SimError if the branch is not of this mode (its Hopf point is not at ``uc``)."""
    import numpy as np

    U = np.asarray(U, dtype=float)
    stable = np.asarray(stable, dtype=bool)
    if U.size < 2 or not np.all(np.isfinite(U)):
        raise SimError('the branch file holds no usable branch (fewer than two points or '
                         'non-finite winds)')
    if not abs(U[0] - uc) <= 0.02 * uc:
        raise SimError(
            f"the branch starts at {U[0]:.2f} m/s, not at this bridge's Uc {uc:.2f} m/s "
            f'({label}): it was computed for another bridge or mode (run bridge-sim '
            'continue with the same --config and --mode)')
    on = np.flatnonzero(stable)
    if on.size == 0:
        raise SimError('the branch file has no stable cycle: nothing to follow')
    first = on[0]
    off = np.flatnonzero(~stable[first:])
    if off.size:
        k = first + off[0]
        limit = 0.5 * (U[k - 1] + U[k])
        return float(limit), (f'the FD cycle loses stability at {limit:.2f} m/s (a Floquet '
                              'multiplier leaves the unit circle)')
    limit = float(np.max(U[first:]))
    return limit, (f'the FD cycle stays stable up to the end of the branch, {limit:.2f} m/s '
                   '(no multiplier leaves the unit circle)')
