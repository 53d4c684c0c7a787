"""The runtime's time-step policy: the integrator step a run uses, and what to say about it.

The rule itself (the step per bridge, the accuracy and stability limits) is the physics'
(``physics.fd.accuracy``); this module applies it to a run's configuration: 0 means
"chosen from the bridge" (then made to divide the sensors' sampling period, or else the
publish tick), a given step is checked. The result is a ``TimeStep``: the step, the note
for the log and its severity, as data (no reader searches the note's text).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from bridge_sim.errors import SimError
from bridge_sim.physics.fd.accuracy import check_time_step, recommended_time_step_s
from bridge_sim.sim.severity import Severity

#: smallest time step accepted [s] (below it no machine keeps up with real time)
MIN_TIME_STEP_S = 1e-4


@dataclass(frozen=True)
class TimeStep:
    """The step [s] a run integrates with; ``note`` (None: nothing to say) is logged at
    ``severity``: OK for a step chosen from the bridge, WARN for a coarse one or one past
    the stability limit accepted by allow_coarse_time_step."""

    seconds: float
    note: str | None = None
    severity: Severity = Severity.OK


def resolve_time_step(params, config, init_mode, same: bool) -> TimeStep:
    """The step to integrate with: chosen from the bridge when ``config.time_step`` is 0,
    else checked. The accuracy follows omega dt of the galloping mode. Chosen and warned
    about: for the critical mode and the initial one (what the run integrates; ``same``:
    they are one). Refused (SimError): past the stability limit of every mode that can
    gallop up to max_wind_speed and of the initial mode, so no accepted step diverges."""
    start = () if same else (init_mode,)
    dt = float(config.time_step)
    if dt == 0.0:
        dt = recommended_time_step_s(params, None, modes=start)
        tick, sample = float(config.tick_s), float(config.sample_s)
        how = ''
        if math.isfinite(sample) and sample > 0:
            per = math.ceil(sample / dt - 1e-9)
            dt = sample / per  # divides the sensors' sampling period
            how = f', {per} per sensor sample'
        elif math.isfinite(tick) and tick > 0:
            per_tick = math.ceil(tick / dt - 1e-9)
            dt = tick / per_tick  # divides the tick: a new state every tick
            how = f', {per_tick} per publish tick'
        return TimeStep(dt, f'time step {dt:.4g} s chosen from the bridge{how} '
                            '(expected settled-amplitude error < 0.01 %)', Severity.OK)
    if not (math.isfinite(dt) and dt >= MIN_TIME_STEP_S):
        raise SimError(f'time_step {dt:g} s must be 0 (chosen from the bridge) or '
                       f'at least {MIN_TIME_STEP_S:g} s')
    u_max = params.u_from_U(config.max_wind_speed)
    try:
        check_time_step(params, dt, u_max, unit=' s', modes=(init_mode,))
        coarse = check_time_step(params, dt, None, unit=' s', modes=start)
    except ValueError as exc:
        if not config.allow_coarse_time_step:
            raise SimError(f'{exc} (or set allow_coarse_time_step)') from None
        return TimeStep(dt, f'{exc}; accepted because allow_coarse_time_step is set',
                        Severity.WARN)
    return TimeStep(dt, coarse, Severity.WARN if coarse else Severity.OK)
