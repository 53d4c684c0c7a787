"""SSI-cov identification and the galloping forecast on records with a known truth.

The records are modal oscillators under white-noise forces, discretised exactly (matrix
exponential, ``bridge_sim.identification.synthetic``): the identified frequencies and
damping ratios are compared with the ones the record was made from."""
import math

import numpy as np
import pytest

from bridge_sim.identification import (
    IdentificationError,
    WindowResult,
    fit_trend,
    forecast,
    identify_window,
)
from bridge_sim.identification.ssi import Mode
from bridge_sim.identification.synthetic import beam_shapes, modal_record

F5 = [0.35, 0.62, 1.10, 1.28, 1.9]
Z5 = [0.015, 0.013, 0.016, 0.007, 0.01]
STATIONS8 = np.linspace(0.1, 0.9, 8)


def _nearest(modes, f0):
    return min(modes, key=lambda m: abs(m.frequency_hz - f0))


def test_five_modes_from_one_hour_of_eight_channels():
    """5 modes (0.35-1.9 Hz, 0.7-1.6 %), 8 channels, 1 h at 20 Hz, 2 % sensor noise.
    Frequencies within 1 % (the issue's figure; the estimate's own scatter is ~0.1 %,
    the MC test below), damping within 3 of its jackknife stds or 25 % (the issue's
    figure for the critical mode), and each std below 35 % of the damping (1 h holds
    450-2500 cycles: std/zeta ~ 1/sqrt(2 pi zeta f T) ~ 5-10 %; the jackknife measured
    10-25 %, the most for the 1.9 Hz mode, which has a spurious cluster beside it)."""
    y = modal_record(F5, Z5, beam_shapes(STATIONS8, 5), 20.0, 3600, seed=1)
    res = identify_window(y, 20.0)
    for f0, z0 in zip(F5, Z5):
        m = _nearest(res.modes, f0)
        assert m.frequency_hz == pytest.approx(f0, rel=0.01)
        assert abs(m.damping_ratio - z0) < max(3 * m.damping_ratio_std, 0.25 * z0), m
        assert m.damping_ratio_std < 0.35 * z0
        assert 0 < m.frequency_std_hz < 0.005 * f0
    # shapes: MAC with the true sin(r pi s) above 0.95 (2 % noise on 8 channels)
    for r, f0 in enumerate(F5):
        phi = np.array(_nearest(res.modes, f0).shape)
        true = beam_shapes(STATIONS8, 5)[:, r]
        assert (phi @ true) ** 2 / (phi @ phi * (true @ true)) > 0.95


def test_offset_and_gravity_do_not_change_the_modes():
    """+9.81 m/s^2 on one channel (an Imu at rest, REP 145) and an offset on another give
    the same modes to 1e-9: the window's linear trend is removed before anything else."""
    y = modal_record(F5[:3], Z5[:3], beam_shapes(STATIONS8[:4], 3), 10.0, 1200, seed=3)
    a = identify_window(y, 10.0)
    y2 = y.copy()
    y2[:, 0] += 9.81
    y2[:, 2] -= 0.37
    b = identify_window(y2, 10.0)
    assert len(a.modes) == len(b.modes) >= 3
    for m, n in zip(a.modes, b.modes):
        assert m.frequency_hz == pytest.approx(n.frequency_hz, rel=1e-9)
        assert m.damping_ratio == pytest.approx(n.damping_ratio, rel=1e-7)


def test_a_fast_record_is_decimated_and_a_low_band_found():
    """A real bridge's 100 Hz record, modes 0.35 and 1.1 Hz, fmax 3 Hz: decimated by 6
    (fs 16.7 Hz); frequencies within 1 % as at the native rate."""
    y = modal_record([0.35, 1.1], [0.02, 0.01], beam_shapes([0.3, 0.6, 0.8], 2), 100.0,
                     1200, seed=4)
    res = identify_window(y, 100.0, fmax_hz=3.0)
    assert res.diagram.fs == pytest.approx(100 / 6)
    for f0 in (0.35, 1.1):
        assert _nearest(res.modes, f0).frequency_hz == pytest.approx(f0, rel=0.01)


@pytest.mark.slow
def test_many_channels_at_a_high_rate_find_the_low_modes():
    """A real bridge's array: 20 channels at 100 Hz, six modes 0.21-2.3 Hz, one channel
    dead, one with a 1 g offset, no fmax given. Before reference-based SSI the Toeplitz
    bound (i x channels <= 400) left lags of 0.2 s and the three modes below 1 Hz were
    missed; now the correlations are against 8 reference channels, the default band is
    identified in two parts with lags that fit each (a note says so) and every mode is
    found within 1 % in frequency and 25 % in damping (the synthetic tests' tolerance)."""
    f = [0.21, 0.45, 0.62, 1.1, 1.5, 2.3]
    z = [0.01, 0.008, 0.012, 0.006, 0.01, 0.015]
    y = modal_record(f, z, beam_shapes(np.linspace(0.05, 0.95, 20), 6), 100.0, 1200, seed=3)
    y[:, 3] = np.nan
    y[:, 5] += 9.81
    res = identify_window(y, 100.0)
    notes = ' '.join(res.notes)
    assert 'against 8 references' in notes and 'ch3' in notes
    assert 'two parts, 0.1-3.96 Hz and 3.96-40 Hz' in notes
    for f0, z0 in zip(f, z):
        m = _nearest(res.modes, f0)
        assert m.frequency_hz == pytest.approx(f0, rel=0.01)
        assert m.damping_ratio == pytest.approx(z0, rel=0.25)


def test_the_default_band_keeps_high_modes_of_a_short_span_bridge():
    """A short-span bridge's record (5 channels at 100 Hz, modes 0.3-10.3 Hz, as a
    highway overpass has): with no fmax given, the upper part of the default band finds
    the modes above the lag-limited top (6.36 Hz here), the lower part the slow ones; all
    six within 1 % in frequency and 25 % in damping."""
    f = [0.3, 1.2, 3.9, 5.0, 9.8, 10.3]
    z = [0.01, 0.012, 0.009, 0.011, 0.015, 0.013]
    y = modal_record(f, z, beam_shapes(np.linspace(0.07, 0.93, 5), 6), 100.0, 1800, seed=5)
    res = identify_window(y, 100.0)
    assert any('two parts' in n for n in res.notes)
    for f0, z0 in zip(f, z):
        m = _nearest(res.modes, f0)
        assert m.frequency_hz == pytest.approx(f0, rel=0.01)
        assert m.damping_ratio == pytest.approx(z0, rel=0.25)


@pytest.mark.slow
def test_damping_near_uc_is_unbiased_in_one_hour_windows():
    """Issue 27 item 3: a critical mode at 0.2 % damping (0.35 Hz) beside three others,
    40 independent 1 h records of 8 channels at 5 Hz. The mean error of the identified
    damping is within the issue's +-5 % plus 2.5 standard errors of a 40-record mean
    (the scatter is about 27 % a window, so 2.5 x 27 / sqrt(40) = 10.7 %): without the
    finite-record correction (ssi.finite_record_bias, +6 % here; +13 % at c = 2, the
    maximum-likelihood value) the mean sits 1-2 standard errors higher. The scatter is at
    most 1.3 x the Cramer-Rao floor sqrt(zeta / (omega T)) of one mode under white
    noise (measured 1.08-1.33 x over 370 records), widened by 2.5 x the relative
    uncertainty of a 40-record std (1 / sqrt(78)). The issue's floor sqrt(zeta /
    (2 omega T)) is sqrt(2) lower than what a maximum-likelihood fit achieves on the same
    records (docs/identification.md, "Damping near Uc")."""
    f, z = [0.35, 0.62, 1.10, 1.28], [0.002, 0.013, 0.016, 0.007]
    phi = beam_shapes(STATIONS8, 4)
    T, n = 3600.0, 40
    err = []
    for seed in range(n):
        res = identify_window(modal_record(f, z, phi, 5.0, T, seed=7000 + seed), 5.0)
        m = _nearest(res.modes, f[0])
        assert m.frequency_hz == pytest.approx(f[0], rel=0.01)
        err.append(m.damping_ratio / z[0] - 1)
    err = np.array(err)
    se = err.std(ddof=1) / math.sqrt(n)
    assert abs(err.mean()) <= 0.05 + 2.5 * se, (err.mean(), se)
    floor = math.sqrt(z[0] / (2 * math.pi * f[0] * T)) / z[0]
    assert err.std(ddof=1) <= 1.3 * floor * (1 + 2.5 / math.sqrt(2 * (n - 1))), \
        (err.std(ddof=1), floor)


def test_the_finite_record_correction_follows_the_data_length():
    """The correction is c / (omega T) with T the data the correlations had: a window
    with a quarter of its samples missing (NaN) is corrected as one of 3/4 its length
    (the damping of the same record identified both ways differs by about
    c / omega (1 / T_valid - 1 / T), within the jackknife std)."""
    from bridge_sim.identification.ssi import BIAS_DECAY, finite_record_bias

    assert finite_record_bias(0.35, 3600.0) == pytest.approx(
        BIAS_DECAY / (2 * math.pi * 0.35 * 3600.0))
    y = modal_record(F5, Z5, beam_shapes(STATIONS8, 5), 5.0, 3600, seed=3)
    full = _nearest(identify_window(y, 5.0).modes, 0.35)
    gappy = y.copy()
    gappy[::4] = np.nan
    part = _nearest(identify_window(gappy, 5.0).modes, 0.35)
    shift = finite_record_bias(0.35, 0.75 * 3600.0) - finite_record_bias(0.35, 3600.0)
    assert shift > 0
    assert part.damping_ratio == pytest.approx(full.damping_ratio - shift,
                                               abs=full.damping_ratio_std)


@pytest.mark.slow
def test_jackknife_std_against_monte_carlo():
    """40 independent 1200 s records of a 3-mode, 3-channel system at 8 Hz: the jackknife
    std (rms over the runs) against the Monte Carlo scatter of the estimates. Measured
    ratios 0.85-1.4 (the jackknife is on the safe side for damping); the MC std of 40 runs
    is itself uncertain by 1/sqrt(78) = 11 %, so the band [0.6, 1.8] is the measured range
    widened by 2 sigma; a std off by 2x fails."""
    f, z = [0.35, 0.62, 1.10], [0.015, 0.01, 0.02]
    phi = beam_shapes([0.25, 0.4, 0.6], 3)
    est, sd = [], []
    for seed in range(40):
        res = identify_window(modal_record(f, z, phi, 8.0, 1200, seed=seed), 8.0,
                              fmin_hz=0.2)
        ms = [_nearest(res.modes, f0) for f0 in f]
        est.append([(m.frequency_hz, m.damping_ratio) for m in ms])
        sd.append([(m.frequency_std_hz, m.damping_ratio_std) for m in ms])
    est, sd = np.array(est), np.array(sd)
    ratio = np.sqrt(np.mean(sd**2, axis=0)) / est.std(axis=0, ddof=1)
    assert np.all((ratio > 0.6) & (ratio < 1.8)), ratio
    # and the estimates are unbiased to within their scatter: frequency 0.2 %, damping
    # 10 % (measured +6 to +9 % at 1200 s: the finite-record bias of SSI damping)
    np.testing.assert_allclose(est[:, :, 0].mean(axis=0), f, rtol=2e-3)
    np.testing.assert_allclose(est[:, :, 1].mean(axis=0), z, rtol=0.12)


def test_a_too_short_window_is_refused_with_the_reason():
    y = modal_record([0.35], [0.02], np.ones((2, 1)), 10.0, 60, seed=0)
    with pytest.raises(IdentificationError, match='periods of the lowest frequency'):
        identify_window(y, 10.0)


# --- forecast ---------------------------------------------------------------------------

def _window(U, f, z, s):
    return WindowResult(0.0, 3600.0, U, (Mode(f, z, 1e-3, s, (1.0,), ('a',), 20, 20),))


def test_forecast_finds_the_zero_crossing_of_a_known_line():
    """zeta = 0.015 (1 - U / 34) at 4 winds up to 0.85 Uc, each point drawn with the
    scatter of a damping identified from one hour (std sqrt(zeta / (2 omega T)), the
    single-mode Cramer-Rao bound, x 1.5 as measured on the simulated bridge) and
    reporting a jackknife std that is itself noisy (chi^2 with 9 dof): Uc within 5 %
    (the issue's figure) and inside the 90 % band; a second mode with a later crossing
    (Uc 51 m/s) is not the critical one; the margin is Uc - 28.9."""
    rng = np.random.default_rng(0)
    winds = [10.0, 17.0, 24.0, 28.9]
    ws = []
    for U in winds:
        for f, z0, uc in ((0.35, 0.015, 34.0), (0.62, 0.013, 51.0)):
            z = z0 * (1 - U / uc)
            s = 1.5 * math.sqrt(z / (2 * 2 * math.pi * f * 3600))
            s_rep = s * math.sqrt(rng.chisquare(9) / 9)
            ws.append(WindowResult(0.0, 3600.0, U, (Mode(f, z + s * rng.standard_normal(),
                                                         1e-3, s_rep, (1.0,), ('a',), 20,
                                                         20),)))
    out = forecast(ws)
    fc = out.forecast
    assert out.reason is None and fc is not None
    assert fc.mode_frequency_hz == pytest.approx(0.35)
    assert fc.critical_wind_m_per_s == pytest.approx(34.0, rel=0.05)
    assert fc.low_m_per_s < 34.0 < fc.high_m_per_s
    assert fc.margin_m_per_s == pytest.approx(fc.critical_wind_m_per_s - 28.9)
    assert fc.windows_used == 4
    assert set(fc.to_dict()) >= {'critical_wind_m_per_s', 'low_m_per_s', 'high_m_per_s',
                                 'mode_frequency_hz', 'windows_used'}


def test_the_warning_does_not_err_late_on_a_damping_that_steepens_toward_uc():
    """zeta = 0.010 (1 - (U / 40)^2), exact, at 4 winds from 0.45 to 0.85 Uc with 3 h stds
    (the floor sqrt(zeta / (omega T))): the line through them crosses zero late (+7 %,
    its band's low end above Uc: a false reassurance), the U^2 law's band holds Uc, and
    the track's warning (``low_m_per_s``, the governing wind) is the U^2 law's, at or
    below Uc. On a linear truth through the same winds the hedge costs at most 8 % of
    Uc (4 % for the point crossing, see ``shape_hedge``) and never puts the warning
    above the line's band end."""
    from bridge_sim.identification.forecast import shape_hedge

    f, T, uc = 0.35, 10800.0, 40.0
    winds = [0.45 * uc, 0.583 * uc, 0.717 * uc, 0.85 * uc]

    def windows(law):
        out = []
        for U in winds:
            z = law(U / uc)
            s = math.sqrt(z / (2 * math.pi * f * T))
            out.append(WindowResult(0.0, T, U, (Mode(f, z, 1e-3, s, (1.0,), ('a',), 20,
                                                     20),)))
        return out

    steep = forecast(windows(lambda u: 0.010 * (1 - u * u)))
    assert steep.forecast.low_m_per_s > uc  # the line alone would reassure falsely
    (track,) = steep.tracks
    assert track.low_from == 'U^2 law' and track.low_m_per_s <= uc
    assert steep.governing.earliest_m_per_s == track.low_m_per_s
    assert 'U^2 law' in steep.governing.why
    line = forecast(windows(lambda u: 0.010 * (1 - u)))
    (lt,) = line.tracks
    assert line.forecast.low_m_per_s < uc < line.forecast.high_m_per_s
    assert 0.92 * line.forecast.low_m_per_s <= lt.low_m_per_s <= line.forecast.low_m_per_s
    assert shape_hedge(line.trends[0]) == pytest.approx(lt.low_m_per_s)


def _monitor_streams(laws, runs: int, seed: int, steps: int = 6, uc: float = 40.0):
    """``runs`` modelled live-monitor streams (the battery's schedule: the winds 0.45,
    0.6, 0.72 and 0.85 Uc held ``steps`` hops of 600 s each, windows of 3 hops every
    hop): per mode (frequency, law zeta(u), shape), each hop has its own independent
    damping error of 1.2x the floor sqrt(zeta / (omega hop)); a window's damping is the
    mean over its hops (so windows are correlated by their overlap, as the monitor's
    are), its std that mean's, read with 9 degrees of freedom (a jackknife's), its wind
    the mean of its hops'. Yields each stream's windows."""
    rng = np.random.default_rng(seed)
    hop, nb = 600.0, 3
    U_hop = np.repeat(np.array([0.45, 0.6, 0.72, 0.85]) * uc, steps)
    chans = tuple(f'c{j}' for j in range(len(laws[0][2])))
    for _ in range(runs):
        hops = []
        for f, law, shape in laws:
            z = law(U_hop / uc)
            sd = 1.2 * np.sqrt(z / (2 * np.pi * f * hop))
            hops.append((f, z + sd * rng.standard_normal(U_hop.size), sd, shape))
        ws = []
        for k in range(U_hop.size - nb + 1):
            q = slice(k, k + nb)
            ms = tuple(Mode(f, float(e[q].mean()), 1e-4,
                            float(np.sqrt(np.sum(sd[q] ** 2)) / nb
                                  * np.sqrt(rng.chisquare(9) / 9)),
                            shape, chans, 20, 20) for f, e, sd, shape in hops)
            ws.append(WindowResult(k * hop, (k + nb) * hop, float(U_hop[q].mean()), ms))
        yield ws


def test_the_monitor_does_not_err_late_on_a_damping_that_steepens_toward_uc():
    """The battery's quadratic_steep in the live monitor: zeta = 0.010 (1 - (U/40)^2),
    40 modelled streams (``_monitor_streams``), every outlook from the third window on
    (680). Before, only a significant trend got the U^2 law's band (``shape_hedge``); a
    caution (a falling trend not yet significant) or a track whose line rose by chance
    kept the line's set, which on this law starts late: measured here, the line alone
    reassures falsely in 12.5 % of outlooks (on the battery's records 9 of 170, each a
    caution crossing zero at 55-62 m/s). Now every track takes the lower of the two:
    3.4 % measured; asserted at most 5 % plus 2 standard errors (the standard error from
    the streams' spread, outlooks of one stream being correlated), and the line's own
    rate above twice that. On a linear truth the price is an earlier warning, bounded:
    its mean above 0.70 Uc (0.77 measured; the highest wind seen is 0.85 Uc) and false
    safety at most 5 % (0.7 % measured)."""
    def rates(law):
        per, early = [], []
        for ws in _monitor_streams([(0.35, law, (1.0,))], 40, seed=11):
            n = bad = bad_line = 0
            for k in range(3, len(ws) + 1):
                out = forecast(ws[:k], overlapping=True)
                if out.earliest_m_per_s is None:
                    continue
                assert out.earliest_m_per_s == min(t.low_m_per_s for t in out.tracks
                                                   if t.low_m_per_s is not None)
                n += 1
                bad += out.earliest_m_per_s > 40.0
                early.append(out.earliest_m_per_s / 40.0)
                (t,) = out.trends
                line = (t.low_m_per_s if t.reason is None else
                        t.zero_from(min(t.winds) if t.slope < 0 else max(t.winds)))
                bad_line += line is not None and line > 40.0
            per.append((n, bad, bad_line))
        n, bad, bad_line = np.array(per, float).T
        rate = bad.sum() / n.sum()
        se = math.sqrt(np.sum((bad - rate * n) ** 2)) / n.sum()
        return rate, se, bad_line.sum() / n.sum(), float(np.mean(early))

    rate, se, line, _ = rates(lambda u: 0.010 * (1 - u * u))
    assert rate <= 0.05 + 2 * se, (rate, se)
    assert line > 2 * rate and line > 0.08, (line, rate)
    rate, se, _, early = rates(lambda u: 0.012 * (1 - u))
    assert rate <= 0.05 and early > 0.70, (rate, early)


def test_the_mode_most_likely_first_is_named_and_the_warning_stays_lowest():
    """A close pair in the monitor with 3 h steps (the battery's close_pair, modelled:
    critical 0.300 Hz, 0.010 (1 - U/40); a mode 2 % below with another shape, 0.006
    (1 - U/52), lower damping but a shallower fall), 10 streams, 530 outlooks. Early
    in a stream both are cautions, and the lower end of either may come first: naming
    the track whose band end is lowest named the critical mode in 78 % of outlooks.
    ``governing`` now names the track most likely to reach zero first (P from both
    tracks' laws drawn from their fits): 84 % measured, asserted at least 3 points above
    the band-end rule; the warning wind (``earliest_m_per_s``) stays the lowest band end
    over all tracks in every outlook, and ``bound_track`` says whose it is."""
    laws = [(0.300, lambda u: 0.010 * (1 - u), (1.0, 1.0)),
            (0.294, lambda u: 0.006 * (1 - u / 1.3), (1.0, -0.5))]
    n = named = bound = differ = 0
    for ws in _monitor_streams(laws, 10, seed=12, steps=18):
        for k in range(3, len(ws) + 1):
            out = forecast(ws[:k], overlapping=True)
            g = out.governing
            if g is None:
                continue
            lows = [t.low_m_per_s for t in out.tracks if t.low_m_per_s is not None]
            assert g.earliest_m_per_s == min(lows)
            assert out.tracks[g.bound_track].low_m_per_s == g.earliest_m_per_s
            assert g.p_first is None or 0.0 <= g.p_first <= 1.0
            n += 1
            named += g.frequency_hz == 0.300
            bound += g.bound_frequency_hz == 0.300
            if g.track != g.bound_track:
                differ += 1
                assert 'most likely to reach zero damping first' in g.why
                assert g.headline().startswith(f'mode {g.frequency_hz:.4g} Hz governs')
    assert n >= 500 and differ > 0
    assert named >= bound + 0.03 * n, (named / n, bound / n)


def test_fieller_band_covers_the_truth_at_the_stated_rate():
    """500 noisy 4-point fits (5 % noise on the damping): the 90 % Fieller band contains
    Uc in 86-99 % of them (binomial 3 sigma of 500 draws at 0.9 is +-4 %; one-sided: the
    covariance is scaled up by chi^2 with Student's t when points scatter more than their
    stds say, never down; 93.4 % measured over 2000 fits). A fit that refuses (unbounded
    band) counts as covering, and refuses in under 10 % of fits (0.8 % measured)."""
    rng = np.random.default_rng(1)
    U = np.array([12.0, 18.0, 24.0, 29.0])
    hits = refused = 0
    for _ in range(500):
        s = np.full(4, 0.0008)
        z = 0.015 * (1 - U / 34.0) + s * rng.standard_normal(4)
        t = fit_trend(U, z, s)
        if t.reason is not None:
            assert 'not significantly negative' in t.reason
            refused += 1
            hits += 1
            continue
        hits += t.low_m_per_s < 34.0 < t.high_m_per_s
    assert 0.86 <= hits / 500 <= 0.99
    assert refused < 50


def test_smoothed_stds_follow_the_damping_and_keep_the_band_honest():
    """The weights' stds are c sqrt(zeta_fit / T): exact on points on a line, whatever
    the stds' own noise (c is their geometric mean). With damping scatter that grows with
    the damping (var ~ zeta / T) and jackknife stds that follow the estimate (as measured
    on the simulated bridge: d ln std / d ln zeta = 0.47, relative scatter 0.31-0.37,
    here sqrt(chi^2_6 / 6)), over 400 four-wind fits the 90 % band of the smoothed fit
    covers Uc in 85-97 % (binomial 3 sigma of 400 at 0.9: +-4.5 %) and it refuses no
    more often than weighting by each window's own std (measured 13 against 21)."""
    from bridge_sim.identification.forecast import smoothed_stds

    U = np.array([13.7, 18.8, 23.9, 29.0])
    z_true = 0.0155 * (1 - U / 34.2)
    T = np.array([3600.0, 3600.0, 1800.0, 3600.0])
    noisy = np.sqrt(z_true / T) * np.array([1.3, 0.7, 1.1, 0.9])
    sm = smoothed_stds(U, z_true, noisy, T)
    c = np.exp(np.mean(np.log(noisy / np.sqrt(z_true / T))))
    np.testing.assert_allclose(sm, c * np.sqrt(z_true / T), rtol=1e-9)

    rng = np.random.default_rng(3)
    w = 2 * (2 * np.pi * 0.35) * 3600
    s_true = 1.5 * np.sqrt(z_true / w)
    held, refused = 0, {True: 0, False: 0}
    for _ in range(400):
        z = z_true + s_true * rng.standard_normal(4)
        s = 1.5 * np.sqrt(np.maximum(z, 2e-4) / w) * np.sqrt(rng.chisquare(6, 4) / 6)
        for smooth in (True, False):
            t = fit_trend(U, z, s, smooth=smooth)
            refused[smooth] += t.reason is not None
            if smooth:
                held += t.reason is not None or t.low_m_per_s <= 34.2 <= t.high_m_per_s
    assert 0.85 <= held / 400 <= 0.97
    assert refused[True] <= refused[False]


def test_a_refused_trend_heading_to_zero_first_is_a_caution():
    """A mode whose damping falls toward zero at about 38 m/s, but too unevenly for a
    significant slope, beside a mode with a clean forecast at 51 m/s: the forecast is the
    51 m/s mode's, and the outlook names the other as a caution (an early warning must
    not call the bridge safe in silence); a caution is never raised for a mode whose
    line crosses zero after the forecast."""
    U = [13.7, 18.8, 23.9, 29.0]
    a1 = [0.009, 0.003, 0.0065, 0.0025]  # falls, but zig-zags: slope not significant
    s2 = [0.0052, 0.00456, 0.00393, 0.00306]  # a clean line to 51 m/s
    ws = [WindowResult(0.0, 3600.0, u, (Mode(0.35, z, 1e-3, 3e-4, (1.0,), ('a',), 20, 20),
                                        Mode(1.27, y, 1e-3, 3e-4, (1.0,), ('a',), 20, 20)))
          for u, z, y in zip(U, a1, s2)]
    out = forecast(ws)
    assert out.forecast.mode_frequency_hz == pytest.approx(1.27)
    assert out.forecast.critical_wind_m_per_s == pytest.approx(51.3, abs=0.5)
    assert len(out.cautions) == 1 and 'mode 0.35 Hz' in out.cautions[0].text
    assert 'not significant' in out.cautions[0].text and 'caution:' in out.describe()
    c = out.cautions[0]
    assert c.frequency_hz == 0.35 and c.crossing_m_per_s == pytest.approx(38.4, abs=0.5)
    # the warning is on the lowest wind at which the caution's band of its line reaches
    # zero (below its point crossing, and here below the highest wind seen: WARN)
    g = out.governing
    assert g.status == 'caution' and g.frequency_hz == pytest.approx(0.35)
    assert 'non-significant falling trend bounds the warning' in g.why
    assert out.earliest_m_per_s == g.earliest_m_per_s < c.crossing_m_per_s
    assert out.earliest_m_per_s < out.forecast.low_m_per_s
    assert set(c.to_dict()) == {'mode_frequency_hz', 'crossing_m_per_s', 'windows_used',
                                'text'}
    late = [WindowResult(0.0, 3600.0, u, (Mode(1.27, y, 1e-3, 3e-4, (1.0,), ('a',), 20, 20),
                                          Mode(0.35, 0.02 - 1e-5 * u * (1 + (-1) ** k), 1e-3,
                                               3e-4, (1.0,), ('a',), 20, 20)))
            for k, (u, y) in enumerate(zip(U, s2))]
    assert forecast(late).cautions == ()


def _overlapping_streams(nwin: int, per_wind: int, extra: float, runs: int = 400):
    """Coverage of Uc by the 90 % band, bounded fits and their median width, overlapping
    and taken as independent, over ``runs`` modelled streams: each hop has its own
    independent estimate error (std ~ sqrt(zeta / hop)), a window's estimate is the mean
    over its 3 hops plus, with ``extra``, an error of its own (that fraction of the
    mean's std: an SSI estimate is not an average of its hops)."""
    rng = np.random.default_rng(5)
    hop, nb = 600.0, 3
    U_hop = np.repeat([13.7, 18.8, 23.9, 29.0], per_wind)[:nwin + nb - 1]
    z_hop = 0.0155 * (1 - U_hop / 34.2)
    s_hop = 1.5 * np.sqrt(z_hop / (2 * 2 * np.pi * 0.35 * hop))
    out = {ov: {'held': 0, 'bounded': 0, 'widths': []} for ov in (True, False)}
    sl = [slice(k, k + nb) for k in range(nwin)]
    spans = [(k * hop, (k + nb) * hop) for k in range(nwin)]
    for _ in range(runs):
        e = z_hop + s_hop * rng.standard_normal(len(U_hop))
        sd = [np.sqrt(np.sum(s_hop[q] ** 2)) / nb for q in sl]
        U = [U_hop[q].mean() for q in sl]
        z = [e[q].mean() + extra * d * rng.standard_normal() for q, d in zip(sl, sd)]
        s = [d * np.sqrt(1 + extra**2) * np.sqrt(rng.chisquare(9) / 9) for d in sd]
        for ov in (True, False):
            t = fit_trend(U, z, s, spans=spans, overlapping=ov)
            if t.reason is None:
                o = out[ov]
                o['bounded'] += 1
                o['held'] += t.low_m_per_s <= 34.2 <= t.high_m_per_s
                o['widths'].append(t.high_m_per_s - t.low_m_per_s)
    return {ov: (o['held'] / o['bounded'], o['bounded'], float(np.median(o['widths'])))
            for ov, o in out.items()}


def test_overlapping_windows_of_one_stream_keep_the_band_honest():
    """A live monitor's windows (3 hops long, one every hop) share data, so their
    damping estimates are correlated by their overlap (``_overlapping_streams``). With
    ``overlapping=True`` the weighted fit's covariance is taken on that correlation (the
    sandwich) with Satterthwaite's degrees of freedom. 12 windows over 4 winds, 400
    streams: the 90 % band (refusals aside) covers Uc in 85-97 % of fits (94.4 %
    measured; 80 % when the windows are taken as independent: a band too narrow), and
    285 of 400 are bounded. The generalised least squares this replaced (on the inverse
    of the overlap correlation) bounded more here (332), where each window is exactly
    the mean of its hops, but see the next test."""
    from bridge_sim.identification.forecast import overlap_correlation

    np.testing.assert_allclose(overlap_correlation([(0, 3), (1, 4), (3, 6), (10, 11)]),
                               [[1, 2 / 3, 0, 0], [2 / 3, 1, 1 / 3, 0], [0, 1 / 3, 1, 0],
                                [0, 0, 0, 1]])
    got = _overlapping_streams(12, 5, 0.0)
    assert 0.85 <= got[True][0] <= 0.97, got
    assert got[False][0] < 0.85, got
    assert got[True][1] >= 260, got  # refusing is not how it stays honest (285 measured)


def test_many_overlapping_windows_do_not_widen_the_band_beyond_their_overlap():
    """The monitor's 3 h steps: 70 windows, each with an error of its own beside its
    hops' mean (half the mean's std). The band stays honest (85-97 %; 93 % measured) and
    about sqrt(window / hop) = 1.7x as wide as the independent fit's (1.8x measured). The
    generalised least squares it replaced made it 4.0x (9.7 against 2.4 m/s): the
    inverse of the nearly singular overlap correlation weighted combinations of windows
    the model says are noise-free, which these (as SSI estimates) are not; on the
    battery's close pair the critical slope's std came out 4.6x the independent fit's,
    and after 12 h of stream neither mode of the pair had a forecast."""
    got = _overlapping_streams(70, 18, 0.5)
    assert 0.85 <= got[True][0] <= 0.97, got
    assert got[True][1] == 400 and got[True][2] <= 2.2 * got[False][2], got


def test_forecast_refusals_say_why():
    few = [_window(U, 0.35, 0.015 * (1 - U / 34), 1e-3) for U in (10, 20)]
    assert forecast(few).forecast is None
    assert '3 or more windows' in forecast(few).reason
    narrow = [_window(U, 0.35, 0.015 * (1 - U / 34), 1e-4) for U in (20.0, 20.5, 21.0)]
    assert 'too narrow' in forecast(narrow).reason
    flat = [_window(U, 0.35, 0.015 + 1e-4 * (-1) ** i, 1e-3)
            for i, U in enumerate((10, 15, 20, 25))]
    out = forecast(flat)
    assert out.forecast is None
    assert 'not significantly negative' in out.reason or 'does not fall' in out.reason
    rising = [_window(U, 0.35, 0.01 + 1e-4 * U, 1e-5) for U in (10, 15, 20, 25)]
    assert 'does not fall' in forecast(rising).reason
    nowind = [WindowResult(0, 1, None, (Mode(0.35, 0.01, 1e-3, 1e-3, (1.0,), ('a',), 2, 2),))]
    assert 'no window has a wind speed' in forecast(nowind).reason
    assert math.isnan(fit_trend([], [], []).intercept)


def test_exactly_the_minimum_periods_is_enough_whatever_the_rate_rounding():
    """A 100 s record at a rate read from 3-decimal stamps (20.000000000001 Hz) holds 10
    periods of 0.1 Hz: accepted (it was refused as '10 periods, at least 10 needed'); a
    sample fewer is still refused, with a message that shows the shortfall."""
    from bridge_sim.identification.ssi import check_window

    fs = 20.000000000001137
    check_window(2000, fs, 0.1, 10, 10)
    with pytest.raises(IdentificationError, match='9.995 periods'):
        check_window(1999, fs, 0.1, 10, 10)
