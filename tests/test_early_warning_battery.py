"""The scored battery of the early warning (benchmarks/bench_early_warning.py, issue 27
item 7): its generator, its scoring on outlooks whose right answer is known, and a tiny
battery run end to end. The figures themselves are the benchmark's, not asserted here."""
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete, lfilter, ss2tf

from bridge_sim.identification import WindowResult, forecast
from bridge_sim.identification.ssi import Mode
from bridge_sim.identification.synthetic import stepped_modal_record

_BENCH = Path(__file__).parents[1] / 'benchmarks'
sys.path.insert(0, str(_BENCH))  # as when it runs: its folder first (benchmarks/common.py)
_spec = importlib.util.spec_from_file_location('bench_early_warning',
                                               _BENCH / 'bench_early_warning.py')
bench = importlib.util.module_from_spec(_spec)
sys.modules['bench_early_warning'] = bench  # dataclasses look their module up
_spec.loader.exec_module(bench)


def test_stepped_record_is_the_exact_discretisation_and_carries_its_state():
    """One mode, one segment: the same samples as scipy's zero-order-hold discretisation
    (cont2discrete + lfilter) of the same force, to round-off (1e-12 of the RMS); the
    same wind split into two segments gives the same stream (the state is carried)."""
    f, z, fs = 0.35, 0.01, 5.0
    w = 2 * math.pi * f
    A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, np.array([[0.0], [1.0]]), A[1:2],
                                       np.array([[1.0]])), 1 / fs, method='zoh')
    num, den = ss2tf(Ad, Bd, Cd, Dd)

    def modes(U):
        return [f], [z], [1.0]
    one = stepped_modal_record(modes, [(10.0, 600.0)], np.ones((1, 1)), fs, seed=4,
                               noise_fraction=0.0)
    force = np.random.default_rng(4).standard_normal((3000, 1))[:, 0]
    ref = lfilter(num[0], den, force)
    assert np.max(np.abs(one[:, 0] - ref)) < 1e-12 * ref.std()
    two = stepped_modal_record(modes, [(10.0, 200.0), (10.0, 400.0)], np.ones((1, 1)),
                               fs, seed=4, noise_fraction=0.0)
    assert np.max(np.abs(two - one)) < 1e-12 * ref.std()


def _windows(uc, f=0.35, zeta0=0.01, winds=(18.0, 24.0, 28.8, 34.0)):
    """Four windows whose damping lies exactly on zeta0 (1 - U / uc), std 1e-4."""
    return [WindowResult(3600.0 * k, 3600.0 * (k + 1), U,
                         (Mode(f, zeta0 * (1 - U / uc), 1e-4, 1e-4, (1.0, 0.5),
                               ('a', 'b'), 20, 20),))
            for k, U in enumerate(winds)]


def test_scoring_on_outlooks_with_a_known_answer():
    """A forecast from points exactly on a line crossing zero at 40 m/s: scored against
    Uc = 40 it is right (error < 0.1 %, band holds, not falsely safe, the 0.35 Hz mode
    named among 0.35 / 0.36 / 0.62 Hz); against Uc = 30 the same outlook is falsely safe
    and its band misses; naming is by the nearest true frequency."""
    out = forecast(_windows(40.0))
    assert out.forecast is not None
    good = bench.score_outlook(out, 40.0, (0.35, 0.36, 0.62), 0)
    assert abs(good['error_pct']) < 0.1 and good['band_holds']
    assert not good['false_safety'] and good['named_critical']
    bad = bench.score_outlook(out, 30.0, (0.35, 0.36, 0.62), 0)
    assert bad['false_safety'] and not bad['band_holds']
    assert bad['error_pct'] == pytest.approx(100 * (out.forecast.critical_wind_m_per_s
                                                    / 30.0 - 1))
    other = bench.score_outlook(out, 40.0, (0.30, 0.351, 0.62), 0)
    assert not other['named_critical']
    s = bench.summarise([good, bad, other])
    assert (s['outlooks'], s['with_warning'], s['false_safety'], s['named_critical'],
            s['forecasts'], s['band_holds'], s['within_5pct']) == (3, 3, 1, 2, 3, 2, 2)
    assert s['false_safety_rate'] == pytest.approx(1 / 3)


def test_an_outlook_without_a_warning_is_not_counted_as_safe():
    """Two windows give no trend: no warning bound, so no false safety and no forecast;
    the rates are over the outlooks that give a warning."""
    out = forecast(_windows(40.0)[:2])
    s = bench.score_outlook(out, 40.0, (0.35,), 0)
    assert s['earliest'] is None and not s['false_safety'] and s['estimate'] is None
    summ = bench.summarise([s])
    assert summ['with_warning'] == 0 and math.isnan(summ['false_safety_rate'])


@pytest.mark.slow
def test_a_tiny_battery_scores_what_it_forecast():
    """One seed of the separated case, 1200 s per wind, and the monitor on a stream of
    1200 s steps (4800 s: windows of 1800 s every 600 s end at 1800, ..., 4800 s, so 6
    outlooks): the battery's scores are those of the outlooks recomputed from the same
    seed (the generator is deterministic), one per record length and one per monitor
    window."""
    res = bench.run_battery(['separated'], 1, [1200.0], [1200.0], progress=lambda s: None)
    r = res['separated']
    assert len(r['1200 s']) == 1 and len(r['monitor 1200 s']) == 6
    case = bench.make_case('separated', 0)
    outlook, windows = bench.per_wind_records(case, 1200.0, 0)
    assert [w.wind_m_per_s for w in windows] == [f * bench.UC for f in bench.FRACTIONS]
    assert r['1200 s'][0] == bench.score_outlook(outlook, bench.UC, case.frequencies, 0)
    # the critical mode's damping error per wind, against the law the record was made of
    d = r['damping 1200 s']
    assert [x['fraction'] for x in d] == list(bench.FRACTIONS)
    for x, w in zip(d, windows):
        m = min(w.modes, key=lambda m: abs(m.frequency_hz - 0.35))
        assert x['zeta'] == pytest.approx(0.012 * (1 - x['fraction']))
        assert x['error'] == pytest.approx(m.damping_ratio / x['zeta'] - 1)
    outs = bench.monitor_stream(case, 1200.0, 0)
    assert [bench.score_outlook(o, bench.UC, case.frequencies, 0) for o in outs] == \
        r['monitor 1200 s']
    assert r['final monitor 1200 s'] == r['monitor 1200 s'][-1:]
