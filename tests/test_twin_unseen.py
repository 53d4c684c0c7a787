"""The calibrated twin on cases its own battery did not hold (issue 32, third review):
the cubic and quintic aerodynamic coefficients of the truth off their design values, and
a sensor with no position, a unit with a prefix. Truths generated here from the project's model
(tests/support/twin.synthetic: each identified mode's frequency and damping drawn about
the truth's own, with the identification's stated scatter)."""
import math

import numpy as np
import pytest

from bridge_sim.calibration import calibrate, observations_from_windows
from bridge_sim.calibration.forecast import outcome
from bridge_sim.calibration.model import model_modes
from bridge_sim.identification.ssi import Mode
from bridge_sim.identification.units import acceleration_scale
from bridge_sim.identification.window import WindowResult
from support.twin import DESIGN, STATIONS, synthetic

FREE = ('eta_b', 'ce_b', 'eta_c', 'EbIb', 'EcAc', 'A1')


def _truth(seed):
    """The case study with the structural damping +-40 %, A1 +-20 % and A3, A5 +-20 %
    (uniform; the issue's ranges, and for A3 and A5 A1's): a wind tunnel's cubic and
    quintic coefficients are as uncertain as its linear one, and no record below Uc
    says which they are."""
    rng = np.random.default_rng(1000 + seed)
    f = {'eta_b': 0.4, 'ce_b': 0.4, 'A1': 0.2, 'A3': 0.2, 'A5': 0.2}
    return DESIGN.replace(**{k: getattr(DESIGN, k) * (1 + rng.uniform(-r, r))
                             for k, r in f.items()})


def test_uninformed_a3_a5_widen_the_u_star_and_a_plus_bands_to_hold_the_truth():
    """Eight truths whose A3 and A5 differ from the design's, calibrated with the default
    --free (A3, A5 not fitted). Before, the forecast held them at their design values:
    its U* band held the truth in about half of such cases and its a+ bands in 9 of 258
    (39 truths, 13 bridges, docs/calibration.md), a confident wrong number. Now they are
    sampled from their prior (0.2), and the bands must hold the truth at about their
    nominal 90 %: U* in 6 of 8 at least (binomial, p = 0.9: P(X <= 5) = 0.04), a+ at
    1-1.2 of the forecast Uc in 80 % of the (truth, wind) pairs at least. Uc is blind to
    A3 and A5: its band's low end must never lie above the truth (false safety) and it
must hold the truth in 6 of 8 (as U*'s; seeded: 6 here, both misses early), and the
    note and the JSON name what was sampled. Seeded: the counts are fixed numbers of
    these draws, not a rate that can flicker."""
    us_held, a_held, a_n, uc_held, uc_safe = 0, 0, 0, 0, 0
    for seed in range(8):
        truth = _truth(seed)
        cal = calibrate(DESIGN, synthetic(truth, seed=seed), free=FREE)
        assert dict(cal.sampled) == {'A3': 0.2, 'A5': 0.2}
        assert any('samples them from their priors' in n for n in cal.notes)
        fc = cal.forecast(samples=200, seed=seed)
        assert fc.to_dict()['method']['sampled_from_prior'] == {'A3': 0.2, 'A5': 0.2}
        winds = [u for u, _ in fc.amplitudes]
        true = outcome(truth, cal.mode_count, winds)
        b = fc.critical_wind
        uc_held += b.low <= true.uc <= b.high
        uc_safe += b.low <= true.uc
        f = fc.fold_wind
        us_held += f.low <= true.fold <= f.high
        for (u, band), a in zip(fc.amplitudes, true.amplitudes):
            if u >= b.value and math.isfinite(a) and band.low is not None:
                a_n += 1
                a_held += band.low <= a <= band.high
    assert uc_safe == 8 and uc_held >= 6, (uc_safe, uc_held)
    assert us_held >= 6, us_held
    assert a_n >= 24 and a_held >= 0.8 * a_n, (a_held, a_n)


def test_a3_a5_held_at_their_design_values_on_request():
    """--prior A3=1e-6,A5=1e-6 (the smallest prior) holds them: the U* band then comes
    from the fitted parameters alone and is narrower than with the default prior, on
    the same records and draws of those parameters; Uc's band is the same to 1e-9
    (the fitted parameters' draws come first and A3, A5 do not move Uc)."""
    obs = synthetic(_truth(0), seed=0)
    wide = calibrate(DESIGN, obs, free=FREE).forecast(samples=200)
    held = calibrate(DESIGN, obs, free=FREE, priors={'A3': 1e-6, 'A5': 1e-6}
                     ).forecast(samples=200)
    w = wide.fold_wind.high - wide.fold_wind.low
    h = held.fold_wind.high - held.fold_wind.low
    assert h < 0.6 * w, (h, w)
    assert math.isclose(wide.critical_wind.low, held.critical_wind.low, rel_tol=1e-9)
    assert math.isclose(wide.critical_wind.high, held.critical_wind.high, rel_tol=1e-9)


def test_a_sensor_without_a_position_leaves_the_others_placed():
    """Four channels, positions for three (one sensor's position lost, a bridge/
    description without it): the shape is compared on the three placed, so a mode at a
    model mode's frequency whose shape is not the model's (alternating signs: a torsional
    mode the vertical model lacks) is still named 'not in the model'. Before, the one
    unplaced channel made every window's positions unknown, every mode was matched by
    frequency alone and the torsional one was fitted as the model's mode (as it is here
    with no positions at all)."""
    a2 = model_modes(DESIGN, 2)['antisymmetric 2'].frequency_hz
    obs = [o for o in synthetic(DESIGN, noise=0.0) if abs(o.frequency_hz / a2 - 1) > 0.01]
    windows = []
    for start in sorted({o.start_s for o in obs}):
        group = [o for o in obs if o.start_s == start]
        modes = [Mode(o.frequency_hz, o.damping_ratio, o.frequency_std_hz,
                      o.damping_ratio_std, o.shape, o.channels, 20, 5) for o in group]
        # at A2's frequency, in place of A2: a shape of alternating signs
        modes.append(Mode(a2 * 1.01, 0.01, 0.002, 0.002, (1.0, -1.0, 1.0, -1.0),
                          group[0].channels, 20, 5))
        windows.append(WindowResult(start, start + group[0].duration_s,
                                    group[0].wind_m_per_s, tuple(modes)))
    plain = calibrate(DESIGN, observations_from_windows(windows, None), free=FREE)
    assert len(plain.matches) == len(obs) + len(windows)  # by frequency: taken for A2
    placed = {'ch0': STATIONS[0], 'ch1': STATIONS[1], 'ch3': STATIONS[3]}
    got = observations_from_windows(windows, placed)
    assert all(o.channels == ('ch0', 'ch1', 'ch3') for o in got)
    assert all(o.stations_m == (STATIONS[0], STATIONS[1], STATIONS[3]) for o in got)
    assert all(max(abs(v) for v in o.shape) == 1.0 for o in got)
    cal = calibrate(DESIGN, got, free=FREE)
    unmodelled = [m for m in cal.misfits if m.kind == 'unmodelled mode']
    assert len(unmodelled) == 1 and unmodelled[0].windows == len(windows), \
        [m.message for m in cal.misfits]
    assert len(cal.matches) == len(obs)
    # one placed channel: no shape to compare, the positions are unknown as before
    one = observations_from_windows(windows, {'ch0': STATIONS[0]})
    assert all(o.stations_m is None and len(o.channels) == 4 for o in one)


@pytest.mark.parametrize('name, scale', [
    ('mid [um/s^2]', 1e-6), ('mid [µm/s²]', 1e-6), ('mid [mm s-2]', 1e-3),
    ('mid [milli-g]', 9.80665e-3), ('mid [micro g]', 9.80665e-6), ('mid [km/s^2]', 1e3),
    ('mid [m s-2]', 1.0), ('mid [mg]', 9.80665e-3), ('mid [mm]', 1.0)])
def test_a_prefixed_acceleration_unit_gives_its_scale(name, scale):
    """An SI prefix on m/s^2 or g in a column's name is that many m/s^2 (the shapes of a
    logger mixing units are compared once scaled); before, a unit outside the fixed
    table ('um/s^2', 'mm s-2', 'milli-g') was read as m/s^2, its shape 1e3-1e6 too
    large. A displacement ('mm') is no acceleration and keeps 1 (kind_of leaves it out).
    Exact to 1e-12: a product of two decimal constants."""
    assert acceleration_scale(name) == pytest.approx(scale, rel=1e-12)
