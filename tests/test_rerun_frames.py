"""Recording -> frames: the node's ticks rebuilt from real CDR messages."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_sim.sim.frame import Event, Frame
from bridge_sim.sim.regime import Regime
from bridge_sim.sim.severity import Severity

pytest.importorskip('rerun')
from msgs_adapter.rerun import frames_from_messages, parse_number  # noqa: E402
from support.rerun import T0, frames_of, node_messages, simulate

SIX = lambda v: f'{v:.6g}'  # noqa: E731 - the writer of older recordings


@pytest.mark.parametrize('order', ['node', 'reversed'])
def test_frames_from_messages_rebuilds_the_ticks(bridge, order):  # noqa: F811
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 60))
    msgs = node_messages(frames, order=order)
    got = list(frames_from_messages(msgs, params))
    rebuilt = frames_of(got)
    events = [g for g in got if isinstance(g, Event)]
    assert len(rebuilt) == len(frames)
    for a, b in zip(rebuilt, frames):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_array_equal(a.z_m, b.z_m)  # float64 from deck/displacement
        np.testing.assert_allclose(a.x_m, b.x_m, rtol=1e-6)  # float32 from deck/points
        assert a.modal_amplitude_m == b.modal_amplitude_m
        assert a.msm_amplitude_m == b.msm_amplitude_m
        assert a.steady_amplitude_m == b.steady_amplitude_m
        assert a.regime == b.regime and isinstance(a.regime, Regime)
        # full-precision sim time: the stamps are rounded to 1 ns, and anchor + integer
        # ns difference adds float64 rounding of a ~1e2 s value (~1e-14 s)
        assert a.sim_time_s == pytest.approx(b.sim_time_s, rel=0, abs=1.5e-9)
    # the wind, sampled only by /diagnostics here (the node's own recorder: every 10th
    # tick and at the regime change), is interpolated between the samples in time: the
    # ramp is linear in the tick index and the ticks are equally spaced up to the 1 ns
    # rounding of their stamps, so the error is at most (wind change between samples) x
    # 1 ns / (time between samples), plus float64 rounding; after the last sample (tick
    # 50) it is held
    wind = np.array([a.wind_speed for a in rebuilt])
    dU = (frames[-1].wind_speed - frames[0].wind_speed) / (len(frames) - 1) * 10
    dt_ns = frames[10].stamp_ns - frames[0].stamp_ns
    tol = abs(dU) * 1.0 / dt_ns + 1e-13
    np.testing.assert_allclose(wind[:51], [b.wind_speed for b in frames[:51]], rtol=0,
                               atol=tol)
    np.testing.assert_array_equal(wind[51:], frames[50].wind_speed)
    assert rebuilt[25].extra.wind_interpolated
    assert [e.level for e in events] == [Severity.OK, Severity.WARN]
    assert events[0].text.startswith('regime bistable at wind 33.00')
    assert 'bistable -> galloping' in events[1].text


def test_older_six_digit_recordings_still_read(bridge):  # noqa: F811
    """Diagnostics written with 6 significant digits: values within their resolution."""
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 60))
    rebuilt = frames_of(frames_from_messages(node_messages(frames, fmt=SIX), params))
    assert len(rebuilt) == len(frames)
    for a, b in zip(rebuilt, frames):
        # 6 digits of the sim time at the best anchor (the first sample, ~0.0x s): 5e-8 s
        # at most, plus the ns stamps
        assert a.sim_time_s == pytest.approx(b.sim_time_s, rel=0, abs=1e-7)
    # the wind samples are known to half a unit in their 6th digit (5e-5 at 33-36 m/s)
    wind = np.array([a.wind_speed for a in rebuilt[:51]])
    np.testing.assert_allclose(wind, [b.wind_speed for b in frames[:51]], rtol=0, atol=5e-5)


def test_parse_number_resolution():
    assert parse_number('34.1907') == (34.1907, pytest.approx(5e-5))
    assert parse_number('1.5e+06') == (1.5e6, pytest.approx(5e4))
    assert parse_number(repr(0.1 + 0.2))[0] == 0.1 + 0.2  # 17 digits round-trip exactly
    assert parse_number(repr(0.1 + 0.2))[1] == pytest.approx(5e-18)
    for bad in ('nan', 'inf', 'True', '', 'x1'):
        assert parse_number(bad) is None
    assert parse_number('-.25') == (-0.25, pytest.approx(5e-3))
    assert parse_number('12') == (12.0, pytest.approx(0.5))


def test_a_warning_is_known_by_its_wording_apart_from_its_numbers():
    from msgs_adapter.rerun.old_recordings import wording

    a = wording('behind real time: factor 180 of 200 (90.0%)')
    assert a == wording('behind real time: factor 17.5 of 200 (8.75%)') == \
        'behind real time: factor # of # #'
    assert a != wording('behind real time: clock 180 of 200 (90.0%)')


def test_frames_from_messages_namespace_and_wind_topic(bridge):  # noqa: F811
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 30))
    b1 = node_messages(frames, ns='/b1', wind_topic=True, diag_every=1000)
    b2 = node_messages(frames, ns='/b2', wind_topic=True, offset=1.0)
    mixed = [m for pair in zip(b1, b2) for m in pair] + b1[len(b2):] + b2[len(b1):]
    for ns, want_offset in ((None, 0.0), ('/b1', 0.0), ('b2', 1.0)):
        got = frames_of(frames_from_messages(mixed, params, namespace=ns))
        assert len(got) == len(frames), ns
        # the topic's float64 values, unchanged (the status agrees within its resolution)
        np.testing.assert_array_equal([g.wind_speed for g in got],
                                      [f.wind_speed + want_offset for f in frames])
        np.testing.assert_array_equal(got[-1].z_m, frames[-1].z_m + want_offset)


def test_frames_from_messages_warn_and_error_statuses_once_per_change(bridge):  # noqa: F811
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 40, U0=30.0, U1=31.0))
    levels = ['ok'] * 10 + ['warn'] * 20 + ['error'] * 10
    by_stamp = {f.stamp_ns: lv for f, lv in zip(frames, levels)}
    got = list(frames_from_messages(
        node_messages(frames, diag_every=5, level_of=lambda f: by_stamp[f.stamp_ns]), params))
    events = [(g.level, g.text.split(': ', 1)[0]) for g in got if isinstance(g, Event)]
    assert events == [(Severity.OK, 'regime bistable at wind 30.00 m/s'),
                      (Severity.WARN, 'bridge_sim'), (Severity.ERROR, 'bridge_sim')]


def test_frames_from_messages_flags_another_bridge(bridge):  # noqa: F811
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 5))
    other = params.replace(A1=-4.0)  # another deck section: Uc = 29.7 m/s
    from bridge_sim.physics.model.msm import critical_mode

    # the caller passes the MSM in (msgs_adapter computes no physics)
    got = list(frames_from_messages(node_messages(frames), other, msm=critical_mode(other)))
    warn = [g for g in got if isinstance(g, Event) and 'another bridge' in g.text]
    assert len(warn) == 1 and warn[0].level == Severity.WARN
    # the same bridge: no such warning
    assert not [g for g in frames_from_messages(node_messages(frames), params, msm=msm)
                if isinstance(g, Event) and 'another bridge' in g.text]


def test_messages_of_another_type_are_skipped_not_imported(bridge):  # noqa: F811
    """A file naming another type on a bridge topic: skipped with one warning, never
    decoded as that type (no import of a name found in a file)."""
    from dataclasses import replace

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 5))
    msgs = node_messages(frames, wind_topic=True)
    evil = [replace(m, type_name='idlelib/idle/X') if m.topic == '/deck/modal_amplitude'
            else m for m in msgs]
    garbled = [replace(m, data=b'\x00\x01') if m.topic == '/msm/amplitude' else m
               for m in evil]
    got = list(frames_from_messages(garbled, params))
    warns = [g.text for g in got if isinstance(g, Event) and g.level == Severity.WARN]
    assert sum('/deck/modal_amplitude has type idlelib/idle/X' in w for w in warns) == 1
    assert sum('/msm/amplitude has a message that does not decode' in w for w in warns) == 1
    rebuilt = frames_of(got)
    assert len(rebuilt) == len(frames)
    assert all(math.isnan(f.modal_amplitude_m) and math.isnan(f.msm_amplitude_m)
               for f in rebuilt)
    assert [f.steady_amplitude_m for f in rebuilt] == [f.steady_amplitude_m for f in frames]
    import sys
    assert 'idlelib.idle' not in sys.modules


def test_regime_filled_in_from_the_msm_when_not_recorded(bridge):  # noqa: F811
    """No /diagnostics at all: the regime and the steady amplitude come from the MSM of
    the bridge at the recorded wind (Regime members), beyond the next mode's Uc too."""
    params, msm = bridge
    from bridge_sim.physics.model.msm import next_critical_speed

    frames = frames_of(simulate(params, msm, 6, U0=30.0, U1=60.0))
    msgs = [m for m in node_messages(frames, wind_topic=True) if m.topic != '/diagnostics']
    nuc = next_critical_speed(params)
    # the MSM and the next Uc are passed in (msgs_adapter computes no physics) ...
    rebuilt = frames_of(frames_from_messages(msgs, params, msm=msm, next_uc=nuc))
    for f in rebuilt:
        u = params.u_from_U(f.wind_speed)
        want = Regime.BEYOND if f.wind_speed > nuc else Regime(msm.regime(u))
        assert f.regime is want
    assert {f.regime for f in rebuilt} >= {Regime.BEYOND, Regime.GALLOPING}
    assert rebuilt[0].stamp_ns > T0 and isinstance(rebuilt[0], Frame)
    # ... and without them nothing is filled in
    bare = frames_of(frames_from_messages(msgs, params))
    assert all(f.regime is None for f in bare)
