"""Turbulent wind (spectral representation, Davenport coherence) and its buffeting of the
FD model against the targets and the linear frequency-domain prediction."""
import numpy as np
import pytest
from scipy.signal import csd, welch

from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.physics.wind.turbulence import (
    TurbulenceError,
    TurbulenceParams,
    TurbulenceStream,
    TurbulentWind,
    buffeting_prediction,
    joint_acceptance,
    spectrum,
)
from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

P = BridgeParams.case_study()
NODES, DS = 33, 195.0 / 32
NPER = 1024
# resolved band: from 8 Welch bins (8 / (NPER dx)) to half the field's Nyquist wavenumber
EDGES = np.geomspace(8.0 / NPER, 0.25, 11)


def _field(comp, spec='kaimal', seed=0, blocks=20):
    p = TurbulenceParams(intensity=0.1, spectrum=spec, seed=seed)
    st = TurbulenceStream(p, comp, NODES, DS)
    return p, st.samples(0, blocks * st.hop)


@pytest.mark.parametrize('spec', ['kaimal', 'von_karman'])
def test_spectra_integrate_to_one(spec):
    # the normalised spectra carry unit variance: integral over kappa within 0.5 %
    # (the quadrature on a log grid to kappa L = 1e6 misses < 0.1 % of the tail)
    for comp in 'uw':
        k = np.geomspace(1e-8, 1e4, 400_001)
        assert np.trapezoid(spectrum(spec, comp, k, 100.0), k) == pytest.approx(1.0, rel=5e-3)


@pytest.mark.slow
@pytest.mark.parametrize('comp,spec', [('u', 'kaimal'), ('w', 'kaimal'), ('w', 'von_karman')])
def test_auto_spectra_within_5_percent(comp, spec):
    """Welch PSD (Hann, NPER = 1024 samples, 50 % overlap, 20 blocks = 143k samples),
    averaged over the 33 nodes and over 10 log-spaced bands of the resolved band
    kappa in [8/(NPER dx), 0.25/dx]: each band within 5 % of the band-averaged target.
    Statistical error: ~270 segments x >= 4 bins x ~10 effective nodes, <= 1.5 % (1 sigma)."""
    p, g = _field(comp, spec)
    f, S = welch(g, fs=1.0 / p.dx, nperseg=NPER, axis=0)
    Sm = S.mean(axis=1)
    target = p.target_spectrum(comp, f)
    for a, b in zip(EDGES[:-1], EDGES[1:]):
        m = (f >= a) & (f < b)
        assert Sm[m].mean() == pytest.approx(target[m].mean(), rel=0.05), (a, b)


@pytest.mark.slow
@pytest.mark.parametrize('comp', ['u', 'w'])
def test_coherence_within_5_percent(comp):
    """Co-coherence Re S_jk / S_jj over all node pairs at separations 1, 2, 4 spacings,
    band-averaged as above, within 5 % of exp(-C kappa ds) wherever the target is >= 0.3
    (below it the relative error of an estimate of a small number is not meaningful)."""
    p, g = _field(comp, seed=3)
    f, S = welch(g, fs=1.0 / p.dx, nperseg=NPER, axis=0)
    Sm = S.mean(axis=1)
    checked = 0
    for d in (1, 2, 4):
        _, C = csd(g[:, :-d], g[:, d:], fs=1.0 / p.dx, nperseg=NPER, axis=0)
        co = C.real.mean(axis=1) / Sm
        for a, b in zip(EDGES[:-1], EDGES[1:]):
            m = (f >= a) & (f < b)
            tgt = p.target_coherence(comp, f[m], d * DS).mean()
            if tgt >= 0.3:
                assert co[m].mean() == pytest.approx(tgt, rel=0.05), (d, a, b)
                checked += 1
    assert checked >= 4


def test_variance_and_crossfade_keep_unit_variance():
    # unit variance minus the part below the lowest represented wavenumber 1/(M dx):
    # for Kaimal that part is 1 - (1 + 6 L/(M dx))^(-2/3); checked within 3 % (the sample
    # variance of 20 blocks of a process with correlation length L_u = 150 m)
    p, g = _field('u', seed=5)
    missing = 1 - (1 + 6 * p.length('u') / (p.block * p.dx)) ** (-2 / 3)
    assert g.var(axis=0).mean() == pytest.approx(1 - missing, rel=0.03)
    st = TurbulenceStream(p, 'u', NODES, DS)
    # the crossfade region alone also keeps the variance (a^2 + b^2 = 1)
    fades = np.concatenate([st.samples(k * st.hop, k * st.hop + p.overlap)
                            for k in range(1, 20)])
    assert fades.var(axis=0).mean() == pytest.approx(1 - missing, rel=0.1)


def test_streams_are_seeded_reproducible_and_random_access():
    p = TurbulenceParams(intensity=0.1, seed=7)
    a = TurbulenceStream(p, 'w', 9, 10.0)
    b = TurbulenceStream(p, 'w', 9, 10.0)
    whole = a.samples(0, 3 * a.hop)
    pieces = np.concatenate([b.samples(i, min(i + 997, 3 * b.hop))
                             for i in range(0, 3 * b.hop, 997)])
    assert np.array_equal(whole, pieces)
    c = TurbulenceStream(TurbulenceParams(intensity=0.1, seed=8), 'w', 9, 10.0)
    assert not np.allclose(c.samples(0, 100), whole[:100])
    # continuous across block boundaries: the largest jump between samples stays of the
    # order of the interior ones (no seam)
    jumps = np.abs(np.diff(whole, axis=0)).max(axis=1)
    seams = jumps[[a.hop * k - 1 for k in (1, 2)]]
    assert seams.max() < 6 * np.median(jumps)


def test_stream_lasts_for_days_in_bounded_memory():
    # 1e8 m of air is 46 days at 25 m/s: any position is generated on the fly (block
    # 14000-odd), only the two latest blocks are kept, and it is still unit variance (10 %:
    # 3 blocks of a process with L_w = 12 m)
    p = TurbulenceParams(intensity=0.1)
    st = TurbulenceStream(p, 'w', 9, 20.0)
    far = st.samples(10**8, 10**8 + 3 * st.hop)
    assert far.var() == pytest.approx(1.0, rel=0.1)
    assert len(st._cache) <= 2 and st.blocks_generated <= 5


def test_joint_acceptance_matches_the_double_sum():
    rng = np.random.default_rng(0)
    phi = rng.normal(size=17)
    rho = np.array([0.0, 0.3, 0.9, 1.0])
    jk = np.abs(np.subtract.outer(np.arange(17), np.arange(17)))
    direct = [phi @ (r ** jk) @ phi for r in rho]
    assert np.allclose(joint_acceptance(phi, rho), direct, rtol=1e-12)


@pytest.mark.parametrize('kwargs,match', [
    ({'intensity': -0.1}, 'turbulence_intensity'),
    ({'length_scale': -5.0}, 'turbulence_length_scale'),
    ({'length_scale': 0.0}, 'turbulence_length_scale'),
    ({'intensity': float('nan')}, 'turbulence_intensity'),
    ({'spectrum': 'dryden'}, 'spectrum'),
    ({'seed': -1}, 'turbulence_seed'),
    ({'block': 1000}, 'power of two'),
])
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(TurbulenceError, match=match):
        TurbulenceParams(**kwargs)


def test_wind_scales_with_the_mean_speed():
    w = TurbulentWind(TurbulenceParams(intensity=0.1, seed=2), 16, 195.0)
    x = np.arange(0.0, 20000.0, 1.0)
    u10, w10 = w.field(x, 10.0)
    u20, w20 = w.field(x, 20.0)
    assert np.allclose(u20, 2 * u10) and np.allclose(w20, 2 * w10)
    # sigma_u = I U (minus the unrepresented low wavenumbers), sigma_w = 0.5 I U
    assert u10.std() == pytest.approx(1.0, rel=0.15)
    assert w10.std() == pytest.approx(0.5, rel=0.1)


@pytest.mark.slow
def test_buffeting_rms_of_the_critical_mode_within_10_percent():
    """Below Uc (U = 15 m/s = 0.44 Uc, I_u = 0.1, Kaimal, N = 32, dt = 0.04 s): the RMS of
    the FD projection on A1 over 12000 s (after 5 decay times of spin-up) against
    ``buffeting_prediction`` (modal admittance with the structural plus aerodynamic
    damping -(d0 + d1 u), joint acceptance of the Davenport coherence). Statistical
    error of an RMS from a record T of a mode with damping rate zeta omega:
    0.5 / sqrt(zeta omega T) = 3.3 % here (1 sigma): 10 % is 3 sigma."""
    crit = critical_mode(P)
    N, dt_s, U = 32, 0.04, 15.0
    mon = Monitor(P, N, dt_s, MonitoringConfig(turbulence_intensity=0.1, sensor_rate=0,
                                               turbulence_seed=11))
    sim = FDSimulation(P, N, dt_s * P.Omega)
    sim.set_wind(P.u_from_U(U))
    phi = crit.mode.on_grid(N)[1:-1]
    zw = -(crit.d0 + crit.d1 * sim.u)
    pred = buffeting_prediction(P, mon.turb, phi, crit.omega, zw, U, N)
    spin = int(5 / (zw * P.Omega) / dt_s)
    mon.advance(sim, spin)
    q = []
    for _ in range(int(12000 / dt_s) // 25):
        mon.advance(sim, 25)
        q.append(sim.x @ phi / (phi @ phi))
    assert np.std(q) == pytest.approx(pred, rel=0.10)


def test_fd_input_is_the_trapezoidal_average():
    """A uniform static load q on the FD model settles at K x = q (the load enters as
    the step-end average; a steady load must give the static deflection to the
    solver's round-off, 1e-9 relative)."""
    N = 16
    sim = FDSimulation(P, N, 0.05)
    n = sim.sys.n
    q = np.full(n, 1e-4)
    for _ in range(400):
        sim.advance(100, load=np.tile(q, (101, 1)), damp=np.zeros((101, n)))
    x_static = np.linalg.solve(sim.sys.dense('K'), q)
    assert np.allclose(sim.x, x_static, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize('backend', ['numba', 'numpy'])
def test_fd_without_input_is_unchanged(backend):
    """Zero input gives bit for bit the run without input (the input path adds exactly
    nothing), and the backends agree on a run with input (1e-12 relative: the same
    arithmetic in a different order)."""
    crit = critical_mode(P)
    runs = []
    for kw in ({}, {'load': np.zeros((201, 31)), 'damp': np.zeros((201, 31))}):
        s = FDSimulation(P, 32, 0.01, backend=backend)
        s.set_mode(crit.mode, 0.005)
        s.set_wind(0.6)
        s.advance(200, **kw)
        runs.append((s.x.copy(), s.v.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    rng = np.random.default_rng(4)
    L, D = rng.normal(size=(201, 31)) * 1e-3, rng.normal(size=(201, 31)) * 1e-2
    out = []
    for be in ('numba', 'numpy'):
        s = FDSimulation(P, 32, 0.01, backend=be)
        s.set_mode(crit.mode, 0.005)
        s.set_wind(0.6)
        s.advance(200, load=L, damp=D)
        out.append(s.x)
    assert np.allclose(out[0], out[1], rtol=1e-12, atol=1e-15)


def test_fd_input_shape_is_checked():
    s = FDSimulation(P, 16, 0.01)
    with pytest.raises(ValueError, match='load must have shape'):
        s.advance(10, load=np.zeros((10, 15)))
