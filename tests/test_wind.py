"""Wind profiles (pure functions)."""
import math

import numpy as np
import pytest

from bridge_sim.physics import wind as W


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


@pytest.mark.parametrize('make, match', [
    (lambda: W.constant(-1), 'speed must be >= 0'),
    (lambda: W.ramp(10, 20, 0), 'duration must be > 0'),
    (lambda: W.triangle(20, float('nan'), 10), 'high must be a finite number'),
    (lambda: W.steps([], 10), 'at least one speed'),
    (lambda: W.gusty(30, 0.9, 100), 'absurd'),
])
def test_bad_profiles(make, match):
    with pytest.raises(W.WindProfileError, match=match):
        make()
