"""How a record is cut into windows, and modes a window cannot resolve (issue 27 items 4-6):
under-resolved modes named, the default fmin, partial tails, windows at the wind's steps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_sim.identification import (
    Record,
    forecast,
    identify_record,
    identify_window,
    prepare,
)
from bridge_sim.identification.plan import fixed_windows, wind_windows
from bridge_sim.identification.ssi import Mode
from bridge_sim.identification.synthetic import beam_shapes, modal_record
from bridge_sim.identification.window import (
    UNDER_RESOLVED_DECAYS,
    UNDER_RESOLVED_STD,
    _resolve,
    default_fmin,
    periods_needed,
    under_resolved_std,
)

SHAPES = beam_shapes(np.linspace(0.1, 0.9, 8), 2)


def test_periods_needed_is_a_block_per_correlation_time():
    """blocks / (2 pi zeta): each of the 10 blocks one correlation time 1/(zeta omega)
    long; the Cramer-Rao bound's relative std there is 1/sqrt(blocks)."""
    assert periods_needed(0.002) == pytest.approx(10 / (2 * math.pi * 0.002))
    f, z = 0.3, 0.004
    T = periods_needed(z) / f
    bound = math.sqrt(z / (2 * math.pi * f * T)) / z
    assert bound == pytest.approx(1 / math.sqrt(10))
    assert periods_needed(0.0) == math.inf and periods_needed(-1e-3) == math.inf


def test_a_mode_near_fmin_with_little_damping_is_named_under_resolved():
    """The issue's fourth failure: a critical mode at 0.108 Hz (1.08x fmin) with damping
    0.2 % in 1 h (390 periods; 796 needed) beside a 0.35 Hz mode at 1 % (1260 periods,
    159 needed). The first is named (under_resolved, a note with its periods, a std of
    at least 1.5x the Cramer-Rao bound); the second is not; both are found."""
    fs, T = 5.0, 3600.0
    y = modal_record([0.108, 0.35], [0.002, 0.01], SHAPES, fs, T, seed=1)
    w = identify_window(y, fs, wind_m_per_s=20.0)
    low = [m for m in w.modes if abs(m.frequency_hz / 0.108 - 1) < 0.02]
    high = [m for m in w.modes if abs(m.frequency_hz / 0.35 - 1) < 0.02]
    assert len(low) == 1 and len(high) == 1
    assert w.under_resolved == (low[0].frequency_hz,)
    note = [n for n in w.notes if 'under-resolved' in n]
    assert len(note) == 1 and f'{low[0].frequency_hz:.4g} Hz' in note[0]
    m = low[0]
    assert f'{m.frequency_hz * T:.0f} periods' in note[0]
    wt = 2 * math.pi * m.frequency_hz * T
    bound = math.sqrt(max(m.damping_ratio, UNDER_RESOLVED_DECAYS / wt) / wt)
    assert m.damping_ratio_std >= UNDER_RESOLVED_STD * bound * (1 - 1e-12)
    assert 'Cramer-Rao bound sqrt(zeta / (omega T))' in note[0]
    assert any('within 10 % of the lowest frequency searched' in n for n in w.notes)
    assert w.to_dict()['under_resolved_hz'] == [m.frequency_hz]


def _mode(f, z, s):
    return Mode(f, z, 1e-4, s, (1.0, 0.5), ('a', 'b'), 10, 20)


def test_under_resolved_notes_say_what_is_true():
    """Issue 27's wording: a damping whose one-std lower end is at or below zero has no
    count of periods that resolves it; the note says its damping cannot be told from
    zero and what the window does resolve (it used to read '13593 periods, more
    needed'). A finite count is given as a count. The std: 1.5x the Cramer-Rao bound of
    the damping, or of UNDER_RESOLVED_DECAYS / (omega T) when the damping reads lower."""
    T = 3600.0
    (m,), under, (note,) = _resolve([_mode(0.3, 0.0002, 0.0003)], T, 10, 0.0, T)
    assert under == (0.3,)
    assert 'cannot be told from zero' in note and 'more needed' not in note
    assert '1080 periods here resolve a damping of 0.15 % or more' in note  # 10/(2 pi 1080)
    wt = 2 * math.pi * 0.3 * T
    assert m.damping_ratio_std == pytest.approx(
        UNDER_RESOLVED_STD * math.sqrt(UNDER_RESOLVED_DECAYS / wt / wt), rel=1e-12)
    (m,), _, (note,) = _resolve([_mode(0.3, 0.0012, 0.0004)], T, 10, 0.0, T)
    assert f'1080 periods, {periods_needed(0.0008):.0f} needed for its damping 0.12' in note
    assert m.damping_ratio_std == pytest.approx(
        UNDER_RESOLVED_STD * math.sqrt(0.0012 / wt), rel=1e-12)
    assert under_resolved_std(0.003, 0.01, 0.3, T) == 0.01  # a larger jackknife std stays
    assert _resolve([_mode(0.3, 0.01, 0.001)], T, 10, 0.0, T)[1:] == ((), [])


@pytest.mark.slow
def test_an_under_resolved_critical_mode_is_forecast_or_named_never_replaced():
    """A 0.108 Hz critical mode in 1 h windows, damping 0.6 % (1 - U / 40) at 4 winds,
    beside a 0.35 Hz mode falling later (Uc 60): the warning is on the 0.108 Hz track (it
    is the lowest, whatever its status), and where a window under-resolves it the track
    and the printed outlook say so."""
    fs, T = 5.0, 3600.0
    ws = []
    for k, U in enumerate([12.0, 20.0, 27.0, 32.0]):
        y = modal_record([0.108, 0.35], [0.006 * (1 - U / 40.0), 0.012 * (1 - U / 60.0)],
                         SHAPES, fs, T, seed=10 + k)
        ws.append(identify_window(y, fs, start_s=k * T, wind_m_per_s=U))
    out = forecast(ws)
    g = out.governing
    assert g is not None and g.frequency_hz == pytest.approx(0.108, rel=0.02)
    crit = out.tracks[g.track]
    assert crit.windows == 4
    assert crit.under_resolved_windows >= 1  # at 32 m/s: 0.12 %, 1300 periods needed
    assert 'under-resolved' in out.describe() and 'under-resolved' in g.why
    assert out.earliest_m_per_s <= 40.0


def test_the_default_fmin_follows_the_window():
    """0.1 Hz for windows long enough; higher for short ones, so a short record is
    identified (the lags fit 10 blocks) rather than refused; never lower."""
    assert default_fmin(3600.0, 5.0) == 0.1
    assert default_fmin(10800.0, 20.0) == 0.1
    f = default_fmin(200.0, 10.0)
    assert f == pytest.approx(40 / (200 - 8)) and f > 0.1
    y = modal_record([0.6, 1.4], [0.02, 0.02], SHAPES, 10.0, 200, seed=2)
    with pytest.raises(Exception, match='too short|periods'):
        identify_window(y, 10.0)  # the old default, 0.1 Hz
    w = identify_window(y, 10.0, fmin_hz=None)
    assert any(abs(m.frequency_hz / 0.6 - 1) < 0.02 for m in w.modes)
    assert any('the band starts at' in n for n in w.notes)


def test_a_short_tail_is_dropped_and_a_long_one_kept_by_its_length():
    spans, notes = fixed_windows(1000, 1.0, 300)
    assert spans == [(0, 300), (300, 600), (600, 900)]
    assert len(notes) == 1
    assert 'window 900-1000 s left out: a tail of 33 % of a window' in notes[0]
    spans, notes = fixed_windows(1000, 1.0, 400)
    assert spans == [(0, 400), (400, 800), (800, 1000)]
    assert 'window 800-1000 s: a tail of 50 % of a window, kept' in notes[0]
    assert 'counts in the forecast by its length' in notes[0]
    assert fixed_windows(900, 1.0, 300) == ([(0, 300), (300, 600), (600, 900)], [])
    # through identify_record: the tail's window is not identified
    fs = 5.0
    y = modal_record([0.35, 0.62], [0.01, 0.01], SHAPES, fs, 2 * 1200 + 400, seed=3)
    t = np.arange(len(y)) / fs
    rec = prepare(Record(t, y, tuple(f's{j}' for j in range(8))))
    wins, notes = identify_record(rec, 1200.0)
    assert len(wins) == 2 and any('left out' in n for n in notes)


def _wind_record(levels, hold_s, *, fs=2.0, noise=0.0, seed=0):
    """A record with zero accelerations (only the plan is tested) and a wind read at 1 Hz
    that steps through ``levels`` every hold_s, with white reading noise of std
    ``noise`` x level (a turbulent anemometer's 1 s readings)."""
    rng = np.random.default_rng(seed)
    n = int(len(levels) * hold_s * fs)
    t = np.arange(n) / fs
    wt = np.arange(0.0, len(levels) * hold_s, 1.0)
    wv = np.repeat(levels, int(hold_s))[:len(wt)].astype(float)
    wv = wv * (1 + noise * rng.standard_normal(len(wv)))
    acc = rng.standard_normal((n, 2))
    return prepare(Record(t, acc, ('a', 'b'), wt, wv))


def test_windows_split_at_the_steps_of_the_mean_wind():
    """Five steps of 1 h (13.7-29 m/s, steps of 9-37 %) with 10 % reading noise (1 s
    readings of turbulence I_u 0.1): one window a step, each starting 600 s after its
    step (the settling left out), the steps found to within 30 s (a least-squares split
    of noisy readings is off by about (noise / step)^2 readings times a few: up to 87 s
    measured at 20 % noise, 0-9 s at 10 %); the windows' winds are the levels."""
    levels = [13.7, 18.8, 23.9, 26.5, 29.0]
    rec = _wind_record(levels, 3600.0, noise=0.1)
    spans, notes = wind_windows(rec)
    assert len(spans) == 5
    starts = [a / rec.fs for a, _ in spans]
    ends = [b / rec.fs for _, b in spans]
    assert starts[0] == 0.0
    np.testing.assert_allclose(starts[1:], [3600.0 * k + 600 for k in range(1, 5)], atol=30)
    np.testing.assert_allclose(ends[:-1], [3600.0 * k for k in range(1, 5)], atol=30)
    winds = [rec.mean_wind(a / rec.fs, b / rec.fs) for a, b in spans]
    np.testing.assert_allclose(winds, levels, rtol=0.01)
    assert any('change(s) of the mean wind' in n for n in notes)


def test_long_steps_are_cut_and_too_few_windows_halved():
    rec = _wind_record([15.0, 25.0], 9000.0)  # 2.5 h a step: 3 windows each, <= 3600 s
    spans, _ = wind_windows(rec)
    lengths = [(b - a) / rec.fs for a, b in spans]
    assert len(spans) == 6 and max(lengths) <= 3600.0
    rec = _wind_record([15.0, 25.0], 2400.0)  # two 40 min steps: halved to 3 windows
    spans, _ = wind_windows(rec)
    assert len(spans) == 3
    rec = _wind_record([20.0], 7200.0, noise=0.2)  # no step: 1800 s windows
    spans, notes = wind_windows(rec)
    assert [(b - a) / rec.fs for a, b in spans] == [1800.0] * 4
    assert 'does not step' in notes[-1]
