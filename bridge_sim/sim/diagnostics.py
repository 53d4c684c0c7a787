"""The bridge's /diagnostics status, composed in one pure place.

``compose(runtime, pacer, state)`` gives the values (keyed by ``frame.Diag``), the level
(a ``Severity``) and the message of the node's DiagnosticStatus. The node only
converts and publishes the result; the view of a recording reads the same keys back.
No ROS here: ``state`` carries what only the node knows (paused, the recorder, the
clock publishers).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from bridge_sim.sim.frame import Diag, Regime
from bridge_sim.sim.severity import Severity


@dataclass(frozen=True)
class NodeState:
    """What the node knows beside the runtime and the pacer."""

    paused: bool = False
    recording: str = 'off'  # 'off' | 'on' | 'stopped'
    recording_error: str | None = None
    publish_clock: bool = False
    clock_publishers: int = 0
    real_time_factor: float = 1.0
    use_sim_time: bool = False  # following another node's /clock (lockstep)
    sensor_gravity: float | None = None  # [m/s^2] in the Imu readings; None: no sensors
    clock_lag_s: float = 0.0  # use_sim_time: the followed clock's time not simulated yet
    clock_lagging: bool = False  # ... by more than ClockFollower.LAG_WARN_S
    clock_waiting_s: float = 0.0  # use_sim_time: ahead of a clock that went back [s]
    clock_jumps_back: int = 0
    peer_failures: int = 0  # callbacks on outside data that failed (ros.guard), dropped
    peer_failure: str | None = None  # the latest one: 'source: error'


@dataclass(frozen=True)
class Diagnostics:
    values: dict
    level: Severity
    message: str


def or_none(x: float):
    """A finite number, or 'none' where the quantity does not exist (U* of a
    supercritical Hopf, the basin of an unbounded section)."""
    return x if math.isfinite(x) else 'none'


def compose(rt, pacer, state: NodeState) -> Diagnostics:
    vals = values(rt, pacer, state)
    level, message = _simulation_level(rt, pacer, state, vals)
    mon = rt.monitor
    if mon is not None and mon.names:
        if mon.level > level:
            level, message = mon.level, f'acceleration alarm: {mon.alarm.reason}'
    return Diagnostics(vals, level, message)


def values(rt, pacer, state: NodeState) -> dict:
    """The DiagnosticStatus values (keys ``Diag`` and a few free ones)."""
    qs = rt.msm.quasi_steady(rt.wind)
    summ = rt.msm.summary(rt.sim.u)
    status = 'diverged' if rt.diverged else ('paused' if state.paused else 'running')
    vals = {
        Diag.REGIME: str(rt.regime()),
        Diag.STATUS: status,
        Diag.WIND: rt.wind,
        Diag.UC: rt.msm.Uc,
        Diag.U_STAR: or_none(rt.msm.U_star),
        'bifurcation': summ['kind'],
        'U_fold [m/s]': or_none(summ['U_fold [m/s]']),
        'basin [m]': or_none(summ['basin_m']),
        Diag.NEXT_UC: rt.next_uc,
        'single_mode_limit [m/s]': rt.single_mode_limit,
        'single_mode_limit_source': rt.single_mode_source,
        Diag.CRITICAL_MODE: rt.msm.mode.label,
        'tracked_mode': rt.tracked.mode.label,
        'dominant_mode': rt.dominant_mode(),
        Diag.MODAL_AMPLITUDE: rt.modal_amplitude() * rt.params.span,
        Diag.MSM_AMPLITUDE: rt.amp.a * rt.params.span,
        Diag.STEADY_AMPLITUDE: rt.steady_amplitude_m(),
        Diag.SIM_TIME: rt.sim_time_s,
        Diag.RTF_REQUESTED: pacer.real_time_factor,
        Diag.RTF_ACHIEVED: pacer.achieved_rtf,
        Diag.STEP_TIME: pacer.step_cost_s * 1e6,
        Diag.TICK_TIME: pacer.last_tick_s * 1e3,
        Diag.OVERRUNS: pacer.overruns,
        Diag.REJECTED_WIND: rt.rejected,
        Diag.QS_RATIO: qs['ratio'],
        Diag.QS_VALID: qs['valid'],
        Diag.N_INTERVALS: rt.config.n_intervals,
        Diag.TIME_STEP: rt.config.time_step,
        'recording': state.recording,
    }
    vals['clock'] = ('following /clock (use_sim_time)' if state.use_sim_time
                     else 'published (/clock)' if state.publish_clock else 'none')
    vals['clock_publishers'] = state.clock_publishers
    if state.use_sim_time:  # lag in the followed clock's own time
        vals['clock_lag [s]'] = state.clock_lag_s
        vals['clock_jumps_back'] = state.clock_jumps_back
    vals['peer_failures'] = state.peer_failures
    if state.peer_failure is not None:
        vals['peer_failure_last'] = state.peer_failure
    mon = rt.monitor
    if mon is not None:
        vals['turbulence_intensity'] = mon.config.turbulence_intensity
        if mon.names:
            vals[Diag.ALARM_LEVEL] = mon.level.label
            vals[Diag.ALARM_WARN] = mon.alarm.p.accel_warn
            vals[Diag.ALARM_ERROR] = mon.alarm.p.accel_error
            vals[Diag.ALARM_WINDOW] = mon.alarm.p.window
            vals[Diag.ALARM_HOLD] = mon.alarm.p.hold
            vals['sensors'] = ','.join(mon.names)
            vals['sensor_rate [Hz]'] = mon.rate
            if state.sensor_gravity is not None:
                vals[Diag.SENSOR_GRAVITY] = state.sensor_gravity
    if rt.diverged:
        vals[Diag.ERROR] = rt.error
    elif state.recording_error:
        vals[Diag.ERROR] = state.recording_error
    return vals


def _simulation_level(rt, pacer, state: NodeState, vals: dict) -> tuple[Severity, str]:
    """(level, message): ERROR for a divergence or a failed recording, WARN while the
    deck gallops (or the MSM no longer applies, or the node falls behind), else OK.
    The same levels as the Rerun event log."""
    regime = Regime.parse(vals[Diag.REGIME])
    if rt.diverged:
        return Severity.ERROR, f'integration stopped: {rt.error}; call ~/reset'
    if state.recording_error:
        return Severity.ERROR, state.recording_error
    if regime == Regime.BEYOND:
        return Severity.WARN, (f'past the single-mode limit {rt.single_mode_limit:.1f} m/s '
                        f'({rt.single_mode_source}): MSM prediction invalid')
    if regime == Regime.UNBOUNDED:
        return Severity.WARN, (f'unbounded growth at {rt.wind:.2f} m/s: no stable cycle '
                        f'({vals["bifurcation"]} Hopf); amplitude '
                        f'{vals[Diag.MODAL_AMPLITUDE]:.2f} m')
    if regime.level == Severity.WARN:
        return Severity.WARN, (f'galloping at {rt.wind:.2f} m/s: amplitude '
                        f'{vals[Diag.MODAL_AMPLITUDE]:.2f} m')
    if state.use_sim_time and state.clock_waiting_s > 0:
        return Severity.WARN, (f'the followed /clock went back: waiting until it passes '
                               f'bridge time {rt.sim_time_s:.6g} s again '
                               f'({state.clock_waiting_s:.6g} s to go)')
    if state.use_sim_time and state.clock_lagging:
        return Severity.WARN, (f'behind the followed /clock: {state.clock_lag_s:.3g} s of '
                               'its time not simulated yet')
    if not state.use_sim_time and pacer.behind:  # real time: the factor asked for
        return Severity.WARN, (f'behind real time: factor {pacer.achieved_rtf:.0f} of '
                        f'{state.real_time_factor:g} requested')
    if state.use_sim_time and state.clock_publishers == 0:
        return Severity.WARN, 'use_sim_time: waiting for a /clock publisher'
    if state.clock_publishers > 1:
        return Severity.WARN, f'{state.clock_publishers} publishers on /clock'
    return Severity.OK, f'{regime} at {rt.wind:.2f} m/s'
