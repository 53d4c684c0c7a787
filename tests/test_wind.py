"""Wind profiles (pure functions): shapes, gust statistics, streaming, hostile values."""
import math
import sys
import tracemalloc

import numpy as np
import pytest

from bridge_sim.io import wind as WIO
from bridge_sim.physics.wind import profiles as W


def test_shapes():
    tri = W.triangle(20, 40, 100, 300)
    assert tri(0) == 20 and tri(100) == 40 and tri(250) == pytest.approx(30) and tri(400) == 20
    assert tri.duration == 400
    st = W.steps([30, 36, 24], hold=10)
    assert [st(t) for t in (5, 15, 25)] == [30, 36, 24] and st.duration == 30
    assert W.ramp(10, 20, 10)(5) == 15
    s = W.sine(30, 4, 100)
    assert s(25) == pytest.approx(34) and s(75) == pytest.approx(26)
    assert W.constant(38)(1e6) == 38 and math.isinf(W.constant(38).duration)


@pytest.mark.slow
def test_gusty_statistics_follow_the_von_karman_spectrum():
    g = W.gusty(36.0, 0.1, 3600.0, seed=7)
    t = np.arange(0, 3600, 0.05)
    u = np.array([g(x) for x in t])
    # mean and standard deviation: the synthesised variance is the spectrum's integral
    # over [1/T, 2 Hz], which holds ~95 % of sigma^2 for L = 150 m, U = 36 m/s
    assert u.mean() == pytest.approx(36.0, abs=0.5)
    assert u.std() == pytest.approx(3.6, rel=0.12)
    assert np.all(u >= 0)
    assert W.gusty(36.0, 0.1, 600.0, seed=7)(100.0) == W.gusty(36.0, 0.1, 600.0, seed=7)(100.0)
    assert W.gusty(36.0, 0.1, 600.0, seed=8)(100.0) != W.gusty(36.0, 0.1, 600.0, seed=7)(100.0)


def test_gusts_are_the_turbulence_generators_von_karman_field():
    """Issue 20: one von Karman generator. A gusty profile is one point of the frozen
    field of physics.wind.turbulence (the node's), carried past at the mean speed; a
    sample depends only on its index, so any reading order gives the same profile."""
    from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulenceStream

    g = W.gusty(36.0, 0.15, 100000.0, seed=3)
    field = TurbulenceStream(TurbulenceParams(intensity=0.15, seed=3, spectrum='von_karman',
                                              dx=36.0 * g.dt, block=4096, overlap=512),
                             'u', n_nodes=2, node_spacing=1.0)
    k = np.arange(9000)
    expected = np.maximum(36.0 + 0.15 * 36.0 * field.samples(0, 9000)[:, 0], 0.0)
    np.testing.assert_array_equal(g.samples(k), expected)  # the same arithmetic: exact
    rng = np.random.default_rng(0)
    order = rng.permutation(k.size)
    streamed = np.array([g(k[j] * g.dt) for j in order])
    # k dt / dt can round below k: linear interpolation then reads 1e-12 of the next sample
    np.testing.assert_allclose(streamed, expected[order], rtol=0, atol=1e-9)
    # between samples the profile is the linear interpolation of its neighbours
    t = 234.567
    i = int(t / g.dt)
    frac = t / g.dt - i
    assert g(t) == pytest.approx(expected[i] + frac * (expected[i + 1] - expected[i]),
                                 abs=1e-9)
    # held at the ends, like the tabulated profiles
    assert g(-5.0) == g(0.0) and g(1e9) == g(g.duration)


def test_gust_memory_does_not_grow_with_the_duration():
    """Issue 12.7: 100000 s of gusts used to need a 6 GiB array; the field keeps two
    blocks, so what reading a profile allocates is the same for 600 s and 1e7 s."""
    peaks = []
    tracemalloc.start()
    try:
        for d in (600.0, 1e7):
            g = W.gusty(36.0, 0.1, d, seed=1)
            tracemalloc.reset_peak()
            for x in np.linspace(0.0, d, 500):
                g(x)
            peaks.append(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()
    assert g.work_bytes == W.gusty(36.0, 0.1, 600.0, seed=1).work_bytes
    # measured 2.77 MB for both (block temporaries and the FFT's own): the same within
    # 10 %, and far below the 8 MiB this test has always allowed
    assert abs(peaks[1] - peaks[0]) <= 0.1 * peaks[0] and peaks[1] < 8 * 2**20


@pytest.mark.parametrize('make, match', [
    (lambda: W.constant(-1), 'speed must be >= 0'),
    (lambda: W.constant(1e308), 'speed must be <= 200'),
    (lambda: W.constant(float('inf')), 'speed must be a finite number'),
    (lambda: W.constant('30'), 'speed must be a number'),
    (lambda: W.ramp(10, 20, 0), 'duration must be >= 0.001'),
    (lambda: W.ramp(10, 20, 5e-324), 'duration must be >= 0.001'),
    (lambda: W.ramp(10, 20, 1e308), 'duration must be <= 1e\\+09'),
    (lambda: W.triangle(20, float('nan'), 10), 'high must be a finite number'),
    (lambda: W.steps([], 10), 'at least one speed'),
    (lambda: W.steps([1.0] * 10, 1e9), 'last longer than'),
    (lambda: W.sine(30, 4, 1e-300), 'period must be >= 0.001'),
    (lambda: W.sine(150, 100, 10), 'mean \\+ amplitude must be <= 200'),
    (lambda: W.gusty(30, 0.9, 100), 'absurd'),
    (lambda: W.gusty(30, 0.1, 100, seed=-1), 'seed must be an integer'),
    (lambda: W.gusty(30, 0.1, 100, seed=2**64), 'seed must be an integer'),
    (lambda: W.gusty(30, 0.1, 100, seed=1.5), 'seed must be an integer'),
    (lambda: W.gusty(30, 0.1, 0.5), 'duration must be >= 1'),
    (lambda: W.gusty(0.0, 0.1, 100), 'mean must be > 0'),
    (lambda: W.gusty(30, 0.1, 100, length_scale=1e308), 'length_scale must be <= 10000'),
])
def test_bad_profiles(make, match):
    with pytest.raises(W.WindProfileError, match=match):
        make()


@pytest.mark.parametrize('value', [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1e-300,
                                   W.MAX_SPEED, np.float32(30.0), np.int64(30)])
def test_edge_speeds_make_finite_non_negative_profiles(value):
    p = W.constant(value)
    assert p(0.0) >= 0 and math.isfinite(p(0.0)) and math.copysign(1, p(0.0)) == 1
    tri = W.triangle(value, W.MAX_SPEED, W.MIN_TIME)
    assert all(math.isfinite(tri(t)) and tri(t) >= 0 for t in (0, 5e-4, 1e-3, 2e-3))


def test_sine_over_its_whole_time_range_is_finite():
    s = W.sine(30.0, 4.0, W.MIN_TIME)
    for t in (0.0, 1.0, W.MAX_TIME, sys.float_info.max):
        v = s(t)
        assert math.isfinite(v) and 26.0 - 1e-9 <= v <= 34.0 + 1e-9


# --- CSV files ------------------------------------------------------------------------------
@pytest.mark.parametrize('text, match', [
    ('0,10,5\n1,20,5\n', ':1: expected 2 columns "time, speed", got 3'),
    ('t,u\n0,10\n1,20,\n', ':3: expected 2 columns'),
    ('0,10\n1e308,20\n', ':2: time must be finite and within'),
    ('0,10\nnan,20\n', ':2: time must be finite'),
    ('0,10\n1,-0.5\n', ':2: speed must be in'),
    ('0,10\n1,1e400\n', ':2: speed must be in'),
    ('0,10\n0,20\n', ':2: times must increase'),
    ('time,speed\n', 'no \\(time, speed\\) rows'),
    ('0,10\n5,x\n', ':2: not numbers'),
    ('-9e8,10\n9e8,20\n', 'more than 1e\\+09 s'),
])
def test_bad_csv_names_the_line(tmp_path, text, match):
    f = tmp_path / 'w.csv'
    f.write_text(text)
    with pytest.raises(W.WindProfileError, match=match):
        WIO.from_csv(f)


def test_csv_accepts_header_comments_blank_lines_and_a_bom(tmp_path):
    f = tmp_path / 'w.csv'
    f.write_text('\ufefftime,speed\n# measured\n\n10,20\n 20 , 30 \n')
    p = WIO.from_csv(f)
    assert p.duration == 10 and p(5) == 25


def test_csv_refuses_binary_non_utf8_fifo_and_directory(tmp_path):
    import os

    (tmp_path / 'bin.csv').write_bytes(bytes(range(256)))
    (tmp_path / 'latin1.csv').write_bytes('0,10\n# caf\xe9\n1,20\n'.encode('latin-1'))
    os.mkfifo(tmp_path / 'fifo.csv')
    cases = {'bin.csv': 'binary file', 'latin1.csv': 'latin1.csv:2: not UTF-8',
             'fifo.csv': 'not a regular file', '.': 'is a directory'}
    for name, match in cases.items():
        with pytest.raises(W.WindProfileError, match=match):
            WIO.from_csv(tmp_path / name)  # a FIFO is refused without opening it: no hang


def test_vectorised_values_equal_the_scalar_profile():
    """The dry run evaluates 4096 times at once; each profile kind gives the same numbers
    as one call per time (to 1e-12 m/s: numpy's and math's sin may differ by an ulp)."""
    profiles = [W.constant(30), W.ramp(20, 40, 10), W.steps([30, 36, 24], 3),
                W.triangle(20, 40, 5, 7), W.sine(30, 4, 3.3), W.gusty(36, 0.1, 200.0, seed=5)]
    t = np.concatenate([np.linspace(-1.0, 250.0, 5000), [0.0, 1e9]])
    for p in profiles:
        scalar = np.array([p(x) for x in t])
        assert np.max(np.abs(p.values(t) - scalar)) <= 1e-12, p.name


def test_csv_over_the_size_limit_is_refused_unread(tmp_path):
    f = tmp_path / 'huge.csv'
    with open(f, 'wb') as fh:  # sparse: no disk used, nothing to read
        fh.truncate(WIO.MAX_CSV_BYTES + 1)
    with pytest.raises(W.WindProfileError, match='more than the 268435456 bytes'):
        WIO.from_csv(f)
