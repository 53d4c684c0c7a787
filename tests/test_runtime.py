"""The node's simulation core without ROS: wind validation, pacing in whole steps,
reset, and the regime beyond single-mode theory."""
import math

import numpy as np
import pytest

from bridge_sim.errors import BridgeSimError
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.sim.config import RuntimeConfig
from bridge_sim.sim.regime import Regime
from bridge_sim.sim.runtime import CALM_WIND_M_PER_S, BridgeRuntime, WindRejected
from bridge_sim.sim.severity import Severity

P = BridgeParams()


def test_wind_validation_keeps_the_last_valid_wind():
    rt = BridgeRuntime(P, RuntimeConfig(initial_wind_speed=30.0, max_wind_speed=80.0))
    for bad, why in ((float('nan'), 'not finite'), (float('inf'), 'not finite'),
                     (-1.0, 'negative'), (81.0, 'exceeds max_wind_speed'), ('x', 'number')):
        with pytest.raises(WindRejected, match=why):
            rt.set_wind(bad)
    assert rt.rejected == 5 and rt.wind == 30.0
    assert rt.sim.u == pytest.approx(P.u_from_U(30.0))
    rt.set_max_wind_speed(100.0)
    assert rt.set_wind(90.0) == 90.0


def test_advance_in_whole_steps_with_carry_and_a_step_budget():
    """Whole steps only; the remainder carries over, so simulated time stays within half
    a step of the time asked for (steps are counted from half a step), whatever the
    sequence of requests; past the budget the rest is dropped and time lags."""
    dt = 0.04
    rt = BridgeRuntime(P, RuntimeConfig(time_step=dt, initial_wind_speed=39.0))
    rng = np.random.default_rng(3)
    asked = 0.0
    for seconds in rng.uniform(0.0, 0.13, 200):
        done = rt.advance(seconds)
        n, wanted = done.steps, done.wanted
        asked += seconds
        assert n == wanted and abs(rt.sim_time_s - asked) <= 0.5 * dt + 1e-9
    t0 = rt.sim_time_s
    done = rt.advance(4.0, max_steps=10)  # cannot keep up: simulated time lags
    assert done.steps == 10 and done.wanted in (99, 100, 101) and done.lagging
    assert rt.sim_time_s == pytest.approx(t0 + 10 * dt)
    assert rt.sim.dt == pytest.approx(dt * P.Omega)  # the physics is unchanged


def test_jittery_ticks_of_exactly_one_step_give_one_step_each():
    """Ticks one step apart whose times jitter by up to 0.2 step each way (the wall clock
    of a timer: a late tick is followed by a short one; two ticks then differ by less
    than half a step) get one step each."""
    dt = 0.02
    rt = BridgeRuntime(P, RuntimeConfig(time_step=dt, initial_wind_speed=30.0, n_intervals=32))
    rng = np.random.default_rng(4)
    times = dt * (np.arange(301) + rng.uniform(-0.2, 0.2, 301))
    steps = [rt.advance(b - a).steps for a, b in zip(times[:-1], times[1:])]
    assert set(steps) == {1}


def test_reset_and_frames_in_si_units():
    rt = BridgeRuntime(P, RuntimeConfig(initial_amplitude=0.5, initial_wind_speed=39.0))
    rt.advance(200.0)
    f = rt.frame(1_800_000_000_000_000_000)
    assert f.x_m[0] == 0.0 and f.x_m[-1] == pytest.approx(195.0) and len(f.z_m) == 129
    assert f.z_m[0] == 0.0 == f.z_m[-1] and f.regime == 'galloping'
    assert f.steady_amplitude_m == pytest.approx(rt.msm.a_plus(rt.sim.u) * 195.0)
    rt.reset()
    assert rt.modal_amplitude() * 195.0 == pytest.approx(0.5, rel=1e-12)
    assert rt.amp.a * 195.0 == pytest.approx(0.5, rel=1e-12)
    # the clock never goes back: still the 200 s advanced (in whole steps: within one)
    assert abs(rt.sim_time_s - 200.0) < rt.time_step


def test_regime_beyond_the_next_critical_speed():
    rt = BridgeRuntime(P, RuntimeConfig(initial_wind_speed=55.0))
    assert rt.next_uc == pytest.approx(51.5, abs=0.05)
    assert rt.regime() == Regime.BEYOND


@pytest.mark.parametrize('mode, label', [('critical', 'antisymmetric 1'),
                                         ('symmetric 1', 'symmetric 1'),
                                         ('a2', 'antisymmetric 2')])
def test_initial_modes(mode, label):
    """The amplitude equation follows the excited mode: its start is the FD projection on
    that mode, equal to the requested amplitude to the grid's sampling of the shape (the
    mode is set on the grid exactly, so 1e-9 relative is round-off), and the projections
    on the other reported modes vanish (orthogonality on the grid, to 1e-3 of a0: the
    discrete modes are not exactly orthogonal)."""
    a0 = 0.2
    rt = BridgeRuntime(P, RuntimeConfig(initial_mode=mode, n_intervals=64,
                                        initial_amplitude=a0))
    assert rt.init_mode.label == label and rt.tracked.mode.label == label
    assert rt.amp.a * P.span == pytest.approx(a0, rel=1e-9)
    assert rt.modal_amplitude() * P.span == pytest.approx(a0, rel=1e-9)
    amps = dict(zip(rt.mode_labels, rt.mode_amplitudes_m()))
    short = label[0].upper() + label.split()[-1]
    assert amps[short] == pytest.approx(a0, rel=1e-9)
    assert all(abs(v) < 1e-3 * a0 for k, v in amps.items() if k != short), amps
    assert rt.dominant_mode() == short


def test_symmetric_start_above_its_uc_is_seen():
    """Issue 13.3: start in symmetric 1 above its Uc (51.5 m/s; max wind raised): the
    mode-amplitude topic sees S1 move while A1 stays at rest, and the MSM follows S1."""
    rt = BridgeRuntime(P, RuntimeConfig(initial_mode='symmetric 1', n_intervals=64,
                                        initial_wind_speed=53.0, initial_amplitude=0.5,
                                        max_wind_speed=100.0))
    rt.advance(200.0)
    amps = dict(zip(rt.mode_labels, rt.mode_amplitudes_m()))
    assert amps['S1'] > 0.5 and amps['A1'] < 1e-3 * amps['S1']
    assert rt.amp.a * P.span > 0.5  # the S1 amplitude equation grows too


@pytest.mark.parametrize('wind', [0.0, -0.0, 5e-324, 2.2e-308, 1e-300, 1e-100, 1e-10, 0.49,
                                  0.5, 1.0, 30.0, 80.0])
def test_every_small_or_valid_wind_runs(wind):
    """Issue 12.1: subnormal, tiny, -0.0 and ordinary winds never crash or diverge; below
    CALM_WIND_M_PER_S the wind is exactly calm."""
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_amplitude=2.0))
    U = rt.set_wind(wind)
    assert U == (0.0 if wind < CALM_WIND_M_PER_S else wind)
    assert math.copysign(1.0, U) == 1.0  # never -0.0
    rt.advance(20.0)
    assert not rt.diverged and math.isfinite(rt.modal_amplitude())


@pytest.mark.parametrize('wind', [float('nan'), float('inf'), -float('inf'), -1e-300, -1.0,
                                  80.000001, 1e308, 'x', None, 10**400])
def test_bad_winds_are_rejected_and_counted(wind):
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=16, initial_wind_speed=30.0))
    with pytest.raises(WindRejected):
        rt.set_wind(wind)
    assert rt.rejected == 1 and rt.wind == 30.0


def test_mode_index_is_bounded():
    """initial_mode 's100000' used to scan for 100000 symmetric modes (a hang)."""
    with pytest.raises(BridgeSimError, match='mode index must be 1..'):
        BridgeRuntime(P, RuntimeConfig(initial_mode='s100000', n_intervals=64))


def test_bad_initial_mode():
    with pytest.raises(BridgeSimError, match="expected 'critical'"):
        BridgeRuntime(P, RuntimeConfig(initial_mode='torsional'))


def test_published_amplitude_is_steady_on_a_limit_cycle():
    """Issue 13.4: the instantaneous envelope sqrt(q^2 + (q'/omega)^2) ripples by 0.3-1 %
    peak to peak on the settled cycle (its third harmonic); the lock-in amplitude the
    runtime publishes does not. Bound 2e-5 peak to peak: 1/100 of the smallest ripple the
    issue measured for the instantaneous envelope (the lock-in's own residual is a
    second-order frequency-mismatch term, about 1e-6 here)."""
    a_plus = P.span * critical_mode_plus(39.0)
    rt = BridgeRuntime(P, RuntimeConfig(initial_wind_speed=39.0, initial_amplitude=a_plus))
    rt.advance(1500.0)  # settled: the transient from the MSM's a+ decays in a few 100 s
    lock, inst = [], []
    for _ in range(3 * 71):  # three periods at one sample per step (71 steps a period)
        rt.advance_steps(1)
        lock.append(rt.modal_amplitude() * P.span)
        inst.append(P.span * float(rt.projector.amplitudes(rt.sim.x, rt.sim.v)[rt._tracked_index]))
    lock, inst = np.array(lock), np.array(inst)
    ripple_inst = np.ptp(inst) / inst.mean()
    ripple_lock = np.ptp(lock) / lock.mean()
    assert ripple_inst > 2e-3, ripple_inst  # the defect exists at this wind
    assert ripple_lock < 2e-5, ripple_lock
    assert lock.mean() == pytest.approx(a_plus, rel=5e-3)  # FD vs MSM a+ (Fig. 5d: 2e-4)


def critical_mode_plus(U: float) -> float:
    from bridge_sim.physics.model.msm import critical_mode

    c = critical_mode(P)
    return c.a_plus(P.u_from_U(U))


def test_time_step_follows_the_bridge():
    """Issue 13.2/12.10: 0 picks omega dt = 0.088 on the critical mode (the case study's
    0.01, i.e. 0.0399 s); a coarse step is accepted with a note stating its expected
    error; one past the stability limit is refused unless allow_coarse_time_step."""
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32))
    assert rt.time_step == pytest.approx(0.01 / P.Omega, rel=1e-12)
    assert 'chosen from the bridge' in rt.step.note and rt.step.severity == Severity.OK
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.04))
    assert rt.time_step == 0.04 and rt.step.note is None and rt.step.severity == Severity.OK
    # below 51.5 m/s only A1 gallops, so its stability limit (0.227 s) applies: 0.09 s is
    # accepted but coarse (omega dt = 0.2, error bound 0.16 %); up to 80 m/s it is refused
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.09, max_wind_speed=40.0))
    assert 'coarse' in rt.step.note and '%' in rt.step.note
    assert rt.step.severity == Severity.WARN  # the log level is data, not found in the text
    with pytest.raises(BridgeSimError, match='too large for this bridge'):
        BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.09))
    with pytest.raises(BridgeSimError, match='too large for this bridge'):
        BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.5))
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, time_step=0.5,
                                        allow_coarse_time_step=True))
    assert 'allow_coarse_time_step' in rt.step.note and rt.step.severity == Severity.WARN
    # a start in symmetric 2 (omega 4x the critical one) gets a finer automatic step
    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_mode='symmetric 2'))
    assert rt.time_step < 0.5 * 0.01 / P.Omega


def test_no_getter_changes_the_state():
    """Issue 28.1: reading the amplitudes, the dominant mode or a frame changes nothing
    (the old _envelopes() consumed the stored samples): a run read after every advance and
    one read only at the end give the same frame, bit for bit."""
    cfg = RuntimeConfig(n_intervals=32, initial_wind_speed=38.0)
    read, quiet = BridgeRuntime(P, cfg), BridgeRuntime(P, cfg)
    for k in range(60):
        for rt in (read, quiet):
            rt.advance_steps((1, 5, 40)[k % 3])
        for _ in range(3):
            read.modal_amplitude(), read.mode_amplitudes_m(), read.dominant_mode()
            read.frame(k)
    a, b = read.frame(0), quiet.frame(0)
    np.testing.assert_array_equal(a.z_m, b.z_m)
    np.testing.assert_array_equal(a.extra.mode_amplitudes_m, b.extra.mode_amplitudes_m)
    assert (a.modal_amplitude_m, a.msm_amplitude_m) == (b.modal_amplitude_m, b.msm_amplitude_m)


def test_the_tick_loop_orders_its_outputs_and_carries_severities():
    """Issue 28.1: the tick loop runs without ROS; a tick that advances gives /clock first,
    then the frame, then the regime change's event (at the regime's severity) and
    "diagnostics now"; a paused tick advances nothing."""
    from bridge_sim.sim.frame import Event, Frame
    from bridge_sim.sim.loop import DIAGNOSTICS, Clock, SimLoop
    from bridge_sim.sim.pacer import RealTimePacer
    from bridge_sim.sim.regime import Regime

    rt = BridgeRuntime(P, RuntimeConfig(n_intervals=32, initial_wind_speed=20.0,
                                        time_step=0.04))
    t = [0.0]
    loop = SimLoop(rt, RealTimePacer(50.0, 1.0, clock=lambda: t[0], perf=lambda: t[0]),
                   start_ns=1_000_000_000)
    out = loop.tick()
    assert isinstance(out[0], Clock) and isinstance(out[1], Frame)
    assert out[0].stamp_ns == out[1].stamp_ns == loop.stamp_ns() > 1_000_000_000
    rt.set_wind(40.0)  # past Uc: the deck gallops
    t[0] += 0.2  # five steps of wall time
    out = loop.tick()
    kinds = [type(o) for o in out]
    assert kinds[:2] == [Clock, Frame] and Event in kinds and out[-1] is DIAGNOSTICS
    ev = next(o for o in out if isinstance(o, Event))
    assert out[1].regime == Regime.GALLOPING and ev.level == Severity.WARN
    assert 'stable -> galloping' in ev.text
    loop.pause(True)
    t[0] += 0.2
    assert not [o for o in loop.tick() if isinstance(o, (Clock, Frame))]
    wind = loop.wind(float('nan'))
    assert [type(o).__name__ for o in wind] == ['Log', 'Event']
    assert wind[0].severity == wind[1].level == Severity.WARN and rt.wind == 40.0
