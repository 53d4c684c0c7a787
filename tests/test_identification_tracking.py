"""Modes tracked across windows by frequency and shape, and the warning governed by risk
(issue 27 items 1 and 2). Truths are known: synthetic records (``synthetic``) identified
for real, or modes built directly where only the tracker is under test."""
from __future__ import annotations

import numpy as np
import pytest

from bridge_sim.identification import WindowResult, forecast, identify_window, track_modes
from bridge_sim.identification.ssi import Mode
from bridge_sim.identification.synthetic import modal_record
from bridge_sim.identification.tracking import mac

STATIONS = np.linspace(0.1, 0.9, 8)
CHANNELS = tuple(f's{j}' for j in range(8))
# two shapes with MAC 0.37 (a vertical mode and a mode mixing it with the second)
SHAPE_A = np.sin(np.pi * STATIONS)
SHAPE_B = np.sin(np.pi * STATIONS) + 1.3 * np.sin(2 * np.pi * STATIONS)


def _mode(f, z, shape, s=3e-4, channels=CHANNELS):
    return Mode(f, z, 1e-4, s, tuple(float(v) for v in shape), channels, 20, 20)


def _win(k, U, modes):
    return WindowResult(3600.0 * k, 3600.0 * (k + 1), U, tuple(modes))


def test_the_shapes_differ_as_the_tests_say():
    a, b = _mode(0.3, 0.01, SHAPE_A), _mode(0.3, 0.01, SHAPE_B)
    assert mac(a, b) == pytest.approx(0.371, abs=1e-3)
    assert mac(a, _mode(0.3, 0.01, -2 * SHAPE_A)) == pytest.approx(1.0)
    one = _mode(0.3, 0.01, [1.0], channels=('s0',))
    assert mac(one, one) is None  # one channel: MAC says nothing


@pytest.mark.slow
@pytest.mark.parametrize('sep', [0.015, 0.03])
def test_a_close_pair_with_different_shapes_stays_two_tracks(sep):
    """The issue's first failure: a mode 1.5-3 % above the critical one, shapes MAC 0.37,
    identified for real from 1 h of 8 channels at 4 winds (damping of the critical mode
    0.012 (1 - U / 37.5), the other 0.008). Two tracks of 4 windows each, every member's
    MAC against its track >= 0.7 (measured >= 0.96), each within 0.5 % of its truth (the
    identification's accuracy); the forecast and the warning are on the critical mode,
    and the warning's wind does not lie above the true Uc (this seed)."""
    f1, f2, uc = 0.30, 0.30 * (1 + sep), 37.5
    ws = []
    for k, U in enumerate([12.0, 20.0, 27.0, 31.0]):
        y = modal_record([f1, f2], [0.012 * (1 - U / uc), 0.008],
                         np.column_stack([SHAPE_A, SHAPE_B]), 4.0, 3600, seed=k)
        ws.append(identify_window(y, 4.0, channels=CHANNELS, start_s=3600.0 * k,
                                  wind_m_per_s=U))
    tracks = [t for t in track_modes(ws) if len(t.members) >= 3]
    assert len(tracks) == 2
    assert [len(t.members) for t in tracks] == [4, 4]
    assert tracks[0].frequency_hz == pytest.approx(f1, rel=0.005)
    assert tracks[1].frequency_hz == pytest.approx(f2, rel=0.005)
    assert min(t.mac_min for t in tracks) >= 0.7
    assert mac(tracks[0].members[0].mode, tracks[1].members[0].mode) <= 0.5
    out = forecast(ws)
    assert out.forecast.mode_frequency_hz == pytest.approx(f1, rel=0.005)
    assert out.governing.frequency_hz == pytest.approx(f1, rel=0.005)
    assert out.earliest_m_per_s <= uc
    assert {t.windows for t in out.tracks if t.windows >= 3} == {4}


def test_crossing_frequencies_are_followed_by_shape():
    """Mode A's frequency rises 0.300 -> 0.310 Hz with the wind, B's falls 0.310 ->
    0.300: they cross between the third and fourth windows (all within 3 %, so frequency
    alone cannot tell them apart). Each track keeps one shape and its own dampings (A's
    falling, B's constant)."""
    winds = [10.0, 15.0, 20.0, 25.0, 30.0, 35.0]
    ws = []
    for k, U in enumerate(winds):
        fa, fb = 0.300 + 0.002 * k, 0.310 - 0.002 * k
        ws.append(_win(k, U, [_mode(fa, 0.01 - 2e-4 * U, SHAPE_A),
                              _mode(fb, 0.008, SHAPE_B)]))
    tracks = track_modes(ws)
    assert len(tracks) == 2
    for t in tracks:
        assert len(t.members) == 6
        shapes = {tuple(np.round(m.mode.shape, 9)) for m in t.members}
        assert len(shapes) == 1
        assert t.mac_min == pytest.approx(1.0)
    by_shape = {tuple(np.round(t.members[0].mode.shape, 9)): t for t in tracks}
    a = by_shape[tuple(np.round(SHAPE_A, 9))]
    assert [m.mode.damping_ratio for m in a.members] == pytest.approx(
        [0.01 - 2e-4 * U for U in winds])


def test_a_mode_missing_from_one_window_carries_on_its_track():
    winds = [10.0, 15.0, 20.0, 25.0, 30.0]
    ws = [_win(k, U, ([_mode(0.30, 0.01 - 2e-4 * U, SHAPE_A)] if k != 2 else [])
                      + [_mode(0.306, 0.008, SHAPE_B)]) for k, U in enumerate(winds)]
    tracks = track_modes(ws)
    assert sorted(len(t.members) for t in tracks) == [4, 5]
    a = min(tracks, key=lambda t: t.frequency_hz)
    assert [m.window for m in a.members] == [0, 1, 3, 4]


def test_a_mode_joins_at_most_one_track_and_a_track_takes_one_mode_a_window():
    """A window with two poles of one mode (same shape, 0.5 % apart) beside a track of
    that mode: the nearer continues the track, the other starts its own; no window gives
    a track two members, and no mode is in two tracks."""
    ws = [_win(k, 10.0 + 5 * k, [_mode(0.30, 0.01, SHAPE_A)]) for k in range(3)]
    ws.append(_win(3, 25.0, [_mode(0.3003, 0.01, SHAPE_A), _mode(0.3018, 0.01, SHAPE_A)]))
    ws.append(_win(4, 30.0, [_mode(0.30, 0.01, SHAPE_A)]))
    tracks = track_modes(ws)
    seen = [id(m.mode) for t in tracks for m in t.members]
    assert len(seen) == len(set(seen)) == 6
    for t in tracks:
        assert len({m.window for m in t.members}) == len(t.members)
    main = max(tracks, key=lambda t: len(t.members))
    assert len(main.members) == 5
    assert main.members[3].mode.frequency_hz == 0.3003


def test_one_channel_tracks_by_frequency_and_damping():
    """With one channel MAC says nothing (mac_min None): frequency and damping continuity
    decide, and two modes 5 % apart are two tracks."""
    one = ('s0',)
    ws = [_win(k, U, [_mode(0.30, 0.01 - 2e-4 * U, [1.0], channels=one),
                      _mode(0.315, 0.008, [1.0], channels=one)])
          for k, U in enumerate([10.0, 15.0, 20.0, 25.0])]
    tracks = track_modes(ws)
    assert [len(t.members) for t in tracks] == [4, 4]
    assert all(t.mac_min is None for t in tracks)


def test_a_falling_trend_not_yet_significant_governs_over_a_confident_forecast():
    """The issue's second failure: the critical mode (0.35 Hz, damping falling toward zero
    near 38 m/s, but zig-zagging: not significant) beside a third mode with a clean
    forecast at 80 m/s. The forecast may be the clean one, but the warning is on the
    caution, at a wind below its point crossing, and the JSON says why."""
    U = [13.7, 18.8, 23.9, 29.0]
    crit = [0.009, 0.003, 0.0065, 0.0025]
    clean = [0.015 * (1 - u / 80.0) for u in U]
    ws = [_win(k, u, [_mode(0.35, z, SHAPE_A), _mode(0.62, y, SHAPE_B)])
          for k, (u, z, y) in enumerate(zip(U, crit, clean))]
    out = forecast(ws)
    assert out.forecast.mode_frequency_hz == pytest.approx(0.62)
    assert out.forecast.critical_wind_m_per_s == pytest.approx(80.0, rel=1e-6)
    g = out.governing
    assert g.frequency_hz == pytest.approx(0.35) and g.status == 'caution'
    assert 'non-significant falling trend bounds the warning' in g.why
    cau = out.tracks[g.track]
    assert cau.status == 'caution' and cau.high_m_per_s is None
    assert out.earliest_m_per_s == cau.low_m_per_s < cau.critical_wind_m_per_s < 80.0
    d = cau.to_dict()
    assert set(d) >= {'frequency_hz', 'mac_min', 'windows', 'slope_per_m_per_s',
                      'critical_wind_m_per_s', 'low_m_per_s', 'high_m_per_s', 'status'}
    assert 'warning on mode 0.35 Hz' in out.describe()
    # without the clean mode there is no forecast at all, and still a warning
    alone = forecast([_win(k, w.wind_m_per_s, w.modes[:1]) for k, w in enumerate(ws)])
    assert alone.forecast is None and alone.reason
    assert alone.governing.status == 'caution'
    assert alone.earliest_m_per_s == pytest.approx(out.earliest_m_per_s)


def test_the_lowest_band_end_governs_not_the_lowest_forecast():
    """Two significant trends: A crosses zero at 40 m/s from noisy points (a wide band),
    B at 42 m/s from clean ones (a narrow band). The forecast is A's (the lowest
    critical wind); the warning is on whichever band starts lower, and it is never above
    either band's lower end."""
    rng = np.random.default_rng(4)
    U = np.array([12.0, 17.0, 22.0, 27.0, 30.0])
    za = 0.012 * (1 - U / 40.0) + 4e-4 * rng.standard_normal(5)
    zb = 0.006 * (1 - U / 42.0)
    ws = [_win(k, u, [_mode(0.35, a, SHAPE_A, s=6e-4), _mode(0.9, b, SHAPE_B, s=2e-5)])
          for k, (u, a, b) in enumerate(zip(U, za, zb))]
    out = forecast(ws)
    fcs = [t for t in out.tracks if t.status == 'forecast']
    assert len(fcs) == 2
    assert out.earliest_m_per_s == min(t.low_m_per_s for t in fcs)
    assert out.governing.why.startswith('lowest band end')
    assert out.earliest_m_per_s <= out.forecast.low_m_per_s


def test_a_track_not_seen_to_fall_bounds_only_beyond_the_winds_seen():
    """A mode whose damping rises a little (1 % + 2e-5 U, +- 0.1 %) gives no forecast;
    the band of its line reaches zero only far above the winds seen (status 'not
    falling'), so it bounds the warning there (it governs only alone)."""
    U = [10.0, 15.0, 20.0, 25.0, 30.0]
    ws = [_win(k, u, [_mode(0.5, 0.01 + 2e-5 * u + 1e-4 * (-1) ** k, SHAPE_A, s=1e-3)])
          for k, u in enumerate(U)]
    out = forecast(ws)
    (t,) = out.tracks
    assert out.forecast is None and 'does not fall' in out.reason
    assert t.status == 'not falling' and t.slope_per_m_per_s > 0
    assert t.low_m_per_s > 2 * max(U)
    assert out.governing.status == 'not falling'
    assert out.earliest_m_per_s == t.low_m_per_s


def test_a_mode_whose_damping_cannot_be_told_from_zero_bounds_the_warning_now():
    """A mode not seen to fall whose damping at the highest wind cannot be told from zero
    (0.1 % +- 0.1 %): 'undetermined', and the warning is at that highest wind (it may be
    at zero damping now), below another mode's comfortable forecast."""
    U = [10.0, 15.0, 20.0, 25.0]
    ws = [_win(k, u, [_mode(0.108, 0.001 + 1e-5 * u, SHAPE_A, s=1e-3),
                      _mode(0.35, 0.012 * (1 - u / 60.0), SHAPE_B, s=5e-5)])
          for k, u in enumerate(U)]
    out = forecast(ws)
    und = [t for t in out.tracks if t.frequency_hz == 0.108]
    assert und[0].status == 'undetermined' and und[0].low_m_per_s == 25.0
    assert out.forecast.mode_frequency_hz == 0.35
    assert out.earliest_m_per_s == 25.0 and out.governing.status == 'undetermined'
    assert 'cannot be told from zero' in out.governing.why
